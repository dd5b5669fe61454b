"""The duaxel_controller node in process, driven over real topics in lockstep on /clock.

A rig node publishes ``/clock``, ``joint_states``, ``imu`` and ``cmd_vel`` and records the
wheel commands and ``/diagnostics``. The controller runs with ``use_sim_time`` and its control
timer (``controller_rig.ControllerRig``): each step publishes the sensor data of time ``t``, waits
until the controller has them, then publishes ``/clock = t`` and waits for the one command that
step publishes. No wall-clock sleeps; the wall time only bounds the waits.
"""

import math

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from controller_rig import ControllerRig, JOINTS, PERIOD, rig_factory_fixture, stamp
from duaxel_control.control_law import feedforward_angular, nominal_steer, wheel_commands
from duaxel_control.controller import DuAxelController, RoverState
from duaxel_control.controller_node import CLOCK_WARN_AFTER, DuAxelControllerNode, STATUS_NAME
from duaxel_control.geometry import Geometry
from duaxel_control.parameters import CONTROLLER, ParameterError
from duaxel_control.ros_conversions import stamp_to_ns

GEOMETRY = Geometry(1.2, 1.0, 0.25, 0.15)
# The limiters at the top of their ranges: one step reaches any command of these tests.
FAST_LIMITS = {f'{axis}.{kind}': CONTROLLER.by_name[f'{axis}.{kind}'].range[1]
               for axis in ('linear.x', 'angular.z')
               for kind in ('max_velocity', 'max_acceleration', 'max_deceleration')}


def ns(t):
    return round(t * 1e9)


class Rig(ControllerRig):
    """The shared rig, with joint_states as a real robot may send them."""

    def joint_state(self, t):
        msg = JointState()
        msg.header.stamp = stamp(t)
        # Extra joint, shuffled order: the controller must pick its joints by name.
        msg.name = ['camera_pan'] + JOINTS[::-1]
        positions = [self.steer[0], self.steer[1], self.front_roll, 0.0, 0.0, 0.0, 0.0]
        msg.position = [0.3] + positions[::-1]
        if self.wheel_velocities is not None:
            msg.velocity = [0.0] + ([0.0, 0.0, 0.0] + list(self.wheel_velocities))[::-1]
        return msg


rig_factory = rig_factory_fixture(Rig)


def reference_2d(linear, angular, steer_measured, kp=1.0, max_steer=0.785):
    nominal, _ = nominal_steer(linear, angular, GEOMETRY.wheelbase, max_steer)
    turn = feedforward_angular(linear, angular, nominal, steer_measured, GEOMETRY.wheelbase,
                               max_steer)
    return wheel_commands(linear, turn, nominal, steer_measured, GEOMETRY, kp)


def status_of(rig):
    return rig.controller.status


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


# --- the law on the wire ------------------------------------------------------------------
def test_flat_ground_commands_equal_the_library_2d_law(rig_factory):
    rig = rig_factory(roll_compensation=False, **FAST_LIMITS)
    rig.steer = [-0.05, 0.12]
    command = rig.advance(3, cmd=(0.3, 0.2))
    np.testing.assert_array_equal(command, reference_2d(0.3, 0.2, rig.steer))
    assert rig.controller.last_twist == (0.3, 0.2)
    assert rig.controller.status == (DiagnosticStatus.OK, 'running')


def test_flat_ground_3d_law_reduces_to_the_2d_law(rig_factory):
    rig = rig_factory(**FAST_LIMITS)
    rig.steer = [-0.1, 0.1]
    command = rig.advance(3, cmd=(0.3, 0.2))
    np.testing.assert_allclose(command, reference_2d(0.3, 0.2, rig.steer), rtol=1e-9)


@pytest.mark.parametrize('send_wheel_velocities', [True, False])
def test_rolled_state_gives_exactly_the_library_3d_commands(rig_factory, send_wheel_velocities):
    rig = rig_factory(**FAST_LIMITS)
    reference = DuAxelController(CONTROLLER.build(CONTROLLER.defaults()).control)
    previous = (0.0, 0.0, 0.0, 0.0)
    for k in range(40):       # > half the 0.1 m Alg. 2 window of travel (2 mm per step)
        # Climbing onto a one-sided obstacle: the roll grows, so Alg. 2 sees slopes (and dt).
        rig.steer = [0.02, -0.03]
        rig.front_roll, rig.body_roll, rig.body_pitch = -0.15 - 0.004 * k, -0.05 - 0.002 * k, 0.03
        rig.wheel_velocities = (0.4 + 0.01 * k, 0.41, 0.39, 0.4) if send_wheel_velocities \
            else None
        command = rig.advance(1, cmd=(0.1, 0.0))
        wheels = rig.wheel_velocities if send_wheel_velocities else previous
        state = RoverState(0.02, -0.03, rig.front_roll, rig.body_roll, 0.03, tuple(wheels))
        result = reference.step(0.1, 0.0, state, PERIOD)
        np.testing.assert_allclose(command, result.wheel_speeds, rtol=1e-12, atol=1e-12)
        previous = tuple(result.wheel_speeds)
    # And the compensation really acted (steer and slope terms), so the comparison can fail.
    assert not np.allclose(command, reference_2d(0.1, 0.0, rig.steer), atol=1e-4)
    assert any(abs(s - 1.0) > 1e-3 for s in result.s_comp)
    assert rig.controller.last_result.newton_converged


