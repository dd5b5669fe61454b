"""Bad-input matrix: the running controller and plant nodes fed bad input over real topics.

Every case checks what the issue asks of it: no crash, nothing non-finite on the wire, the wheels
at zero (or the last safe command within its timeout), a log line on ``/rosout`` and a WARN or
ERROR status on ``/diagnostics``, and recovery once good input returns. ``docs/reliability.md``
maps each case to its test; cases already covered by ``test_controller_node.py`` /
``test_sim_node.py`` are extended here only by what those do not check (log line, the status on
the wire, recovery).

The controller runs with ``use_sim_time`` on its control timer; the rig publishes the inputs of
time t, waits until the controller has them, then publishes ``/clock = t`` and waits for the one
command of that step. The plant runs in lockstep. No wall-clock sleeps: wall time only bounds
the waits.
"""

import copy
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ElementTree

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from controller_rig import (ControllerRig, JOINTS, PERIOD, quaternion, rig_factory_fixture,
                            spin_until)
from controller_rig import stamp as rig_stamp
from duaxel_control.control_law import feedforward_angular, nominal_steer, wheel_commands
from duaxel_control.controller_node import DuAxelControllerNode
from duaxel_control.geometry import Geometry
from duaxel_control.parameters import CONTROLLER, ParameterError
from duaxel_control.resources import scenario_path
from duaxel_control.ros_conversions import stamp_to_ns
from duaxel_control.sim.scenario import ScenarioError
from duaxel_control.sim.sim_node import COMMAND_TOPIC, DuAxelSimNode

ROOT = Path(__file__).resolve().parents[1]
GEOMETRY = Geometry(1.2, 1.0, 0.25, 0.15)
# The limiters at the top of their ranges: one step reaches any command of these tests.
FAST_LIMITS = {f'{axis}.{kind}': CONTROLLER.by_name[f'{axis}.{kind}'].range[1]
               for axis in ('linear.x', 'angular.z')
               for kind in ('max_acceleration', 'max_deceleration')}
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


Rig = ControllerRig
rig_factory = rig_factory_fixture(Rig)


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


def reasons_of(status):
    """The full reasons of a status, from its ``reason_*`` values (each <= 128 characters)."""
    parts = [kv for kv in status.values if kv.key.startswith('reason_')]
    assert all(len(kv.value) <= 128 for kv in parts)
    return ''.join(kv.value for kv in parts)


def assert_finite(commands):
    assert np.all(np.isfinite(np.asarray(commands))), commands


def reference_2d(linear, angular, steer_measured, kp=1.0, max_steer=0.785):
    nominal, _ = nominal_steer(linear, angular, GEOMETRY.wheelbase, max_steer)
    turn = feedforward_angular(linear, angular, nominal, steer_measured, GEOMETRY.wheelbase,
                               max_steer)
    return wheel_commands(linear, turn, nominal, steer_measured, GEOMETRY, kp)


# ============================================================================================
# cmd_vel
# ============================================================================================
@pytest.mark.parametrize('bad', [(math.nan, 0.0), (0.0, math.nan), (math.inf, 0.0),
                                 (0.2, -math.inf), (math.nan, math.inf)],
                         ids=['nan_linear', 'nan_angular', 'inf_linear', 'minus_inf_angular',
                              'nan_and_inf'])
def test_non_finite_cmd_vel_keeps_the_last_safe_command_then_brakes_and_recovers(rig_factory,
                                                                                 bad):
    rig = rig_factory(roll_compensation=False, **FAST_LIMITS)
    good = rig.run(3, cmd=(0.2, 0.1))[-1]
    # 30 steps (0.6 s) of refused commands: the last good one holds for cmd_vel_timeout, then
    # the rover brakes (instantly with these limits).
    commands = rig.run(30, cmd=bad)
    assert_finite(commands)
    ages = np.arange(1, 31) * PERIOD + PERIOD       # age of the last good cmd_vel at each step
    held = ages <= 0.5 + 1e-9
    np.testing.assert_array_equal(commands[held], np.tile(good, (held.sum(), 1)))
    np.testing.assert_array_equal(commands[~held], np.zeros(((~held).sum(), 4)))
    status = rig.wire_status()
    assert status.level == WARN and 'cmd_vel refused' in status.message
    assert 'non-finite' in status.message
    assert 'non-finite' in rig.wait_for_log('cmd_vel refused', Log.WARN)
    # Good input again: driving, status OK.
    np.testing.assert_array_equal(rig.run(1, cmd=(0.2, 0.1))[-1], good)
    assert rig.wire_status().level == OK


@pytest.mark.parametrize('absurd, limited', [
    ((1e9, 0.0), (1.0, 0.0)),
    ((-1e9, 1e9), (-1.0, 1.0)),
    ((1e308, -1e308), (1.0, -1.0)),
    ((-1.7e308, 0.0), (-1.0, 0.0)),
], ids=['1e9', 'reverse_1e9', '1e308', 'minus_max_float'])
def test_absurd_cmd_vel_is_clamped_to_the_limits_with_a_warning_and_recovers(rig_factory,
                                                                             absurd, limited):
    rig = rig_factory()                              # default limits: 1 m/s, 1 rad/s
    speeds = []
    for _ in range(150):                             # 3 s: long enough to reach the limits
        assert_finite(rig.run(1, cmd=absurd))
        speeds.append(rig.controller.last_twist)
    speeds = np.array(speeds)
    np.testing.assert_allclose(speeds[-1], limited, atol=1e-12)
    assert np.all(np.abs(speeds) <= 1.0 + 1e-12)
    # and it got there through the acceleration limit (0.5 m/s^2: 0.01 m/s per step)
    assert np.all(np.abs(np.diff(speeds[:, 0])) <= 0.5 * PERIOD + 1e-12)
    assert np.all(np.abs(rig.commands[-1]) <= 10.0 + 1e-9)        # max_wheel_speed
    status = rig.wire_status()
    assert status.level == WARN and 'max_velocity' in status.message
    assert 'clamped' in rig.wait_for_log('max_velocity', Log.WARN)
    rig.run(200, cmd=(0.1, 0.0))
    assert rig.controller.last_twist == pytest.approx((0.1, 0.0))
    assert rig.wire_status().level == OK
    assert 'recovered' in rig.wait_for_log('recovered', Log.INFO)


