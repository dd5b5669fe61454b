"""The gyro's bias (gyro_bias, through Odometry3D): field events that must not fool it, no ROS.

The sensors are a VN-100 class IMU as the plant models it (docs/plant.md, ``mems_vn100``): white
noise per 50 Hz sample, Gauss-Markov biases of 300 s, wheel encoders with 1e-3 rad/s of noise.
Geometry L = 1.2 m, d = 1.0 m, r = 0.25 m, b = 0.15 m.
"""

import math

import numpy as np
import pytest

from duaxel_control.geometry import Geometry
from duaxel_control.gyro_bias import GyroBias
from duaxel_control.odometry import Odometry3D, OdometryConfig
from duaxel_control.tilt_estimator import GRAVITY

GEOMETRY = Geometry(1.2, 1.0, 0.25, 0.15)
DT = 0.02
L, D, R_WHEEL = 1.2, 1.0, 0.25


class Vn100:
    """Readings of a VN-100 class IMU and the wheel encoders from the true motion."""

    GYRO_WHITE, GYRO_BIAS = 3.1e-4, 4.8e-5
    ACCEL_WHITE, ACCEL_BIAS = 6.9e-3, 3.9e-4
    WHEEL_WHITE, TAU = 1e-3, 300.0

    def __init__(self, seed, gyro_bias=None):
        self.rng = np.random.default_rng(seed)
        self.gyro_bias = (self.rng.normal(0.0, self.GYRO_BIAS, 3) if gyro_bias is None
                          else np.asarray(gyro_bias, dtype=float))
        self.accel_bias = self.rng.normal(0.0, self.ACCEL_BIAS, 3)
        self._normals, self._next = None, 0

    def _draws(self):
        """16 standard normal draws for one sample (drawn in blocks: this runs 30 000 times)."""
        if self._normals is None or self._next == len(self._normals):
            self._normals, self._next = self.rng.standard_normal((4096, 16)), 0
        self._next += 1
        return self._normals[self._next - 1]

    def read(self, dt, rates, roll, pitch, wheel_rates):
        """``(gyro, specific_force, wheel_rates)`` for true body rates and tilt at rest."""
        n = self._draws()
        decay = math.exp(-dt / self.TAU)
        spread = math.sqrt(1 - decay * decay)
        self.gyro_bias = self.gyro_bias * decay + self.GYRO_BIAS * spread * n[0:3]
        self.accel_bias = self.accel_bias * decay + self.ACCEL_BIAS * spread * n[3:6]
        gyro = np.asarray(rates) + self.gyro_bias + self.GYRO_WHITE * n[6:9]
        force = gravity(roll, pitch) + self.accel_bias + self.ACCEL_WHITE * n[9:12]
        wheels = np.asarray(wheel_rates) + self.WHEEL_WHITE * n[12:16]
        return tuple(gyro.tolist()), tuple(force.tolist()), tuple(wheels.tolist())


def gravity(roll, pitch):
    """The specific force at rest at ``roll``/``pitch``, body frame (last row of R_WB)."""
    return GRAVITY * np.array([-math.sin(pitch), math.sin(roll) * math.cos(pitch),
                               math.cos(roll) * math.cos(pitch)])


def body_rates(roll, pitch, roll_rate, pitch_rate, yaw_rate):
    """Body rates ``(p, q, r)`` of ZYX Euler angle rates."""
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    return (roll_rate - yaw_rate * sp, pitch_rate * cr + yaw_rate * cp * sr,
            -pitch_rate * sr + yaw_rate * cp * cr)


def bump(t, start, length, area):
    """A raised-cosine rate from ``start`` over ``length`` s whose integral is ``area``."""
    if not start <= t < start + length:
        return 0.0
    return area / length * (1.0 - math.cos(2 * math.pi * (t - start) / length))


def hand_on_the_rover(t, start=4.0):
    """Euler rates of a nudge by hand: yawed 7.5 deg, pitched 3 deg and set down, 1.5 s."""
    pitch_rate = (bump(t, start, 0.75, math.radians(3.0))
                  - bump(t, start + 0.75, 0.75, math.radians(3.0)))
    return 0.0, pitch_rate, bump(t, start, 1.5, math.radians(7.5))


