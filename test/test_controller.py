"""One control step (Eq. 3 with Algs. 1-2) through DuAxelController, without ROS."""

import math

import numpy as np
import pytest

from duaxel_control.control_law import wheel_commands
from duaxel_control.controller import ControllerConfig, DuAxelController, RoverState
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
        expected = wheel_commands(*twist, a.steer_nominal, (state.steer_rear, state.steer_front),
                                  GEOMETRY, 0.3)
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


def test_turn_on_the_spot_is_saturated_and_finite():
    controller = DuAxelController(ControllerConfig(GEOMETRY, max_steer_angle=0.6))
    result = controller.step(0.0, 0.5, RoverState(0.0, 0.0, 0.0, 0.0, 0.0), 0.02)
    assert result.steer_saturated and result.steer_nominal == (-0.6, 0.6)
    assert np.all(np.isfinite(result.wheel_speeds))


def test_wheel_speeds_are_limited_together():
    controller = DuAxelController(ControllerConfig(GEOMETRY, max_wheel_speed=2.0))
    result = controller.step(2.0, 0.5, RoverState(0.0, 0.0, 0.0, 0.0, 0.0), 0.02)
    assert result.wheel_saturated
    assert np.max(np.abs(result.wheel_speeds)) == pytest.approx(2.0)


@pytest.mark.parametrize('field', ['steer_rear', 'steer_front', 'front_roll', 'body_roll',
                                   'body_pitch'])
def test_nan_state_raises_before_touching_the_history(field):
    controller = DuAxelController(ControllerConfig(GEOMETRY))
    values = dict(steer_rear=0.0, steer_front=0.0, front_roll=0.0, body_roll=0.0, body_pitch=0.0)
    values[field] = float('nan')
    with pytest.raises(ValueError, match=field):
        controller.step(0.1, 0.0, RoverState(**values), 0.02)


def test_invalid_configuration_is_rejected_with_the_reason():
    with pytest.raises(ValueError, match='max_steer_angle.*90 degrees'):
        ControllerConfig(GEOMETRY, max_steer_angle=1.6)
    controller = DuAxelController(ControllerConfig(GEOMETRY))
    with pytest.raises(ValueError, match='kp'):
        controller.configure(kp=float('nan'))
    assert controller.config.kp == 0.1
