"""Property-based tests of the core over its whole input space (hypothesis).

For any finite state, command and time step, and any configuration the validators accept, a
control step raises nothing but the documented ``ValueError`` and returns finite wheel speeds
within ``max_wheel_speed``. The same holds for each building block. Runs are deterministic
(``derandomize=True``, no example database): CI sees the same examples every time. Inputs
that once broke a property are kept as ``@example`` regression cases.
"""

import math

from hypothesis import assume, example, given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from duaxel_control.control_law import feasible_angular, nominal_steer
from duaxel_control.controller import (ControllerConfig, DuAxelController, kp_stability_limit,
                                       RoverState)
from duaxel_control.geometry import Geometry
from duaxel_control.parameters import CONTROLLER
from duaxel_control.kinematics import contact_heights
from duaxel_control.speed_limiter import SpeedLimiter, TwistLimiter
from duaxel_control.steer_compensation import compensated_steer, steer_error_and_jacobian
from duaxel_control.velocity_scaling import VelocityScaler

#: The CI profile: fixed examples, no timing deadline (a shared CI machine), no database.
CI = settings(derandomize=True, max_examples=400, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])

HALF_PI = math.pi / 2
NOMINAL = Geometry(1.2, 1.0, 0.25, 0.15)

finite = st.floats(allow_nan=False, allow_infinity=False)
#: A joint reading: mostly plausible, sometimes any finite float (refused with ValueError).
joint = st.one_of(st.floats(-HALF_PI, HALF_PI), finite)
#: An IMU angle: anything finite, with the singular attitudes drawn often.
attitude = st.one_of(st.sampled_from([0.0, HALF_PI, -HALF_PI, math.pi, 1.5707963267948966]),
                     st.floats(-math.pi, math.pi), finite)
wheel_speed = st.one_of(st.floats(-20.0, 20.0), finite)
time_step = st.one_of(st.floats(0.0, 0.1), finite)
twist_value = st.one_of(st.floats(-2.0, 2.0), st.just(0.0), finite)


def bounded(name):
    low, high = CONTROLLER.by_name[name].range
    return st.floats(low, high)


geometries = st.builds(Geometry, bounded('wheelbase'), bounded('wheel_separation'),
                       bounded('wheel_radius'), bounded('axle_drop'))
open_angle = st.floats(0.0, HALF_PI, exclude_min=True, exclude_max=True)


@st.composite
def configs(draw):
    """Any configuration ControllerConfig accepts (its bounds, drawn to their edges)."""
    geometry = draw(geometries)
    rate = draw(st.floats(1.0, 1000.0))
    return ControllerConfig(
        geometry=geometry,
        kp=draw(st.floats(0.0, min(10.0, kp_stability_limit(geometry.wheel_separation, rate)))),
        max_steer_angle=draw(open_angle),
        max_wheel_speed=draw(st.floats(0.0, 100.0, exclude_min=True)),
        roll_compensation=draw(st.booleans()), steer_compensation=draw(st.booleans()),
        velocity_scaling=draw(st.booleans()),
        newton_tolerance=draw(st.floats(1e-14, 0.01)),
        newton_max_iterations=draw(st.integers(1, 50)),
        newton_max_step=draw(st.floats(0.0, 1.0, exclude_min=True)),
        max_terrain_slope=draw(open_angle),
        slope_min_travel=draw(st.floats(0.0, 1.0)),
        slope_window=draw(st.floats(0.01, 2.0)),
        control_rate=rate)


states = st.builds(RoverState, joint, joint, joint, attitude, attitude,
                   st.tuples(wheel_speed, wheel_speed, wheel_speed, wheel_speed))
steps = st.lists(st.tuples(twist_value, twist_value, states, time_step), min_size=1,
                 max_size=4)


