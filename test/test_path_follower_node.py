"""The duaxel_path_follower node in process, over real topics in lockstep on /clock.

A rig node publishes ``/clock``, ``plan`` and ``odom`` and records ``cmd_vel``, ``/diagnostics``
and the follower's ``/rosout`` lines. The follower runs with ``use_sim_time``: each tick publishes
the odometry of time ``t``, waits until the follower has it, then publishes ``/clock = t`` and
waits for the one ``cmd_vel`` of that step. No wall-clock sleeps; wall time only bounds waits.
"""

import math
import os
import signal
import subprocess
import sys
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
import pytest
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from duaxel_control.path_follower_node import main, PathFollowerNode, STATUS_NAME, usage

PERIOD = 0.05                   # 1 / rate (20 Hz default)
WALL_TIMEOUT = 10.0


def stamp(t):
    sec = math.floor(t + 1e-12)
    return TimeMsg(sec=sec, nanosec=round((t - sec) * 1e9))


def plan(points, frame='odom', pose_frame=''):
    msg = Path()
    msg.header.frame_id = frame
    for x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = pose_frame
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


class Rig:
    def __init__(self, context, **params):
        self.executor = SingleThreadedExecutor(context=context)
        self.node = Node('follower_rig', context=context)
        overrides = [Parameter('use_sim_time', value=True)]
        overrides += [Parameter(name, value=value) for name, value in params.items()]
        self.follower = PathFollowerNode(context=context, parameter_overrides=overrides)
        self.clock_pub = self.node.create_publisher(Clock, '/clock', 10)
        self.plan_pub = self.node.create_publisher(Path, 'plan', 10)
        self.odom_pub = self.node.create_publisher(Odometry, 'odom', 10)
        self.offset_pub = self.node.create_publisher(Float64, 'heading_offset', 10)
        self.commands, self.diagnostics, self.logs = [], [], []
        self.node.create_subscription(Twist, 'cmd_vel', self.commands.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      10)
        self.node.create_subscription(
            Log, '/rosout', lambda m: self.logs.append(m) if m.name == 'duaxel_path_follower'
            else None, 100)
        for node in (self.node, self.follower):
            self.executor.add_node(node)
        self.t = 0.0
        self.pose = [0.0, 0.0, 0.0]      # x, y, yaw the rig reports as odometry
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in (
            self.clock_pub, self.plan_pub, self.odom_pub, self.offset_pub))
            and self.node.count_publishers('cmd_vel') > 0
            and self.node.count_publishers('/diagnostics') > 0, 'matching')

    def close(self):
        self.executor.shutdown()
        self.follower.destroy_node()
        self.node.destroy_node()

    def spin_until(self, condition, what='the follower', on_wait=None):
        deadline = time.monotonic() + WALL_TIMEOUT
        last = time.monotonic()
        while not condition():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.executor.spin_once(timeout_sec=0.01)
            if on_wait and time.monotonic() - last > 0.1:
                on_wait()
                last = time.monotonic()

    def send_plan(self, msg):
        count = self.follower.plans_received
        self.plan_pub.publish(msg)
        self.spin_until(lambda: self.follower.plans_received > count, 'the plan')

    def send_heading_offset(self, value):
        count = self.follower.heading_offsets_received
        self.offset_pub.publish(Float64(data=float(value)))
        self.spin_until(lambda: self.follower.heading_offsets_received > count,
                        'the heading offset')

    def odometry(self, frame='odom', pose=None):
        x, y, yaw = self.pose if pose is None else pose
        msg = Odometry()
        msg.header.stamp = stamp(self.t)
        msg.header.frame_id, msg.child_frame_id = frame, 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        msg.pose.pose.orientation.z = math.sin(yaw / 2)
        msg.pose.pose.orientation.w = math.cos(yaw / 2)
        return msg

    def tick(self, odom=True, odom_msg=None):
        """Odometry of time t (unless ``odom`` is False), then /clock t + PERIOD: one cmd_vel."""
        if odom or odom_msg is not None:
            count = self.follower.odom_received
            self.odom_pub.publish(odom_msg if odom_msg is not None else self.odometry())
            self.spin_until(lambda: self.follower.odom_received > count, 'the odometry')
        self.t += PERIOD
        published = self.follower.commands_published
        clock = Clock(clock=stamp(self.t))
        self.clock_pub.publish(clock)
        self.spin_until(lambda: self.follower.commands_published > published
                        and len(self.commands) == self.follower.commands_published,
                        'cmd_vel', on_wait=lambda: self.clock_pub.publish(clock))
        return self.commands[-1]

    def drive(self, steps):
        """Ticks with the rig's pose moved by each command (an ideal unicycle)."""
        command = None
        for _ in range(steps):
            command = self.tick()
            v, w = command.linear.x, command.angular.z
            self.pose[0] += v * math.cos(self.pose[2]) * PERIOD
            self.pose[1] += v * math.sin(self.pose[2]) * PERIOD
            self.pose[2] += w * PERIOD
            if self.follower.last_command.status != 'following':
                break
        return command

    def wire_status(self):
        count = len(self.diagnostics)
        self.follower.publish_diagnostics()
        self.spin_until(lambda: len(self.diagnostics) > count, '/diagnostics')
        (status,) = self.diagnostics[-1].status
        assert status.name == STATUS_NAME
        return status, {kv.key: kv.value for kv in status.values}

    def log_lines(self, words):
        self.spin_until(lambda: any(words in m.msg for m in self.logs), f'a log with {words!r}')
        return [m for m in self.logs if words in m.msg]