def test_roll_compensation_switch_takes_effect_on_the_next_step(rig_factory):
    rig = rig_factory(**FAST_LIMITS)
    rig.steer, rig.front_roll, rig.body_roll = [0.0, 0.0], -0.15, -0.05
    compensated = rig.advance(2, cmd=(0.1, 0.0))
    result = rig.controller.set_parameters([Parameter('roll_compensation', value=False)])[0]
    assert result.successful
    plain = rig.advance(1, cmd=(0.1, 0.0))
    np.testing.assert_array_equal(plain, reference_2d(0.1, 0.0, rig.steer))
    assert not np.allclose(plain, compensated, atol=1e-4)
    rig.controller.set_parameters([Parameter('roll_compensation', value=True)])
    again = rig.advance(1, cmd=(0.1, 0.0))
    assert not np.allclose(again, plain, atol=1e-4)


def test_commands_ramp_up_through_the_acceleration_limit(rig_factory):
    rig = rig_factory()
    speeds = []
    for _ in range(5):
        rig.advance(1, cmd=(0.5, 0.0))
        speeds.append(rig.controller.last_twist[0])
    # linear.x.max_acceleration 0.5 m/s^2 * 0.02 s = 0.01 m/s per step.
    assert speeds == pytest.approx([0.01, 0.02, 0.03, 0.04, 0.05])


def test_absurd_cmd_vel_is_clamped_by_the_limiter(rig_factory):
    rig = rig_factory(**{**FAST_LIMITS, 'linear.x.max_velocity': 0.8,
                         'angular.z.max_velocity': 0.4})
    command = rig.advance(2, cmd=(1e9, -1e9))
    assert rig.controller.last_twist == (0.4, -0.4)    # one factor for both: curvature kept
    assert np.all(np.abs(command) <= 10.0)


def test_cmd_vel_timeout_brakes_to_zero_through_the_deceleration_limit(rig_factory):
    rig = rig_factory(**{'linear.x.max_acceleration': 5.0, 'linear.x.max_deceleration': 1.0})
    rig.advance(20, cmd=(0.3, 0.0))                 # 5 m/s^2: at 0.3 m/s after 3 steps
    assert rig.controller.last_twist[0] == pytest.approx(0.3)
    last_cmd_time = rig.t                           # received at clock t - PERIOD
    speeds, times = [], []
    while rig.t < last_cmd_time + 1.0:
        rig.advance(1)
        speeds.append(rig.controller.last_twist[0])
        times.append(rig.t)
    speeds = np.array(speeds)
    holding = speeds[np.array(times) <= last_cmd_time - PERIOD + 0.5 + 1e-9]
    assert holding == pytest.approx(0.3)            # within cmd_vel_timeout: keep going
    braking = np.diff(speeds[len(holding) - 1:])
    ramp = braking[:15]                             # 0.3 m/s at 1 m/s^2: 15 steps of -0.02
    assert ramp == pytest.approx(-0.02 * np.ones(15), abs=1e-12)
    assert speeds[-1] == 0.0
    np.testing.assert_array_equal(rig.commands[-1], np.zeros(4))
    level, message = rig.controller.status
    assert level == DiagnosticStatus.OK and 'no cmd_vel for' in message


def test_sensor_timeout_stops_at_once_with_an_error_and_recovers_with_a_ramp(rig_factory):
    rig = rig_factory()
    rig.advance(30, cmd=(0.5, 0.0))
    assert rig.controller.last_twist[0] == pytest.approx(0.3)
    commands = []
    for _ in range(30):                              # 0.6 s without joint_states
        commands.append(rig.advance(1, joints=False, cmd=(0.5, 0.0)))
    ages = np.arange(1, 31) * PERIOD + PERIOD       # joint_states age at each of those steps
    stopped = [np.all(c == 0.0) for c in commands]
    assert stopped == list(ages > 0.5 + 1e-9)
    level, message = rig.controller.status
    assert level == DiagnosticStatus.ERROR
    assert 'no joint_states for' in message and 'sensor_timeout 0.5 s' in message
    assert 'joint_state_broadcaster' in message
    # Data back: running again, ramping from rest through the acceleration limit.
    rig.advance(1, cmd=(0.5, 0.0))
    assert rig.controller.last_twist[0] == pytest.approx(0.01)
    assert rig.controller.status[0] == DiagnosticStatus.OK
    assert np.all(rig.commands[-1] > 0.0)


def test_no_sensor_data_at_start_is_awaited_with_the_wheels_stopped_then_an_error(rig_factory):
    rig = rig_factory(sensor_startup_grace=0.1)
    rig.publish(joints=False, imu=False, cmd=(0.5, 0.0))
    np.testing.assert_array_equal(rig.tick(), np.zeros(4))
    level, message = rig.controller.status
    assert level == DiagnosticStatus.WARN
    assert message.startswith('wheels stopped: waiting for joint_states, imu (/joint_states, '
                              '/imu): an ERROR in 0.1 s (sensor_startup_grace 0.1 s)')
    rig.run(4, joints=False, imu=False, cmd=(0.5, 0.0))             # 0.1 s after the first step
    np.testing.assert_array_equal(rig.tick(), np.zeros(4))
    level, message = rig.controller.status
    assert level == DiagnosticStatus.ERROR and 'no joint_states received yet' in message
    assert 'no imu received yet' in message
    assert rig.wait_for_log('waiting for joint_states, imu', Log.WARN)
    assert len([m for m in rig.logs if 'waiting for' in m.msg]) == 1     # one line, not one a step


# --- bad inputs ---------------------------------------------------------------------------
def test_nan_twist_is_refused_and_treated_as_no_new_command(rig_factory):
    rig = rig_factory(**FAST_LIMITS)
    before = rig.advance(2, cmd=(0.2, 0.0))
    after = rig.advance(1, cmd=(math.nan, 0.0))
    np.testing.assert_array_equal(after, before)      # the last good command is kept
    level, message = rig.controller.status
    assert level == DiagnosticStatus.WARN and 'cmd_vel refused' in message
    assert 'non-finite' in message
    rig.advance(1, cmd=(0.2, math.inf))
    assert np.all(np.isfinite(rig.commands[-1]))