def test_reverse_motion_brakes_through_zero_and_drives_backwards(rig_factory):
    rig = rig_factory(roll_compensation=False)
    rig.steer = [-0.02, 0.03]
    rig.run(60, cmd=(0.3, 0.2))
    linear = []
    for _ in range(120):
        assert_finite(rig.run(1, cmd=(-0.3, 0.2)))
        linear.append(rig.controller.last_twist[0])
    steps = np.diff([0.3] + linear)
    # braking at max_deceleration (1 m/s^2), then reversing at max_acceleration (0.5 m/s^2)
    assert np.all(np.abs(steps) <= 1.0 * PERIOD + 1e-12)
    assert linear[-1] == pytest.approx(-0.3)
    assert rig.controller.last_twist == pytest.approx((-0.3, 0.2))
    np.testing.assert_allclose(rig.commands[-1], reference_2d(-0.3, 0.2, rig.steer),
                               rtol=1e-9)
    assert np.mean(rig.commands[-1]) < 0.0           # the wheels turn backwards
    assert rig.wire_status().level == OK             # valid input: no warning


@pytest.mark.parametrize('omega', [0.5, -0.5])
def test_turn_on_the_spot_is_saturated_explained_and_recovers(rig_factory, omega):
    rig = rig_factory(**FAST_LIMITS)
    commands = rig.run(3, cmd=(0.0, omega))
    assert_finite(commands)
    status = rig.wire_status()
    values = values_of(status)
    assert status.level == WARN and 'passive-steering limit' in status.message
    assert values['steer_saturated'] == 'true'
    # front +, rear - for a CCW turn, held at max_steer_angle
    assert float(values['steer_nominal_front']) == pytest.approx(math.copysign(0.785, omega))
    assert float(values['steer_nominal_rear']) == pytest.approx(-math.copysign(0.785, omega))
    assert 'command a larger turn radius' in rig.wait_for_log('passive-steering', Log.WARN)
    rig.run(2, cmd=(0.3, 0.0))
    assert rig.wire_status().level == OK


def test_stamp_far_in_the_past_is_refused_and_stops_the_rover(rig_factory):
    rig = rig_factory(t0=1000.0, use_stamped_vel=True, **FAST_LIMITS)
    rig.run(5, cmd=rig.twist(0.2, 0.0, t=rig.t))
    assert rig.controller.last_twist == (0.2, 0.0)
    commands = rig.run(30, cmd=rig.twist(0.4, 0.0, t=1.0))       # 999 s old
    assert np.all(commands[-1] == 0.0)               # the good one timed out; the old refused
    assert rig.controller.last_twist == (0.0, 0.0)
    status = rig.wire_status()
    assert status.level == WARN and 'older than cmd_vel_timeout' in status.message
    assert 'check the clocks' in rig.wait_for_log('older than cmd_vel_timeout', Log.WARN)
    rig.run(1, cmd=rig.twist(0.2, 0.0, t=rig.t))
    assert rig.controller.last_twist == (0.2, 0.0) and rig.wire_status().level == OK


def test_stamp_far_in_the_future_counts_from_receipt_with_a_warning(rig_factory):
    rig = rig_factory(t0=1000.0, use_stamped_vel=True, **FAST_LIMITS)
    rig.run(2, cmd=rig.twist(0.2, 0.0, t=rig.t + 1e6))           # 11.6 days ahead
    assert rig.controller.last_twist == (0.2, 0.0)
    status = rig.wire_status()
    assert status.level == WARN and 'in the future' in status.message
    assert 'check the clocks' in rig.wait_for_log('in the future', Log.WARN)
    # A future stamp must not keep a command alive: its age counts from receipt.
    commands = rig.run(30)
    assert np.all(commands[-1] == 0.0) and rig.controller.last_twist == (0.0, 0.0)
    rig.run(1, cmd=rig.twist(0.2, 0.0, t=rig.t))
    assert rig.controller.last_twist == (0.2, 0.0) and rig.wire_status().level == OK


# ============================================================================================
# joint_states
# ============================================================================================
def _joints(positions=None, names=None, velocities=None):
    positions = [0.0] * 7 if positions is None else positions
    return JointState(name=list(JOINTS) if names is None else names, position=positions,
                      velocity=[0.0] * 7 if velocities is None else velocities)