@pytest.fixture
def rig_factory(context):
    rigs = []

    def make(**params):
        rig = Rig(context, **params)
        rigs.append(rig)
        return rig
    yield make
    for rig in rigs:
        rig.close()


def is_zero(twist):
    return (twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y,
            twist.angular.z) == (0.0,) * 6


def test_a_path_is_followed_to_its_goal_and_the_rover_stops_there(rig_factory):
    rig = rig_factory(kp=1.0)
    assert is_zero(rig.tick())                               # no plan yet: idle
    assert rig.wire_status()[1]['status'] == 'idle'
    rig.pose = [0.0, 0.3, 0.0]
    rig.send_plan(plan([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0)]))
    first = rig.tick()
    assert 0.0 < first.linear.x <= 0.3 and first.angular.z < 0   # back to the line
    status, values = rig.wire_status()
    assert status.level == DiagnosticStatus.OK and values['status'] == 'following'
    assert float(values['cross_track_error']) == pytest.approx(0.3, abs=1e-6)
    last = rig.drive(400)
    assert is_zero(last)
    assert math.hypot(rig.pose[0] - 3.0, rig.pose[1]) <= 0.05 + 1e-3
    status, values = rig.wire_status()
    assert status.level == DiagnosticStatus.OK and values['goal_reached'] == 'true'
    assert values['progress'] == '1.0000' and 'goal reached' in status.message
    assert rig.log_lines('goal reached')
    assert is_zero(rig.tick())                               # and stays stopped


def test_the_commanded_turn_is_never_tighter_than_the_passive_limit(rig_factory):
    rig = rig_factory(max_steer_angle=0.5, max_cross_track=5.0)     # 2 m beside the plan
    rig.pose = [1.0, 2.0, 0.0]                 # a plan behind the rover would be refused
    rig.send_plan(plan([(0.0, 0.0), (10.0, 0.0)]))
    rig.tick()
    rig.pose = [1.0, 2.0, math.pi / 2]                       # turned to face away from it
    command = rig.tick()
    limit = 2 * math.tan(0.5) / 1.2
    assert abs(command.angular.z / command.linear.x) == pytest.approx(limit)