@pytest.mark.parametrize('q, words', [
    ((0.0, 0.0, 0.0, 0.0), 'quaternion is zero'),
    ((math.nan, 0.0, 0.0, 1.0), 'NaN'),
    ((0.0, 0.0, 0.0, 2.0), 'not unit'),
    ((1.0, 0.0, 0.0, 0.0), 'upside down'),
])
def test_bad_quaternion_stops_the_wheels_with_an_error(rig_factory, q, words):
    rig = rig_factory()
    rig.advance(5, cmd=(0.5, 0.0))
    assert np.any(rig.commands[-1] != 0.0)
    command = rig.advance(1, imu=False, imu_msg=rig.imu(rig.t + PERIOD, q), cmd=(0.5, 0.0))
    np.testing.assert_array_equal(command, np.zeros(4))
    level, message = rig.controller.status
    assert level == DiagnosticStatus.ERROR and 'imu unusable' in message and words in message
    assert_stop_holds_then_ramps_from_rest(rig)


def assert_stop_holds_then_ramps_from_rest(rig, hold=0.5):
    """Good data again: zero for about ``fault_hold_time``, then a ramp from rest."""
    held = 0
    while not np.any(rig.advance(1, cmd=(0.5, 0.0)) != 0.0):
        assert 'fault_hold_time' in rig.controller.status[1]
        held += 1
        assert held <= hold / PERIOD
    assert held >= hold / PERIOD - 2
    assert rig.controller.last_twist[0] == pytest.approx(0.01)    # ramps again from rest


def _joint_msg(names, positions, velocities=()):
    msg = JointState(name=names, position=positions, velocity=list(velocities))
    return msg


@pytest.mark.parametrize('msg, words', [
    (_joint_msg(JOINTS[:-1], [0.0] * 6), "'front_right_wheel_joint' missing"),
    (_joint_msg(JOINTS, [0.0] * 6), '7 names but 6 positions'),
    (_joint_msg(JOINTS, [0.0, math.nan] + [0.0] * 5), "'front_steer_joint' position is nan"),
    (_joint_msg(JOINTS, [0.0] * 7, [0.0] * 6 + [math.nan]), 'velocity is nan'),
])
def test_unusable_joint_states_stop_the_wheels_with_an_error(rig_factory, msg, words):
    rig = rig_factory()
    rig.advance(5, cmd=(0.5, 0.0))
    command = rig.advance(1, joints=False, joint_msg=msg, cmd=(0.5, 0.0))
    np.testing.assert_array_equal(command, np.zeros(4))
    level, message = rig.controller.status
    assert level == DiagnosticStatus.ERROR and 'joint_states unusable' in message
    assert words in message and 'joint name parameters' in message


def test_library_value_error_gives_zero_command_and_error_not_a_crash(rig_factory, monkeypatch):
    rig = rig_factory()
    rig.advance(3, cmd=(0.5, 0.0))

    def broken(*args):
        raise ValueError('steer_rear must be finite, got nan')
    monkeypatch.setattr(rig.controller.controller, 'step', broken)
    np.testing.assert_array_equal(rig.advance(1, cmd=(0.5, 0.0)), np.zeros(4))
    level, message = rig.controller.status
    assert level == DiagnosticStatus.ERROR and 'control step failed' in message


def test_non_finite_law_output_is_never_published(rig_factory, monkeypatch):
    rig = rig_factory()
    rig.advance(3, cmd=(0.5, 0.0))
    real = rig.controller.controller.step

    def poisoned(*args):
        return real(*args)._replace(wheel_speeds=np.array([1.0, math.nan, 1.0, math.inf]))
    monkeypatch.setattr(rig.controller.controller, 'step', poisoned)
    np.testing.assert_array_equal(rig.advance(1, cmd=(0.5, 0.0)), np.zeros(4))
    assert rig.controller.status[0] == DiagnosticStatus.ERROR


# --- parameters at run time -----------------------------------------------------------------
# rclpy's descriptor range refuses first ('out of range'); the schema's check refuses what
# rclpy lets through (1e-6 relative beyond a range) and the rules spanning parameters.
@pytest.mark.parametrize('name, value, words', [
    ('wheelbase', -1.2, 'out of range'),
    ('wheel_radius', math.nan, 'out of range'),
    ('wheel_radius', 0.02, 'out of range'),                 # chaos run case 5
    ('wheel_separation', 1e-300, 'out of range'),           # chaos run case 2
    ('cmd_vel_timeout', -0.5, 'out of range'),
    ('cmd_vel_timeout', 1.8e308, 'out of range'),           # chaos run case 5
    ('sensor_timeout', 1.8e308, 'out of range'),
    ('sensor_timeout', 0.001, 'must exceed one control period'),
    ('kp', 100.0, 'out of range'),                          # chaos run case 5
    ('kp', 10.000001, 'kp must be in [0, 10]'),             # within rclpy's tolerance
    ('max_steer_angle', 2.0, 'out of range'),
    ('front_roll_joint', 'x', 'Trying to set a read-only parameter: front_roll_joint'),
])
def test_invalid_parameter_at_run_time_is_rejected_with_reason(rig_factory, name, value, words):
    rig = rig_factory(**FAST_LIMITS)
    before = rig.advance(2, cmd=(0.3, 0.1))
    old = rig.controller.get_parameter(name).value
    result = rig.controller.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and words in result.reason
    assert rig.controller.get_parameter(name).value == old
    np.testing.assert_array_equal(rig.advance(1, cmd=(0.3, 0.1)), before)


def test_geometry_change_at_run_time_takes_effect(rig_factory):
    rig = rig_factory(roll_compensation=False, **FAST_LIMITS)
    rig.advance(2, cmd=(0.25, 0.0))
    assert rig.controller.set_parameters([Parameter('wheel_radius', value=0.5)])[0].successful
    np.testing.assert_allclose(rig.advance(1, cmd=(0.25, 0.0)), 0.5 * np.ones(4))


