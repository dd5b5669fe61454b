"""The duaxel_sim node in-process, in lockstep, with a test node on one executor.

Simulated time only: the node steps when the test calls ``advance``. The only waiting on wall time
is for DDS discovery and delivery, by spinning until a condition holds (with a generous cap).
"""

import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from duaxel_control.sim.sensor_model import JOINT_NAMES
from duaxel_control.resources import scenario_path
from duaxel_control.sim.scenario import ScenarioError
from duaxel_control.sim.sensor_profiles import SENSOR_PROFILES
from duaxel_control.sim.sim_node import COMMAND_TOPIC, DuAxelSimNode, GROUND_TRUTH_TOPIC
from duaxel_control.parameter_schema import ParameterError
from duaxel_control.sim.sim_settings import SIM

pytestmark = pytest.mark.sim

WAIT_S = 15.0  # cap on waiting for discovery / delivery; normally well under a second


@pytest.fixture(scope='module')
def ros(context):
    """The session's rclpy context and an executor for this module."""
    executor = SingleThreadedExecutor(context=context)
    yield context, executor
    executor.shutdown()


def spin_until(executor, predicate, what):
    """Spin until ``predicate()`` holds; fail naming ``what`` after WAIT_S of wall time."""
    clock = rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME)
    deadline = clock.now().nanoseconds + WAIT_S * 1e9
    while not predicate():
        if clock.now().nanoseconds > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        executor.spin_once(timeout_sec=0.01)


class Probe:
    """The test's side: subscribes to everything the sim publishes, publishes wheel commands."""

    def __init__(self, context, name):
        self.node = Node(name, context=context)
        self.last = {}
        self.count = {}
        self.subs = [self.node.create_subscription(kind, topic, self._store(topic), 10)
                     for kind, topic in ((JointState, 'joint_states'), (Imu, 'imu'),
                                         (Odometry, GROUND_TRUTH_TOPIC), (Clock, '/clock'))]
        self.commands = self.node.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10)

    def _store(self, topic):
        def callback(msg):
            self.last[topic] = msg
            self.count[topic] = self.count.get(topic, 0) + 1
        return callback

    def received(self, topic):
        return self.count.get(topic, 0)


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture(scope='module')
def rig(ros):
    """A lockstep sim node and a probe node, matched, on the module's executor."""
    context, executor = ros
    sim = DuAxelSimNode(context=context, parameter_overrides=[
        Parameter('lockstep', value=True),
        Parameter('scenario', value=str(scenario_path('flat'))),
    ])
    probe = Probe(context, 'sim_node_probe')
    executor.add_node(sim)
    executor.add_node(probe.node)
    spin_until(executor, lambda: (
        all(s.get_publisher_count() >= 1 for s in probe.subs)
        and probe.commands.get_subscription_count() >= 1
        and sim._command_sub.get_publisher_count() >= 1
        and all(pub.get_subscription_count() >= 1 for pub in (
            sim._joint_pub, sim._imu_pub, sim._odom_pub, sim._clock_pub))), 'topic matching')
    yield sim, probe, executor
    executor.remove_node(sim)
    executor.remove_node(probe.node)
    probe.node.destroy_node()
    sim.destroy_node()


def publish_sensors_and_wait(rig):
    sim, probe, executor = rig
    before = {t: probe.received(t) for t in ('joint_states', 'imu', GROUND_TRUTH_TOPIC)}
    sim.publish_sensors()
    spin_until(executor, lambda: all(probe.received(t) > n for t, n in before.items()),
               'joint_states, imu and ground_truth/odom')


def send_command(rig, speeds):
    """Publish a wheel command and spin until the sim accepted or rejected it."""
    sim, probe, executor = rig
    handled = sim.commands_received + sim.commands_rejected
    probe.commands.publish(Float64MultiArray(data=[float(s) for s in speeds]))
    spin_until(executor, lambda: sim.commands_received + sim.commands_rejected > handled,
               'the command to arrive')


def wheel_speeds(sim):
    names, _, velocities = sim.plant.joint_state()
    return np.array([velocities[names.index(n)] for n in sim.plant.wheel_names])


def test_node_exposes_the_plant_and_its_name(rig):
    sim, _, _ = rig
    assert sim.get_name() == 'duaxel_sim'
    assert sim.plant.joint_names == list(JOINT_NAMES)
    assert sim.lockstep is True