def test_an_odometry_outlier_stops_the_rover_with_a_warning_until_a_new_plan(rig_factory):
    from rcl_interfaces.msg import Log
    rig = rig_factory()
    legs = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)]
    rig.send_plan(plan(legs))
    rig.drive(20)
    assert rig.follower.last_command.status == 'following'
    outlier = rig.odometry(pose=(1.0, 3.0, rig.pose[2]))       # one pose 3 m off
    assert is_zero(rig.tick(odom_msg=outlier))
    assert is_zero(rig.tick())                                 # the next pose is fine again
    status, values = rig.wire_status()
    assert status.level == DiagnosticStatus.WARN and values['status'] == 'jumped'
    assert status.message.startswith('odometry jumped 3.')
    line, = rig.log_lines('odometry jumped')
    assert line.level == Log.WARN
    rig.send_plan(plan(legs))
    assert rig.tick().linear.x > 0.0


def test_a_rover_off_its_path_is_an_error_and_a_stop_until_a_new_plan(rig_factory):
    # A 10 m odometry jump is refused as a jump; one that creeps sideways (a second odom
    # publisher drifting, a push) is stopped once 1 m off the path (max_cross_track).
    from rcl_interfaces.msg import Log
    rig = rig_factory()
    legs = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)]
    rig.send_plan(plan(legs))
    rig.drive(20)
    for _ in range(100):
        rig.pose[1] -= 0.02
        command = rig.tick()
        if rig.follower.last_command.status != 'following':
            break
    assert is_zero(command) and rig.follower.last_command.status == 'off_path'
    status, values = rig.wire_status()
    assert status.level == DiagnosticStatus.ERROR and values['status'] == 'off_path'
    assert 'm off the path (max_cross_track 1 m): stopped, send a new plan' in status.message
    line, = rig.log_lines('off the path')
    assert line.level == Log.ERROR
    rig.pose[1] = 0.0
    assert is_zero(rig.tick())                                  # until a new plan
    rig.send_plan(plan(legs))
    assert rig.tick().linear.x > 0.0


def test_a_plan_above_max_path_poses_is_refused_unread_and_the_rover_stops(rig_factory,
                                                                          monkeypatch):
    # A valid 10^5-pose Path froze the follower for 11.8 s (reading it alone takes seconds).
    # Above max_path_poses (2000) a plan is refused before it is deserialised: the rover
    # stops with an ERROR, the follower keeps stepping; a plan at the bound is followed.
    import duaxel_control.path_follower_node as follower_node
    read = []
    real = follower_node.deserialize_message
    monkeypatch.setattr(follower_node, 'deserialize_message',
                        lambda data, kind: read.append(len(data)) or real(data, kind))
    rig = rig_factory()
    rig.send_plan(plan([(0.0, 0.0), (10.0, 0.0)]))
    rig.drive(10)
    huge = plan([(0.001 * k, 0.0) for k in range(100_000)])
    rig.send_plan(huge)
    assert not read or max(read) < 1000            # never deserialised
    assert is_zero(rig.tick())
    status, _ = rig.wire_status()
    assert status.level == DiagnosticStatus.ERROR
    assert 'above the 257024 bytes of max_path_poses 2000: not read' in status.message
    rig.send_plan(plan([(0.005 * k, 0.0) for k in range(2000)]))
    assert rig.tick().linear.x > 0.0
    rig.send_plan(plan([(0.005 * k, 0.0) for k in range(2001)]))
    assert is_zero(rig.tick())
    assert '2001 waypoints, more than max_path_poses 2000' in rig.wire_status()[0].message


def test_a_new_plan_logs_the_radius_of_each_rounded_corner(rig_factory):
    rig = rig_factory()
    rig.send_plan(plan([(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)]))
    assert rig.log_lines('corner at waypoint 1 rounded at R = 1.00 m')
    assert rig.tick().linear.x > 0.0


