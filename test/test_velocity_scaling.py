"""Alg. 2: feedforward velocity scaling from the rise of each wheel's contact point."""

import math

import numpy as np
import pytest

from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import contact_heights
from duaxel_control import velocity_scaling
from duaxel_control.velocity_scaling import ground_heights, slope_scale, VelocityScaler

RADIUS = 0.25
GEOMETRY = Geometry(wheelbase=1.2, wheel_separation=1.0, wheel_radius=RADIUS, axle_drop=0.15)
SEEDS = range(5)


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


def test_a_stop_keeps_the_window_of_the_terrain_under_the_wheel():
    scaler = VelocityScaler(RADIUS)
    on_slope = climb(scaler, math.radians(15), steps=60)
    assert scaler.update([-0.4] * 4, [0.0] * 4, 0.02) == (1.0,) * 4
    assert climb(scaler, math.radians(15), steps=1, start=60 * 0.002 * math.sin(
        math.radians(15)))[3] == pytest.approx(on_slope[3], rel=1e-3)


def test_a_slope_steeper_than_believed_is_clamped_to_the_maximum_slope():
    scales = climb(VelocityScaler(RADIUS, max_slope=0.5), math.radians(60), steps=60)
    assert scales[3] == pytest.approx(1.0 / math.cos(0.5))


def noisy_heights(rng, steps, noise, bias=0.002, tau=20.0, dt=0.02, steer=(0.0, 0.0)):
    """Contact heights on flat ground seen through an IMU with white noise and a slow bias.

    ``noise``: roll/pitch white noise, rad (1 sigma); ``bias``: 1 sigma of a first-order
    Gauss-Markov bias with time constant ``tau`` (s), as the plant's realistic IMU.
    """
    decay = math.exp(-dt / tau)
    drive = bias * math.sqrt(1.0 - decay * decay)
    drift = rng.normal(0.0, bias, 2)
    for _ in range(steps):
        drift = decay * drift + rng.normal(0.0, drive, 2)
        roll, pitch = drift + rng.normal(0.0, noise, 2)
        yield np.array(contact_heights(GEOMETRY, roll, pitch, steer[0], steer[1], 0.0))


@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('noise', [0.001, 0.003, 0.005])
def test_flat_ground_with_a_noisy_imu_leaves_every_wheel_unscaled_on_average(seed, noise):
    # 0.1 m/s (0.4 rad/s) at 50 Hz for 60 s: 6 m of travel. Differencing the heights over
    # 5 mm (Alg. 2 read literally) gives mean scales of ~1.05-1.1 here, different per wheel.
    rng = np.random.default_rng(seed)
    scaler = VelocityScaler(RADIUS)
    scales = np.array([scaler.update(z, [0.4] * 4, 0.02)
                       for z in noisy_heights(rng, 3000, noise)])
    mean = scales.mean(axis=0)
    assert np.all(np.abs(mean - 1.0) < 1e-3), mean
    assert abs(mean[0] - mean[1]) < 1e-3 and abs(mean[2] - mean[3]) < 1e-3, mean
    assert scales.max() < 1.02


@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('slope_deg', [5.0, 10.0, 20.0])
def test_ramp_under_one_wheel_with_a_noisy_imu_gives_one_over_cos_slope(seed, slope_deg):
    # The front-right wheel climbs a 0.6 m flank (the paper's ramp) at 0.1 m/s; the IMU sees
    # 0.003 rad of white noise. Judged once the 0.1 m window lies on the flank.
    slope = math.radians(slope_deg)
    rng = np.random.default_rng(seed)
    scaler = VelocityScaler(RADIUS)
    travel_per_step = RADIUS * 0.4 * 0.02
    on_flank, off_ramp = [], []
    for k, heights in enumerate(noisy_heights(rng, 600, 0.003)):
        travel = k * travel_per_step - 0.3             # the flank starts after 0.3 m
        heights[3] += min(max(travel, 0.0), 0.6) * math.sin(slope)
        scales = scaler.update(heights, [0.4] * 4, 0.02)
        if 0.1 <= travel <= 0.6:
            on_flank.append(scales[3])
        elif travel < 0.0 or travel > 0.7:
            off_ramp.append(scales[3])
    assert np.mean(on_flank) == pytest.approx(1.0 / math.cos(slope), rel=0.01)
    assert np.mean(off_ramp) == pytest.approx(1.0, abs=2e-3)


def test_lag_on_a_short_obstacle_is_one_window_of_travel():
    # A 10 degree flank starting at s = 0 under wheel 3: the fit sees it fully after 0.1 m.
    scaler = VelocityScaler(RADIUS, window=0.1)
    travel_per_step = RADIUS * 0.4 * 0.02
    seen = []
    for k in range(100):
        s = k * travel_per_step - 0.1
        scales = scaler.update([-0.4, -0.4, -0.4, -0.4 + max(s, 0.0) * math.sin(0.1745)],
                               [0.4] * 4, 0.02)
        seen.append((s, scales[3]))
    full = 1.0 / math.cos(0.1745)
    assert all(scale == 1.0 for s, scale in seen if s <= 0.0)
    assert all(scale == pytest.approx(full) for s, scale in seen if s > 0.1 + 1e-9)
    assert any(1.0 < scale < full - 1e-4 for s, scale in seen if 0.0 < s < 0.1)