def test_sensors_report_seven_joints_a_level_imu_and_odom_at_rest(rig):
    sim, probe, _ = rig
    sim.advance(24)
    publish_sensors_and_wait(rig)
    expected_stamp = sim.sim_time_ns()

    joints = probe.last['joint_states']
    assert sorted(joints.name) == sorted(JOINT_NAMES)
    assert len(joints.position) == 7 and len(joints.velocity) == 7
    assert stamp_ns(joints.header.stamp) == expected_stamp

    imu = probe.last['imu']
    assert imu.header.frame_id == 'base_link'
    q = np.array([imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w])
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-9)
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=0.05)
    assert abs(imu.linear_acceleration.x) < 0.05 and abs(imu.linear_acceleration.y) < 0.05
    for covariance in (imu.orientation_covariance, imu.angular_velocity_covariance,
                       imu.linear_acceleration_covariance):
        assert all(covariance[i] > 0 for i in (0, 4, 8))
        assert min(covariance) >= 0.0  # never -1: every field is provided

    odom = probe.last[GROUND_TRUTH_TOPIC]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    # In odom, whose origin is the start pose (base_link 0.4 m above the ground there).
    position = odom.pose.pose.position
    assert (position.x, position.y, position.z) == pytest.approx((0.0, 0.0, 0.0), abs=0.005)
    assert sim.driver.odom_origin.z == pytest.approx(0.4, abs=0.005)
    assert stamp_ns(odom.header.stamp) == expected_stamp


def test_clock_advances_by_exactly_the_stepped_time(rig):
    sim, probe, executor = rig

    def clock_after_publish():
        n = probe.received('/clock')
        sim.publish_clock()
        spin_until(executor, lambda: probe.received('/clock') > n, '/clock')
        return stamp_ns(probe.last['/clock'].clock)

    t0 = clock_after_publish()
    sim.advance(120)  # 120 steps at 240 Hz = 0.5 s
    t1 = clock_after_publish()
    sim.advance(240 * 3)
    t2 = clock_after_publish()
    assert t1 - t0 == 500_000_000
    assert t2 - t1 == 3_000_000_000


def test_valid_command_moves_the_rover(rig):
    sim, probe, _ = rig
    publish_sensors_and_wait(rig)
    x0 = probe.last[GROUND_TRUTH_TOPIC].pose.pose.position.x
    received = sim.commands_received
    for _ in range(5):  # 5 x 0.1 s, re-sent within the 0.5 s timeout like a controller
        send_command(rig, [2.0] * 4)
        sim.advance(24)
    assert sim.commands_received == received + 5
    publish_sensors_and_wait(rig)
    odom = probe.last[GROUND_TRUTH_TOPIC]
    # 2 rad/s * 0.25 m = 0.5 m/s once spun up; 0.5 s of driving minus the spin-up
    assert 0.15 < odom.pose.pose.position.x - x0 < 0.26
    assert odom.twist.twist.linear.x == pytest.approx(0.5, rel=0.05)
    assert wheel_speeds(sim) == pytest.approx([2.0] * 4, abs=0.05)


def test_the_ground_truth_is_in_odom_whose_origin_and_x_axis_are_the_start_pose(ros,
                                                                                  tmp_path):
    # A start pose off the world's origin and axes: the truth still starts at zero in odom,
    # and driving straight ahead is +x there, as the controller's odometry has it.
    context, executor = ros
    path = tmp_path / 'turned.yaml'
    path.write_text(scenario_path('flat').read_text().replace(
        'start: {x: 0.0, y: 0.0, yaw: 0.0}', 'start: {x: 2.0, y: -1.0, yaw: 0.7}'))
    sim = DuAxelSimNode(context=context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('scenario', value=str(path))])
    probe = Probe(context, 'turned_probe')
    executor.add_node(sim)
    executor.add_node(probe.node)
    rig = (sim, probe, executor)
    try:
        spin_until(executor, lambda: sim._odom_pub.get_subscription_count() >= 1 and
                   sim._command_sub.get_publisher_count() >= 1, 'topic matching')
        publish_sensors_and_wait(rig)
        start = probe.last[GROUND_TRUTH_TOPIC].pose.pose
        assert (start.position.x, start.position.y, start.position.z) == pytest.approx(
            (0.0, 0.0, 0.0), abs=0.005)
        assert 2.0 * math.atan2(start.orientation.z, start.orientation.w) == pytest.approx(
            0.0, abs=0.005)
        for _ in range(5):
            send_command(rig, [2.0] * 4)
            sim.advance(24)
        publish_sensors_and_wait(rig)
        moved = probe.last[GROUND_TRUTH_TOPIC].pose.pose.position
        assert 0.15 < moved.x < 0.26 and abs(moved.y) < 0.01 and abs(moved.z) < 0.005
        world = sim.plant.base_pose().position
        assert math.hypot(world[0] - 2.0, world[1] + 1.0) == pytest.approx(moved.x, abs=0.01)
    finally:
        executor.remove_node(sim)
        executor.remove_node(probe.node)
        probe.node.destroy_node()
        sim.destroy_node()