@pytest.mark.parametrize('points, frame, pose_frame, message', [
    ([], 'odom', '', 'path is empty'),
    ([(0.0, 0.0), (float('nan'), 1.0)], 'odom', '', 'path waypoint 1 is not finite'),
    ([(0.0, 0.0), (2.0, 0.0)], 'map', '', "path is in frame 'map', expected 'odom'"),
    ([(0.0, 0.0), (2.0, 0.0)], 'odom', 'map', "path waypoint 0 is in frame 'map'"),
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0)], 'odom', '', 'waypoints 1 and 2 repeat'),
    ([(0.0, 0.0), (2.0, 0.0), (2.0, 0.2)], 'odom', '', 'corner at waypoint 1 turns 90 deg'),
])
def test_a_bad_plan_stops_the_rover_with_the_reason(rig_factory, points, frame, pose_frame,
                                                    message):
    rig = rig_factory()
    rig.send_plan(plan([(0.0, 0.0), (5.0, 0.0)]))
    assert rig.tick().linear.x > 0                           # driving
    rig.send_plan(plan(points, frame, pose_frame))
    assert is_zero(rig.tick())
    assert is_zero(rig.tick())
    status, values = rig.wire_status()
    assert status.level == DiagnosticStatus.ERROR
    assert message in status.message and status.message.startswith('path refused: ')
    assert values['status'] == 'error'
    assert len(rig.log_lines(message)) == 1                  # logged once, not every step


def test_stale_odometry_stops_the_rover(rig_factory):
    rig = rig_factory(odom_timeout=0.3)
    rig.send_plan(plan([(0.0, 0.0), (5.0, 0.0)]))
    assert rig.tick().linear.x > 0
    commands = [rig.tick(odom=False) for _ in range(8)]      # 0.4 s without odometry
    assert commands[3].linear.x > 0 and all(is_zero(c) for c in commands[-2:])
    status, values = rig.wire_status()
    assert status.level == DiagnosticStatus.ERROR
    assert 'odometry is stale' in status.message and 'odom_timeout 0.3 s' in status.message
    assert len(rig.log_lines('odometry is stale')) == 1
    assert rig.tick().linear.x > 0                           # fresh odometry: driving again


@pytest.mark.parametrize('bad, message', [
    ('frame', "odom is in frame 'map', expected 'odom'"),
    ('nan', 'odom position is not finite'),
    ('quaternion', 'orientation quaternion is zero'),
])
def test_unusable_odometry_stops_the_rover(rig_factory, bad, message):
    rig = rig_factory()
    rig.send_plan(plan([(0.0, 0.0), (5.0, 0.0)]))
    assert rig.tick().linear.x > 0
    msg = rig.odometry(frame='map' if bad == 'frame' else 'odom')
    if bad == 'nan':
        msg.pose.pose.position.x = float('nan')
    if bad == 'quaternion':
        msg.pose.pose.orientation.w = 0.0
    assert is_zero(rig.tick(odom_msg=msg))
    status, _ = rig.wire_status()
    assert status.level == DiagnosticStatus.ERROR and message in status.message
    assert rig.log_lines(message)
    assert rig.tick().linear.x > 0                           # a good message: driving again


def test_the_pursuit_aims_along_the_heading_the_controller_steers(rig_factory):
    # The controller steers the Axels to yaw + heading_offset (Eq. 9's offset under steer
    # compensation): a rover on the line whose body is yawed by -delta while its Axels point
    # along the path must not be turned back, and one yawed without the offset must be.
    delta = math.radians(3.0)
    rig = rig_factory(kp=1.0)
    rig.send_plan(plan([(0.0, 0.0), (10.0, 0.0)]))
    rig.pose = [1.0, 0.0, -delta]
    assert rig.follower.heading_offset == 0.0                # none received: the body yaw
    turned = rig.tick()
    assert turned.angular.z > 0.01                           # corrects the -3 deg it sees
    rig.send_heading_offset(delta)
    along = rig.tick()
    assert along.linear.x > 0 and along.angular.z == pytest.approx(0.0, abs=1e-9)
    _, values = rig.wire_status()
    assert float(values['heading_offset']) == pytest.approx(delta, abs=1e-5)
    rig.send_heading_offset(float('nan'))                    # a broken offset stops the rover
    assert is_zero(rig.tick())
    status, _ = rig.wire_status()
    assert status.level == DiagnosticStatus.ERROR and 'heading offset is not finite' in \
        status.message
    rig.send_heading_offset(0.0)
    assert rig.tick().linear.x > 0                           # a good one: driving again