JOINT_FAULTS = {
    'missing_front_roll': (_joints([0.0] * 6, names=JOINTS[:2] + JOINTS[3:],
                                   velocities=[0.0] * 6),
                           "joint 'front_roll_joint' missing"),
    'no_joints_at_all': (_joints([], names=[], velocities=[]), 'missing from joint_states'),
    'fewer_positions_than_names': (_joints([0.0] * 3), '7 names but 3 positions'),
    'more_positions_than_names': (_joints([0.0] * 9), '7 names but 9 positions'),
    'fewer_velocities_than_names': (_joints(velocities=[0.0] * 3), '7 names but 3 velocities'),
    'nan_rear_steer': (_joints([math.nan] + [0.0] * 6), "'rear_steer_joint' position is nan"),
    'inf_front_roll': (_joints([0.0, 0.0, -math.inf] + [0.0] * 4), 'position is -inf'),
    'steer_beyond_joint_limit': (_joints([0.0, 1.3] + [0.0] * 5),
                                 "'front_steer_joint' position 1.3 rad outside"),
    'steer_in_degrees': (_joints([-30.0] + [0.0] * 6), 'outside the plausible range'),
    'roll_beyond_joint_limit': (_joints([0.0, 0.0, 0.7] + [0.0] * 4),
                                "'front_roll_joint' position 0.7 rad outside"),
    'nan_wheel_velocity': (_joints(velocities=[0.0] * 6 + [math.nan]), 'velocity is nan'),
    # Within the joint range, but 0.9 rad from the last reading 20 ms before: 45 rad/s.
    'steer_jump_between_samples': (_joints([0.9] + [0.0] * 6),
                                   "'rear_steer_joint' moved 0.90 rad in"),
}


JOINT_ODDITIES = {
    # Other joints (with NaN even), any order: ignored.
    'extra_joints_with_nan': _joints([math.nan, 0.0] + [0.0] * 7,
                                     names=['camera_pan', 'arm_lift'] + JOINTS,
                                     velocities=[math.nan, 1.0] + [0.0] * 7),
    'shuffled_order': _joints([0.0] * 7, names=JOINTS[::-1]),
    # Velocities are optional in a JointState: Alg. 2 then uses the last command.
    'empty_velocity_array': _joints(velocities=[]),
    # A NaN steer *velocity* is not used by the law.
    'nan_steer_velocity': _joints(velocities=[math.nan] + [0.0] * 6),
    # At the joint stop (urdf: 1.0 rad steer, 0.5 rad roll) is still plausible.
    'at_the_joint_stops': _joints([-1.0, 1.0, 0.5] + [0.0] * 4),
}


@pytest.mark.parametrize('case', list(JOINT_ODDITIES))
def test_harmless_joint_state_oddities_are_accepted(rig_factory, case):
    rig = rig_factory(roll_compensation=False, **FAST_LIMITS)
    msg = JOINT_ODDITIES[case]
    command = send_sensor(rig, 'joint_states', msg, 2, cmd=(0.3, 0.1))[-1]
    steer = [msg.position[msg.name.index(n)] for n in JOINTS[:2]]
    np.testing.assert_allclose(command, reference_2d(0.3, 0.1, steer), rtol=1e-12)
    status = rig.wire_status()
    assert status.level in (OK, WARN) and 'unusable' not in status.message


def test_joint_limit_defaults_sit_just_above_the_urdf_joint_ranges():
    # Refusing a reading at the joint stop would stop the rover exactly when it steers hard.
    limits = {j.get('name'): float(j.find('limit').get('upper'))
              for j in ElementTree.parse(ROOT / 'urdf' / 'duaxel.urdf').getroot().findall('joint')
              if j.find('limit') is not None and j.get('type') == 'revolute'}
    values = CONTROLLER.defaults()
    for name in ('rear_steer_joint', 'front_steer_joint'):
        assert limits[name] < values['steer_joint_limit'] <= limits[name] + 0.2
    assert limits['front_roll_joint'] < values['roll_joint_limit'] <= \
        limits['front_roll_joint'] + 0.2


# ============================================================================================
# imu
# ============================================================================================
def _imu(q=(0.0, 0.0, 0.0, 1.0), covariance0=1e-6):
    msg = Imu()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = q
    msg.orientation_covariance[0] = covariance0
    return msg


IMU_FAULTS = {
    'zero_quaternion': (_imu((0.0, 0.0, 0.0, 0.0)), 'quaternion is zero'),
    'non_unit_quaternion': (_imu((0.0, 0.0, 0.0, 2.0)), 'not unit'),
    'slightly_non_unit': (_imu((0.0, 0.0, 0.0, 1.05)), 'not unit'),
    'nan_component': (_imu((math.nan, 0.0, 0.0, 1.0)), 'NaN/inf'),
    'inf_component': (_imu((0.0, 0.0, math.inf, 1.0)), 'NaN/inf'),
    'covariance_unknown': (_imu(covariance0=-1.0), 'no orientation estimate'),
    'upside_down_roll': (_imu(quaternion(math.pi)), 'upside down'),
    'upside_down_pitch': (_imu((0.0, 1.0, 0.0, 0.0)), 'upside down'),
    'on_its_side': (_imu(quaternion(1.7)), 'upside down'),
    # chaos run case 7: implausible attitudes and a message nobody filled in
    'default_message': (Imu(), 'no orientation'),
    'rolled_1_5_rad': (_imu(quaternion(1.5)), 'tipping'),
    'nose_down_1_55_rad': (_imu(quaternion(0.0, -1.55)), 'tipping'),
    # chaos run case 1: pitch exactly 90 deg (the Newton step's singularity)
    'pitch_90_deg': (_imu((0.0, 0.7071067811865475, 0.0, 0.7071067811865476)), 'tipping'),
}


