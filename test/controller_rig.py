"""A test rig for the duaxel_controller node in process, in lockstep on /clock.

A rig node publishes ``/clock``, ``joint_states``, ``imu`` and ``cmd_vel`` and records the wheel
commands, ``/diagnostics`` and the controller's ``/rosout`` lines. The controller runs with
``use_sim_time`` and its control timer: :meth:`ControllerRig.run` publishes the sensor data of
time ``t``, waits until the controller has them, then publishes ``/clock = t`` and waits for the
one command that step publishes. No wall-clock sleeps; the wall time only bounds the waits.
"""

import math
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, Header

from duaxel_control.controller_node import DuAxelControllerNode, STATUS_NAME
from duaxel_control.rotations import quaternion_from_rpy

JOINTS = ['rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint']
PERIOD = 0.02                   # 1 / control_rate (50 Hz default)
WALL_TIMEOUT = 10.0


def quaternion(roll, pitch=0.0):
    """(x, y, z, w) of Ry(pitch) Rx(roll): a tilt without yaw."""
    return quaternion_from_rpy(roll, pitch, 0.0)


def stamp(t):
    """builtin_interfaces/Time of ``t`` seconds."""
    sec = math.floor(t + 1e-12)
    return TimeMsg(sec=sec, nanosec=round((t - sec) * 1e9))


def spin_until(executor, condition, what, on_wait=None):
    """Spin until ``condition()``; ``on_wait`` is called every 0.1 s wall (e.g. to re-publish)."""
    deadline = time.monotonic() + WALL_TIMEOUT
    last_nudge = time.monotonic()
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        executor.spin_once(timeout_sec=0.01)
        if on_wait and time.monotonic() - last_nudge > 0.1:
            on_wait()
            last_nudge = time.monotonic()


