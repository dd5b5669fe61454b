"""Speed limiter of one axis: velocity clamp, acceleration/deceleration ramps, jerk, reset."""

import math

import pytest

from duaxel_control.speed_limiter import (limit_acceleration, limit_jerk, limit_velocity,
                                          SpeedLimiter)


def ramp(limiter, target, dt, steps):
    """Outputs of ``steps`` calls towards ``target``."""
    return [limiter.limit(target, dt) for _ in range(steps)]


def test_velocity_is_clamped_symmetrically():
    assert limit_velocity(5.0, 1.5) == 1.5
    assert limit_velocity(-5.0, 1.5) == -1.5
    assert limit_velocity(0.3, 1.5) == 0.3


def test_speeding_up_follows_max_acceleration():
    # 0.5 m/s^2 over 0.02 s steps: +0.01 m/s per step until the 0.1 m/s target.
    out = ramp(SpeedLimiter(1.0, 0.5, 2.0), 0.1, 0.02, 12)
    assert out[:10] == pytest.approx([0.01 * (k + 1) for k in range(10)], abs=1e-12)
    assert out[10:] == pytest.approx([0.1, 0.1], abs=1e-12)


def test_braking_follows_max_deceleration_not_acceleration():
    limiter = SpeedLimiter(1.0, 0.5, 2.0)
    limiter.reset(0.4)
    out = ramp(limiter, 0.0, 0.02, 12)
    # 2 m/s^2 * 0.02 s = 0.04 m/s per step: 0.36, 0.32, ... reaches 0 after 10 steps.
    assert out[:10] == pytest.approx([0.4 - 0.04 * (k + 1) for k in range(10)], abs=1e-12)
    assert out[10:] == [0.0, 0.0]


def test_reversing_brakes_then_speeds_up_backwards():
    limiter = SpeedLimiter(1.0, 1.0, 4.0)
    limiter.reset(0.1)
    # Braking from 0.1 at 4 m/s^2 takes 0.025 s; the remaining 0.075 s at 1 m/s^2 give -0.075.
    assert limiter.limit(-1.0, 0.1) == pytest.approx(-0.075)
    # From here speeding up backwards: -0.075 - 1 * 0.1.
    assert limiter.limit(-1.0, 0.1) == pytest.approx(-0.175)


def test_negative_velocity_braking_uses_deceleration():
    assert limit_acceleration(0.0, -1.0, 0.1, 1.0, 3.0) == pytest.approx(-0.7)
    assert limit_acceleration(-2.0, -1.0, 0.1, 1.0, 3.0) == pytest.approx(-1.1)


def test_zero_dt_keeps_the_previous_output():
    limiter = SpeedLimiter(1.0, 1.0)
    limiter.reset(0.3)
    assert limiter.limit(1.0, 0.0) == 0.3


def test_absurd_command_is_clamped_by_the_ramp_and_the_velocity_limit():
    limiter = SpeedLimiter(1.0, 100.0)
    assert limiter.limit(1e12, 1.0) == 1.0


def test_jerk_limit_smooths_the_start():
    limiter = SpeedLimiter(10.0, 100.0, max_jerk=10.0)
    out = ramp(limiter, 1.0, 0.1, 3)
    # dv may change by at most jerk * 2 dt^2 = 0.2 per step: 0.2, 0.6, 1.0.
    assert out == pytest.approx([0.2, 0.6, 1.0])
    assert limit_jerk(0.0, 0.0, 0.0, 0.0, 1.0) == 0.0


def test_non_finite_command_is_refused_without_touching_the_history():
    limiter = SpeedLimiter(1.0, 1.0)
    limiter.limit(1.0, 0.1)
    with pytest.raises(ValueError, match='finite'):
        limiter.limit(math.nan, 0.1)
    assert (limiter.v0, limiter.v1) == pytest.approx((0.1, 0.0))


@pytest.mark.parametrize('kwargs', [
    {'max_velocity': 0.0, 'max_acceleration': 1.0},
    {'max_velocity': 1.0, 'max_acceleration': -1.0},
    {'max_velocity': 1.0, 'max_acceleration': 1.0, 'max_deceleration': math.nan},
    {'max_velocity': 1.0, 'max_acceleration': 1.0, 'max_jerk': -1.0},
])
def test_construction_fails_on_non_positive_limits(kwargs):
    with pytest.raises(ValueError):
        SpeedLimiter(**kwargs)


def test_reset_makes_the_next_output_ramp_from_rest():
    limiter = SpeedLimiter(1.0, 0.5)
    ramp(limiter, 1.0, 0.5, 4)
    limiter.reset()
    assert limiter.limit(1.0, 0.1) == pytest.approx(0.05)