#: Every unusable sensor message: (topic, message, words of the reason, source hint).
SENSOR_FAULTS = {
    **{f'joint_states_{case}': ('joint_states', msg, words, 'joint name parameters')
       for case, (msg, words) in JOINT_FAULTS.items()},
    **{f'imu_{case}': ('imu', msg, words, 'check the IMU driver')
       for case, (msg, words) in IMU_FAULTS.items()},
}


def stamped(msg, rig):
    """A copy of ``msg`` stamped with the time of the rig's next step."""
    msg = copy.deepcopy(msg)
    msg.header.stamp = rig_stamp(rig.t + PERIOD)
    return msg


def send_sensor(rig, topic, msg, steps=1, cmd=(0.3, 0.0)):
    """``steps`` steps with ``msg`` in place of the rig's good ``topic`` message."""
    if topic == 'joint_states':
        return np.array([rig.run(1, joints=False, joint_msg=stamped(msg, rig), cmd=cmd)[-1]
                         for _ in range(steps)])
    return np.array([rig.run(1, imu=False, imu_msg=stamped(msg, rig), cmd=cmd)[-1]
                     for _ in range(steps)])


def steps_held(rig, cmd=(0.3, 0.0), hold=0.5):
    """Good data again: the zero steps of the held stop (about ``fault_hold_time``)."""
    held = 0
    while not np.all(rig.run(1, cmd=cmd)[-1] > 0.0):
        assert 'fault_hold_time' in rig.controller.status[1]
        held += 1
        assert held <= hold / PERIOD, 'the stop held longer than fault_hold_time'
    return held


@pytest.mark.parametrize('case', list(SENSOR_FAULTS))
def test_unusable_sensor_message_stops_the_wheels_logs_holds_and_recovers(rig_factory, case):
    topic, msg, words, hint = SENSOR_FAULTS[case]
    rig = rig_factory(**FAST_LIMITS)
    assert np.all(rig.run(3, cmd=(0.3, 0.0))[-1] > 0.0)
    np.testing.assert_array_equal(send_sensor(rig, topic, msg, 3), np.zeros((3, 4)))
    status = rig.wire_status()
    reasons = reasons_of(status)
    assert status.level == ERROR and f'{topic} unusable' in status.message
    assert words in reasons and 'wheels stopped' in status.message and hint in reasons
    assert len(status.message) <= 128
    assert values_of(status)['wheel_commands'] == '[0.0, 0.0, 0.0, 0.0]'
    assert words in rig.wait_for_log(f'{topic} unusable', Log.ERROR)
    # Good data again: the stop holds fault_hold_time (0.5 s), then status OK, logged.
    assert steps_held(rig) >= 0.5 / PERIOD - 2
    assert rig.wire_status().level == OK
    rig.wait_for_log('recovered', Log.INFO)


@pytest.mark.parametrize('q', [(0.0, 0.0, 0.0, 1.005), (0.0, 0.0, 0.0, -1.0),
                               (0.0, 0.0, 0.7071068, 0.7071068)],
                         ids=['near_unit', 'negated', 'yawed_90'])
def test_harmless_imu_oddities_are_accepted(rig_factory, q):
    rig = rig_factory(roll_compensation=False, **FAST_LIMITS)
    command = send_sensor(rig, 'imu', _imu(q), 2)[-1]
    np.testing.assert_allclose(command, reference_2d(0.3, 0.0, [0.0, 0.0]), rtol=1e-12)
    assert rig.wire_status().level == OK


# ============================================================================================
# parameters: every one, invalid, at start-up and at run time
# ============================================================================================
_SPECIFIC = {
    'max_steer_angle': [1.6, 0.0], 'max_terrain_slope': [1.6], 'steer_joint_limit': [4.0, 0.5],
    'roll_joint_limit': [3.2, 0.0], 'diagnostics_rate': [0.5], 'sensor_timeout': [0.01, 0.0],
    'control_rate': [0.0], 'newton_max_iterations': [0, -3], 'control_trigger': ['clock'],
    'rear_steer_joint': ['', ' padded ', 'front_roll_joint'],
    'front_steer_joint': ['', 'rear_left_wheel_joint'], 'front_roll_joint': [''],
    'wheel_joints': [['a', 'b', 'c'], ['a', 'a', 'b', 'c'], ['a', 'b', 'c', ''],
                     ['rear_steer_joint', 'b', 'c', 'd']],
}


def _invalid_values(spec):
    """Invalid values of one parameter: wrong type, non-finite, out of range, rule-breaking."""
    default = spec.default
    if isinstance(default, bool):
        return ['yes', 1]
    if isinstance(default, int):
        return _SPECIFIC.get(spec.name, []) + [2.5, 'ten']
    if isinstance(default, float):
        return _SPECIFIC.get(spec.name, []) + [math.nan, math.inf, -1.0, 'fast']
    if isinstance(default, str):
        return _SPECIFIC.get(spec.name, []) + [3.0]
    return _SPECIFIC.get(spec.name, []) + [[]]


INVALID = [(spec.name, value) for spec in CONTROLLER.specs
           for value in _invalid_values(spec)]
INVALID_IDS = [f'{name}={value!r}' for name, value in INVALID]


def test_every_parameter_has_invalid_cases():
    assert {name for name, _ in INVALID} == set(CONTROLLER.by_name)


@pytest.mark.parametrize('name, value', INVALID, ids=INVALID_IDS)
def test_every_invalid_parameter_at_start_up_is_refused_with_a_reason(context, name, value):
    with pytest.raises(ParameterError) as error:
        DuAxelControllerNode(context=context, parameter_overrides=[
            Parameter(name, value=value)])
    reason = str(error.value)
    assert 'invalid parameters of duaxel_controller' in reason
    shown = value if isinstance(value, str) and value.strip() else name
    assert name in reason or repr(shown) in reason, reason


