"""The controller's start-up hold for the gyro calibration, and the IMU's field events, no ROS.

The runtime gets plain message objects as the node would pass them (test_controller_runtime.py
has the loop's conventions); the IMU is a VN-100 class one (test_gyro_bias.Vn100).
"""

import math
from types import SimpleNamespace as Msg

import pytest

from duaxel_control.controller_runtime import ControllerRuntime, ERROR, OK, WARN
from duaxel_control.parameters import CONTROLLER
from test_controller_runtime import imu, joint_state, PERIOD_NS
from test_gyro_bias import body_rates, hand_on_the_rover, Vn100


class StillRover:
    """The runtime on a rover whose wheels follow their command, its IMU a VN-100's."""

    def __init__(self, seed=0, **values):
        self.runtime = ControllerRuntime(CONTROLLER.build({
            **CONTROLLER.defaults(), 'control_trigger': 'manual', **values}))
        self.sensor = Vn100(seed)
        self.t = 0
        self.wheels = (0.0,) * 4
        self.roll = self.pitch = self.yaw = 0.0

    def period(self, twist=(0.3, 0.0), nudge=None, stamp_ns=None):
        received, self.t = self.t, self.t + PERIOD_NS
        euler_rates = nudge(self.t / 1e9) if nudge else (0.0, 0.0, 0.0)
        rates = body_rates(self.roll, self.pitch, *euler_rates)
        self.roll += euler_rates[0] * PERIOD_NS / 1e9
        self.pitch += euler_rates[1] * PERIOD_NS / 1e9
        self.yaw += euler_rates[2] * PERIOD_NS / 1e9
        gyro, force, wheels = self.sensor.read(PERIOD_NS / 1e9, rates, self.roll, self.pitch,
                                               self.wheels)
        runtime = self.runtime
        runtime.receive_twist(received, *twist)
        runtime.receive_joint_state(received, joint_state(
            self.t, velocities=(0.0, 0.0, 0.0, *wheels)))
        runtime.receive_imu(received, imu(self.t if stamp_ns is None else stamp_ns, gyro, force))
        output = runtime.step(self.t)
        self.wheels = output.command
        return output


def test_the_wheels_are_held_while_the_gyro_calibrates_and_the_status_counts_down():
    rover = StillRover()
    outputs = [rover.period() for _ in range(600)]
    held = [k for k, out in enumerate(outputs) if out.command == (0.0,) * 4]
    assert held == list(range(len(held))) and 500 <= len(held) <= 502     # 10 s, then drives
    assert outputs[0].level == WARN
    assert outputs[0].message == 'calibrating gyro: keep still, 10 s left: wheels held'
    assert outputs[250].message == 'calibrating gyro: keep still, 5 s left: wheels held'
    assert outputs[-1].level == OK and outputs[-1].command[0] > 0.5
    values = rover.runtime.diagnostic_values(rover.t)
    assert values['gyro_calibration'] == 'gyro calibrated'
    assert values['gyro_calibration_restarts'] == 0


def test_a_hand_on_the_rover_during_the_calibration_restarts_it_and_the_hold():
    rover = StillRover(seed=1)
    outputs = [rover.period(nudge=hand_on_the_rover) for _ in range(1000)]
    messages = [out.message for out in outputs]
    assert 'moved during calibration: restarting: wheels held' in messages
    first_drive = next(k for k, out in enumerate(outputs) if out.command != (0.0,) * 4)
    # The hand let go at 5.5 s: a whole still window after it, then the rover drives.
    assert 15.3 <= first_drive * PERIOD_NS / 1e9 <= 16.1
    assert rover.runtime.diagnostic_values(rover.t)['gyro_calibration_restarts'] >= 1
    # The heading carries the turn by hand (7.5 deg), not a bias made of it.
    assert math.degrees(rover.runtime.odometry.state.yaw) == pytest.approx(7.5, abs=0.2)


def test_without_the_start_up_calibration_the_rover_drives_at_once():
    rover = StillRover(odom_startup_calibration=False)
    outputs = [rover.period() for _ in range(5)]
    assert outputs[-1].level == OK and outputs[-1].command[0] > 0.0


def test_a_noiseless_simulated_imu_at_rest_lets_the_rover_drive():
    # Identity orientation, all-zero covariances, no rotation, gravity on the accelerometer:
    # refused before as "a default Imu message", so the wheels never turned.
    runtime = ControllerRuntime(CONTROLLER.build({**CONTROLLER.defaults(),
                                                  'control_trigger': 'manual'}))
    zero = Msg(x=0.0, y=0.0, z=0.0)
    outputs = []
    wheels = (0.0,) * 4
    for k in range(1, 600):
        ns = k * PERIOD_NS
        noiseless = Msg(header=Msg(stamp=Msg(sec=ns // 10**9, nanosec=ns % 10**9)),
                        orientation=Msg(x=0.0, y=0.0, z=0.0, w=1.0),
                        orientation_covariance=[0.0] * 9, angular_velocity=zero,
                        angular_velocity_covariance=[0.0] * 9,
                        linear_acceleration=Msg(x=0.0, y=0.0, z=9.80665),
                        linear_acceleration_covariance=[0.0] * 9)
        runtime.receive_twist(ns - PERIOD_NS, 0.3, 0.0)
        runtime.receive_joint_state(ns - PERIOD_NS, joint_state(
            ns, velocities=(0.0, 0.0, 0.0, *wheels)))
        assert runtime.receive_imu(ns - PERIOD_NS, noiseless) is None
        outputs.append(runtime.step(ns))
        wheels = outputs[-1].command
    assert not any(out.level == ERROR for out in outputs)
    assert outputs[-1].level == OK and outputs[-1].command[0] > 0.5


def test_a_repeated_imu_stamp_is_skipped_counted_and_logged():
    rover = StillRover(odom_startup_calibration=False)
    for _ in range(50):
        rover.period()
    repeated = rover.period(stamp_ns=rover.t)                 # the previous sample's stamp
    assert repeated.level == OK
    assert any(level == WARN and 'imu stamp not after the previous one: 1 samples skipped'
               in text for level, text in repeated.log)
    assert rover.runtime.diagnostic_values(rover.t)['imu_stamps_skipped'] == 1
    assert not rover.period().log                             # logged once per new skip
