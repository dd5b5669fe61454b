"""Body roll and pitch from the gyro and the accelerometer (tilt_estimator), no ROS."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from duaxel_control.kinematics import rotation_zyx
from duaxel_control.tilt_estimator import (body_acceleration, euler_rates, GRAVITY,
                                           gravity_tilt, ImuOdometryPairing, TiltEstimator)

DT = 0.02


def at_rest(roll, pitch):
    """The specific force an accelerometer at rest reads at ``roll``/``pitch`` (body frame)."""
    return tuple(rotation_zyx(roll, pitch, 0.3).T @ np.array([0.0, 0.0, GRAVITY]))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6))
def test_any_static_tilt_is_recovered_from_the_accelerometer_alone(roll, pitch):
    got = gravity_tilt(at_rest(roll, pitch))
    assert got == pytest.approx((roll, pitch), abs=1e-12)


def test_level_and_still_the_estimate_ignores_a_biased_orientation():
    tilt = TiltEstimator()
    for _ in range(50):
        estimate = tilt.update(DT, (0.01, -0.02), (0.0, 0.0, 0.0), at_rest(0.0, 0.0))
    assert (estimate.roll, estimate.pitch) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert estimate.source == 'fused'


def test_a_static_tilt_is_recovered_at_once_and_held():
    tilt = TiltEstimator()
    first = tilt.update(0.0, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.2, -0.1))
    assert (first.roll, first.pitch) == pytest.approx((0.2, -0.1), abs=1e-9)
    for _ in range(500):
        estimate = tilt.update(DT, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.2, -0.1))
    assert (estimate.roll, estimate.pitch) == pytest.approx((0.2, -0.1), abs=1e-9)


def test_a_roll_rate_is_followed_by_the_gyro_without_lag():
    """Rolling at 0.5 rad/s, the accelerometer agreeing: the estimate is the true roll."""
    tilt = TiltEstimator(time_constant=5.0)
    tilt.update(0.0, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.0, 0.0))
    for k in range(1, 41):
        estimate = tilt.update(DT, (0.0, 0.0), (0.5, 0.0, 0.0), at_rest(0.5 * k * DT, 0.0))
    assert estimate.roll == pytest.approx(0.4, abs=1e-9)


def test_the_gyro_carries_the_tilt_when_the_accelerometer_disagrees_with_it():
    """A tilt the accelerometer does not see moves the estimate only at the time constant.

    (The blend alone: the bias term, which such a disagreement would start, is off.)
    """
    tilt = TiltEstimator(time_constant=5.0, max_bias=0.0)
    for _ in range(int(5.0 / DT)):                       # past the running-mean start
        tilt.update(DT, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.0, 0.0))
    for _ in range(10):                                  # 0.2 s of a wrong accelerometer
        estimate = tilt.update(DT, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.1, 0.0))
    assert estimate.roll == pytest.approx(0.1 * (1 - (1 - DT / 5.0) ** 10), rel=1e-9)


def test_a_sample_far_from_one_g_is_not_used():
    tilt = TiltEstimator(accel_gate=0.5)
    tilt.update(0.0, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.0, 0.0))
    bump = (3.0, 0.0, GRAVITY + 2.0)                     # a wheel dropping off an edge
    estimate = tilt.update(DT, (0.0, 0.0), (0.1, 0.0, 0.0), bump)
    assert estimate.source == 'gyro'
    assert estimate.roll == pytest.approx(0.1 * DT, abs=1e-12)
    assert estimate.pitch == pytest.approx(0.0, abs=1e-12)


def test_the_body_acceleration_is_taken_out_of_the_accelerometer():
    """Braking at 2 m/s^2 on level ground: without the correction the tilt would be 0.2 rad."""
    tilt = TiltEstimator()
    braking = (-2.0, 0.0, 0.0)
    force = tuple(np.array(at_rest(0.0, 0.0)) + braking)
    for _ in range(20):
        estimate = tilt.update(DT, (0.0, 0.0), (0.0, 0.0, 0.0), force, braking)
    assert (estimate.roll, estimate.pitch) == pytest.approx((0.0, 0.0), abs=1e-12)
    uncorrected = TiltEstimator().update(0.0, (0.0, 0.0), (0.0, 0.0, 0.0), force)
    assert uncorrected.pitch == pytest.approx(math.atan2(2.0, GRAVITY), abs=1e-12)


@pytest.mark.parametrize('dt', [0.0, -0.02, 0.6])
def test_a_gap_or_a_clock_going_back_restarts_from_the_accelerometer(dt):
    tilt = TiltEstimator(max_gap=0.5)
    tilt.update(0.0, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.0, 0.0))
    estimate = tilt.update(dt, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.3, 0.1))
    assert (estimate.roll, estimate.pitch) == pytest.approx((0.3, 0.1), abs=1e-12)


def test_without_a_gyro_each_sample_is_the_accelerometers_own():
    tilt = TiltEstimator()
    tilt.update(DT, (0.0, 0.0), None, at_rest(0.1, 0.0))
    estimate = tilt.update(DT, (0.0, 0.0), None, at_rest(0.2, 0.0))
    assert estimate.source == 'accelerometer'
    assert estimate.roll == pytest.approx(0.2, abs=1e-12)


def test_with_nothing_but_the_orientation_it_is_passed_through():
    tilt = TiltEstimator()
    estimate = tilt.update(DT, (0.05, -0.01), (0.0, 0.0, 0.0), None)
    assert estimate == (0.05, -0.01, 'imu')


def test_body_acceleration_adds_the_centripetal_term():
    # 0.5 m/s forward turning at 1 rad/s: 0.5 m/s^2 towards the centre (+y), plus dv/dt.
    a = body_acceleration((0.5, 0.0, 0.0), (0.0, 0.0, 1.0), (0.4, 0.0, 0.0), 0.1)
    assert a == pytest.approx((1.0, 0.5, 0.0), abs=1e-12)
    assert body_acceleration((0.5, 0.0, 0.0), (0.0, 0.0, 0.0), None, 0.1) == (0.0, 0.0, 0.0)


def test_euler_rates_match_a_finite_difference_of_the_rotation():
    roll, pitch, yaw = 0.3, -0.2, 0.5
    body_rates = np.array([0.1, -0.2, 0.3])
    h = 1e-6
    rotation = rotation_zyx(roll, pitch, yaw)
    # R(t + h) = R(t) exp([omega] h): read the Euler angles back.
    wx, wy, wz = body_rates * h
    skew = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    later = rotation @ (np.eye(3) + skew + skew @ skew / 2)
    roll_later = math.atan2(later[2, 1], later[2, 2])
    pitch_later = -math.asin(later[2, 0])
    rates = euler_rates(roll, pitch, tuple(body_rates))
    assert rates == pytest.approx(((roll_later - roll) / h, (pitch_later - pitch) / h), rel=1e-4)


def test_with_a_vn100_class_imu_the_error_stays_within_its_budget():
    """White accelerometer and gyro noise and a gyro bias (mems_vn100), rolling back and forth.

    The gyro reads the mean rate over each interval (a delta-angle output, as the plant's).
    Budget: gyro bias x time constant (4.8e-5 x 5 = 2.4e-4 rad) + the white noise left (the
    accelerometer's averaged over 2 tau f samples, 7e-4 / sqrt(500) = 3e-5 rad, and the gyro's
    random walk over tau, 3.1e-4 DT sqrt(tau / (2 DT)) = 7e-5 rad), well below the AHRS's
    8.7e-3 rad.
    """
    rng = np.random.default_rng(4)
    tilt = TiltEstimator(time_constant=5.0)
    bias = np.array([4.8e-5, -4.8e-5, 4.8e-5])
    errors = []
    for k in range(int(60.0 / DT)):
        t = k * DT
        roll = 0.1 * math.sin(0.5 * t)
        rate = (roll - 0.1 * math.sin(0.5 * (t - DT))) / DT
        gyro = tuple(np.array([rate, 0.0, 0.0]) + bias + rng.normal(0.0, 3.1e-4, 3))
        force = tuple(np.array(at_rest(roll, 0.02)) + rng.normal(0.0, 6.9e-3, 3))
        estimate = tilt.update(DT if k else 0.0, (0.0, 0.0), gyro, force)
        if t > 20.0:
            errors.append((estimate.roll - roll, estimate.pitch - 0.02))
    errors = np.abs(np.array(errors))
    assert errors.max() < 2.4e-4 + 4 * (3e-5 + 7e-5)     # bias x tau + 4 sigma of noise
    assert errors.max() < 8.7e-3 / 10


def test_bad_settings_are_refused():
    for kwargs in ({'time_constant': 0.0}, {'accel_gate': -1.0}, {'max_gap': math.inf}):
        with pytest.raises(ValueError, match='must be a finite number > 0'):
            TiltEstimator(**kwargs)


def test_the_pairing_takes_out_the_acceleration_of_the_odometry_step_the_sample_spans():
    """Speeding up at 0.5 m/s^2: the accelerometer's mean over a step, less the odometry's.

    The previous sample spans the odometry's latest step when the odometry has not yet run on
    this one's interval (a control step follows the IMU).
    """
    pairing = ImuOdometryPairing()
    ms = 1_000_000
    level = at_rest(0.0, 0.0)
    speeding = tuple(np.array(level) + (0.5, 0.0, 0.0))
    pairing.update(0, (0.0, 0.0), (0.0, 0.0, 0.0), level)
    pairing.odometry_step(0, (0.0, 0.0, 0.0))
    # One odometry step only: its acceleration is not known yet, the gyro carries the tilt.
    assert pairing.update(20 * ms, (0.0, 0.0), (0.0, 0.0, 0.0), speeding).source == 'gyro'
    pairing.odometry_step(20 * ms, (0.01, 0.0, 0.0))                  # 0.5 m/s^2 over 20 ms
    estimate = pairing.update(40 * ms, (0.0, 0.0), (0.0, 0.0, 0.0), level)
    assert (estimate.roll, estimate.pitch) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_the_pairing_gives_the_orientation_without_an_accelerometer():
    pairing = ImuOdometryPairing()
    pairing.update(0, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.1, 0.0))
    assert pairing.update(20_000_000, (0.03, 0.01), (0.0, 0.0, 0.0), None) == (0.03, 0.01, 'imu')


# --- a gyro bias that changes after the calibration ------------------------------------------
def drive_with_bias_step(max_bias, seconds=120.0, step=(1e-3, -1e-3), seed=5):
    """Roll and pitch errors (rad, per sample) rolling gently with an x/y bias step at 10 s."""
    rng = np.random.default_rng(seed)
    tilt = TiltEstimator(time_constant=5.0, max_bias=max_bias)
    errors = []
    for k in range(int(seconds / DT)):
        t = k * DT
        roll, pitch = 0.05 * math.sin(0.3 * t), 0.03 + 0.02 * math.sin(0.2 * t)
        roll_rate = 0.05 * 0.3 * math.cos(0.3 * t)
        pitch_rate = 0.02 * 0.2 * math.cos(0.2 * t)
        # body rates of these Euler rates (no yaw): p = phi_dot, q = theta_dot cos(phi)
        rates = np.array([roll_rate, pitch_rate * math.cos(roll), -pitch_rate * math.sin(roll)])
        bias = np.array([*step, 0.0]) if t >= 10.0 else np.zeros(3)
        gyro = tuple(rates + bias + rng.normal(0.0, 3.1e-4, 3))
        force = tuple(np.array(at_rest(roll, pitch)) + rng.normal(0.0, 6.9e-3, 3))
        estimate = tilt.update(DT if k else 0.0, (0.0, 0.0), gyro, force)
        errors.append((estimate.roll - roll, estimate.pitch - pitch))
    return np.abs(np.array(errors)), tilt


def test_an_x_y_gyro_bias_step_after_the_calibration_is_tracked_out_of_the_tilt():
    # A 1e-3 rad/s step of the x and y bias at 10 s (20 times the in-run stability). The blend
    # alone holds the estimate bias x tau = 5e-3 rad off for as long as the step lasts; the
    # bias term follows it with a time constant of 2 tau (10 s): at most 0.74 bias tau on the
    # way, and after a minute the error is the noise's again.
    untracked, _ = drive_with_bias_step(max_bias=0.0)
    tracked, tilt = drive_with_bias_step(max_bias=0.01)
    late = slice(int(90.0 / DT), None)                     # 80 s after the step
    assert untracked[late].min() > 0.8 * 1e-3 * 5.0
    assert tracked[late].max() < 3e-4
    assert tracked.max() < 0.8 * 1e-3 * 5.0
    assert tilt.bias == pytest.approx((1e-3, -1e-3), abs=5e-5)


def test_the_tracked_bias_is_clamped_and_rebased_when_the_correction_upstream_moves():
    tracked, tilt = drive_with_bias_step(max_bias=5e-4)
    assert tilt.bias == (5e-4, -5e-4)                        # held at the clamp
    tilt.rebase_bias((2e-4, -2e-4))                          # the odometry found 2e-4 of it
    assert tilt.bias == pytest.approx((3e-4, -3e-4), abs=1e-12)


# --- IMU stamps ---------------------------------------------------------------------------------
@pytest.mark.parametrize('repeat', ['duplicated', 'backward'])
def test_a_repeated_or_older_stamp_is_skipped_and_the_filter_keeps_its_state(repeat):
    # Before, the filter restarted from that one accelerometer sample: 7.7e-4 rad of error
    # (from 7.9e-5), 6.4e-2 rad under 0.3 m/s^2 of vibration.
    rng = np.random.default_rng(2)
    pairing = ImuOdometryPairing()
    ms = 1_000_000
    truth = (0.1, -0.05)

    def sample(stamp_ms, vibration=0.0):
        force = np.array(at_rest(*truth)) + rng.normal(0.0, 6.9e-3 + vibration, 3)
        return pairing.update(stamp_ms * ms, (0.0, 0.0), (0.0, 0.0, 0.0), tuple(force))
    for k in range(500):
        settled = sample(20 * k)
    stamp = 20 * 499 if repeat == 'duplicated' else 20 * 497
    skipped = sample(stamp, vibration=0.3)
    assert skipped == settled and pairing.skipped_stamps == 1
    after = sample(20 * 500)
    assert abs(after.roll - truth[0]) < 2e-4 and abs(after.pitch - truth[1]) < 2e-4


def test_a_stamp_far_behind_is_a_new_timeline_and_restarts_the_filter():
    pairing = ImuOdometryPairing()
    for k in range(100):
        pairing.update(10_000_000_000 + 20_000_000 * k, (0.0, 0.0), (0.0, 0.0, 0.0),
                       at_rest(0.0, 0.0))
    restarted = pairing.update(20_000_000, (0.0, 0.0), (0.0, 0.0, 0.0), at_rest(0.2, 0.0))
    assert restarted.roll == pytest.approx(0.2, abs=1e-12)
    assert pairing.skipped_stamps == 0
