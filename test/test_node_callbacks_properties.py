"""Property tests through the nodes' own callbacks: any value in any field of any input.

``hypothesis`` (the derandomized ``duaxel`` profile of ``test_ros_conversions_properties``, a
few dozen examples per test so the fast tier stays fast) draws ``JointState``, ``Imu``,
``Twist`` and ``Path`` / ``Odometry`` messages with any float in every field (NaN, inf,
1e308, 1.7e308, subnormals), empty, duplicate and unknown names, arrays of any length and one
too large to read. Each is serialised and handed to the node's input callback the way the
middleware hands it (the size limit, deserialisation, the handler), between control steps
of good data on a clock the test sets. After every step:

- no exception escaped; the command (the follower's twist) is finite and within
  ``max_wheel_speed``; the tilt filter's and the odometry's state is finite;
- a refused sensor reading gives a zero command at once;
- with good data again the rover drives again (within ``fault_hold_time`` and the tilt
  filter's recovery from an accepted but extreme reading).

The nodes are not spun: their callbacks are called in process, so every example is the same
on every run.
"""

import math

from geometry_msgs.msg import PoseStamped, Twist
from hypothesis import example, given, settings, strategies as st
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rclpy.time import Time
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from duaxel_control.controller_node import DuAxelControllerNode
from duaxel_control.path_follower_node import PathFollowerNode
import test_ros_conversions_properties  # noqa: F401  (registers and loads the profile)

JOINTS = ('rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint')
PERIOD_NS = 20_000_000
EXAMPLES = 40
#: Control periods of good data within which the rover must drive again: the stop's hold
#: (0.5 s) and, after an accepted extreme reading, the tilt filter's recovery (its
#: accelerometer averaging, tilt_time_constant 5 s, to within the cross-check's stop bound).
RECOVERY_PERIODS = 600
EXTREMES = (1e308, -1e308, 1.7e308, -1.7e308, 5e-324, -5e-324, 1e-300, 1e160, -1e160, 0.0,
            -0.0, 34.0, 1e3, 1e6)
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(EXTREMES))
HUGE = [0.0] * 10_000                                    # 80 kB: above max_message_size
ARRAYS = st.one_of(st.lists(FLOATS, max_size=12), st.just(HUGE))
NAMES = st.lists(st.one_of(st.sampled_from(JOINTS), st.text(max_size=6)), max_size=12)
STAMPS = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999))


def good_joint_state(t_ns):
    msg = JointState(name=list(JOINTS), position=[0.0] * 7, velocity=[0.0] * 7)
    msg.header.stamp = Time(nanoseconds=t_ns).to_msg()
    return msg


def good_imu(t_ns):
    msg = Imu()
    msg.header.stamp = Time(nanoseconds=t_ns).to_msg()
    msg.orientation.w = 1.0
    msg.orientation_covariance[0::4] = [1e-6] * 3
    msg.linear_acceleration.z = 9.80665
    return msg


def good_twist():
    msg = Twist()
    msg.linear.x = 0.3
    return msg


