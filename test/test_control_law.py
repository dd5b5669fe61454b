"""Eqs. 2-3: nominal steer, per-Axel wheel speeds, wheel-speed saturation."""

import math

import numpy as np
import pytest

from duaxel_control.control_law import (axel_wheel_speeds, nominal_steer, saturate_wheel_speeds,
                                        wheel_commands)
from duaxel_control.geometry import Geometry

GEOMETRY = Geometry(wheelbase=1.2, wheel_separation=1.0, wheel_radius=0.25, axle_drop=0.15)


def test_nominal_steer_points_both_axles_at_the_turn_centre():
    # R = V / omega = 2 m: the front joint at x = L/2 sees the centre at atan(L / 2R).
    steer, saturated = nominal_steer(0.5, 0.25, GEOMETRY.wheelbase, 0.785)
    assert not saturated
    assert steer[1] == pytest.approx(math.atan(1.2 / 4.0))
    assert steer[0] == -steer[1]


def test_straight_command_steers_zero_forwards_and_backwards():
    assert nominal_steer(0.3, 0.0, 1.2, 0.785) == ((-0.0, 0.0), False)
    assert nominal_steer(-0.3, 0.0, 1.2, 0.785)[0] == (-0.0, 0.0)


def test_reversing_with_the_same_yaw_rate_mirrors_the_steer():
    forward, _ = nominal_steer(0.5, 0.25, 1.2, 0.785)
    backward, _ = nominal_steer(-0.5, 0.25, 1.2, 0.785)
    assert backward == (-forward[0], -forward[1])


def test_turn_on_the_spot_is_saturated_and_reported():
    steer, saturated = nominal_steer(0.0, 0.4, 1.2, 0.6)
    assert saturated and steer == (-0.6, 0.6)
    assert math.isfinite(axel_wheel_speeds(0.0, 0.4, steer[1], 0.0, 1.0, 0.1)[0])


def test_max_steer_outside_zero_to_ninety_degrees_is_rejected():
    with pytest.raises(ValueError, match='max_steer'):
        nominal_steer(0.1, 0.1, 1.2, math.pi / 2)


def test_nominal_steer_rejects_nan_twist():
    with pytest.raises(ValueError, match='angular'):
        nominal_steer(0.1, float('nan'), 1.2, 0.785)


def test_feedforward_follows_eq2_on_a_turn():
    # v_l,r = V / cos(Psi_hat) -+ omega d / 2, with no steer error.
    steer = math.atan(1.2 / 4.0)
    left, right = axel_wheel_speeds(0.5, 0.25, steer, steer, 1.0, 0.1)
    assert left == pytest.approx(0.5 / math.cos(steer) - 0.125)
    assert right == pytest.approx(0.5 / math.cos(steer) + 0.125)


def test_positive_steer_error_speeds_up_the_right_wheel_on_both_axels():
    speeds = wheel_commands(0.2, 0.0, (0.1, 0.1), (0.0, 0.0), GEOMETRY, kp=0.5)
    assert speeds[1] > speeds[0] and speeds[3] > speeds[2]
    np.testing.assert_allclose(speeds[1] - speeds[0], 2 * 0.5 * 0.1 / 0.25)


def test_slope_scales_multiply_only_the_feedforward_term():
    base = wheel_commands(0.2, 0.1, (-0.05, 0.05), (-0.02, 0.03), GEOMETRY, kp=0.5)
    scaled = wheel_commands(0.2, 0.1, (-0.05, 0.05), (-0.02, 0.03), GEOMETRY, kp=0.5,
                            s_comp=(1.0, 1.2, 1.0, 1.0))
    feedback = 0.5 * (-0.05 - -0.02)
    feedforward_rr = (0.2 / math.cos(-0.05) + 0.1 * 0.5) / 0.25
    np.testing.assert_allclose(scaled[[0, 2, 3]], base[[0, 2, 3]])
    assert scaled[1] == pytest.approx(1.2 * feedforward_rr + feedback / 0.25)


def test_saturation_scales_all_wheels_by_one_factor_keeping_the_turn():
    speeds = np.array([2.0, 6.0, 3.0, -1.0])
    limited, saturated = saturate_wheel_speeds(speeds, 3.0)
    assert saturated and np.max(np.abs(limited)) == pytest.approx(3.0)
    np.testing.assert_allclose(limited / speeds, 0.5)
    unchanged, saturated = saturate_wheel_speeds(speeds, 10.0)
    assert not saturated and np.array_equal(unchanged, speeds)