def assert_finite_result(result, config):
    speeds = np.asarray(result.wheel_speeds)
    assert speeds.shape == (4,) and np.all(np.isfinite(speeds)), result
    assert np.max(np.abs(speeds)) <= config.max_wheel_speed * (1 + 1e-12), result
    for value in (*result.steer_nominal, *result.steer_target, *result.s_comp,
                  result.heading_offset, result.effective_linear, result.effective_angular):
        assert math.isfinite(value), result
    assert all(abs(a) <= config.max_steer_angle for a in result.steer_target)
    assert all(s >= 1.0 for s in result.s_comp)


@CI
@given(configs(), steps)
@example(  # chaos run, case 1: pitch exactly 90 deg with a little steer and roll
    ControllerConfig(NOMINAL), [(0.2, 0.05, RoverState(0.02, -0.03, 0.1, 0.0, HALF_PI,
                                                       (0.8,) * 4), 0.02)])
@example(  # a regression: the state where Newton stalled on the kink of Eq. 9's weights
    ControllerConfig(NOMINAL), [(0.3, 0.5, RoverState(-0.688, 0.688, -0.4804, -0.3545, 0.1318),
                                 0.02)])
@example(  # V/cos(Psi) / r overflows for a finite V of 1e308 unless the twist is bounded
    ControllerConfig(NOMINAL, kp=0.0), [(1e308, 1e308, RoverState(0.0, 0.0, 0.0, 0.0, 0.0),
                                         0.02)])
@example(  # travel r |omega| dt overflows in the Alg. 2 window unless a long step restarts
    ControllerConfig(NOMINAL), [(0.1, 0.0, RoverState(0.0, 0.0, 0.1, 0.0, 0.0, (1e308,) * 4),
                                 1e308)] * 2)
@example(  # a steer reading of 1e300 makes Kp e / r overflow unless refused
    ControllerConfig(NOMINAL, kp=6.0), [(0.1, 0.0, RoverState(1e300, 0.0, 0.0, 0.0, 0.0), 0.02)])
def test_a_step_never_raises_but_value_error_and_never_leaves_the_wheel_limit(config, drive):
    controller = DuAxelController(config)
    for linear, angular, state, dt in drive:
        try:
            result = controller.step(linear, angular, state, dt)
        except ValueError:
            continue
        assert_finite_result(result, config)
        if result.wheels_held:
            assert np.all(result.wheel_speeds == 0.0)


@CI
@given(geometries, finite, finite, st.floats(-HALF_PI, HALF_PI),
       st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)), st.integers(1, 50))
def test_compensated_steer_is_finite_for_any_attitude(geometry, roll, pitch, front_roll,
                                                      nominal, max_iterations):
    result = compensated_steer(geometry, roll, pitch, front_roll, nominal,
                               max_iterations=max_iterations)
    assert np.all(np.isfinite(result.steer))
    assert math.isfinite(result.residual) and math.isfinite(result.heading_offset)
    if not result.converged:
        assert tuple(result.steer) == nominal


@CI
@given(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(-0.6, 0.6),
       st.floats(-0.785, 0.785), st.floats(0.3, 1.2))
def test_the_solve_under_the_steer_limit_is_never_worse_than_clipping_each_axel(
        roll, pitch, front_roll, nominal, limit):
    # Over the envelope (|roll|, |pitch|, |front roll| <= 0.6 rad, any command up to the
    # passive limit, limits of a small to a large steer range), Alg. 1's solution held within
    # +-limit has an Eq. 10 error no larger than the unconstrained solution's Axels clipped one
    # by one, and stays within the limit.
    command = [-nominal, nominal]
    free = compensated_steer(NOMINAL, roll, pitch, front_roll, command, max_iterations=50)
    assume(free.converged)
    held = compensated_steer(NOMINAL, roll, pitch, front_roll, command, max_iterations=50,
                             max_steer=limit)
    assert held.converged and np.all(np.abs(held.steer) <= limit)
    clipped = np.clip(free.steer, -limit, limit)

    def error(steer):
        return float(np.linalg.norm(steer_error_and_jacobian(NOMINAL, roll, pitch, front_roll,
                                                             steer, command)[0]))
    assert error(held.steer) <= error(clipped) + 1e-12
    if np.all(np.abs(free.steer) <= limit):
        assert not held.bounded and np.array_equal(held.steer, free.steer)
    else:
        assert held.bounded