@pytest.mark.parametrize('name, value', INVALID, ids=INVALID_IDS)
def test_every_invalid_parameter_at_run_time_is_refused_and_the_old_value_kept(rig_factory,
                                                                                name, value):
    rig = rig_factory(**FAST_LIMITS)
    before = rig.run(2, cmd=(0.3, 0.1))[-1]
    old = rig.controller.get_parameter(name).value
    old_values = rig.controller.values
    result = rig.controller.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and result.reason
    assert name in result.reason or 'type' in result.reason, result.reason
    assert rig.controller.get_parameter(name).value == old
    assert rig.controller.values == old_values
    np.testing.assert_array_equal(rig.run(1, cmd=(0.3, 0.1))[-1], before)
    if not CONTROLLER.by_name[name].read_only and 'type' not in result.reason \
            and 'range' not in result.reason:
        # refused by the node's own validator (rclpy refuses types, ranges, read-only first)
        assert name in rig.wait_for_log('parameter change refused', Log.WARN)


# ============================================================================================
# the outside chaos run's eight cases, through the real topics
# ============================================================================================
def drive_with_steer_and_roll(rig, steps=10):
    rig.steer, rig.front_roll, rig.body_roll = [-0.05, 0.05], 0.1, 0.05
    commands = rig.run(steps, cmd=(0.4, 0.05))
    assert np.all(np.abs(commands[-1]) > 0.0)


def test_case1_pitch_90_deg_imu_stops_within_one_period_and_the_node_lives(rig_factory):
    rig = rig_factory(**FAST_LIMITS)
    drive_with_steer_and_roll(rig)
    pitch_90 = _imu((0.0, 0.7071067811865475, 0.0, 0.7071067811865476))
    np.testing.assert_array_equal(send_sensor(rig, 'imu', pitch_90, 5, cmd=(0.4, 0.05)),
                                  np.zeros((5, 4)))
    assert 'tipping' in rig.wire_status().message
    assert steps_held(rig, cmd=(0.4, 0.05)) >= 0                 # alive, drives again


@pytest.mark.parametrize('error', [ZeroDivisionError('float division by zero'),
                                   IndexError('tuple index out of range'),
                                   FloatingPointError('overflow')],
                         ids=lambda e: type(e).__name__)
def test_case1_2_any_exception_in_a_step_is_a_zero_command_an_error_and_a_traceback(
        rig_factory, monkeypatch, error):
    rig = rig_factory(**FAST_LIMITS)
    drive_with_steer_and_roll(rig)
    real = rig.controller.controller.step

    def broken(*args):
        raise error
    monkeypatch.setattr(rig.controller.controller, 'step', broken)
    np.testing.assert_array_equal(rig.run(1, cmd=(0.4, 0.05))[-1], np.zeros(4))
    status = rig.wire_status()
    assert status.level == ERROR and type(error).__name__ in status.message
    assert 'Traceback' in rig.wait_for_log('control step failed:', Log.ERROR)
    monkeypatch.setattr(rig.controller.controller, 'step', real)
    assert steps_held(rig, cmd=(0.4, 0.05)) >= 0.5 / PERIOD - 2   # held, then drives again
    assert rig.wire_status().level == OK


def test_case3_frozen_samples_go_stale_within_sensor_timeout(rig_factory):
    rig = rig_factory(t0=10.0, **FAST_LIMITS)
    rig.run(3, cmd=(0.3, 0.0))
    frozen_at = rig.t + PERIOD
    joints, imu = rig.joint_state(frozen_at), rig.imu(frozen_at)
    stopped_after = None
    for k in range(40):                    # a hung driver re-publishing its last sample
        command = rig.run(1, joints=False, imu=False, joint_msg=joints, imu_msg=imu,
                          cmd=(0.3, 0.0))[-1]
        if stopped_after is None and np.all(command == 0.0):
            stopped_after = rig.t - frozen_at
    assert stopped_after is not None and stopped_after <= 0.5 + PERIOD + 1e-9
    status = rig.wire_status()
    assert status.level == ERROR and 'stamped' in status.message and 'ago' in status.message


def _rss_bytes():
    with open('/proc/self/statm') as statm:
        return int(statm.read().split()[1]) * os.sysconf('SC_PAGE_SIZE')


@pytest.fixture
def private_rig():
    """A rig on a DDS domain of its own.

    RSS then counts this controller's buffers only, not those of readers another test module
    may have left behind in this process.
    """
    import rclpy
    private = rclpy.Context()
    rclpy.init(context=private, domain_id=200 + os.getpid() % 30)
    rig = Rig(private, **FAST_LIMITS)
    yield rig
    rig.close()
    rclpy.shutdown(context=private)


