"""The ``duaxel_sim`` node: the pybullet plant behind the ROS 2 interface of a Gazebo diff-drive.

Subscribes ``wheel_velocity_controller/commands`` (``std_msgs/Float64MultiArray``, 4 wheel speeds
in rad/s, ``[rear_left, rear_right, front_left, front_right]``). Publishes ``joint_states`` (all
seven joints, as the encoders measure them), ``imu`` (frame ``base_link``, with the sensor
model's noise and biases), the ground truth on ``ground_truth/odom`` (``odom`` -> ``base_link``
in the rover's ``odom`` frame: origin and x axis at the start pose, where the controller's
odometry starts too; a rover has no such topic, so nothing on the rover side may use it) and
``/clock``, all stamped with the simulated time. The node itself runs on system time: it is
the clock source.

The sensor model is the scenario's ``sensors:`` section; the ``sensors.*`` parameters override
it (at start-up and at run time), see :data:`~duaxel_control.sim.sim_settings.SIM`. The
scenario's ``faults:`` act on the plant's clock; during a ``sensor_dropout`` nothing is
published on its topic.

Two modes:

* free-run (default): a wall timer paces the physics at ``real_time_factor`` (0 = as fast as
  possible); ``/clock`` is published every timer tick and with every sensor sample, the sensors
  at ``publish_rate``.
* lockstep (``lockstep: true``): nothing moves unless a caller runs :meth:`DuAxelSimNode.advance`,
  then :meth:`~DuAxelSimNode.publish_sensors` / :meth:`~DuAxelSimNode.publish_clock`; made for
  tests and the in-process experiment runner.

The command timeout is measured in simulated time, so lockstep runs are deterministic.
Parameters and topics: ``docs/plant.md``; defaults: ``config/duaxel_sim.yaml``.
"""

import sys
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from duaxel_control.interface import COMMAND_TOPIC, GROUND_TRUTH_TOPIC, NS_PER_S, SIM_TOPICS
from duaxel_control.node_exit import (node_usage, stall_if_requested, TeardownWatchdog,
                                      wants_help)
from duaxel_control.ros_parameters import declare_and_watch, node_arguments
from duaxel_control.resources import shipped_or_share_path
from duaxel_control.rotations import quaternion_matrix
from duaxel_control.sim.plant_driver import (imu_covariances, MIN_VARIANCE, plant_from_settings,
                                             PlantDriver)
from duaxel_control.sim.scenario import ScenarioError
from duaxel_control.sim.sim_settings import SIM, sensors_from_parameters

NODE_NAME = 'duaxel_sim'


#: Parameters of earlier versions and what replaced them (refused with that hint).
REPLACED_PARAMETERS = {
    'imu_noise_orientation': 'sensors.imu_orientation_noise',
    'imu_noise_angular_velocity': 'sensors.imu_angular_velocity_noise',
    'imu_noise_linear_acceleration': 'sensors.imu_linear_acceleration_noise',
}