@pytest.mark.parametrize('bad', [[1.0, 2.0, 3.0], [1.0] * 5, [], [1.0, math.nan, 1.0, 1.0],
                                 [1.0, 1.0, math.inf, 1.0]],
                         ids=['three', 'five', 'empty', 'nan', 'inf'])
def test_malformed_command_is_rejected_and_stops_the_wheels(rig, bad):
    sim, _, _ = rig
    send_command(rig, [2.0] * 4)
    sim.advance(48)
    assert np.all(wheel_speeds(sim) > 1.5)
    rejected, received = sim.commands_rejected, sim.commands_received
    send_command(rig, bad)
    assert sim.commands_rejected == rejected + 1
    assert sim.commands_received == received
    assert np.all(sim.plant.wheel_commands == 0.0)
    sim.advance(96)
    assert wheel_speeds(sim) == pytest.approx([0.0] * 4, abs=0.05)


def test_command_timeout_brings_the_wheels_to_zero(rig):
    sim, _, _ = rig
    assert sim.command_timeout == 0.5
    send_command(rig, [2.0] * 4)
    sim.advance(119)  # 0.5 s = 120 steps: one step short of the timeout
    assert np.all(sim.plant.wheel_commands == 2.0)
    assert np.all(wheel_speeds(sim) > 1.9)
    sim.advance(1)
    assert np.all(sim.plant.wheel_commands == 0.0)
    sim.advance(96)
    assert wheel_speeds(sim) == pytest.approx([0.0] * 4, abs=0.05)


def test_runtime_parameters_are_validated(rig):
    sim, _, _ = rig
    result = sim.set_parameters([Parameter('real_time_factor', value=-1.0)])[0]
    assert not result.successful and 'real_time_factor' in result.reason
    result = sim.set_parameters([Parameter('lockstep', value=False)])[0]
    assert not result.successful and 'read-only parameter: lockstep' in result.reason
    result = sim.set_parameters([Parameter('command_timeout', value=0.75)])[0]
    assert result.successful and sim.command_timeout == 0.75
    sim.set_parameters([Parameter('command_timeout', value=0.5)])
    default = sim.plant.sensors
    result = sim.set_parameters([Parameter('sensors.imu_angular_velocity_noise', value=0.01)])[0]
    assert result.successful and sim.plant.sensors.imu_angular_velocity_noise == 0.01
    assert sim.plant.sensors.gyro_bias == default.gyro_bias  # the others unchanged
    result = sim.set_parameters([Parameter('sensors.profile', value='ideal')])[0]
    assert result.successful and sim.plant.sensors.imu_orientation_noise == 0.0
    assert sim.plant.sensors.imu_angular_velocity_noise == 0.01  # an override still holds
    result = sim.set_parameters([Parameter('sensors.gyro_bias', value=-0.5)])[0]
    assert not result.successful and 'sensors.gyro_bias' in result.reason
    sim.set_parameters([Parameter('sensors.profile', value=''),
                        Parameter('sensors.imu_angular_velocity_noise', value=-1.0)])
    assert sim.plant.sensors == default


@pytest.mark.parametrize('name, value, reason', [
    ('physics_rate', -240.0, 'physics_rate must be > 0'),
    ('publish_rate', 0.0, 'publish_rate must be > 0'),
    ('publish_rate', 500.0, 'at most physics_rate'),
    ('command_timeout', -0.1, 'command_timeout must be >= 0'),
    ('sensors.imu_orientation_noise', math.nan, 'sensors.imu_orientation_noise must be'),
    ('sensors.bias_correlation_time', 0.0, '> 0'),
    ('sensors.profile', 'perfect', 'must be one of'),
    ('seed', -3, 'seed must be >= 0'),
    ('imu_noise_orientation', 0.0, 'replaced by sensors.imu_orientation_noise'),
])
def test_invalid_parameter_is_rejected_with_a_reason(ros, name, value, reason):
    context, _ = ros
    with pytest.raises((ParameterError, InvalidParameterValueException), match=reason):
        DuAxelSimNode(context=context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter(name, value=value)])


def test_parameters_use_the_shared_schema():
    names = [spec.name for spec in SIM.specs]
    assert 'sensors.profile' in names and 'sensors.gyro_bias' in names
    assert not any(name.startswith('imu_noise_') for name in names)