def test_limits_change_at_run_time_keeps_the_ramp_state(rig_factory):
    rig = rig_factory()
    rig.advance(2, cmd=(0.5, 0.0))
    rig.controller.set_parameters([Parameter('linear.x.max_acceleration', value=1.0)])
    rig.advance(1, cmd=(0.5, 0.0))
    assert rig.controller.last_twist[0] == pytest.approx(0.04)


def test_invalid_parameters_at_construction_raise_a_clear_error(context):
    with pytest.raises(ParameterError, match='wheel_joints must list 4 joints'):
        DuAxelControllerNode(context=context, parameter_overrides=[
            Parameter('wheel_joints', value=['a', 'b', 'c'])])
    with pytest.raises(ParameterError, match='joint names must be distinct'):
        DuAxelControllerNode(context=context, parameter_overrides=[
            Parameter('rear_steer_joint', value='front_roll_joint')])


# --- stamped twists ----------------------------------------------------------------------
def test_stamped_twist_zero_stamp_means_now_and_old_stamps_are_ignored(rig_factory):
    rig = rig_factory(use_stamped_vel=True, **FAST_LIMITS)
    rig.advance(2, cmd=rig.twist(0.2, 0.0))          # zero stamp
    assert rig.controller.last_twist == (0.2, 0.0)
    rig.advance(1, cmd=rig.twist(0.3, 0.0, t=rig.t))  # fresh stamp
    assert rig.controller.last_twist == (0.3, 0.0)
    assert rig.controller.latest_input_stamps()['cmd_vel'] == ns(rig.t - PERIOD)
    rig.advance(30)
    rig.advance(1, cmd=rig.twist(0.4, 0.0, t=rig.t - 0.7))   # 0.7 s old: ignored
    level, message = rig.controller.status
    assert rig.controller.last_twist == (0.0, 0.0)
    assert level == DiagnosticStatus.WARN and 'older than cmd_vel_timeout' in message


def test_stamped_twist_age_counts_from_its_stamp(rig_factory):
    rig = rig_factory(use_stamped_vel=True, **FAST_LIMITS)
    rig.advance(1, cmd=rig.twist(0.2, 0.0, t=rig.t - 0.4))    # accepted: 0.4 s old
    assert rig.controller.last_twist == (0.2, 0.0)
    rig.advance(5)                                             # 0.52 s old now: stop
    assert rig.controller.last_twist == (0.0, 0.0)


def test_diagnostics_carry_the_compensation_terms_and_ages(rig_factory):
    rig = rig_factory()
    rig.front_roll, rig.body_roll = -0.15, -0.05
    rig.advance(30, cmd=(0.1, 0.0))                  # passes t = 0.5 s: one diagnostics tick
    rig.spin_until(lambda: len(rig.diagnostics) > 0)
    status = rig.diagnostics[-1].status[0]
    assert status.name == STATUS_NAME
    values = values_of(status)
    for key in ('steer_nominal_rear', 'steer_nominal_front', 'steer_target_rear',
                'steer_target_front', 's_comp_rear_left', 's_comp_rear_right',
                's_comp_front_left', 's_comp_front_right', 'newton_iterations',
                'newton_converged', 'heading_offset', 'roll_compensation', 'velocity_scaling',
                'steer_saturated', 'wheel_saturated', 'cmd_vel_age', 'joint_states_age',
                'imu_age'):
        assert key in values, key
    assert values['roll_compensation'] == 'true' and values['newton_converged'] == 'true'
    assert float(values['steer_target_front']) != 0.0            # compensation acted
    assert float(values['joint_states_age']) == pytest.approx(PERIOD)
    assert int(values['step_time_ns']) == ns(0.5)                # the step it reports
    assert rig.diagnostics[-1].header.stamp.sec == 0             # sim time


def test_each_step_publishes_the_heading_it_steers_to_for_the_path_follower(rig_factory):
    rig = rig_factory()
    offsets = []
    rig.node.create_subscription(Float64, 'heading_offset', lambda m: offsets.append(m.data), 10)
    rig.spin_until(lambda: rig.node.count_publishers('heading_offset') > 0, 'the publisher')
    rig.front_roll, rig.body_roll = -0.15, -0.05      # the front Axel rolled on an obstacle
    rig.advance(5, cmd=(0.1, 0.0))
    rig.spin_until(lambda: len(offsets) == rig.controller.heading_offsets_published)
    assert rig.controller.heading_offsets_published == rig.controller.steps == 5
    # Eq. 9's offset of the step just made: about (b + r) Phi_f / L, nonzero under Alg. 1.
    assert offsets[-1] == rig.controller.last_result.heading_offset != 0.0
    rig.controller.set_parameters([Parameter('roll_compensation', value=False)])
    rig.advance(1, cmd=(0.1, 0.0))
    rig.spin_until(lambda: len(offsets) == rig.controller.heading_offsets_published)
    assert offsets[-1] == 0.0                          # the 2D law steers the body's yaw


def test_a_run_time_alg2_change_reaches_the_controller_and_the_odometry(rig_factory):
    # One setting, two consumers: the controller's Alg. 2 fit and the odometry's slope fit.
    rig = rig_factory()
    rig.wheel_velocities = (1.0,) * 4
    rig.run(20, cmd=(0.25, 0.0))
    before = rig.controller.runtime.odometry.state
    result = rig.controller.set_parameters([Parameter('slope_window', value=0.3)])[0]
    assert result.successful
    assert rig.controller.controller.config.slope_window == 0.3
    odometry = rig.controller.runtime.odometry
    assert odometry.config.slope_window == 0.3
    assert odometry.state.position == before.position                 # the pose is kept
    assert odometry.state.gyro_bias == before.gyro_bias
    assert rig.run(5, cmd=(0.25, 0.0))[-1][0] > 0.0