@CI
@given(geometries, st.lists(st.tuples(attitude, attitude, joint, joint, joint,
                                      st.tuples(*[wheel_speed] * 4), time_step),
                            min_size=1, max_size=30),
       open_angle, st.floats(0.01, 2.0))
# Found by this test: a cap just below pi/2, where 1 - sin^2 rounds to 0 (ZeroDivisionError).
@example(Geometry(1.0, 1.0, 1.0, 0.0),
         [(0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 0.0), 0.0),
          (0.0, math.pi / 2, 0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0625),
          (0.0, 0.0, 0.0, 0.0, 0.0, (3.0, 0.0, 0.0, 0.0), 0.0625),
          (0.0, 0.0, 0.0, 0.0, 0.0, (5.0, 0.0, 0.0, 0.0), 0.0625)],
         1.5707963267948961, 1.0)
def test_slope_scales_stay_between_one_and_their_cap(geometry, drive, max_slope, window):
    scaler = VelocityScaler(geometry.wheel_radius, max_slope=max_slope, window=window)
    cap = 1.0 / math.cos(max_slope)
    for roll, pitch, rear, front, front_roll, speeds, dt in drive:
        heights = contact_heights(geometry, roll, pitch, rear, front, front_roll)
        scales = scaler.update(heights, speeds, dt)
        assert all(1.0 <= s <= cap * (1 + 1e-12) for s in scales), scales


@CI
@given(st.lists(st.tuples(twist_value, twist_value, time_step), min_size=1, max_size=20),
       st.tuples(*[st.floats(0.01, 10.0)] * 6), st.sampled_from([0.0, 5.0]))
def test_the_twist_limiter_stays_within_the_velocity_limits(commands, limits, jerk):
    v_lin, a_lin, d_lin, v_ang, a_ang, d_ang = limits
    limiter = TwistLimiter(SpeedLimiter(v_lin, a_lin, d_lin, jerk),
                           SpeedLimiter(v_ang, a_ang, d_ang, jerk))
    for linear, angular, dt in commands:
        try:
            out = limiter.limit(linear, angular, dt)
        except ValueError:
            assert dt < 0.0              # the documented refusal: a time step backwards
            continue
        assert all(math.isfinite(v) for v in out)
        assert abs(out[0]) <= v_lin * (1 + 1e-12) and abs(out[1]) <= v_ang * (1 + 1e-12)


@CI
@given(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(0.0, 0.1),
       st.tuples(*[st.floats(0.01, 10.0)] * 6))
def test_the_twist_limiter_keeps_the_curvature_from_rest(linear, angular, dt, limits):
    v_lin, a_lin, d_lin, v_ang, a_ang, d_ang = limits
    limiter = TwistLimiter(SpeedLimiter(v_lin, a_lin, d_lin), SpeedLimiter(v_ang, a_ang, d_ang))
    for _ in range(3):
        out = limiter.limit(linear, angular, dt)
        # out is a non-negative multiple of the command: the cross product vanishes.
        assert abs(out[0] * angular - out[1] * linear) <= 1e-9 * (1 + abs(linear) + abs(angular))
        assert out[0] * linear >= 0.0 and out[1] * angular >= 0.0


@CI
@given(st.floats(-5.0, 5.0).filter(lambda v: abs(v) > 1e-6), st.floats(-5.0, 5.0),
       st.floats(0.2, 5.0), open_angle)
def test_the_feasible_turn_is_the_command_unless_saturated(linear, angular, wheelbase,
                                                           max_steer):
    steer, saturated = nominal_steer(linear, angular, wheelbase, max_steer)
    turn = feasible_angular(linear, steer[1], wheelbase)
    if not saturated:
        assert turn == pytest.approx(angular, rel=1e-9, abs=1e-12)
    else:
        assert abs(turn) <= abs(angular) and turn * angular >= 0.0
