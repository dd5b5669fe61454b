"""The topic contract of the rover-side nodes and the simulator (names and types, no ROS).

Each node's topic table (:data:`CONTROLLER_TOPICS`, :data:`FOLLOWER_TOPICS`,
:data:`SIM_TOPICS`) is the one its ``--help`` prints and the docs show (:func:`topic_table`); a
test checks that a node creates exactly these. Frames and conventions: ``docs/conventions.md``.
"""

from typing import NamedTuple

#: Wheel velocity commands (``std_msgs/Float64MultiArray``, rad/s, order :data:`WHEELS`).
COMMAND_TOPIC = 'wheel_velocity_controller/commands'
#: The controller's Eq. 9 heading offset, ``std_msgs/Float64`` (rad, CCW +): the angle from the
#: body's yaw to the heading it steers the Axels to (``alpha - psi``; 0 without steer
#: compensation). Published after each control step; the path follower pursues on it.
HEADING_OFFSET_TOPIC = 'heading_offset'
#: The plant's ground truth (``nav_msgs/Odometry``); nothing on the rover side reads it.
GROUND_TRUTH_TOPIC = 'ground_truth/odom'
#: The controller's terrain model: its track samples (``sensor_msgs/PointCloud2``) and the
#: surface it stands on (``visualization_msgs/MarkerArray``), for RViz or Foxglove.
TERRAIN_POINTS_TOPIC = 'terrain/contact_points'
TERRAIN_SURFACE_TOPIC = 'terrain/surface'
#: Wheel order of every command, measurement and per-wheel value.
WHEELS = ('rear_left', 'rear_right', 'front_left', 'front_right')
#: Nanoseconds per second, for ROS stamps and clocks.
NS_PER_S = 1_000_000_000


class Topic(NamedTuple):
    """One topic of a node: direction, name (relative names follow a namespace), type, content."""

    direction: str    #: 'in' or 'out'
    name: str
    type: str         #: ``package/msg/Name``
    about: str


#: The topics ``duaxel_controller`` creates (besides rclpy's own ``/rosout`` and
#: ``/parameter_events``).
CONTROLLER_TOPICS = (
    Topic('in', 'cmd_vel', 'geometry_msgs/msg/Twist',
          'the commanded body twist (TwistStamped with use_stamped_vel: true)'),
    Topic('in', 'joint_states', 'sensor_msgs/msg/JointState',
          'steer, front roll and wheel joints, by the configured names'),
    Topic('in', 'imu', 'sensor_msgs/msg/Imu',
          'body roll and pitch from the gyro and accelerometer (the orientation with '
          'tilt_source: orientation or without an accelerometer)'),
    Topic('out', COMMAND_TOPIC, 'std_msgs/msg/Float64MultiArray',
          'wheel speeds, rad/s, [rear_left, rear_right, front_left, front_right], every step'),
    Topic('out', 'odom', 'nav_msgs/msg/Odometry',
          '3D kinematic odometry, odom -> base_link (REP-105), heading from the gyro and the '
          'wheels'),
    Topic('out', HEADING_OFFSET_TOPIC, 'std_msgs/msg/Float64',
          "Eq. 9's heading offset, rad: the heading the Axels are steered to less the body yaw "
          '(0 without steer compensation), for duaxel_path_follower'),
    Topic('out', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
          'status with a message to act on, compensation terms, Newton status, input ages, '
          'odometry slip residual'),
    Topic('out', TERRAIN_POINTS_TOPIC, 'sensor_msgs/msg/PointCloud2',
          "the terrain model's samples of both wheel tracks in odom (x, y, z, track), at "
          'terrain_publish_rate'),
    Topic('out', TERRAIN_SURFACE_TOPIC, 'visualization_msgs/msg/MarkerArray',
          'the ground the rover stands on as the model holds it: a ribbon between the tracks '
          "coloured by height (at most 60 quads), each wheel's slope"),
    Topic('out', '/tf', 'tf2_msgs/msg/TFMessage',
          'odom -> base_link, only with enable_odom_tf (needs tf2_msgs)'),
)
#: The topics ``duaxel_path_follower`` creates.
FOLLOWER_TOPICS = (
    Topic('in', 'plan', 'nav_msgs/msg/Path', 'the path to drive, poses in odom'),
    Topic('in', 'odom', 'nav_msgs/msg/Odometry', "the rover's own estimate (never ground truth)"),
    Topic('in', HEADING_OFFSET_TOPIC, 'std_msgs/msg/Float64',
          "the controller's Eq. 9 heading offset, rad (0 until one arrives)"),
    Topic('out', 'cmd_vel', 'geometry_msgs/msg/Twist', 'the twist to drive, every 1/rate s'),
    Topic('out', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
          'status, progress, cross-track error, distance to the goal'),
)
#: The topics ``duaxel_sim`` creates.
SIM_TOPICS = (
    Topic('in', COMMAND_TOPIC, 'std_msgs/msg/Float64MultiArray',
          'wheel speeds, rad/s, [rear_left, rear_right, front_left, front_right]'),
    Topic('out', 'joint_states', 'sensor_msgs/msg/JointState',
          'all seven joints, as the encoders measure them; nothing during a scenario '
          'sensor_dropout of it'),
    Topic('out', 'imu', 'sensor_msgs/msg/Imu',
          "frame base_link, with the sensor model and the scenario's gyro faults; nothing "
          'during a sensor_dropout of it'),
    Topic('out', GROUND_TRUTH_TOPIC, 'nav_msgs/msg/Odometry',
          'ground truth, odom -> base_link, odom at the start pose as the controller has it '
          '(a rover has no such topic)'),
    Topic('out', '/clock', 'rosgraph_msgs/msg/Clock',
          'simulated time: run the other nodes with use_sim_time:=true'),
)


def topic_table(topics):
    """A Markdown table of ``topics`` (direction, topic, type, content)."""
    rows = ['| direction | topic | type | content |', '|---|---|---|---|']
    rows += [f'| {t.direction} | `{t.name}` | `{t.type}` | {t.about} |' for t in topics]
    return '\n'.join(rows)