def test_the_odometry_gyro_bias_tracking_time_comes_from_its_parameter(rig_factory):
    default = rig_factory()
    assert default.controller.runtime.odometry.config.gyro_bias_tracking_time == 300.0
    off = rig_factory(odom_gyro_bias_tracking_time=0.0)          # 0 disables step 2b
    assert off.controller.runtime.odometry.config.gyro_bias_tracking_time == math.inf
    result = off.controller.set_parameters(
        [Parameter('odom_gyro_bias_tracking_time', value=100.0)])[0]
    assert not result.successful and 'read-only' in result.reason
    line = off.wait_for_log('parameter change refused', Log.WARN)
    assert line == ('parameter change refused: odom_gyro_bias_tracking_time is fixed after '
                    'start-up (0.0): restart the node with the new value (-p or its '
                    '--params-file)')


def test_diagnostics_rate_follows_the_node_clock(rig_factory):
    rig = rig_factory(diagnostics_rate=5.0)
    rig.advance(50, cmd=(0.1, 0.0))                  # 1 s of sim time: 5 diagnostics
    rig.spin_until(lambda: len(rig.diagnostics) >= 5)
    assert len(rig.diagnostics) == 5


def test_turn_on_the_spot_warns_about_the_passive_steering_limit(rig_factory):
    rig = rig_factory(**FAST_LIMITS)
    rig.advance(2, cmd=(0.0, 0.5))
    level, message = rig.controller.status
    assert level == DiagnosticStatus.WARN
    assert 'turn radius below the passive-steering limit' in message
    assert rig.controller.last_result.steer_saturated
    assert values_of(rig.controller.diagnostic_status())['steer_saturated'] == 'true'


def test_wheel_saturation_is_reported(rig_factory):
    rig = rig_factory(max_wheel_speed=1.0, **FAST_LIMITS)
    command = rig.advance(2, cmd=(0.5, 0.0))
    assert np.max(np.abs(command)) == pytest.approx(1.0)
    level, message = rig.controller.status
    assert level == DiagnosticStatus.WARN and 'max_wheel_speed' in message


def test_latest_input_stamps_tell_a_runner_what_the_controller_has_seen(rig_factory):
    rig = rig_factory()
    assert rig.controller.latest_input_stamps() == {'joint_states': None, 'imu': None,
                                                    'cmd_vel': None}
    rig.advance(3)
    stamps = rig.controller.latest_input_stamps()
    assert stamps['joint_states'] == stamps['imu'] == ns(rig.t)


# --- other triggers -----------------------------------------------------------------------
def test_manual_trigger_steps_only_when_called(rig_factory):
    rig = rig_factory(control_trigger='manual', **FAST_LIMITS)
    rig.publish(cmd=(0.25, 0.0))
    rig.clock_pub.publish(Clock(clock=stamp(0.02)))
    for _ in range(20):
        rig.executor.spin_once(timeout_sec=0.005)
    assert rig.controller.commands_published == 0
    rig.controller.step(ns(0.02))
    rig.spin_until(lambda: len(rig.commands) == 1)
    np.testing.assert_allclose(rig.commands[0], np.ones(4))


def test_joint_states_trigger_steps_on_each_arrival(rig_factory):
    rig = rig_factory(control_trigger='joint_states', **FAST_LIMITS)
    rig.publish(joints=False, cmd=(0.25, 0.0))
    for k in range(1, 4):
        rig.publish(imu=False)
        rig.spin_until(lambda k=k: len(rig.commands) == k)
    assert rig.controller.commands_published == 3
    np.testing.assert_allclose(rig.commands[-1], np.ones(4))


def test_best_effort_sensor_qos_takes_data_from_a_sensor_data_qos_imu(context):
    from rclpy.qos import qos_profile_sensor_data, ReliabilityPolicy
    rig = Rig(context, sensor_qos='best_effort')
    try:
        best_effort_imu = rig.node.create_publisher(Imu, 'imu', qos_profile_sensor_data)
        rig.spin_until(lambda: best_effort_imu.get_subscription_count() > 0)
        (info,) = rig.node.get_subscriptions_info_by_topic('imu')
        assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        before = rig.controller.input_counts()['imu']
        message = Imu()
        message.orientation.w = 1.0
        rig.spin_until(lambda: rig.controller.input_counts()['imu'] > before,
                       on_wait=lambda: best_effort_imu.publish(message))
    finally:
        rig.close()


def test_a_best_effort_imu_publisher_is_named_with_the_parameter_to_set(rig_factory):
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    rig = rig_factory(sensor_startup_grace=0.1)              # sensor_qos: reliable (default)
    driver = Node('imu_driver', context=rig.executor.context, namespace='/vn100')
    try:
        driver.create_publisher(Imu, '/imu', qos_profile_sensor_data)    # BEST_EFFORT
        rig.spin_until(lambda: rig.node.count_publishers('imu') >= 2, 'the graph')
        hint = ('/imu publisher /vn100/imu_driver offers BEST_EFFORT, this controller '
                'subscribes RELIABLE: set sensor_qos: best_effort')
        rig.advance(1, imu=False, cmd=(0.1, 0.0))            # steps run: the status will say it
        assert hint in rig.controller.check_clock_and_graph()
        rig.advance(1, imu=False, cmd=(0.1, 0.0))            # waiting for imu: it says why
        level, message = rig.controller.status
        assert level == DiagnosticStatus.WARN and 'waiting for imu' in message and hint in message
        rig.run(4, imu=False, cmd=(0.1, 0.0))                # the grace over: the ERROR says it
        level, message = rig.controller.status
        assert level == DiagnosticStatus.ERROR and f'no imu received yet: {hint}' in message
        assert 'check that the IMU driver' not in message
        rig.wait_for_log('no imu received yet', Log.ERROR)
        assert len([m for m in rig.logs if 'offers BEST_EFFORT' in m.msg]) == 2   # WARN, ERROR
    finally:
        driver.destroy_node()
    assert rig.controller.check_clock_and_graph() == []