def test_reversing_restarts_the_window():
    scaler = VelocityScaler(RADIUS)
    climb(scaler, math.radians(20), steps=60)
    assert scaler.update([-0.4] * 4, [-0.4] * 4, 0.02) == (1.0,) * 4


def test_a_step_longer_than_the_window_restarts_it():
    scaler = VelocityScaler(RADIUS)
    climb(scaler, math.radians(20), steps=60)
    assert scaler.update([-0.4] * 4, [0.4] * 4, 1e300)[3] == 1.0
    assert scaler.update([-0.4] * 4, [1e300] * 4, 1.0) == (1.0,) * 4


def test_samples_are_bounded_at_creeping_speed():
    scaler = VelocityScaler(RADIUS, max_samples=50)
    climb(scaler, math.radians(10), speed=0.01, steps=40000)
    assert max(scaler.window_sizes()) <= 51


@pytest.mark.parametrize('speed_mm_s', [1.0, 2.0, 5.0])
def test_a_creeping_wheel_fits_its_slope_over_the_same_travel(speed_mm_s):
    # Samples are spaced by travel (0.2 mm), not by time: below 5 mm/s the 500-sample cap
    # used to hold less than the 5 cm the fit needs, and no slope was ever estimated.
    slope = math.radians(10.0)
    speed = speed_mm_s / 1000 / RADIUS
    steps = round(0.12 / (RADIUS * speed * 0.02))             # 12 cm of travel
    scaler = VelocityScaler(RADIUS)
    scales = climb(scaler, slope, speed=speed, steps=steps)
    assert scales[3] == pytest.approx(1.0 / math.cos(slope), abs=1e-6)
    assert max(scaler.window_sizes()) <= 501


@pytest.mark.parametrize('seed', range(3))
def test_a_stop_with_encoder_noise_keeps_the_window(seed):
    # At rest the measured wheel speeds are the encoders' noise (1e-3 rad/s), as large as the
    # still threshold: each sign flip used to count as a reversal, so the window restarted
    # and s_comp was 1 for 5 cm after moving off. Now only 1 mm of rolling back does.
    rng = np.random.default_rng(seed)
    slope = math.radians(15.0)
    scaler = VelocityScaler(RADIUS)
    on_slope = climb(scaler, slope, steps=60)
    height = -0.4 + 60 * RADIUS * 0.4 * 0.02 * math.sin(slope)
    for _ in range(500):                                       # 10 s at rest
        scaler.update([-0.4, -0.4, -0.4, height], rng.normal(0.0, 1e-3, 4), 0.02)
    moved_off = climb(scaler, slope, steps=2, start=height + 0.4)
    assert moved_off[3] == pytest.approx(on_slope[3], rel=1e-3)


def test_non_positive_dt_changes_nothing():
    scaler = VelocityScaler(RADIUS, min_travel=0.0)
    before = climb(scaler, math.radians(10))
    assert scaler.update([-0.4, -0.4, -0.4, 0.5], [0.4] * 4, 0.0) == before
    assert scaler.update([-0.4, -0.4, -0.4, 0.5], [0.4] * 4, -0.02) == before


def test_heights_are_measured_above_the_mean_of_the_two_lowest_contacts():
    assert ground_heights([-0.5, -0.4, -0.5, -0.45]) == pytest.approx((0.0, 0.1, 0.0, 0.05))
    assert ground_heights([-0.5, -0.4, -0.48, -0.3]) == pytest.approx((-0.01, 0.09, 0.01, 0.19))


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
    with pytest.raises(ValueError, match='window'):
        VelocityScaler(RADIUS, window=0.0)


def test_slope_scale_is_one_on_the_level():
    assert slope_scale(0.0, 0.01, 0.6) == 1.0


@pytest.mark.parametrize('seed', SEEDS)
def test_the_compiled_window_step_gives_the_floats_of_its_python_source(seed):
    # The windows' step runs as machine code (duaxel_control.compiled): the same function run
    # by the interpreter must give the same floats, scale for scale and sum for sum, through
    # stops, reversals, rebased origins, the sample cap and steps longer than the window.
    rng = np.random.default_rng(seed)
    compiled = VelocityScaler(RADIUS, window=0.02, max_samples=40)
    interpreted = VelocityScaler(RADIUS, window=0.02, max_samples=40)
    step = velocity_scaling.advance_windows.py_func
    heights = np.zeros(4)
    for k in range(4000):
        if k % 150 == 0:                  # a drive of 150 steps: on, back, stopped, creeping
            drive = rng.choice([0.4, -0.4, 0.0, 5e-4, 1e-3, 2.0])
        speeds = drive + 0.01 * rng.standard_normal(4)
        dt = 5.0 if k % 997 == 0 else 0.02
        heights += 0.002 * rng.standard_normal(4) + 1e-3 * np.sign(speeds)
        z, w = heights.tolist(), speeds.tolist()
        fitted = compiled.advance_heights(z, w, dt)
        expected = step(interpreted._state, interpreted._samples, interpreted._params,
                        *z, *w, dt)
        assert fitted == expected[:4] and compiled.slope_sines == expected[4:]
        assert np.array_equal(compiled._state, interpreted._state)
    assert max(compiled.window_sizes()) <= 41
