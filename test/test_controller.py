"""One control step (Eq. 3 with Algs. 1-2) through DuAxelController, without ROS."""

import math

import numpy as np
import pytest

from duaxel_control.control_law import feedforward_angular, wheel_commands
from duaxel_control.controller import (ControllerConfig, DuAxelController, kp_stability_limit,
                                       RoverState)
from duaxel_control.geometry import Geometry
from duaxel_control.steer_compensation import compensated_steer

GEOMETRY = Geometry(wheelbase=1.2, wheel_separation=1.0, wheel_radius=0.25, axle_drop=0.15)


def flat_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for steer_rear, steer_front in rng.uniform(-0.3, 0.3, (n, 2)):
        yield RoverState(steer_rear, steer_front, 0.0, 0.0, 0.0, tuple(rng.uniform(0.2, 0.6, 4)))


@pytest.mark.parametrize('twist', [(0.1, 0.0), (0.3, 0.1), (-0.2, 0.05)])
def test_on_flat_ground_the_3d_law_equals_the_2d_law_exactly(twist):
    on = DuAxelController(ControllerConfig(GEOMETRY, kp=0.3))
    off = DuAxelController(ControllerConfig(GEOMETRY, kp=0.3, roll_compensation=False))
    for state in flat_states(50):
        a, b = on.step(*twist, state, 0.02), off.step(*twist, state, 0.02)
        np.testing.assert_array_equal(a.wheel_speeds, b.wheel_speeds)
        assert a.s_comp == (1.0, 1.0, 1.0, 1.0)
        assert a.steer_target == a.steer_nominal
        measured = (state.steer_rear, state.steer_front)
        turn = feedforward_angular(twist[0], twist[1], a.steer_nominal, measured,
                                   GEOMETRY.wheelbase, 0.785)
        expected = wheel_commands(twist[0], turn, a.steer_nominal, measured, GEOMETRY, 0.3)
        np.testing.assert_array_equal(a.wheel_speeds, expected)


def test_rolled_state_targets_the_newton_solution():
    controller = DuAxelController(ControllerConfig(GEOMETRY, kp=0.3))
    state = RoverState(0.0, 0.01, -0.15, -0.05, 0.02, (0.4,) * 4)
    result = controller.step(0.1, 0.0, state, 0.02)
    reference = compensated_steer(GEOMETRY, -0.05, 0.02, -0.15, result.steer_nominal)
    np.testing.assert_allclose(result.steer_target, reference.steer, atol=1e-10)
    expected = wheel_commands(0.1, 0.0, result.steer_target, (0.0, 0.01), GEOMETRY, 0.3,
                              result.s_comp)
    np.testing.assert_array_equal(result.wheel_speeds, expected)
    assert result.newton_converged and result.heading_offset < 0


def test_switches_take_effect_on_the_next_step():
    controller = DuAxelController(ControllerConfig(GEOMETRY))
    state = RoverState(0.0, 0.0, -0.2, 0.0, 0.0, (0.4,) * 4)
    compensated = controller.step(0.1, 0.0, state, 0.02)
    controller.configure(roll_compensation=False)
    plain = controller.step(0.1, 0.0, state, 0.02)
    assert plain.steer_target == plain.steer_nominal == (-0.0, 0.0)
    assert not np.allclose(compensated.wheel_speeds, plain.wheel_speeds)
    controller.configure(roll_compensation=True, steer_compensation=False)
    assert controller.step(0.1, 0.0, state, 0.02).steer_target == (-0.0, 0.0)


def test_velocity_scaling_applies_while_a_wheel_climbs():
    controller = DuAxelController(ControllerConfig(GEOMETRY, slope_min_travel=0.0))
    for k in range(30):
        # Front roll grows as the front-right wheel climbs while the rear stays level.
        roll = -math.asin(0.003 * k / GEOMETRY.wheel_separation)
        result = controller.step(0.1, 0.0, RoverState(0.0, 0.0, roll, 0.0, 0.0, (0.4,) * 4), 0.02)
    assert result.s_comp[3] > 1.0
    controller.configure(velocity_scaling=False)
    assert controller.step(0.1, 0.0, RoverState(0.0, 0.0, roll, 0.0, 0.0, (0.4,) * 4),
                           0.02).s_comp == (1.0,) * 4