# --- a ROS user's first hour -----------------------------------------------------------------
def test_use_sim_time_without_clock_warns_after_a_few_wall_seconds(rig_factory):
    rig = rig_factory()
    node = rig.controller
    assert node.check_clock_and_graph(wall_s=100.0) == []             # starts watching
    assert node.check_clock_and_graph(wall_s=102.0) == []
    count = len(rig.diagnostics)
    (warning,) = node.check_clock_and_graph(wall_s=100.0 + CLOCK_WARN_AFTER)
    assert 'no /clock for 3 s: is the simulator running?' in warning
    rig.spin_until(lambda: len(rig.diagnostics) > count, '/diagnostics of a stopped clock')
    status = rig.diagnostics[-1].status[0]
    assert status.level == DiagnosticStatus.WARN and 'no /clock' in status.message
    rig.wait_for_log('no /clock', Log.WARN)
    rig.advance(1)                                                   # the clock moves again
    assert node.check_clock_and_graph(wall_s=104.0) == []


def test_a_use_sim_time_switch_at_run_time_puts_a_zero_command_on_the_wire_first(rig_factory):
    # Switched at run time, the clock the control timer runs on changes (here sim -> wall);
    # on a clock without /clock it would never fire, leaving the last driving command on the
    # wire. One zero command goes out before the switch, the status (and the log) says why.
    rig = rig_factory()
    driving = rig.advance(30, cmd=(0.4, 0.0))
    assert driving[0] > 0.5
    published = rig.controller.commands_published
    (result,) = rig.controller.set_parameters([Parameter('use_sim_time', value=False)])
    assert result.successful
    assert rig.controller.commands_published == published + 1     # no step ran meanwhile
    rig.spin_until(lambda: len(rig.commands) > published, 'the zero command')
    assert list(rig.commands[published]) == [0.0] * 4       # the first one after the switch
    rig.wait_for_log('use_sim_time switched to False at run time: zero command published',
                     Log.WARN)
    before = len([m for m in rig.logs if 'use_sim_time switched' in m.msg])
    (result,) = rig.controller.set_parameters([Parameter('use_sim_time', value=False)])
    assert result.successful          # unchanged: nothing published for it, nothing said
    assert len([m for m in rig.logs if 'use_sim_time switched' in m.msg]) == before
    published = rig.controller.commands_published
    (result,) = rig.controller.set_parameters([Parameter('use_sim_time', value=True)])
    assert result.successful and rig.controller.commands_published == published + 1


def test_a_second_clock_publisher_is_named_in_a_warning(rig_factory):
    # Two /clock publishers (a second simulator, a bag player) make the node clock jump back
    # and forth; the graph check names them.
    import rclpy
    from rclpy.node import Node
    rig = rig_factory()
    assert rig.controller.check_clock_and_graph(wall_s=100.0) == []
    elsewhere = rclpy.Context()                    # another process, as far as DDS can tell
    rclpy.init(context=elsewhere)
    player = Node('bag_player', context=elsewhere)
    try:
        player.create_publisher(Clock, '/clock', 10)
        rig.spin_until(lambda: '/bag_player' in ''.join(
            rig.controller.check_clock_and_graph(wall_s=100.0)), 'the graph')
        (warning,) = rig.controller.check_clock_and_graph(wall_s=100.0)
        assert warning == ('2 /clock publishers (/bag_player, /rig): the node clock jumps '
                           'between them — stop all but one')
        rig.advance(1, cmd=(0.2, 0.0))
        assert rig.controller.status[0] == DiagnosticStatus.WARN
        assert '/bag_player' in rig.controller.status[1]
    finally:
        player.destroy_node()
        rclpy.shutdown(context=elsewhere)
    rig.spin_until(lambda: rig.node.count_publishers('/clock') == 1, 'the graph')
    assert rig.controller.check_clock_and_graph(wall_s=100.0) == []


def test_a_cmd_vel_publisher_of_the_other_type_is_named_with_the_parameter(rig_factory):
    from geometry_msgs.msg import TwistStamped
    import rclpy
    from rclpy.node import Node
    rig = rig_factory()
    elsewhere = rclpy.Context()                    # another process, as far as DDS can tell
    rclpy.init(context=elsewhere)
    teleop = Node('stamped_teleop', context=elsewhere)
    other = teleop.create_publisher(TwistStamped, 'cmd_vel', 10)
    rig.spin_until(lambda: rig.node.count_publishers('cmd_vel') >= 2, 'the graph')
    rig.advance(1, cmd=(0.1, 0.0))                          # driving
    (warning,) = rig.controller.check_clock_and_graph()
    assert 'sends geometry_msgs/msg/TwistStamped' in warning
    assert 'set use_stamped_vel: true' in warning
    rig.run(3, cmd=(0.1, 0.0))
    assert rig.controller.status[0] == DiagnosticStatus.WARN
    rig.wait_for_log('sends geometry_msgs/msg/TwistStamped', Log.WARN)
    rig.advance(1, cmd=(0.1, 0.0))
    # Logged once: by the status of the step that shows it, not by the graph check as well.
    assert len([m for m in rig.logs if 'sends geometry_msgs' in m.msg]) == 1
    teleop.destroy_publisher(other)
    teleop.destroy_node()
    rclpy.shutdown(context=elsewhere)
    rig.spin_until(lambda: rig.node.count_publishers('cmd_vel') == 1, 'the graph')
    assert rig.controller.check_clock_and_graph() == []


def _parameter_client(rig):
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(rig.node, 'duaxel_controller')
    rig.spin_until(client.services_are_ready, 'the parameter services')
    return client