def test_joint_states_and_imu_are_measured_with_the_scenario_sensors(rig):
    """The default (realistic) profile: encoder steps on steer/roll.

    The IMU covariances are the white + bias variances of the profile.
    """
    sim, probe, _ = rig
    publish_sensors_and_wait(rig)
    joints = probe.last['joint_states']
    step = SENSOR_PROFILES['mems_vn100']['joint_position_resolution']
    for name, position in zip(joints.name, joints.position):
        if name in ('rear_steer_joint', 'front_steer_joint', 'front_roll_joint'):
            assert position / step == pytest.approx(round(position / step), abs=1e-6)
    imu = probe.last['imu']
    figures = SENSOR_PROFILES['mems_vn100']
    assert imu.orientation_covariance[0] == pytest.approx(
        figures['imu_orientation_noise'] ** 2 + figures['imu_orientation_bias'] ** 2)
    assert imu.angular_velocity_covariance[4] == pytest.approx(
        figures['imu_angular_velocity_noise'] ** 2 + figures['gyro_bias'] ** 2)
    assert imu.linear_acceleration_covariance[8] == pytest.approx(
        figures['imu_linear_acceleration_noise'] ** 2 + figures['accelerometer_bias'] ** 2)


@pytest.mark.parametrize('value', ['ramp_left', 'ramp_left.yaml'])
def test_scenario_parameter_takes_a_shipped_name(ros, value):
    context, _ = ros
    sim = DuAxelSimNode(context=context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('scenario', value=value),
        Parameter('sensors.profile', value='ideal')])
    try:
        assert sim.scenario.name == 'ramp_left'
        assert sim.plant.sensors.is_ideal
    finally:
        sim.destroy_node()


def test_unknown_scenario_name_says_what_was_looked_for(ros):
    context, _ = ros
    with pytest.raises(ScenarioError, match='ramp_middle: scenario file not found.*'
                                            'config/scenarios/ramp_middle.yaml'):
        DuAxelSimNode(context=context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('scenario', value='ramp_middle')])


def test_bad_scenario_file_raises_a_scenario_error(ros, tmp_path):
    context, _ = ros
    bad = tmp_path / 'bad.yaml'
    bad.write_text('drive: {linear: 0.1, duration: -5}\n')
    with pytest.raises(ScenarioError, match=r'drive\.duration: must be a positive number'):
        DuAxelSimNode(context=context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('scenario', value=str(bad))])


def test_free_run_as_fast_as_possible_publishes_clock_and_sensors(ros):
    context, executor = ros
    sim = DuAxelSimNode(context=context, parameter_overrides=[
        Parameter('real_time_factor', value=0.0),
        Parameter('scenario', value=str(scenario_path('flat'))),
    ])
    probe = Probe(context, 'free_run_probe')
    executor.add_node(sim)
    executor.add_node(probe.node)
    try:
        spin_until(executor, lambda: probe.received('/clock') > 0
                   and stamp_ns(probe.last['/clock'].clock) >= 2_000_000_000, '2 s of /clock')
        spin_until(executor, lambda: probe.received('joint_states') > 0, 'joint_states')
        # sensors come at 50 Hz of simulated time: each sample is the first physics step (1/240 s)
        # at or after a point of the 20 ms grid
        assert stamp_ns(probe.last['joint_states'].header.stamp) % 20_000_000 < 1e9 / 240
    finally:
        executor.remove_node(sim)
        executor.remove_node(probe.node)
        probe.node.destroy_node()
        sim.destroy_node()


def _run_main(*ros_args):
    return subprocess.Popen(
        [sys.executable, '-m', 'duaxel_control.sim.sim_node', '--ros-args', *ros_args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))


def test_main_exits_nonzero_with_a_clear_message_on_a_missing_scenario():
    process = _run_main('-p', 'scenario:=no/such/scenario.yaml')
    _, err = process.communicate(timeout=60)
    assert process.returncode == 1
    assert 'no/such/scenario.yaml: scenario file not found' in err
    assert 'Traceback' not in err


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_main_exits_zero_on_a_signal(sig):
    process = _run_main('-p', 'lockstep:=true', '-p', 'scenario:=ramp_left')
    try:
        for line in process.stderr:  # rclpy logs to stderr; wait for the ready line
            if 'duaxel_sim ready' in line:
                assert "scenario 'ramp_left'" in line  # a shipped name is accepted
                break
        else:
            pytest.fail('the node never reported ready')
        process.send_signal(sig)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert 'Traceback' not in err