def test_turn_on_the_spot_is_refused_with_the_wheels_held():
    controller = DuAxelController(ControllerConfig(GEOMETRY, max_steer_angle=0.6))
    result = controller.step(0.0, 0.5, RoverState(0.1, -0.1, 0.0, 0.0, 0.0), 0.02)
    assert result.steer_saturated and result.steer_nominal == (-0.6, 0.6)
    assert result.wheels_held and np.array_equal(result.wheel_speeds, np.zeros(4))
    assert result.effective_linear == result.effective_angular == 0.0
    assert 'turn in place not possible' in result.limit


def test_zero_twist_holds_the_wheels_despite_a_steer_error():
    # Without the hold the steer feedback alone would turn the wheels at Kp e / r.
    controller = DuAxelController(ControllerConfig(GEOMETRY, kp=0.5))
    result = controller.step(0.0, 0.0, RoverState(0.2, -0.1, -0.1, 0.05, 0.0, (0.4,) * 4), 0.02)
    assert result.wheels_held and np.array_equal(result.wheel_speeds, np.zeros(4))
    assert result.limit == ''
    moving = controller.step(0.1, 0.0, RoverState(0.2, -0.1, -0.1, 0.05, 0.0), 0.02)
    assert not moving.wheels_held and np.all(moving.wheel_speeds != 0.0)


@pytest.mark.parametrize('linear', [0.5, -0.5, 0.1])
def test_turn_tighter_than_the_passive_limit_drives_the_tightest_feasible_turn(linear):
    # teleop_twist_keyboard's default 1 rad/s: R = 0.5 m (at 0.5 m/s) is below the passive
    # limit L / (2 tan 0.785) = 0.6 m. The wheel differential must be that of the 0.6 m turn,
    # or both Axels wind into their stops and the rover crabs.
    controller = DuAxelController(ControllerConfig(GEOMETRY, max_steer_angle=0.785,
                                                   roll_compensation=False))
    steer = (-0.785, 0.785) if linear > 0 else (0.785, -0.785)
    result = controller.step(linear, 1.0, RoverState(*steer, 0.0, 0.0, 0.0), 0.02)
    feasible = 2 * abs(linear) * math.tan(0.785) / GEOMETRY.wheelbase    # omega keeps its sign
    assert result.steer_saturated and result.effective_angular == pytest.approx(feasible)
    assert result.effective_linear == linear
    np.testing.assert_allclose(result.wheel_speeds,
                               wheel_commands(linear, feasible, steer, steer, GEOMETRY, 0.1))
    # Each Axel's differential is omega_eff d / r: no feedback term, no excess turn.
    v = result.wheel_speeds * GEOMETRY.wheel_radius
    assert v[1] - v[0] == pytest.approx(feasible * GEOMETRY.wheel_separation)
    assert 'passive-steering limit' in result.limit and f'{feasible:.4g}' in result.limit


def test_a_turn_asks_no_more_turn_than_the_measured_steers_make():
    # R = 2 m at 0.5 m/s: Psi_hat = 0.2915. With the steers still at +-0.1 the differential is
    # the turn those make (0.5 * 2 sin(0.1) / cos(0.2915) / 1.2 = 0.0870 rad/s), not 0.25.
    controller = DuAxelController(ControllerConfig(GEOMETRY, kp=0.0, roll_compensation=False))
    v = controller.step(0.5, 0.25, RoverState(-0.1, 0.1, 0.0, 0.0, 0.0), 0.02).wheel_speeds
    v = v * GEOMETRY.wheel_radius
    made = 0.5 * 2 * math.sin(0.1) / math.cos(math.atan(0.3)) / GEOMETRY.wheelbase
    assert v[1] - v[0] == pytest.approx(made * GEOMETRY.wheel_separation)
    straight = controller.step(0.5, 0.25, RoverState(0.0, 0.0, 0.0, 0.0, 0.0), 0.02)
    v = straight.wheel_speeds
    assert v[0] == v[1] and v[2] == v[3]