def test_no_odometry_yet_with_a_plan_is_an_error(rig_factory):
    rig = rig_factory()
    rig.send_plan(plan([(0.0, 0.0), (5.0, 0.0)]))
    assert is_zero(rig.tick(odom=False))
    status, values = rig.wire_status()
    assert status.level == DiagnosticStatus.ERROR and 'no odometry received yet' in \
        status.message
    assert values['odom_age'] == 'never'


def test_parameters_are_validated_at_start_and_on_change(rig_factory, context):
    with pytest.raises(ValueError, match=r'min_speed must be in \(0, cruise_speed\]'):
        PathFollowerNode(context=context, parameter_overrides=[
            Parameter('cruise_speed', value=0.1), Parameter('min_speed', value=0.2)])
    rig = rig_factory()
    node = rig.follower
    result = node.set_parameters([Parameter('kp', value=-1.0)])[0]
    assert not result.successful
    result = node.set_parameters([Parameter('min_speed', value=1.0)])[0]
    assert not result.successful and 'min_speed' in result.reason
    result = node.set_parameters([Parameter('rate', value=5.0)])[0]
    assert not result.successful                              # read-only
    assert node.set_parameters([Parameter('cruise_speed', value=0.5)])[0].successful
    rig.send_plan(plan([(0.0, 0.0), (10.0, 0.0)]))
    assert rig.tick().linear.x == pytest.approx(0.5)
    descriptor = node.describe_parameter('max_steer_angle')
    assert descriptor.floating_point_range[0].to_value == pytest.approx(math.pi / 2)
    assert 'passive' in descriptor.description


def test_help_prints_the_usage_and_the_parameters(capsys):
    assert main(['--help']) == 0
    out = capsys.readouterr().out
    assert out == usage()
    for name in ('cruise_speed', 'lookahead', 'goal_tolerance', 'odom_timeout', 'rate'):
        assert f'  {name} (' in out


def test_the_process_drives_and_stops_the_rover_on_ctrl_c(context, tmp_path):
    # The real entry point in its own process (what `ros2 run` starts): it follows a plan on
    # odometry, and on SIGINT its last cmd_vel is a zero twist and it exits with code 0.
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(sys.path)
    process = subprocess.Popen([sys.executable, '-m', 'duaxel_control.path_follower_node'],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    node = Node('follower_process_rig', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    commands = []
    node.create_subscription(Twist, 'cmd_vel', commands.append, 10)
    plan_pub = node.create_publisher(Path, 'plan', 10)
    odom_pub = node.create_publisher(Odometry, 'odom', 10)
    try:
        def spin_until(condition, what, on_wait=None):
            deadline = time.monotonic() + 30.0
            while not condition():
                assert process.poll() is None, process.communicate()
                assert time.monotonic() < deadline, f'timed out waiting for {what}'
                executor.spin_once(timeout_sec=0.05)
                if on_wait:
                    on_wait()
        spin_until(lambda: plan_pub.get_subscription_count() and
                   odom_pub.get_subscription_count() and node.count_publishers('cmd_vel'),
                   'the follower process')
        plan_pub.publish(plan([(0.0, 0.0), (5.0, 0.0)]))
        odometry = Odometry()
        odometry.header.frame_id = 'odom'
        odometry.pose.pose.orientation.w = 1.0
        spin_until(lambda: commands and commands[-1].linear.x > 0, 'a driving cmd_vel',
                   lambda: odom_pub.publish(odometry))
        process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 30.0
        while process.poll() is None:
            assert time.monotonic() < deadline, 'the process did not exit on SIGINT'
            executor.spin_once(timeout_sec=0.05)
        for _ in range(20):                    # the final twist may still be in flight
            executor.spin_once(timeout_sec=0.05)
        assert process.returncode == 0, process.communicate()
        assert is_zero(commands[-1])
    finally:
        if process.poll() is None:
            process.kill()
        process.communicate()
        executor.shutdown()
        node.destroy_node()