def test_case4_huge_joint_states_are_dropped_unread_without_a_gap_or_memory_growth(
        private_rig, monkeypatch):
    import duaxel_control.controller_node as controller_node
    from rclpy.serialization import serialize_message
    rig = private_rig
    rig.run(3, cmd=(0.3, 0.0))
    names = [f'extra_{k:07d}' for k in range(10**6)] + list(JOINTS)
    huge = serialize_message(JointState(name=names, position=[0.0] * len(names)))
    del names
    assert len(huge) > 28e6
    read = []
    real = controller_node.deserialize_message
    monkeypatch.setattr(controller_node, 'deserialize_message',
                        lambda data, kind: read.append(len(data)) or real(data, kind))
    big_pub = rig.node.create_publisher(JointState, 'joint_states', 1)
    rig.spin_until(lambda: big_pub.get_subscription_count() > 0, 'the big publisher')
    assert big_pub.get_subscription_count() == 1                 # the controller alone

    walls = []

    def period_with_a_huge_message():
        count = rig.controller.input_counts()['joint_states']
        start = time.perf_counter()
        big_pub.publish(huge)
        rig.spin_until(lambda: rig.controller.input_counts()['joint_states'] > count,
                       'the huge message')
        walls.append(time.perf_counter() - start)
        return rig.run(1, cmd=(0.3, 0.0))[-1]

    assert np.all(period_with_a_huge_message() > 0.0)           # warm-up (DDS buffers)
    before = _rss_bytes()
    commands = np.array([period_with_a_huge_message() for _ in range(9)])
    growth = _rss_bytes() - before
    print(f'case 4: RSS growth over 9 messages of {len(huge) / 1e6:.1f} MB: '
          f'{growth / 1e6:.2f} MB; publish to dropped, wall: max {max(walls) * 1e3:.1f} ms '
          '(printed, not asserted: no timed tests)')
    assert np.all(commands > 0.0)            # a command every period, still driving
    assert max(read) < 1000                  # the huge ones were never deserialised
    assert growth < 20e6, f'RSS grew by {growth / 1e6:.1f} MB'
    status = rig.wire_status()
    assert status.level == WARN and 'max_message_size' in reasons_of(status)


def test_case5_unsafe_values_are_refused_through_the_parameter_service(rig_factory):
    from rclpy.parameter_client import AsyncParameterClient
    rig = rig_factory(parameter_services=True)
    client = AsyncParameterClient(rig.node, 'duaxel_controller')
    rig.spin_until(client.services_are_ready, 'the parameter services')
    unsafe = [('wheel_radius', 0.02), ('kp', 100.0), ('kp', 100.0001), ('kp', 10.000001),
              ('sensor_timeout', 1.8e308), ('cmd_vel_timeout', 1.8e308),
              ('wheel_separation', 1e-300)]
    future = client.set_parameters([Parameter(n, value=v) for n, v in unsafe])
    rig.spin_until(future.done, 'the set_parameters answer')
    results = future.result().results
    assert [r.successful for r in results] == [False] * len(unsafe), results
    # (the rig starts without the start-up calibration's hold)
    assert rig.controller.values == {**CONTROLLER.defaults(), 'odom_startup_calibration': False}


def test_case6_interleaved_garbage_gives_a_stop_not_stop_and_go(rig_factory):
    rig = rig_factory(**FAST_LIMITS)
    rig.run(3, cmd=(0.3, 0.0))
    bad = _joints([math.nan] + [0.0] * 6)
    commands = []
    for _ in range(100):                   # ~10 joint_states per period, every other bad
        for k in range(10):
            t = rig.t + PERIOD * (k + 1) / 10
            msg = rig.joint_state(t) if k % 2 else copy.deepcopy(bad)
            msg.header.stamp = rig_stamp(t)
            rig.joint_pub.publish(msg)
            rig.spin_until(lambda: rig.controller.latest_input_stamps()['joint_states']
                           == stamp_to_ns(msg.header.stamp), 'the interleaved joint_states')
        commands.append(rig.run(1, joints=False, cmd=(0.3, 0.0))[-1])
    zero = np.mean([np.all(c == 0.0) for c in commands])
    print(f'case 6: {zero:.0%} of the commands zero')
    assert zero >= 0.95, f'{zero:.0%} of the commands zero'
    levels = {d.status[0].level for d in rig.diagnostics}
    assert levels == {ERROR}                                   # no OK/ERROR flipping


def test_case6_2_a_hung_driver_interleaving_a_frozen_steer_is_refused(rig_factory):
    # A second driver repeats a frozen rear steer of 0.9 rad with fresh stamps between the
    # real readings (0 rad): it reached 5.35 rad/s of wheel command with status OK. Each
    # frozen reading is refused (steer_rate_limit): the stop holds throughout.
    rig = rig_factory(**FAST_LIMITS)
    rig.run(3, cmd=(0.3, 0.0))
    commands = []
    for k in range(60):
        rig.steer = [0.9 if k % 2 else 0.0, 0.0]
        commands.append(rig.run(1, cmd=(0.3, 0.0))[-1])
    zero = np.mean([np.all(c == 0.0) for c in commands])
    assert zero >= 0.95 and np.max(np.abs(commands)) <= 1.2 + 1e-9
    status = rig.wire_status()
    assert status.level == ERROR and 'beyond steer_rate_limit 10 rad/s' in reasons_of(status)
    rig.steer = [0.0, 0.0]
    assert steps_held(rig) <= 0.5 / PERIOD