def test_a_feasible_turn_is_driven_as_commanded():
    controller = DuAxelController(ControllerConfig(GEOMETRY))
    result = controller.step(0.5, 0.25, RoverState(-0.29, 0.29, 0.0, 0.0, 0.0), 0.02)
    assert not result.steer_saturated and result.limit == ''
    assert (result.effective_linear, result.effective_angular) == (0.5, 0.25)


def test_wheel_speeds_are_limited_together():
    controller = DuAxelController(ControllerConfig(GEOMETRY, max_wheel_speed=2.0))
    result = controller.step(2.0, 0.5, RoverState(0.0, 0.0, 0.0, 0.0, 0.0), 0.02)
    assert result.wheel_saturated
    assert np.max(np.abs(result.wheel_speeds)) == pytest.approx(2.0)


def climbing_states(n):
    """A drive in which the front-right wheel climbs: Alg. 1 and Alg. 2 both build history."""
    for k in range(n):
        roll = -math.asin(0.003 * k / GEOMETRY.wheel_separation)
        yield RoverState(0.0, 0.01, roll, -0.02, 0.01, (0.4,) * 4)


@pytest.mark.parametrize('field', ['steer_rear', 'steer_front', 'front_roll', 'body_roll',
                                   'body_pitch', 'wheel_speeds', 'linear', 'angular', 'dt'])
def test_nan_state_raises_before_touching_the_history(field):
    # Two controllers see the same drive; one also gets a NaN input in the middle. If the
    # refused step touched the Alg. 2 windows or the Newton warm start, every later step would
    # differ from the twin's.
    nan = float('nan')
    hit, twin = (DuAxelController(ControllerConfig(GEOMETRY)) for _ in range(2))
    states = list(climbing_states(60))
    for state in states[:30]:
        hit.step(0.1, 0.02, state, 0.02)
        twin.step(0.1, 0.02, state, 0.02)
    bad_state = states[30]
    bad_state = RoverState(**{**bad_state.__dict__, field: (nan,) * 4 if field == 'wheel_speeds'
                              else nan}) if hasattr(bad_state, field) else bad_state
    linear, angular, dt = (nan if field == name else value
                           for name, value in (('linear', 0.1), ('angular', 0.02), ('dt', 0.02)))
    with pytest.raises(ValueError, match=field if field != 'linear' else 'linear velocity'):
        hit.step(linear, angular, bad_state, dt)
    for state in states[30:]:
        a, b = hit.step(0.1, 0.02, state, 0.02), twin.step(0.1, 0.02, state, 0.02)
        np.testing.assert_array_equal(a.wheel_speeds, b.wheel_speeds)
        assert a.s_comp == b.s_comp and a.steer_target == b.steer_target
    assert a.s_comp[3] > 1.0          # the windows did carry a slope: the check can fail


@pytest.mark.parametrize('field', ['steer_rear', 'steer_front', 'front_roll'])
def test_a_joint_reading_beyond_ninety_degrees_is_refused(field):
    values = dict(steer_rear=0.0, steer_front=0.0, front_roll=0.0, body_roll=0.0, body_pitch=0.0)
    values[field] = 1e300
    with pytest.raises(ValueError, match=f'{field}.*pi/2'):
        DuAxelController(ControllerConfig(GEOMETRY)).step(0.1, 0.0, RoverState(**values), 0.02)