def _wait(rig, future):
    rig.spin_until(future.done, 'the parameter service')
    return future.result()


def test_ros2_param_set_of_an_integer_for_a_double_is_accepted(rig_factory):
    rig = rig_factory(parameter_services=True)
    client = _parameter_client(rig)
    (result,) = _wait(rig, client.set_parameters([Parameter('kp', value=1)])).results
    assert result.successful, result.reason
    value = rig.controller.get_parameter('kp').value
    assert value == 1.0 and isinstance(value, float) and rig.controller.values['kp'] == 1.0
    (result,) = _wait(rig, client.set_parameters(
        [Parameter('newton_max_iterations', value=2.5)])).results
    assert not result.successful                       # a double for an integer is not


def test_ros2_param_load_of_a_dump_sets_what_may_change_and_logs_only_changes(rig_factory,
                                                                               tmp_path):
    # A dump holds every parameter: rclpy refuses each read-only one (its own value too), as
    # for rclpy's own start_type_description_service; every other one is set.
    import yaml
    rig = rig_factory(parameter_services=True)
    client = _parameter_client(rig)
    names = list(rig.controller._parameters)
    dump = {name: rig.controller.get_parameter(name).value for name in names}
    read_only = {name for name in names if rig.controller.describe_parameter(name).read_only}
    assert read_only == {'start_type_description_service'} | {
        spec.name for spec in CONTROLLER.specs if spec.read_only}
    path = tmp_path / 'dump.yaml'

    def load(values):
        path.write_text(yaml.safe_dump({'/duaxel_controller': {'ros__parameters': values}},
                                       sort_keys=False))
        results = _wait(rig, client.load_parameter_file(str(path))).results
        return dict(zip(values, results))          # load_parameter_file keeps the file order

    results = load(dump)
    assert {n for n, r in results.items() if not r.successful} == read_only
    assert all('Trying to set a read-only parameter' in results[n].reason for n in read_only)
    results = load({**dump, 'kp': 0.2})
    assert results['kp'].successful and rig.controller.values['kp'] == 0.2
    line = rig.wait_for_log('parameters changed', Log.INFO)
    assert line == "parameters changed: {'kp': 0.2}"
    assert len([m for m in rig.logs if 'parameters changed' in m.msg]) == 1
    assert not [m for m in rig.logs if 'change refused' in m.msg]   # no read-only value changed


def test_diagnostic_texts_fit_ros2_topic_echo(rig_factory):
    rig = rig_factory(sensor_startup_grace=0.0)
    rig.publish(joints=False, imu=False, cmd=(0.5, 0.0))
    rig.tick()                                        # two long faults at once
    status = rig.wire_status()
    assert len(status.message) <= 128 and status.message.endswith('(+1 more)')
    assert all(len(kv.value) <= 128 for kv in status.values)
    assert 'no imu received yet' in ''.join(kv.value for kv in status.values
                                            if kv.key.startswith('reason_2'))