def calibrate_then_drive(odometry, imu, nudge=None, drive_time=60.0, speed=0.3,
                         hold_at_least=10.0):
    """Stand (held) until calibrated, with an optional ``nudge(t)`` by hand, then drive straight.

    Returns the odometry's yaw less the true yaw after ``drive_time`` s, the messages the
    calibration gave (in order, each once) and the time it was calibrated.
    """
    t, roll, pitch, yaw = 0.0, 0.0, 0.0, 0.0
    messages = []
    calibrated_at = None
    while True:
        roll_rate, pitch_rate, yaw_rate = nudge(t) if nudge else (0.0, 0.0, 0.0)
        rates = body_rates(roll, pitch, roll_rate, pitch_rate, yaw_rate)
        roll, pitch, yaw = roll + roll_rate * DT, pitch + pitch_rate * DT, yaw + yaw_rate * DT
        t += DT
        gyro, force, wheels = imu.read(DT, rates, roll, pitch, (0.0,) * 4)
        odometry.update(DT, wheels, 0.0, 0.0, 0.0, roll, pitch, gyro, force)
        message = odometry.calibration.message
        if not messages or messages[-1] != message:
            messages.append(message)
        if odometry.calibration.calibrated and t >= hold_at_least:
            calibrated_at = t
            imu.bias_at_calibration = imu.gyro_bias.copy()
            break
        assert t < 120.0, messages
    for _ in range(round(drive_time / DT)):
        gyro, force, wheels = imu.read(DT, (0.0, 0.0, 0.0), roll, pitch,
                                       (speed / R_WHEEL,) * 4)
        odometry.update(DT, wheels, 0.0, 0.0, 0.0, roll, pitch, gyro, force)
    return math.remainder(odometry.state.yaw - yaw, math.tau), messages, calibrated_at


# --- start-up calibration ---------------------------------------------------------------------
def test_the_calibration_counts_down_while_the_rover_stands_still():
    bias = GyroBias(OdometryConfig())
    messages = []
    for _ in range(250):
        bias.update(DT, True, (2e-4, 0.0, 0.0), (0.0, 0.0, GRAVITY))
        messages.append(bias.calibration.message)
    assert messages[0] == 'calibrating gyro: keep still, 10 s left'
    assert messages[-1] == 'calibrating gyro: keep still, 5 s left'
    assert not bias.calibrated and bias.bias == (0.0, 0.0, 0.0)


@pytest.mark.parametrize('seed', range(3))
def test_a_hand_on_the_rover_restarts_the_calibration_and_says_so(seed):
    odometry = Odometry3D(GEOMETRY)
    error, messages, calibrated_at = calibrate_then_drive(odometry, Vn100(seed),
                                                          hand_on_the_rover, drive_time=0.0)
    assert messages[0] == 'calibrating gyro: keep still, 10 s left'
    assert 'calibrating gyro: keep still, 6 s left' in messages        # before the nudge
    restart = messages.index('moved during calibration: restarting')
    assert messages[restart + 1] == 'calibrating gyro: keep still, 9 s left'
    assert messages[-1] == 'gyro calibrated'
    # A full still window after the hand let go (at 5.5 s; its last 0.1 s turn at less
    # than the noise).
    assert 15.3 <= calibrated_at <= 16.0
    assert odometry.calibration.restarts >= 1


@pytest.mark.parametrize('seed', range(5))
def test_after_a_nudged_calibration_the_heading_holds_within_half_a_degree(seed):
    # A field case: during the 10 s start-up calibration someone turns the rover by 7.5
    # deg and pitches it by 3 deg by hand; the wheels stay still. Judged from the wheels
    # alone, the nudge was averaged into the bias (z 1.2e-2 rad/s): -46 deg of heading after a
    # minute of straight driving. Now the window restarts once the hand lets go, and the
    # heading carries the turn the gyro saw.
    imu = Vn100(seed)
    odometry = Odometry3D(GEOMETRY)
    error, _, _ = calibrate_then_drive(odometry, imu, hand_on_the_rover)
    assert abs(math.degrees(error)) <= 0.5
    # The bias then, to the white noise left in a 10 s mean (1.4e-5 rad/s) and the bias's
    # own wander within it (1.2e-5 rad/s); driving, x and y keep it (z is tracked).
    estimate = np.array(odometry.state.gyro_bias)
    assert np.max(np.abs(estimate[:2] - imu.bias_at_calibration[:2])) < 6e-5