@pytest.mark.parametrize('pitch', [math.pi / 2, -math.pi / 2, 1.5707963267948966, 3.0])
def test_a_tipped_over_rover_gets_finite_commands_not_an_exception(pitch):
    # Chaos run, case 1: pitch 90 deg with a little steer and roll divided by det J = 0.
    controller = DuAxelController(ControllerConfig(GEOMETRY))
    for _ in range(3):
        result = controller.step(0.2, 0.05, RoverState(0.02, -0.03, 0.1, 0.05, pitch,
                                                       (0.8,) * 4), 0.02)
        assert np.all(np.isfinite(result.wheel_speeds))
        assert np.max(np.abs(result.wheel_speeds)) <= 10.0
        assert all(math.isfinite(x) for x in (*result.steer_target, *result.s_comp,
                                               result.heading_offset))


def test_absurd_twist_gives_saturated_finite_commands_on_the_same_curvature():
    controller = DuAxelController(ControllerConfig(GEOMETRY, kp=0.0, roll_compensation=False))
    result = controller.step(1e308, 2e307, RoverState(0.0, 0.0, 0.0, 0.0, 0.0), 0.02)
    assert result.wheel_saturated and np.max(np.abs(result.wheel_speeds)) == pytest.approx(10.0)
    assert result.effective_angular / result.effective_linear == pytest.approx(0.2)


def test_kp_limit_follows_from_the_discretised_steer_loop():
    # de/dt = -(2 Kp / d) e at 50 Hz with one period of delay is critically damped at
    # Kp = d f / 8 = 6.25 (m/s)/rad for d = 1 m.
    assert kp_stability_limit(1.0, 50.0) == 6.25
    ControllerConfig(GEOMETRY, kp=6.25, control_rate=50.0)
    with pytest.raises(ValueError, match=r'kp 6.3 \(m/s\)/rad must be at most wheel_separation'):
        ControllerConfig(GEOMETRY, kp=6.3, control_rate=50.0)
    ControllerConfig(GEOMETRY, kp=10.0, control_rate=100.0)     # below d f / 8 = 12.5
    with pytest.raises(ValueError, match='kp'):
        ControllerConfig(GEOMETRY, kp=100.0)                     # the chaos run's unsafe value
    # The loop itself: e[k+1] = e[k] - a e[k-1], a = 2 Kp T / d, decays at the limit and
    # grows at 4x (a = 1 is the edge).
    for factor, decays in ((1.0, True), (4.5, False)):
        a = 2 * factor * kp_stability_limit(1.0, 50.0) * 0.02 / 1.0
        e = [0.1, 0.1]
        for _ in range(200):
            e.append(e[-1] - a * e[-2])
        assert (abs(e[-1]) < 1e-6) == decays


def test_invalid_configuration_is_rejected_with_the_reason():
    with pytest.raises(ValueError, match=r'max_steer_angle must be in \(0, 1.571\) rad'):
        ControllerConfig(GEOMETRY, max_steer_angle=1.6)
    with pytest.raises(ValueError, match='wheel_separation must be in'):
        Geometry(1.2, 1e-300, 0.25, 0.15)                      # chaos run, case 2
    with pytest.raises(ValueError, match='wheel_radius must be in'):
        Geometry(1.2, 1.0, 0.02, 0.15)                         # chaos run, case 5
    for name, value in (('max_wheel_speed', 1e6), ('newton_max_iterations', 0),
                        ('slope_window', 0.0), ('control_rate', 0.0), ('newton_tolerance', 1.0)):
        with pytest.raises(ValueError, match=name):
            ControllerConfig(GEOMETRY, **{name: value})
    controller = DuAxelController(ControllerConfig(GEOMETRY))
    with pytest.raises(ValueError, match='kp'):
        controller.configure(kp=float('nan'))
    assert controller.config.kp == 1.0


