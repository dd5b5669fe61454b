"""Alg. 2: feedforward velocity scaling from the rise of each wheel's contact point."""

import math

import pytest

from duaxel_control.velocity_scaling import ground_heights, slope_scale, VelocityScaler

RADIUS = 0.25


def climb(scaler, slope, speed=0.4, dt=0.02, steps=20, wheel=3, start=0.0):
    """Feed one wheel moving along a slope at its surface speed r * omega; others stay flat."""
    travel_per_step = RADIUS * speed * dt
    scales = None
    for k in range(steps):
        heights = [-0.4] * 4
        heights[wheel] += start + k * travel_per_step * math.sin(slope)
        scales = scaler.update(heights, [speed] * 4, dt)
    return scales


@pytest.mark.parametrize('slope_deg', [5.0, 10.0, 20.0, 30.0])
def test_wheel_on_a_ramp_of_known_slope_gets_one_over_cos_slope(slope_deg):
    slope = math.radians(slope_deg)
    for min_travel in (0.0, 0.005, 0.02):
        scales = climb(VelocityScaler(RADIUS, min_travel=min_travel), slope, steps=60)
        assert scales[3] == pytest.approx(1.0 / math.cos(slope), abs=1e-6)
        assert scales[:3] == (1.0, 1.0, 1.0)


def test_descending_the_far_side_of_an_obstacle_scales_like_climbing():
    up = climb(VelocityScaler(RADIUS), math.radians(15))
    down = climb(VelocityScaler(RADIUS), -math.radians(15), start=0.1)
    assert up[3] == pytest.approx(down[3], abs=1e-12)


def test_flat_ground_leaves_every_wheel_unscaled():
    scaler = VelocityScaler(RADIUS)
    for _ in range(50):
        assert scaler.update([-0.4] * 4, [0.4] * 4, 0.02) == (1.0, 1.0, 1.0, 1.0)


def test_still_wheel_gets_unit_scale_even_if_its_height_changes():
    scaler = VelocityScaler(RADIUS, min_travel=0.0)
    scaler.update([-0.4] * 4, [0.0] * 4, 0.02)
    assert scaler.update([-0.4, -0.3, -0.4, -0.4], [0.0] * 4, 0.02) == (1.0,) * 4


def test_noise_spike_is_clamped_to_the_maximum_slope():
    scaler = VelocityScaler(RADIUS, max_slope=0.5, min_travel=0.0)
    scaler.update([-0.4] * 4, [0.4] * 4, 0.02)
    scales = scaler.update([-0.4, -0.4, -0.4, -0.3], [0.4] * 4, 0.02)  # 10 cm in 2 mm travel
    assert scales[3] == pytest.approx(1.0 / math.cos(0.5))


def test_non_positive_dt_changes_nothing():
    scaler = VelocityScaler(RADIUS, min_travel=0.0)
    before = climb(scaler, math.radians(10))
    assert scaler.update([-0.4, -0.4, -0.4, 0.5], [0.4] * 4, 0.0) == before
    assert scaler.update([-0.4, -0.4, -0.4, 0.5], [0.4] * 4, -0.02) == before


def test_heights_are_measured_above_the_lowest_contact():
    assert ground_heights([-0.5, -0.4, -0.5, -0.45]) == pytest.approx((0.0, 0.1, 0.0, 0.05))


def test_nan_inputs_are_rejected_with_a_clear_error():
    scaler = VelocityScaler(RADIUS)
    with pytest.raises(ValueError, match='contact_z'):
        scaler.update([-0.4, float('nan'), -0.4, -0.4], [0.4] * 4, 0.02)
    with pytest.raises(ValueError, match='wheel_speeds'):
        scaler.update([-0.4] * 4, [0.4, float('inf'), 0.4, 0.4], 0.02)
    with pytest.raises(ValueError, match='dt'):
        scaler.update([-0.4] * 4, [0.4] * 4, float('nan'))


def test_invalid_settings_are_rejected():
    with pytest.raises(ValueError, match='max_slope'):
        VelocityScaler(RADIUS, max_slope=2.0)
    with pytest.raises(ValueError, match='wheel_radius'):
        VelocityScaler(0.0)


def test_slope_scale_is_one_on_the_level():
    assert slope_scale(0.0, 0.01, 0.6) == 1.0
