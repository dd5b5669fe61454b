"""Property tests: the converters take any message, the validators admit only safe values.

``hypothesis`` draws the inputs under a fixed, derandomized profile (the same examples on
every run, so CI is deterministic). Counter-examples found while writing these are kept as
``@example`` regression cases.
"""

import math
from types import SimpleNamespace

from hypothesis import example, given, HealthCheck, settings, strategies as st
import numpy as np

from duaxel_control.controller import DuAxelController, RoverState
from duaxel_control.parameters import CONTROLLER
from duaxel_control.ros_conversions import (finite_twist, imu_tilt, quaternion_to_rpy,
                                            select_joints, stamp_to_ns)
from duaxel_control.supervisor import Supervisor

settings.register_profile('duaxel', derandomize=True, max_examples=300, deadline=None,
                          database=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile('duaxel')

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
JOINTS = ('rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint')
NAMES = st.one_of(st.sampled_from(JOINTS), st.text(max_size=8))


def _assert_outcome(outcome):
    """A converter's outcome: exactly one of (value, None) / (None, non-empty reason)."""
    value, reason = outcome
    assert (value is None) != (reason is None)
    assert reason is None or (isinstance(reason, str) and reason)
    return value


@given(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT)
@example(0.0, 0.7071067811865475, 0.0, 0.7071067811865476)     # pitch exactly 90 deg
@example(1e308, 1e308, 0.0, 0.0)                                 # the norm overflows
@example(5e-324, 0.0, 0.0, 0.0)                                  # subnormal, "zero"
def test_any_quaternion_gives_finite_angles_or_a_reason(x, y, z, w):
    tilt = _assert_outcome(quaternion_to_rpy(x, y, z, w))
    if tilt is not None:
        assert all(math.isfinite(a) for a in tilt)
        assert abs(tilt.roll) <= math.pi / 2 and abs(tilt.pitch) <= math.pi / 2


@given(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT,
       st.lists(ANY_FLOAT, min_size=0, max_size=9))
@example(0.0, 0.0, 0.0, 1.0, [0.0] * 9)                          # a default Imu
def test_any_imu_message_gives_a_tilt_or_a_reason(x, y, z, w, covariance):
    imu = SimpleNamespace(orientation=SimpleNamespace(x=x, y=y, z=z, w=w),
                          orientation_covariance=covariance)
    tilt = _assert_outcome(imu_tilt(imu))
    if (x, y, z, w) == (0.0, 0.0, 0.0, 1.0) and not any(covariance):
        assert tilt is None
    if tilt is not None:                        # and the supervisor judges it without error
        settings = CONTROLLER.build(CONTROLLER.defaults())
        supervisor = Supervisor(settings.supervision, settings.control, settings.limits)
        supervisor.receive_sensor('imu', 1, 1, tilt, None)
        assert (supervisor.imu.value is None) == (supervisor.imu.error is not None)


@given(st.lists(NAMES, max_size=12), st.lists(ANY_FLOAT, max_size=12),
       st.lists(ANY_FLOAT, max_size=12))
@example(list(JOINTS), [0.0] * 7, [])
@example(list(JOINTS) * 2, [0.0] * 14, [math.nan] * 14)          # duplicates: refused
def test_any_joint_state_gives_finite_wanted_joints_or_a_reason(names, positions, velocities):
    limits = {JOINTS[0]: (1.1, 'steer'), JOINTS[1]: (1.1, 'steer'), JOINTS[2]: (0.6, 'roll')}
    wheel_limits = dict.fromkeys(JOINTS[3:], (30.0, 'wheel'))
    selection = _assert_outcome(select_joints(names, positions, velocities, JOINTS,
                                              velocities_needed=JOINTS[3:], limits=limits,
                                              velocity_limits=wheel_limits))
    if selection is not None:
        assert len(selection.positions) == len(JOINTS)
        assert all(names.count(joint) == 1 for joint in JOINTS)
        assert all(math.isfinite(p) for p in selection.positions)
        assert all(abs(selection.positions[k]) <= limits[JOINTS[k]][0] for k in range(3))
        if selection.velocities is not None:
            assert all(abs(v) <= 30.0 for v in selection.velocities[3:])


@given(ANY_FLOAT, ANY_FLOAT)
def test_any_twist_is_finite_or_refused(linear, angular):
    twist = _assert_outcome(finite_twist(linear, angular))
    assert twist is None or all(math.isfinite(v) for v in twist)


@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))
def test_stamps_convert_exactly(sec, nanosec):
    assert stamp_to_ns(SimpleNamespace(sec=sec, nanosec=nanosec)) == sec * 10**9 + nanosec


# --- parameter validators -------------------------------------------------------------------
def _candidate(spec):
    """Values a user might type for ``spec``: anything of its type, edges and beyond."""
    default = spec.default
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(-10**9, 10**9)
    if isinstance(default, float):
        around = []
        if spec.range is not None:
            low, high = spec.range
            around = [st.floats(low, high), st.sampled_from([low, high, low + 1e-300,
                                                             high * (1 + 1e-7)])]
        return st.one_of(ANY_FLOAT, *around)
    return st.just(default)


NUMERIC = [spec for spec in CONTROLLER.specs if spec.name in (
    'wheelbase', 'wheel_separation', 'wheel_radius', 'axle_drop', 'kp', 'max_steer_angle',
    'max_wheel_speed', 'newton_tolerance', 'newton_max_iterations', 'newton_max_step',
    'max_terrain_slope', 'slope_min_travel', 'roll_compensation', 'steer_compensation',
    'velocity_scaling')]
NOMINAL = RoverState(steer_rear=0.05, steer_front=-0.05, front_roll=0.1, body_roll=0.05,
                     body_pitch=0.1, wheel_speeds=(1.0, 1.1, 0.9, 1.0))


@given(st.fixed_dictionaries({spec.name: _candidate(spec) for spec in NUMERIC}),
       st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
@example({'wheel_separation': 1e-300}, 0.3, 0.1)                 # chaos run case 2
@example({'wheel_radius': 0.02}, 1.0, 0.0)                       # chaos run case 5
@example({'kp': 100.0}, 0.3, 0.0)
def test_every_accepted_configuration_gives_a_finite_bounded_step(changes, linear, angular):
    values = {**CONTROLLER.defaults(), **changes}
    if CONTROLLER.check(values):
        return                                                   # refused: nothing to run
    controller = DuAxelController(CONTROLLER.build(values).control)
    for _ in range(3):
        result = controller.step(linear, angular, NOMINAL, 0.02)
        speeds = np.asarray(result.wheel_speeds)
        assert speeds.shape == (4,) and np.all(np.isfinite(speeds))
        assert np.all(np.abs(speeds) <= values['max_wheel_speed'] * (1 + 1e-12))


@given(st.sampled_from([s for s in CONTROLLER.specs if s.range is not None]), st.data())
def test_a_value_accepted_alone_lies_in_the_declared_range(spec, data):
    value = data.draw(_candidate(spec))
    if not CONTROLLER.check({**CONTROLLER.defaults(), spec.name: value}):
        low, high = spec.range
        assert low <= value <= high