@pytest.mark.parametrize('name', ['kp', 'max_wheel_speed', 'slope_window', 'control_rate'])
@pytest.mark.parametrize('value', ['0.1', None, True, float('inf')])
def test_a_setting_that_is_not_a_finite_number_is_refused_by_name(name, value):
    with pytest.raises(ValueError, match=f'{name} must be (a double|in )'):
        ControllerConfig(GEOMETRY, **{name: value})


def test_a_saturated_turn_from_straight_asks_no_more_turn_than_the_steers_make():
    # At the start of a tight turn both steers are 0: the full differential (omega_eff d / 2
    # on every Axel) would yaw both Axels CCW, the rear away from its -0.785 target (the crab
    # mode, found in review: both steers end at +1.0). Here the differential follows the turn the
    # present steers make, and the feedback alone swings the Axels apart.
    controller = DuAxelController(ControllerConfig(GEOMETRY, kp=0.5, roll_compensation=False))
    v = controller.step(0.5, 1.0, RoverState(0.0, 0.0, 0.0, 0.0, 0.0), 0.02).wheel_speeds
    v = v * GEOMETRY.wheel_radius
    assert v[1] - v[0] == pytest.approx(-2 * 0.5 * 0.785)       # rear: CW, towards -0.785
    assert v[3] - v[2] == pytest.approx(+2 * 0.5 * 0.785)       # front: CCW, towards +0.785
    # Half-way there, the differential is the turn those steers make, below omega_eff.
    result = controller.step(0.5, 1.0, RoverState(-0.4, 0.4, 0.0, 0.0, 0.0), 0.02)
    v = result.wheel_speeds * GEOMETRY.wheel_radius
    made = 0.5 * 2 * math.sin(0.4) / math.cos(0.785) / GEOMETRY.wheelbase
    feedback = 2 * 0.5 * (0.785 - 0.4)
    assert v[3] - v[2] == pytest.approx(made * GEOMETRY.wheel_separation + feedback)
    assert result.effective_angular == pytest.approx(2 * 0.5 * math.tan(0.785) / 1.2)


def test_a_valid_ground_estimate_sets_the_scales_and_is_reported():
    from duaxel_control.terrain_model import GroundEstimate
    controller = DuAxelController(ControllerConfig(GEOMETRY, kp=0.3))
    ground = GroundEstimate(True, '', (0.0, 0.0, 0.2, 0.0), (1.0, 1.0, 1.0206, 1.0))
    state = RoverState(0.0, 0.0, -0.05, 0.0, 0.0, (0.4,) * 4)
    result = controller.step(0.1, 0.0, state, 0.02, ground)
    assert result.s_comp == ground.s_comp
    assert (result.ground_reference, result.ground_note) == ('terrain', '')
    off = DuAxelController(ControllerConfig(GEOMETRY, kp=0.3, velocity_scaling=False))
    assert off.step(0.1, 0.0, state, 0.02, ground).s_comp == (1.0, 1.0, 1.0, 1.0)


def test_an_uncertain_ground_estimate_falls_back_to_the_papers_reference_and_says_why():
    from duaxel_control.terrain_model import GroundEstimate
    paper = DuAxelController(ControllerConfig(GEOMETRY, kp=0.3))
    fallback = DuAxelController(ControllerConfig(GEOMETRY, kp=0.3))
    reason = 'start-up: the ground under the first footprint is assumed planar'
    ground = GroundEstimate(False, reason, (0.1,) * 4, (1.5,) * 4)
    rng = np.random.default_rng(1)
    for roll, front_roll in rng.uniform(-0.1, 0.1, (40, 2)):
        state = RoverState(0.01, -0.01, front_roll, roll, 0.02, (0.4,) * 4)
        a = paper.step(0.1, 0.05, state, 0.02)
        b = fallback.step(0.1, 0.05, state, 0.02, ground)
        np.testing.assert_array_equal(a.wheel_speeds, b.wheel_speeds)
        assert (b.ground_reference, b.ground_note) == ('contacts', reason)
        assert (a.ground_reference, a.ground_note) == ('contacts', '')