# --- odometry ---------------------------------------------------------------------------------
def test_odom_follows_the_wheels_and_carries_the_propagated_covariance(rig_factory):
    from nav_msgs.msg import Odometry
    rig = rig_factory(pose_covariance_diagonal=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    received = []
    rig.node.create_subscription(Odometry, 'odom', received.append, 100)
    rig.spin_until(lambda: rig.node.count_publishers('odom') > 0, 'the odom publisher')
    # Wheels at 2 rad/s on flat ground, straight: r * omega = 0.5 m/s for 50 steps of 20 ms.
    rig.wheel_velocities = [2.0] * 4
    rig.run(50, cmd=(0.5, 0.0))
    rig.spin_until(lambda: len(received) >= 50, 'the odom messages')
    last = received[-1]
    assert (last.header.frame_id, last.child_frame_id) == ('odom', 'base_link')
    # The first update has no previous step: 49 integrated steps of 0.02 s at 0.5 m/s.
    assert last.pose.pose.position.x == pytest.approx(49 * 0.02 * 0.5, rel=0.03)
    assert abs(last.pose.pose.position.y) < 1e-6
    assert last.twist.twist.linear.x == pytest.approx(0.5, rel=1e-3)
    # The estimate's own covariances, plus the parameters' diagonals (errors it does not see).
    state = rig.controller.runtime.odometry_state
    np.testing.assert_allclose(np.reshape(last.pose.covariance, (6, 6)),
                               state.pose_covariance + np.diag([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
                               rtol=1e-12)
    np.testing.assert_allclose(np.reshape(last.twist.covariance, (6, 6)),
                               state.twist_covariance, rtol=1e-12)
    assert state.pose_covariance[0, 0] > 0.0 and state.pose_covariance[5, 5] > 0.0
    values = {kv.key: kv.value for kv in rig.wire_status().values}
    assert float(values['odom_residual']) < 1e-6      # consistent wheels: no slip


def test_the_terrain_model_goes_out_as_a_point_cloud_and_markers_in_odom(rig_factory):
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray
    rig = rig_factory(terrain_publish_rate=10.0)
    clouds, surfaces = [], []
    rig.node.create_subscription(PointCloud2, 'terrain/contact_points', clouds.append, 10)
    rig.node.create_subscription(MarkerArray, 'terrain/surface', surfaces.append, 10)
    rig.spin_until(lambda: rig.node.count_publishers('terrain/surface') > 0, 'the publishers')
    rig.wheel_velocities = [2.0] * 4          # 0.5 m/s straight: 0.5 m in 50 steps
    rig.run(50, cmd=(0.5, 0.0))
    rig.spin_until(lambda: clouds and surfaces, 'the terrain messages')
    cloud = clouds[-1]
    assert cloud.header.frame_id == 'odom' and cloud.point_step == 16
    assert [f.name for f in cloud.fields] == ['x', 'y', 'z', 'track']
    points = np.frombuffer(bytes(cloud.data), dtype='<f4').reshape(-1, 4)
    assert len(points) == cloud.width > 100
    assert set(np.round(points[:, 1], 3)) == {0.5, -0.5}    # the two tracks, level ground
    assert np.allclose(points[:, 2], points[0, 2], atol=1e-6)
    ribbon, slopes = surfaces[-1].markers
    assert (ribbon.ns, slopes.ns) == ('ground', 'slopes')
    assert ribbon.header.frame_id == 'odom' and len(ribbon.points) % 3 == 0
    assert len(slopes.points) == 8
    # 10 Hz over 1 s of simulated time, not every step: the step at each multiple of 0.1 s,
    # stamped with that step's time (the state it shows, as odom), as are the markers.
    stamps = [stamp_to_ns(c.header.stamp) for c in clouds]
    assert 9 <= len(clouds) <= 11
    assert all(b - a == 100_000_000 for a, b in zip(stamps, stamps[1:])), stamps
    assert stamps[-1] <= round(rig.t * 1e9) and stamps[-1] % 20_000_000 == 0
    assert [stamp_to_ns(s.markers[0].header.stamp) for s in surfaces] == stamps


def test_odom_heading_ignores_the_imu_yaw(rig_factory):
    from nav_msgs.msg import Odometry
    rig = rig_factory()
    received = []
    rig.node.create_subscription(Odometry, 'odom', received.append, 100)
    rig.spin_until(lambda: rig.node.count_publishers('odom') > 0, 'the odom publisher')
    rig.wheel_velocities = [0.0] * 4
    yawed = (0.0, 0.0, math.sin(0.5), math.cos(0.5))    # the IMU says yaw 1 rad
    for _ in range(10):
        rig.publish(imu_msg=rig.imu(rig.t + PERIOD, q=yawed), cmd=(0.0, 0.0))
        rig.tick()
    rig.spin_until(lambda: len(received) >= 10, 'the odom messages')
    assert received[-1].pose.pose.orientation.z == pytest.approx(0.0, abs=1e-9)


def test_enable_odom_tf_is_refused_where_tf2_msgs_is_missing():
    try:
        import tf2_msgs  # noqa: F401
    except ImportError:
        reasons = CONTROLLER.check({**CONTROLLER.defaults(), 'enable_odom_tf': True})
        assert len(reasons) == 1 and 'tf2_msgs is not installed' in reasons[0]
    else:
        assert CONTROLLER.check({**CONTROLLER.defaults(), 'enable_odom_tf': True}) == []


# --- body tilt from the gyro and the accelerometer ------------------------------------------
def _imu_with_accelerometer(rig, t, roll, pitch, orientation_error=0.0, gyro=(0.0, 0.0, 0.0)):
    """An Imu at rest at ``roll``/``pitch``, its orientation off by ``orientation_error`` rad.

    The accelerometer reads gravity's reaction; the orientation error is an AHRS's roll bias.
    """
    from controller_rig import quaternion
    from duaxel_control.tilt_estimator import GRAVITY
    msg = rig.imu(t, q=quaternion(roll + orientation_error, pitch))
    a = msg.linear_acceleration
    a.x = -GRAVITY * math.sin(pitch)
    a.y = GRAVITY * math.sin(roll) * math.cos(pitch)
    a.z = GRAVITY * math.cos(roll) * math.cos(pitch)
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = gyro
    return msg


def _drive_with_imu(rig, steps, roll, pitch, orientation_error):
    for _ in range(steps):
        rig.publish(imu_msg=_imu_with_accelerometer(rig, rig.t + PERIOD, roll, pitch,
                                                    orientation_error))
        rig.tick()
    return rig.controller.supervisor.imu.value


@pytest.mark.parametrize('roll, pitch', [(0.0, 0.0), (0.12, -0.05)])
def test_fused_tilt_follows_the_accelerometer_not_a_biased_orientation(rig_factory, roll,
                                                                       pitch):
    rig = rig_factory()
    tilt = _drive_with_imu(rig, 10, roll, pitch, orientation_error=0.01)
    assert rig.controller.tilt_source == 'fused'
    assert tilt.roll == pytest.approx(roll, abs=1e-9)
    assert tilt.pitch == pytest.approx(pitch, abs=1e-9)


def test_tilt_source_orientation_takes_the_imu_orientation_as_it_is(rig_factory):
    rig = rig_factory(tilt_source='orientation')
    tilt = _drive_with_imu(rig, 5, 0.0, 0.0, orientation_error=0.01)
    assert rig.controller.tilt_source == 'imu'
    assert tilt.roll == pytest.approx(0.01, abs=1e-9)


def test_fused_tilt_without_an_accelerometer_reading_uses_the_orientation(rig_factory):
    rig = rig_factory()
    msg = _imu_with_accelerometer(rig, PERIOD, 0.0, 0.0, orientation_error=0.01)
    msg.linear_acceleration_covariance[0] = -1.0      # the driver says: no accelerometer
    rig.publish(imu_msg=msg)
    rig.tick()
    assert rig.controller.tilt_source == 'imu'
    assert rig.controller.supervisor.imu.value.roll == pytest.approx(0.01, abs=1e-9)


def test_switching_tilt_source_at_run_time_takes_effect_on_the_next_imu(rig_factory):
    rig = rig_factory()
    assert _drive_with_imu(rig, 3, 0.0, 0.0, 0.01).roll == pytest.approx(0.0, abs=1e-9)
    assert rig.controller.set_parameters([Parameter('tilt_source',
                                                    value='orientation')])[0].successful
    assert _drive_with_imu(rig, 1, 0.0, 0.0, 0.01).roll == pytest.approx(0.01, abs=1e-9)
    assert not rig.controller.set_parameters([Parameter('tilt_source',
                                                        value='magnetometer')])[0].successful
