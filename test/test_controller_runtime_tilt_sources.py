"""The IMU's tilt sources cross-checked: the four ways tipping detection was delayed or bypassed.

Each case drives the ROS-free runtime with a VN-100 class IMU (test_gyro_bias.Vn100; its AHRS
orientation carries the 0.5 deg static bias and the 0.05 deg noise of ``mems_vn100``) and one
fault that used to delay or bypass the tipping stop, with the figure the stop must meet.
Several seeds; a healthy IMU on a fast roll raises nothing.
"""

import math

import numpy as np
import pytest

from duaxel_control.controller_runtime import ControllerRuntime, ERROR, OK, WARN
from duaxel_control.parameters import CONTROLLER
from test_controller_runtime import imu, joint_state, PERIOD_NS
from test_gyro_bias import body_rates, Vn100

DT = PERIOD_NS / 1e9
AHRS_BIAS, AHRS_NOISE = math.radians(0.5), math.radians(0.05)
STOPPED = (0.0,) * 4


def roll_quaternion(roll, pitch=0.0):
    """``[x, y, z, w]`` of ZYX roll and pitch (no yaw)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return (sr * cp, cr * sp, -sr * sp, cr * cp)


class Rover:
    """The runtime on a rover whose wheels follow their command; the IMU a VN-100's.

    ``roll_rate(t)``: the true roll rate (rad/s); the faults replace one of the readings.
    """

    def __init__(self, seed=0, **values):
        self.runtime = ControllerRuntime(CONTROLLER.build({
            **CONTROLLER.defaults(), 'control_trigger': 'manual',
            'odom_startup_calibration': False, **values}))
        self.sensor = Vn100(seed)
        self.rng = np.random.default_rng(seed + 100)
        self.ahrs_bias = self.rng.normal(0.0, AHRS_BIAS, 2)
        self.t = 0
        self.wheels = (0.0,) * 4
        self.roll = 0.0

    def period(self, twist=(0.4, 0.0), roll_rate=0.0, gyro=None, force=None, ahrs_roll=None):
        received, self.t = self.t, self.t + PERIOD_NS
        self.roll += roll_rate * DT
        rates = body_rates(self.roll, 0.0, roll_rate, 0.0, 0.0)
        true_gyro, true_force, wheels = self.sensor.read(DT, rates, self.roll, 0.0, self.wheels)
        noise = self.rng.normal(0.0, AHRS_NOISE, 2)
        reported_roll = self.roll if ahrs_roll is None else ahrs_roll
        q = roll_quaternion(reported_roll + self.ahrs_bias[0] + noise[0],
                            self.ahrs_bias[1] + noise[1])
        runtime = self.runtime
        runtime.receive_twist(received, *twist)
        runtime.receive_joint_state(received, joint_state(
            self.t, velocities=(0.0, 0.0, 0.0, *wheels)))
        runtime.receive_imu(received, imu(self.t, true_gyro if gyro is None else gyro,
                                          true_force if force is None else force, q))
        output = runtime.step(self.t)
        assert all(math.isfinite(v) for v in output.command)
        self.wheels = output.command
        return output

    def drive(self, seconds, **fault):
        return [self.period(**fault) for _ in range(round(seconds / DT))]


def first(outputs, wanted):
    """Seconds until the first output for which ``wanted`` holds (None: never)."""
    return next((k * DT for k, out in enumerate(outputs, 1) if wanted(out)), None)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_healthy_imu_on_a_fast_roll_raises_nothing(seed):
    rover = Rover(seed)
    rover.drive(3.0)
    outputs = rover.drive(1.0, roll_rate=0.6) + rover.drive(3.0)     # to 0.6 rad and hold
    assert all(out.level == OK for out in outputs), {out.message for out in outputs}
    assert rover.runtime.tilt_disagreement < 0.05


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_gyro_that_dies_while_the_rover_rolls_over_stops_it_before_max_tilt(seed):
    # The gyro reads 0 while the body rolls at 0.6 rad/s towards 1.2 rad; the AHRS and the
    # accelerometer agree on the roll. The fused tilt lags behind them (the gyro says no
    # motion): the disagreement stops the rover before the true roll reaches max_tilt, at
    # 1.33 s; beyond it, the two trustworthy sources say tipping.
    rover = Rover(seed)
    rover.drive(3.0)
    outputs = rover.drive(2.0, roll_rate=0.6, gyro=(0.0, 0.0, 0.0))
    stop = first(outputs, lambda out: out.level == ERROR)
    assert stop is not None and stop <= 1.1           # true roll at most 0.66 rad
    assert 'tilt sources disagree' in outputs[round(stop / DT) - 1].message
    assert all(out.command == STOPPED for out in outputs[round(stop / DT) - 1:])
    assert 'tipping: ahrs tilt' in outputs[-1].message or \
        'tipping: accelerometer tilt' in outputs[-1].message


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_gyro_offset_at_a_standstill_is_not_learnt_and_stops_the_rover(seed):
    # 0.14 rad/s on the gyro's x axis while the rover stands: 14 times the datasheet's
    # turn-on bias. The odometry's standstill bias stays within the datasheet bound
    # (gyro_turn_on_bias 0.01 rad/s), the tilt filter's own within its max_bias; the fused
    # tilt runs ahead of the AHRS and the accelerometer (towards 0.14 rad/s x 5 s) and the
    # rover is stopped within 3.5 s, instead of driving on the roll compensation of a 0.6 rad
    # roll.
    rover = Rover(seed)
    rover.drive(3.0, twist=(0.0, 0.0))
    offset = []
    for _ in range(round(10.0 / DT)):
        rates = rover.sensor.gyro_bias + (0.14, 0.0, 0.0)
        offset.append(rover.period(twist=(0.0, 0.0), gyro=tuple(rates.tolist())))
    stop = first(offset, lambda out: out.level == ERROR)
    assert stop is not None and stop <= 3.5
    assert 'tilt sources disagree: fused' in offset[round(stop / DT) - 1].message
    odometry = rover.runtime.odometry
    turn_on_bias = odometry.config.gyro_turn_on_bias
    assert max(abs(b) for b in odometry.gyro_bias.bias) <= turn_on_bias
    assert max(abs(b) for b in rover.runtime.tilt.estimator.bias) <= 0.01
    driving = [rover.period(twist=(0.4, 0.0), gyro=tuple(
        (rover.sensor.gyro_bias + (0.14, 0.0, 0.0)).tolist())) for _ in range(100)]
    assert all(out.command == STOPPED and out.level == ERROR for out in driving)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_an_ahrs_claiming_a_roll_the_other_sources_deny_is_refused(seed):
    # The AHRS says 1.2 rad of roll, the gyro and accelerometer say level: outvoted, it does
    # not count as tipping, and the disagreement stops the rover within 0.2 s.
    rover = Rover(seed)
    rover.drive(3.0)
    outputs = rover.drive(1.0, ahrs_roll=1.2)
    stop = first(outputs, lambda out: out.level == ERROR)
    assert stop is not None and stop <= 0.2
    message = outputs[-1].message
    assert 'tilt sources disagree: ahrs roll 1.' in message and 'tipping' not in message
    assert 'against fused' in message and 'and accelerometer' in message
    assert all(out.command == STOPPED for out in outputs[round(stop / DT) - 1:])


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_a_saturated_accelerometer_with_gyro_drift_is_reported_then_stopped(seed):
    # The accelerometer reads 3 g (gated out: the fused tilt rests on the gyro) and the gyro
    # drifts by 0.1 rad/s. The gated-out time is on /diagnostics and a WARN after 2 s; the
    # fused tilt leaves the AHRS behind: a WARN within 1.6 s, the stop within 3.6 s (the
    # fused tilt at 0.36 rad), long before the false tipping at 8 s.
    rover = Rover(seed)
    rover.drive(3.0)
    outputs = []
    for _ in range(round(5.0 / DT)):
        rates = rover.sensor.gyro_bias + (0.1, 0.0, 0.0)
        outputs.append(rover.period(gyro=tuple(rates.tolist()), force=(0.0, 0.0, 3 * 9.80665)))
        if len(outputs) == round(2.5 / DT):
            values = rover.runtime.diagnostic_values(rover.t)
            assert 2.4 <= values['accelerometer_gated_time'] <= 2.5
    warn = first(outputs, lambda out: out.level == WARN and 'tilt sources disagree' in
                 out.message)
    gated = first(outputs, lambda out: 'accelerometer gated out for' in out.message)
    stop = first(outputs, lambda out: out.level == ERROR)
    assert warn is not None and warn <= 1.6
    assert gated is not None and 2.0 <= gated <= 2.1
    assert stop is not None and stop <= 3.6
    assert 'tilt sources disagree: ahrs' in outputs[round(stop / DT) - 1].message
    assert not any('tipping' in out.message for out in outputs)


# --- tilt_source: orientation (the AHRS primary, the fused tilt and the accelerometer beside)
@pytest.mark.parametrize('seed', [0, 1, 2])
def test_with_the_ahrs_primary_a_healthy_imu_on_a_fast_roll_raises_nothing(seed):
    rover = Rover(seed, tilt_source='orientation')
    rover.drive(3.0)
    outputs = rover.drive(1.0, roll_rate=0.6) + rover.drive(3.0)
    assert all(out.level == OK for out in outputs), {out.message for out in outputs}
    assert rover.runtime.tilt_source == 'imu'
    assert 0.0 < rover.runtime.tilt_disagreement < 0.05         # the check runs


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_with_the_ahrs_primary_a_gyro_that_dies_during_a_roll_stops_before_max_tilt(seed):
    # The body rolls at 0.6 rad/s towards 1.2 rad, the gyro reads 0: the AHRS (driven on)
    # and the accelerometer agree, the fused tilt lags. The disagreement stops the rover
    # before the AHRS's own tilt reaches max_tilt (1.33 s), as with tilt_source: fused.
    rover = Rover(seed, tilt_source='orientation')
    rover.drive(3.0)
    outputs = rover.drive(2.0, roll_rate=0.6, gyro=(0.0, 0.0, 0.0))
    stop = first(outputs, lambda out: out.level == ERROR)
    assert stop is not None and stop <= 1.1
    assert 'tilt sources disagree: fused' in outputs[round(stop / DT) - 1].message
    assert all(out.command == STOPPED for out in outputs[round(stop / DT) - 1:])
    assert 'tipping: ahrs tilt' in outputs[-1].message


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_with_the_ahrs_primary_an_ahrs_claiming_a_roll_the_others_deny_is_refused(seed):
    # The AHRS, the tilt the controller drives on, says 1.2 rad while the gyro and the
    # accelerometer say level: the wheels stop at once and stay stopped; once the filtered
    # difference says who is wrong, the AHRS is outvoted (not tipping) and refused by name.
    rover = Rover(seed, tilt_source='orientation')
    rover.drive(3.0)
    outputs = rover.drive(1.0, ahrs_roll=1.2)
    assert all(out.command == STOPPED and out.level == ERROR for out in outputs)
    message = outputs[-1].message
    assert 'tilt sources disagree: ahrs roll 1.' in message and 'tipping' not in message
    assert 'against fused' in message and 'and accelerometer' in message
    recovered = rover.drive(2.0)
    assert recovered[-1].level == OK and recovered[-1].command != STOPPED


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_with_the_ahrs_primary_a_gyro_offset_warns_then_stops(seed):
    # A 0.14 rad/s offset on the gyro while standing: the controller drives on the AHRS
    # (which stays right), the fused tilt runs ahead of it and of the accelerometer: a WARN,
    # then the stop, as with tilt_source: fused (a gyro that wrong also corrupts the odometry).
    rover = Rover(seed, tilt_source='orientation')
    rover.drive(3.0, twist=(0.0, 0.0))
    outputs = [rover.period(twist=(0.0, 0.0), gyro=tuple(
        (rover.sensor.gyro_bias + (0.14, 0.0, 0.0)).tolist())) for _ in range(round(10 / DT))]
    warn = first(outputs, lambda out: out.level == WARN and 'tilt sources disagree' in
                 out.message)
    stop = first(outputs, lambda out: out.level == ERROR)
    assert warn is not None and stop is not None and warn < stop <= 3.5
    assert 'tilt sources disagree: fused' in outputs[round(stop / DT) - 1].message