def test_case5_1_a_cmd_vel_flood_from_another_process_takes_the_newest_only(rig_factory):
    # A separate process publishes cmd_vel as fast as it can (some 10^4 per second; the
    # flood of 12.7 kHz dropped the command rate to 18.9 Hz with a 2.68 s gap). cmd_vel is
    # taken, newest first, at the poll timer and each step, never queued as callbacks ahead of
    # the control timer: every step of the lockstep gives its command, and the controller
    # reads a bounded number of the messages.
    rig = rig_factory(**FAST_LIMITS)
    flood = subprocess.Popen([sys.executable, str(ROOT / 'benchmarks' / 'bench_flood.py'),
                              '--flood', '60'], stdout=subprocess.PIPE, text=True)
    try:
        assert flood.stdout.readline().strip() == 'flooding'
        before = rig.controller.input_counts()['cmd_vel']
        commands = []
        for _ in range(100):
            counts = dict(rig.controller.input_counts())
            rig.joint_pub.publish(rig.joint_state(rig.t + PERIOD))
            rig.imu_pub.publish(rig.imu(rig.t + PERIOD))
            rig.spin_until(lambda: all(rig.controller.input_counts()[name] > counts[name]
                                       for name in ('joint_states', 'imu')), 'the sensors')
            commands.append(rig.tick())
        read = rig.controller.input_counts()['cmd_vel'] - before
    finally:
        flood.send_signal(signal.SIGINT)
        sent = int(flood.communicate(timeout=30)[0].strip() or 0)
    print(f'case 5.1: {sent} cmd_vel sent, {read} read by the controller')
    # Every step gave its command (tick() waits for it); the flood's twist was driven (its
    # wall-clock pace against the lockstep's decides for how many steps: not judged).
    assert sent > 10 * read > 0
    assert np.max(commands) == pytest.approx(1.2)                  # 0.3 m/s on 0.25 m wheels


@pytest.mark.parametrize('kind', ['joint_states', 'imu'])
def test_case5_1_a_sensor_flood_from_another_process_cannot_starve_the_step(rig_factory, kind):
    # A separate process floods joint_states or imu as fast as it can (tens of kHz; while the
    # executor dispatched them such a flood dropped the command rate to 16-20 Hz with gaps of
    # 0.4-0.8 s). The node takes a bounded number of them per poll and step, so every step of
    # the lockstep gives its command. The flood is stamped on its own wall clock, not the rig's
    # simulated one: refused, so the wheels stop (never a crash or a non-finite command). Once
    # the flood ends the rover drives on its own data again.
    rig = rig_factory(**FAST_LIMITS)
    rig.run(3, cmd=(0.3, 0.0))
    flood = subprocess.Popen([sys.executable, str(ROOT / 'benchmarks' / 'bench_flood.py'),
                              '--flood', '60', '--kind', kind], stdout=subprocess.PIPE, text=True)
    try:
        assert flood.stdout.readline().strip() == 'flooding'
        before = rig.controller.input_counts()[kind]
        commands = [rig.tick() for _ in range(100)]
        read = rig.controller.input_counts()[kind] - before
    finally:
        flood.send_signal(signal.SIGINT)
        sent = int(flood.communicate(timeout=30)[0].strip() or 0)
    print(f'{kind} flood: {sent} sent, {read} read by the controller')
    # The flood reached the node, and each of the 100 steps gave its command (tick() waits
    # for it); how much of it was read depends on the two processes' pace: not judged.
    assert sent >= read > 0
    commands = np.array(commands)
    assert np.all(np.isfinite(commands)) and np.max(np.abs(commands)) <= 1.2 + 1e-9
    for _ in range(5):                   # the last flooded messages still on their way
        rig.tick()
    assert rig.run(60, cmd=(0.3, 0.0))[-1] == pytest.approx([1.2] * 4)


@pytest.mark.parametrize('measured, words', [
    ((0.0, 0.0, 0.0, 0.0), 'wheel rear_left not following'),        # held at 0
    ((20.0, 1.6, 1.6, 1.6), 'wheel rear_left not following'),       # spun to 20 rad/s
    ((1.6, 1.6, 1.6, 0.0), 'wheel front_right not following'),      # one drive stalled
])
def test_case8_wheels_that_do_not_follow_give_an_error_within_a_second(rig_factory,
                                                                        measured, words):
    rig = rig_factory(roll_compensation=False)
    rig.wheel_velocities = (0.0,) * 4
    rig.run(50, cmd=(0.4, 0.0))             # ramped to 0.4 m/s = 1.6 rad/s, wheels "follow"
    rig.wheel_velocities = tuple(rig.commands[-1])
    rig.run(5, cmd=(0.4, 0.0))
    assert rig.wire_status().level == OK
    rig.wheel_velocities = measured
    for step in range(1, 60):
        rig.run(1, cmd=(0.4, 0.0))
        if rig.controller.status[0] == ERROR:
            break
    assert step * PERIOD <= 1.0 and words in rig.controller.status[1]
    assert words in rig.wait_for_log(words, Log.WARN)              # WARN came first


# ============================================================================================
# plant
# ============================================================================================
@pytest.fixture
def sim_rig(context):
    """A fresh lockstep sim (fresh log throttling) and a probe node, matched."""
    executor = SingleThreadedExecutor(context=context)
    sim = DuAxelSimNode(context=context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('scenario', value=str(scenario_path('flat')))])
    probe = Node('reliability_plant_probe', context=context)
    publisher = probe.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10)
    logs, joints = [], []
    probe.create_subscription(Log, '/rosout', lambda m: logs.append(m)
                              if m.name == 'duaxel_sim' else None, 100)
    probe.create_subscription(JointState, 'joint_states', joints.append, 10)
    executor.add_node(sim)
    executor.add_node(probe)
    spin_until(executor, lambda: publisher.get_subscription_count() >= 1
               and sim.count_subscribers('joint_states') >= 1
               and probe.count_publishers('/rosout') >= 1, 'matching')

    def send(speeds):
        handled = sim.commands_received + sim.commands_rejected
        publisher.publish(Float64MultiArray(data=[float(s) for s in speeds]))
        spin_until(executor, lambda: sim.commands_received + sim.commands_rejected > handled,
                   'the command')

    def sensors():
        count = len(joints)
        sim.publish_sensors()
        spin_until(executor, lambda: len(joints) > count, 'joint_states')
        return joints[-1]

    yield sim, send, sensors, logs, executor
    executor.shutdown()
    probe.destroy_node()
    sim.destroy_node()