def test_a_slow_tilt_during_the_calibration_is_caught_by_its_two_halves():
    # 1 deg of pitch over the whole window, 1.7e-3 rad/s: each sample passes the running-mean
    # test (6 sigma is 1.9e-3 rad/s), but the two halves' accelerometer means differ.
    bias = GyroBias(OdometryConfig())
    imu = Vn100(0)
    pitch, rate = 0.0, math.radians(1.0) / 10.0
    for _ in range(500):
        pitch += rate * DT
        gyro, force, _ = imu.read(DT, (0.0, rate, 0.0), 0.0, pitch, (0.0,) * 4)
        bias.update(DT, True, gyro, force)
    assert not bias.calibrated
    assert bias.calibration.restarts >= 1


def test_without_the_start_up_calibration_the_rover_is_free_to_drive_at_once():
    bias = GyroBias(OdometryConfig(startup_calibration=False))
    assert bias.calibrated and bias.calibration.message == 'gyro calibrated'


# --- zero-velocity updates ----------------------------------------------------------------------
def test_a_later_standstill_updates_the_bias_and_a_disturbed_one_is_rolled_back():
    bias = GyroBias(OdometryConfig())
    for _ in range(500):
        bias.update(DT, True, (0.0, 0.0, 1e-4), None)
    assert bias.calibrated and bias.bias[2] == pytest.approx(1e-4)
    bias.update(DT, False, (0.0, 0.0, 0.0), None)            # drives off, then stops
    for _ in range(500):                                      # the bias moved to 2e-4
        bias.update(DT, True, (0.0, 0.0, 2e-4), None)
    # 10 s at gain dt / 10 s, less the 0.5 s not committed yet: 1 - exp(-9.5 / 10) of it.
    assert bias.bias[2] == pytest.approx(1e-4 + 1e-4 * (1 - math.exp(-9.5 / 10)), rel=1e-2)
    before = bias.bias
    for _ in range(20):                                       # 0.4 s, then a hand
        bias.update(DT, True, (0.0, 0.0, 2e-4), None)
    assert not bias.update(DT, True, (0.0, 0.0, 0.05), None)
    # The samples of the last 0.5 s before the disturbance were never committed.
    assert bias.bias == pytest.approx(before, abs=2e-6)


# --- yaw tracking that slip cannot drag -------------------------------------------------------
def steady_turn(radius, yaw_rate):
    rho = math.hypot(radius, L / 2)
    steer = math.atan2(L / 2, radius)
    left, right = yaw_rate * (rho - D / 2) / R_WHEEL, yaw_rate * (rho + D / 2) / R_WHEEL
    return -steer, steer, (left, right, left, right)


def turn_with_slip(slip, tracking, seconds=600.0, seed=0, checks=(60.0, 300.0, 600.0)):
    """Heading errors (rad) at ``checks`` of a steady R = 2 m, 0.3 m/s turn, and the estimator.

    The rover calibrates standing, then turns with its wheels spinning ``slip`` faster than
    they roll.
    """
    yaw_rate = 0.3 / 2.0
    steer_rear, steer_front, rates = steady_turn(2.0, yaw_rate)
    imu = Vn100(seed)
    config = OdometryConfig(gyro_bias_tracking_time=300.0 if tracking else math.inf)
    odometry = Odometry3D(GEOMETRY, config)
    for _ in range(501):
        gyro, force, wheels = imu.read(DT, (0.0, 0.0, 0.0), 0.0, 0.0, (0.0,) * 4)
        odometry.update(DT, wheels, steer_rear, steer_front, 0.0, 0.0, 0.0, gyro, force)
    assert odometry.calibration.calibrated
    yaw0 = odometry.state.yaw
    errors = {}
    for k in range(1, round(seconds / DT) + 1):
        gyro, force, wheels = imu.read(DT, (0.0, 0.0, yaw_rate), 0.0, 0.0,
                                       tuple(w * (1 + slip) for w in rates))
        state = odometry.update(DT, wheels, steer_rear, steer_front, 0.0, 0.0, 0.0, gyro,
                                force)
        t = round(k * DT, 9)
        if t in checks:
            errors[t] = abs(math.remainder(state.yaw - yaw0 - yaw_rate * t, math.tau))
    return errors, odometry.gyro_bias