class ControllerUnderTest:
    """The controller node on a clock the test sets; inputs through its own callbacks."""

    def __init__(self, context):
        self.node = DuAxelControllerNode(
            context=context, start_parameter_services=False, parameter_overrides=[
                Parameter('use_sim_time', value=True),
                Parameter('start_type_description_service', value=False),
                Parameter('odom_startup_calibration', value=False),
                Parameter('control_trigger', value='manual')])
        self.callbacks = {subscription.topic_name.lstrip('/'): on_bytes
                          for subscription, on_bytes, *_ in self.node._inputs}
        self.t_ns = 10**9
        self.max_wheel_speed = self.node.values['max_wheel_speed']

    def close(self):
        self.node.destroy_node()

    def deliver(self, topic, msg):
        self.callbacks[topic](serialize_message(msg))

    def period(self, joints=True, imu=True, twist=True):
        """One control period of good data (those asked for); the command published."""
        self.t_ns += PERIOD_NS
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=self.t_ns))
        if twist:
            self.deliver('cmd_vel', good_twist())
        if joints:
            self.deliver('joint_states', good_joint_state(self.t_ns))
        if imu:
            self.deliver('imu', good_imu(self.t_ns))
        return self.step()

    def step(self):
        self.node.step()
        command = np.array(self.node.last_command)
        assert command.shape == (4,) and np.all(np.isfinite(command)), command
        assert np.all(np.abs(command) <= self.max_wheel_speed + 1e-9), command
        runtime = self.node.runtime
        estimator = runtime.tilt.estimator
        for value in (estimator.roll, estimator.pitch):
            assert value is None or math.isfinite(value)
        assert all(math.isfinite(b) for b in estimator.bias)
        state = runtime.odometry_state
        if state is not None:
            assert all(math.isfinite(v) for v in (state.x, state.y, state.z, state.roll,
                                                   state.pitch, state.yaw))
            assert all(math.isfinite(b) for b in state.gyro_bias)
        return command

    def drives(self):
        return bool(np.any(self.node.last_command))

    def garbage(self, topic, msg):
        """Good data but ``msg`` on ``topic`` this period; the rover drives again after."""
        assert self.drive_again(), 'not driving before the garbage'
        self.t_ns += PERIOD_NS
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=self.t_ns))
        self.deliver('cmd_vel', good_twist() if topic != 'cmd_vel' else msg)
        inputs = self.node.supervisor
        sensor = {'joint_states': inputs.joints, 'imu': inputs.imu}.get(topic)
        count = None if sensor is None else sensor.count
        for name, make in (('joint_states', good_joint_state), ('imu', good_imu)):
            self.deliver(name, msg if name == topic else make(self.t_ns))
        command = self.step()
        if sensor is not None and sensor.count > count and sensor.error:
            assert not np.any(command), (sensor.error, command)     # refused: stopped
        assert self.drive_again(), f'not driving again after {topic} garbage'

    def drive_again(self):
        for _ in range(RECOVERY_PERIODS):
            if self.drives():
                return True
            self.period()
        return self.drives()


@pytest.fixture(scope='module')
def controller(context):
    rover = ControllerUnderTest(context)
    for _ in range(5):
        rover.period()
    assert rover.drives()
    yield rover
    rover.close()


def _stamped(msg, stamp):
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    return msg


@settings(max_examples=EXAMPLES)
@given(NAMES, ARRAYS, ARRAYS, ARRAYS, STAMPS)
@example(list(JOINTS) + ['front_steer_joint'], [0.0] * 7 + [0.9], [0.0] * 8, [], (1, 0))
@example(list(JOINTS), [0.0] * 7, [0.0] * 3 + [1e308] * 4, [], (1, 0))     # 1e308 wheel
@example([], [], [], [], (0, 0))
def test_any_joint_state_through_the_callback(controller, names, positions, velocities,
                                              efforts, stamp):
    msg = JointState(name=names, position=positions, velocity=velocities, effort=efforts)
    controller.garbage('joint_states', _stamped(msg, stamp))


@settings(max_examples=EXAMPLES)
@given(st.lists(FLOATS, min_size=10, max_size=10), st.lists(FLOATS, min_size=6, max_size=6),
       st.lists(FLOATS, min_size=27, max_size=27), STAMPS)
@example([0.0, 0.0, 0.0, 1.0, 1e300, 0.0, 0.0, 0.0, 0.0, 9.8], [0.0] * 6, [1e-6] * 27, (1, 0))
@example([0.0, 0.0, 0.0, 1.0, 1.7e308, 0.0, 0.0, 0.0, 0.0, 9.8], [0.0] * 6, [1e-6] * 27,
         (1, 0))
@example([0.0, 0.7071067811865475, 0.0, 0.7071067811865476, 0.0, 0.0, 0.0, 0.0, 0.0, 9.8],
         [0.0] * 6, [1e-6] * 27, (1, 0))                                  # pitch 90 deg
@example([0.0, 0.0, 0.0, 1.0, 30.0, 30.0, 30.0, 150.0, 150.0, 150.0], [0.0] * 6,
         [1e-6] * 27, (1, 0))                             # every rate and force near full scale
def test_any_imu_through_the_callback(controller, fields, spare, covariances, stamp):
    # fields: orientation x y z w, gyro x y z, accelerometer x y z (spare: unused draws, so a
    # shrink of one does not shift the others)
    msg = Imu()
    o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    o.x, o.y, o.z, o.w = fields[0:4]
    g.x, g.y, g.z = fields[4:7]
    a.x, a.y, a.z = fields[7:10]
    msg.orientation_covariance = covariances[0:9]
    msg.angular_velocity_covariance = covariances[9:18]
    msg.linear_acceleration_covariance = covariances[18:27]
    del spare
    controller.garbage('imu', _stamped(msg, stamp))