class ControllerRig:
    """Test node + controller on one executor, stepped in lockstep on /clock."""

    def __init__(self, context, t0=0.0, parameter_services=False, **params):
        self.executor = SingleThreadedExecutor(context=context)
        # No parameter or type-description services unless a test talks to them as `ros2
        # param` does: the tests call the nodes' methods, and fewer entities make each rig
        # cheaper on the session's long-lived participant.
        quiet = dict(context=context, start_parameter_services=False)
        self.node = Node('rig', **quiet, enable_rosout=False, parameter_overrides=[
            Parameter('start_type_description_service', value=False)])
        overrides = [Parameter('use_sim_time', value=True),
                     Parameter('start_type_description_service', value=False)]
        # The rig drives from its first step unless a test asks for the start-up hold.
        params = {'odom_startup_calibration': False, **params}
        overrides += [Parameter(name, value=value) for name, value in params.items()]
        self.controller = DuAxelControllerNode(
            context=context, start_parameter_services=parameter_services,
            parameter_overrides=overrides)
        stamped = params.get('use_stamped_vel', False)
        self.clock_pub = self.node.create_publisher(Clock, '/clock', 10)
        self.cmd_pub = self.node.create_publisher(TwistStamped if stamped else Twist,
                                                  'cmd_vel', 10)
        self.joint_pub = self.node.create_publisher(JointState, 'joint_states', 10)
        self.imu_pub = self.node.create_publisher(Imu, 'imu', 10)
        self.commands, self.diagnostics, self.logs = [], [], []
        self.node.create_subscription(Float64MultiArray, 'wheel_velocity_controller/commands',
                                      lambda m: self.commands.append(np.array(m.data)), 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                      self.diagnostics.append, 10)
        self.node.create_subscription(
            Log, '/rosout', lambda m: self.logs.append(m) if m.name == 'duaxel_controller'
            else None, 100)
        for node in (self.node, self.controller):
            self.executor.add_node(node)
        self.t = t0
        self.steer = [0.0, 0.0]
        self.front_roll = 0.0
        self.body_roll = 0.0
        self.body_pitch = 0.0
        self.wheel_velocities = None
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in (
            self.cmd_pub, self.joint_pub, self.imu_pub, self.clock_pub)) and
            self.node.count_publishers('wheel_velocity_controller/commands') > 0 and
            self.node.count_publishers('/diagnostics') > 0, 'matching')
        if t0:
            self.clock_pub.publish(Clock(clock=stamp(t0)))
            self.spin_until(lambda: self.controller.get_clock().now().nanoseconds
                            == round(t0 * 1e9), 'the start clock')

    def close(self):
        """Destroy the rig's nodes."""
        self.executor.shutdown()
        self.controller.destroy_node()
        self.node.destroy_node()

    def spin_until(self, condition, what='the controller', on_wait=None):
        """Spin the rig's executor until ``condition()``."""
        spin_until(self.executor, condition, what, on_wait)

    # --- inputs ---
    def joint_state(self, t):
        """The seven joints in URDF order, wheel velocities if ``wheel_velocities`` is set."""
        positions = [self.steer[0], self.steer[1], self.front_roll, 0.0, 0.0, 0.0, 0.0]
        velocities = ([] if self.wheel_velocities is None
                      else [0.0, 0.0, 0.0] + list(self.wheel_velocities))
        return JointState(name=list(JOINTS), position=positions, velocity=velocities,
                          header=Header(stamp=stamp(t)))

    def imu(self, t, q=None):
        """An Imu of the body tilt ``body_roll``, ``body_pitch`` (or quaternion ``q``)."""
        msg = Imu()
        msg.header.stamp = stamp(t)
        q = quaternion(self.body_roll, self.body_pitch) if q is None else q
        msg.orientation_covariance[0::4] = [1e-6] * 3     # an orientation estimate
        msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = q
        return msg

    def twist(self, linear, angular, t=None):
        """A Twist, or a TwistStamped (stamped ``t`` if given) when the controller wants one."""
        msg = Twist()
        msg.linear.x, msg.angular.z = float(linear), float(angular)
        if self.cmd_pub.msg_type is TwistStamped:
            stamped = TwistStamped(twist=msg)
            if t is not None:
                stamped.header.stamp = stamp(t)
            return stamped
        return msg

    def publish(self, *, joints=True, imu=True, cmd=None, joint_msg=None, imu_msg=None):
        """Publish the inputs of time ``self.t + PERIOD``; wait until the controller has them."""
        t = self.t + PERIOD
        counts = dict(self.controller.input_counts())
        if joint_msg is not None or joints:
            self.joint_pub.publish(joint_msg if joint_msg is not None else self.joint_state(t))
            counts['joint_states'] += 1
        if imu_msg is not None or imu:
            self.imu_pub.publish(imu_msg if imu_msg is not None else self.imu(t))
            counts['imu'] += 1
        if cmd is not None:
            self.cmd_pub.publish(cmd if not isinstance(cmd, tuple) else self.twist(*cmd))
            counts['cmd_vel'] += 1
        self.spin_until(lambda: self.controller.input_counts() == counts)

    def tick(self):
        """Publish /clock = t + PERIOD; wait for the one command of that control step."""
        self.t += PERIOD
        published = self.controller.commands_published
        clock = Clock(clock=stamp(self.t))
        self.clock_pub.publish(clock)
        self.spin_until(lambda: self.controller.commands_published > published
                        and len(self.commands) == self.controller.commands_published,
                        on_wait=lambda: self.clock_pub.publish(clock))
        assert self.controller.commands_published == published + 1
        return self.commands[-1]

    def run(self, steps=1, **inputs):
        """``steps`` control steps, publishing the inputs before each; all their commands."""
        commands = []
        for _ in range(steps):
            self.publish(**inputs)
            commands.append(self.tick())
        return np.array(commands)

    def advance(self, steps=1, **inputs):
        """As :meth:`run`, returning the last command only."""
        return self.run(steps, **inputs)[-1]

    # --- outputs ---
    def wire_status(self):
        """The controller's status as it arrives on /diagnostics (published now)."""
        count = len(self.diagnostics)
        self.controller.publish_diagnostics()
        self.spin_until(lambda: len(self.diagnostics) > count, '/diagnostics')
        (status,) = self.diagnostics[-1].status
        assert status.name == STATUS_NAME
        return status

    def wait_for_log(self, words, level):
        """The first /rosout line of the controller containing ``words``, at ``level``."""
        def found():
            return [m for m in self.logs if words in m.msg]
        self.spin_until(lambda: found(), f'a log line with {words!r}')
        line = found()[0]
        assert line.level == level, (line.level, line.msg)
        return line.msg


def rig_factory_fixture(rig_class=ControllerRig):
    """A pytest fixture ``make(**params)`` building ``rig_class(context, **params)`` objects.

    Bind it to the fixture name you want (``rig_factory = rig_factory_fixture(Rig)``); every
    object made is closed after the test.
    """
    @pytest.fixture
    def rig_factory(context):
        rigs = []

        def make(**params):
            rigs.append(rig_class(context, **params))
            return rigs[-1]
        yield make
        for rig in rigs:
            rig.close()
    return rig_factory