@pytest.mark.sim  # minutes of simulated driving
@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_creeping_offset_at_standstills_is_learnt_no_farther_than_the_datasheet_bound(seed):
    # A still gyro whose offset creeps by 3e-5 rad/s every second (x up, z down): each sample
    # stays in the still test's band around the estimate, so the zero-velocity updates follow
    # it; in 20 min it reached 0.036 rad/s. The estimate stays within gyro_turn_on_bias (0.01
    # rad/s, the class's power-on bias) on every axis, and holds there.
    config = OdometryConfig()
    bias = GyroBias(config)
    sensor = Vn100(seed)
    for _ in range(500):
        gyro, force, _ = sensor.read(DT, (0.0, 0.0, 0.0), 0.0, 0.0, (0.0,) * 4)
        bias.update(DT, True, gyro, force)
    assert bias.calibrated
    largest = 0.0
    for k in range(round(1200 / DT)):
        creep = 3e-5 * DT * k
        gyro, force, _ = sensor.read(DT, (creep, 0.0, -creep), 0.0, 0.0, (0.0,) * 4)
        bias.update(DT, True, gyro, force)
        largest = max(largest, *map(abs, bias.bias))
    assert largest <= config.gyro_turn_on_bias
    assert bias.bias[0] == config.gyro_turn_on_bias
    assert bias.bias[2] == -config.gyro_turn_on_bias


@pytest.mark.sim  # minutes of simulated driving
@pytest.mark.parametrize('slip', [0.01, 0.05])
def test_a_steady_slip_in_a_turn_never_makes_the_tracking_worse_than_none(slip):
    # The wheels spinning 1 % faster than they roll (loose ground, a side slope) tell a yaw
    # rate 1 % too high, 1.5e-3 rad/s here, 30 times what the gyro's bias can move. Followed
    # as if it were bias (a plain average over 300 s), it made the heading 0.53 / 9.7 / 29.5
    # deg wrong at 60 / 300 / 600 s (5 %: 148 deg at 600 s), against 0.06 / 0.28 / 0.56 deg
    # without tracking. Every window now lies outside the bias's possible excursion: refused.
    tracked, bias = turn_with_slip(slip, tracking=True)
    untracked, _ = turn_with_slip(slip, tracking=False)
    for t in (60.0, 300.0, 600.0):
        assert tracked[t] <= untracked[t] + 1e-9, (t, tracked[t], untracked[t])
    # 60 windows of 10 s: 58 judged (the last 2 still within the 30 s horizon), all refused.
    assert bias.windows_accepted == 0 and bias.windows_refused == 58


@pytest.mark.sim  # minutes of simulated driving
def test_a_bias_that_wanders_after_the_calibration_is_still_tracked_from_the_wheels():
    # No slip, the gyro's own Gauss-Markov bias (4.8e-5 rad/s over 300 s) wandering for 10
    # minutes after the calibration: the wheels see it, and the tracking keeps most of it out
    # of the heading (where the bias stayed put, tracking can only add its windows' noise:
    # a few hundredths of a degree).
    tracked, untracked = [], []
    for seed in range(4):
        errors, bias = turn_with_slip(0.0, tracking=True, seed=seed, checks=(600.0,))
        tracked.append(errors[600.0])
        untracked.append(turn_with_slip(0.0, tracking=False, seed=seed, checks=(600.0,))[0][600.0])
        assert bias.windows_accepted >= 55
        assert tracked[-1] < untracked[-1] + math.radians(0.05)
    assert sum(tracked) < 0.5 * sum(untracked)