@settings(max_examples=EXAMPLES)
@given(st.lists(FLOATS, min_size=6, max_size=6))
@example([1e-300, 0.0, 0.0, 0.0, 0.0, 1e-300])
@example([math.nan, 0.0, 0.0, 0.0, 0.0, math.inf])
def test_any_twist_through_the_callback(controller, values):
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.linear.z = values[0:3]
    msg.angular.x, msg.angular.y, msg.angular.z = values[3:6]
    controller.garbage('cmd_vel', msg)


# --- the follower ---------------------------------------------------------------------------
class FollowerUnderTest:
    """The follower node on a clock the test sets; plan, odom, heading offset by callback."""

    def __init__(self, context):
        self.node = PathFollowerNode(context=context, start_parameter_services=False,
                                     parameter_overrides=[
                                         Parameter('use_sim_time', value=True),
                                         Parameter('start_type_description_service',
                                                   value=False)])
        self.node.step_timer.cancel()
        self.t_ns = 10**9
        self.x = 0.0

    def close(self):
        self.node.destroy_node()

    def good_plan(self):
        msg = Path()
        msg.header.frame_id = 'odom'
        for k in range(5):
            pose = PoseStamped()
            pose.pose.position.x = self.x + 2.0 * (k + 1)
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        return msg

    def good_odom(self):
        msg = Odometry()
        msg.header.stamp = Time(nanoseconds=self.t_ns).to_msg()
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.pose.pose.position.x = self.x
        msg.pose.pose.orientation.w = 1.0
        return msg

    def step(self, odom=None):
        self.t_ns += PERIOD_NS * 2
        self.node.get_clock().set_ros_time_override(Time(nanoseconds=self.t_ns))
        self.node._on_odom(self.good_odom() if odom is None else odom)
        self.node.step()
        command = self.node.last_command
        assert math.isfinite(command.linear) and math.isfinite(command.angular), command
        self.x += command.linear * 0.04
        return command

    def drives(self):
        return self.node.last_command is not None and self.node.last_command.linear > 0.0

    def drive_again(self):
        self.node._on_plan_bytes(serialize_message(self.good_plan()))
        for _ in range(50):
            if self.step().linear > 0.0:
                return True
        return False


@pytest.fixture(scope='module')
def follower(context):
    rover = FollowerUnderTest(context)
    assert rover.drive_again()
    yield rover
    rover.close()


POSES = st.lists(st.lists(FLOATS, min_size=7, max_size=7), max_size=6)


@settings(max_examples=EXAMPLES)
@given(POSES, st.sampled_from(['odom', '', 'map']), st.one_of(FLOATS, st.none()))
@example([[math.nan] * 7], 'odom', None)
@example([[1e308, 1e308, 0.0, 0.0, 0.0, 0.0, 1.0]] * 2, 'odom', None)
@example([], 'odom', math.nan)
def test_any_plan_and_heading_offset_through_the_callbacks(follower, poses, frame, offset):
    assert follower.drive_again()
    msg = Path()
    msg.header.frame_id = frame
    for values in poses:
        pose = PoseStamped()
        p, q = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = values
        msg.poses.append(pose)
    follower.node._on_plan_bytes(serialize_message(msg))
    if offset is not None:
        follower.node._on_heading_offset(Float64(data=offset))
    command = follower.step()
    if command.status == 'error':
        assert command.linear == 0.0 and command.angular == 0.0
    follower.node._on_heading_offset(Float64(data=0.0))
    assert follower.drive_again(), 'not driving again after a good plan'


@settings(max_examples=EXAMPLES)
@given(st.lists(FLOATS, min_size=7, max_size=7), st.sampled_from(['odom', '', 'map']))
@example([math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 'odom')
@example([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 'odom')
def test_any_odom_through_the_callback(follower, values, frame):
    assert follower.drive_again()
    msg = Odometry()
    msg.header.stamp = Time(nanoseconds=follower.t_ns).to_msg()
    msg.header.frame_id = frame
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = values
    follower.step(odom=msg)
    assert follower.drive_again(), 'not driving again after good odom'