def wheel_speeds(sim):
    names, _, velocities = sim.plant.joint_state()
    return np.array([velocities[names.index(n)] for n in sim.plant.wheel_names])


@pytest.mark.parametrize('bad, words', [
    ([1.0, 2.0, 3.0], 'expected 4 wheel speeds, got 3'),
    ([1.0] * 7, 'expected 4 wheel speeds, got 7'),
    ([], 'expected 4 wheel speeds, got 0'),
    ([math.nan, 1.0, 1.0, 1.0], 'non-finite wheel speed'),
    ([1.0, 1.0, 1.0, -math.inf], 'non-finite wheel speed'),
], ids=['three', 'seven', 'empty', 'nan', 'minus_inf'])
@pytest.mark.sim
def test_plant_refuses_bad_commands_with_a_log_line_and_recovers(sim_rig, bad, words):
    sim, send, sensors, logs, executor = sim_rig
    send([2.0] * 4)
    sim.advance(48)
    send(bad)
    assert np.all(sim.plant.wheel_commands == 0.0)          # wheels stopped, not held
    spin_until(executor, lambda: any(words in m.msg for m in logs), 'the log line')
    line = next(m for m in logs if words in m.msg)
    assert line.level == Log.ERROR and 'command rejected' in line.msg
    assert '[rear_left, rear_right, front_left, front_right]' in line.msg
    sim.advance(96)
    assert wheel_speeds(sim) == pytest.approx([0.0] * 4, abs=0.05)
    msg = sensors()
    assert np.all(np.isfinite(msg.position)) and np.all(np.isfinite(msg.velocity))
    send([2.0] * 4)                                          # good commands drive again
    sim.advance(48)
    assert np.all(wheel_speeds(sim) > 1.5)


@pytest.mark.sim
def test_plant_stays_finite_under_an_absurd_finite_command(sim_rig):
    sim, send, sensors, _, _ = sim_rig
    for _ in range(5):                                       # 1 s at 1e6 rad/s, re-sent
        send([1e6, -1e6, 1e6, -1e6])
        sim.advance(48)
    msg = sensors()
    assert np.all(np.isfinite(msg.position)) and np.all(np.isfinite(msg.velocity))
    assert np.all(np.isfinite(sim.plant.base_pose().position))
    send([0.0] * 4)
    sim.advance(240)
    assert np.all(np.isfinite(sensors().velocity))


MALFORMED = {
    'unknown_type': ('obstacles:\n  - {type: wall, x: 1.0, y: 0.0}\n',
                     "obstacles[0].type: must be one of ramp, box, bump, heightfield, got 'wall'"),
    'missing_x': ('obstacles:\n  - {type: box, y: 0.0, length: 1, width: 1, height: 0.1}\n',
                  'obstacles[0].x: required'),
    'negative_height_second_entry': (
        'obstacles:\n  - {type: box, x: 1, y: 0, length: 1, width: 1, height: 0.1}\n'
        '  - {type: ramp, x: 2, side: right, up_length: 0.5, down_length: 0.5, '
        'height: -0.1}\n', 'obstacles[1].height: must be a positive number, got -0.1'),
    'string_width': ('obstacles:\n  - {type: box, x: 1, y: 0, length: 1, width: wide, '
                     'height: 0.1}\n', 'obstacles[0].width: must be a positive number'),
    'unknown_key': ('obstacles:\n  - {type: bump, x: 1, side: left, length: 0.6, width: 0.5, '
                    'height: 0.08, colour: red}\n', 'obstacles[0]: unknown key(s) colour'),
    'entry_not_a_mapping': ('obstacles:\n  - ramp\n', 'obstacles[0]: must be a mapping'),
    'obstacles_not_a_list': ('obstacles: {type: ramp}\n', 'obstacles: must be a list'),
    'not_yaml': ('obstacles: [\n', 'not valid YAML'),
}


@pytest.mark.parametrize('case', list(MALFORMED))
def test_plant_refuses_a_malformed_scenario_naming_the_field(context, tmp_path, case):
    text, words = MALFORMED[case]
    path = tmp_path / f'{case}.yaml'
    path.write_text(text)
    with pytest.raises(ScenarioError) as error:
        DuAxelSimNode(context=context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('scenario', value=str(path))])
    assert words in str(error.value) and str(path) in str(error.value)


def test_plant_refuses_an_unknown_scenario_file(context, tmp_path):
    missing = tmp_path / 'no_such_course.yaml'
    with pytest.raises(ScenarioError, match='no_such_course.yaml: scenario file not found'):
        DuAxelSimNode(context=context, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('scenario', value=str(missing))])


def test_sim_main_exits_1_naming_the_obstacle_field(tmp_path):
    path = tmp_path / 'course.yaml'
    path.write_text(MALFORMED['negative_height_second_entry'][0])
    process = subprocess.run(
        [sys.executable, '-m', 'duaxel_control.sim.sim_node', '--ros-args', '-p',
         f'scenario:={path}'], capture_output=True, text=True, timeout=60, env=dict(os.environ))
    assert process.returncode == 1
    assert 'obstacles[1].height: must be a positive number, got -0.1' in process.stderr
    assert 'Traceback' not in process.stderr