def sim_time_msg(nanoseconds):
    """Return a ``builtin_interfaces/Time`` for a non-negative time in integer nanoseconds.

    >>> m = sim_time_msg(2_500_000_001)
    >>> (m.sec, m.nanosec)
    (2, 500000001)
    """
    return TimeMsg(sec=int(nanoseconds // NS_PER_S), nanosec=int(nanoseconds % NS_PER_S))


class DuAxelSimNode(Node):
    """The ``duaxel_sim`` node; ``plant`` is its :class:`~duaxel_control.sim.plant.DuAxelPlant`.

    Raises :class:`~duaxel_control.sim.scenario.ScenarioError` on a bad scenario file and
    :class:`~duaxel_control.parameter_schema.ParameterError` on invalid parameters (every
    problem), and ``rclpy.exceptions.InvalidParameterValueException`` for a parameter of an
    earlier version.
    """

    def __init__(self, **kwargs):
        """Declare and validate the parameters, build the plant, wire the topics."""
        super().__init__(NODE_NAME, **kwargs)
        overrides = getattr(self, '_parameter_overrides', {})
        for old, new in REPLACED_PARAMETERS.items():
            if old in overrides:
                raise InvalidParameterValueException(
                    old, overrides[old].value, f"was replaced by {new} (and the scenario's "
                    'sensors: section); `duaxel_sim --help` lists every parameter')
        values = declare_and_watch(self, SIM, self._on_parameters_changed,
                                   arguments=node_arguments(kwargs))
        settings = SIM.build(values)
        plant = settings.plant
        self.scenario, self.plant = plant_from_settings(settings)
        self.physics_rate = plant.physics_rate
        self.publish_rate = plant.publish_rate
        self.real_time_factor = plant.real_time_factor
        self.lockstep = plant.lockstep
        #: The ROS-free :class:`~duaxel_control.sim.plant_driver.PlantDriver`: time, commands,
        #: sensor samples.
        self.driver = PlantDriver(self.plant, plant.command_timeout)
        self._last_publish_index = -1

        self._joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self._imu_pub = self.create_publisher(Imu, 'imu', 10)
        self._odom_pub = self.create_publisher(Odometry, GROUND_TRUTH_TOPIC, 10)
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._command_sub = self.create_subscription(
            Float64MultiArray, COMMAND_TOPIC, self._on_command, 10)
        self._build_messages()

        self._timer = None
        if not self.lockstep:
            self._restart_pacing()
            tick = 1.0 / max(self.publish_rate, 100.0) if self.real_time_factor > 0 else 1e-4
            self._timer = self.create_timer(tick, self._on_tick)
        self.get_logger().info(
            f"duaxel_sim ready: scenario '{self.scenario.name}' ({self.scenario.source}), "
            f"{'lockstep' if self.lockstep else f'free-run x{self.real_time_factor:g}'}, "
            f'physics {self.physics_rate:g} Hz, sensors {self.publish_rate:g} Hz '
            f"(profile '{self.plant.sensors.profile}'"
            f"{', noiseless' if self.plant.sensors.is_ideal else ''}), seed {plant.seed}")

    # ------------------------------------------------------------------------------------------
    # parameters

    def _on_parameters_changed(self, values, changed):
        """A validated run-time change: pacing, command timeout and the sensor model."""
        settings = SIM.build(values)
        sensors = sensors_from_parameters(self.scenario.sensors, settings.sensors)
        if 'real_time_factor' in changed:
            self.real_time_factor = settings.plant.real_time_factor
            self._restart_pacing()
        self.driver.command_timeout = settings.plant.command_timeout
        if sensors != self.plant.sensors:
            self.plant.sensors = sensors

    # ------------------------------------------------------------------------------------------
    # commands

    def _on_command(self, msg):
        problem = self.driver.command(msg.data)
        if problem is not None:
            self.get_logger().error(
                f'{COMMAND_TOPIC}: command rejected ({problem}; order [rear_left, rear_right, '
                f'front_left, front_right] rad/s); wheels stopped', throttle_duration_sec=1.0)

    @property
    def commands_received(self):
        """Accepted wheel command messages."""
        return self.driver.commands_received

    @property
    def commands_rejected(self):
        """Rejected wheel command messages."""
        return self.driver.commands_rejected

    @property
    def command_timeout(self):
        """Simulated seconds without a command after which the wheels stop (0 = never)."""
        return self.driver.command_timeout

    # ------------------------------------------------------------------------------------------
    # lockstep API

    def advance(self, n_steps):
        """Step the physics ``n_steps`` times with the latest accepted command; no publishing.

        The command timeout is applied at the exact step it expires.
        """
        if self.driver.advance(n_steps):
            self.get_logger().warning(
                f'no wheel command for {self.command_timeout:g} s (simulated): wheels stopped',
                throttle_duration_sec=5.0)

    def sim_time_ns(self):
        """The simulated time in integer nanoseconds (exact for integer physics rates)."""
        return self.driver.sim_time_ns()

    def _build_messages(self):
        """The outgoing messages, kept: each sample writes only the fields that change.

        One ``builtin_interfaces/Time`` is every header's stamp; the frame ids, joint names
        and the ground truth's covariances never change; the IMU covariances change with the
        sensor model (:meth:`_imu_covariances`). A message is serialised when published, so
        the next sample can rewrite it.
        """
        self._stamp = TimeMsg()
        self._clock_msg = Clock()
        self._joint_msg = JointState()
        self._joint_msg.header.stamp = self._stamp
        self._joint_msg.name = self.plant.joint_names
        self._imu_msg = Imu()
        self._imu_msg.header.stamp = self._stamp
        self._imu_msg.header.frame_id = 'base_link'
        self._imu_sensors = None      # the Sensors whose covariances _imu_msg carries
        truth = self._truth_msg = Odometry()
        truth.header.stamp = self._stamp
        truth.header.frame_id = 'odom'
        truth.child_frame_id = 'base_link'
        truth.pose.covariance = np.diag([MIN_VARIANCE] * 6).ravel().tolist()
        truth.twist.covariance = np.diag([MIN_VARIANCE] * 6).ravel().tolist()

    def _imu_covariances(self, imu, sensors):
        """The model's covariances on ``imu``: white variance + bias variance, per axis."""
        (imu.orientation_covariance, imu.angular_velocity_covariance,
         imu.linear_acceleration_covariance) = imu_covariances(sensors)
        self._imu_sensors = sensors

    def publish_clock(self):
        """Publish ``/clock`` with the current simulated time."""
        clock = self._clock_msg.clock
        clock.sec, clock.nanosec = divmod(self.sim_time_ns(), NS_PER_S)
        self._clock_pub.publish(self._clock_msg)

    def publish_sensors(self):
        """Publish ``joint_states``, ``imu`` and ``ground_truth/odom``, stamped now (sim time).

        ``joint_states`` and ``imu`` are the measured values (sensor model on); the IMU
        covariances are the model's: white variance + bias variance, per axis. The ground
        truth is built only while a subscription is matched to it (volatile QoS: a message
        published to nobody reaches nobody, later subscribers included). A scenario
        ``sensor_dropout`` that acts now keeps its topic's message back (the sensor is still
        read, so the samples after the dropout are those of a run without it).

        Returns the names of the sensor topics published (``'joint_states'``, ``'imu'``).
        """
        sample = self.driver.sample()
        stamp = self._stamp
        stamp.sec, stamp.nanosec = divmod(sample.stamp_ns, NS_PER_S)
        published = []
        if 'joint_states' not in sample.dropped:
            joints = self._joint_msg
            joints.name = sample.joint_names
            joints.position = sample.positions
            joints.velocity = sample.velocities
            self._joint_pub.publish(joints)
            published.append('joint_states')
        imu = self._imu_msg
        sensors = self.plant.sensors
        if sensors is not self._imu_sensors:
            self._imu_covariances(imu, sensors)
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = \
            sample.orientation
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = \
            sample.angular_velocity
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = \
            sample.linear_acceleration
        if 'imu' not in sample.dropped:
            self._imu_pub.publish(imu)
            published.append('imu')
        pose = sample.pose

        # The ground truth is a pure query (no noise stream advances), and with the volatile
        # QoS a message nobody is matched to reaches no one: skip it then.
        if self._odom_pub.get_subscription_count() == 0:
            return published
        rotation = quaternion_matrix(pose.orientation_xyzw)
        odom = self._truth_msg
        (x, y, z), (qx, qy, qz, qw) = self.driver.in_odom(pose)
        position = odom.pose.pose.position
        position.x, position.y, position.z = x, y, z
        orientation = odom.pose.pose.orientation
        orientation.x, orientation.y, orientation.z, orientation.w = qx, qy, qz, qw
        linear = rotation.T @ pose.linear_velocity
        angular = rotation.T @ pose.angular_velocity
        twist = odom.twist.twist
        twist.linear.x, twist.linear.y, twist.linear.z = map(float, linear)
        twist.angular.x, twist.angular.y, twist.angular.z = map(float, angular)
        self._odom_pub.publish(odom)
        return published

    # ------------------------------------------------------------------------------------------
    # free-run pacing

    def _restart_pacing(self):
        self._wall_origin = time.monotonic()
        self._step_origin = self.plant.steps

    def _on_tick(self):
        if self.real_time_factor > 0:
            elapsed = time.monotonic() - self._wall_origin
            target = self._step_origin + int(elapsed * self.real_time_factor * self.physics_rate)
            due = target - self.plant.steps
            max_due = max(1, int(0.25 * self.physics_rate))
            if due > max_due:  # fell behind (slow machine, debugger): do not try to catch up
                self.get_logger().warning(
                    f'physics cannot keep up with real_time_factor {self.real_time_factor:g}; '
                    'running slower', throttle_duration_sec=5.0)
                due = max_due
                self._restart_pacing()
        else:
            # as fast as possible: a batch of 0.1 s per tick keeps the executor overhead small
            due = max(1, round(0.1 * self.physics_rate))
        published = False
        for _ in range(due):
            self.advance(1)
            index = int(self.plant.steps * self.publish_rate // self.physics_rate)
            published = index != self._last_publish_index
            if published:
                self._last_publish_index = index
                self.publish_clock()
                self.publish_sensors()
        if due > 0 and not published:
            self.publish_clock()

    def destroy_node(self):
        """Close the plant, then destroy the node."""
        if getattr(self, 'plant', None) is not None:
            self.plant.close()
        return super().destroy_node()


SUMMARY = ("The DuAxel simulator: a pybullet plant of the rover driving a scenario's terrain, "
           'behind the ROS 2 interface of a Gazebo diff-drive, with the sensors of the '
           "scenario's sensors: profile. It is the clock source.")


def usage():
    """The ``--help`` text: what the node does, its topics and every parameter."""
    scenarios = shipped_or_share_path('config', 'scenarios')
    config = shipped_or_share_path('config', 'duaxel_sim.yaml')
    return node_usage(NODE_NAME, SUMMARY, SIM_TOPICS, SIM, examples=(
        f'{NODE_NAME} --ros-args -p scenario:={scenarios}/flat.yaml -p real_time_factor:=2.0',
        f'{NODE_NAME} --ros-args --params-file {config}'))


def main(args=None):
    """Run the ``duaxel_sim`` node until SIGINT/SIGTERM; exit 1 on a bad scenario or parameter.

    ``-h``/``--help`` prints :func:`usage` and returns 0 without starting ROS. The teardown runs
    under a :class:`~duaxel_control.node_exit.TeardownWatchdog`: the process is gone within
    2 s of the signal even if DDS teardown stalls (then exit code 1, logged).
    """
    argv = sys.argv if args is None else args
    if wants_help(argv):
        print(usage(), end='')
        return 0
    rclpy.init(args=args)
    node = None
    code = 0
    watchdog = TeardownWatchdog(NODE_NAME)
    try:
        executor = SingleThreadedExecutor()
        node = DuAxelSimNode()
        executor.add_node(node)
        executor.spin()
    # Each clause arms the watchdog first: leaving it frees a half-built node (DDS teardown).
    except (KeyboardInterrupt, ExternalShutdownException):
        watchdog.arm()
    except (ScenarioError, ParameterException, ValueError) as exc:
        watchdog.arm()
        print(f'{NODE_NAME}: error: {exc}', file=sys.stderr)
        code = 1
    except Exception:
        if rclpy.ok():
            raise
        watchdog.arm()
        # A signal shut the context down while the node was starting: a normal exit.
    finally:
        with watchdog:
            if node is not None:
                stall_if_requested()
                node.destroy_node()
            rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
