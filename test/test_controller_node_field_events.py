"""``duaxel_controller`` through ROS: the start-up hold, a noiseless IMU, repeated IMU stamps.

The rig (controller_rig.py) publishes the inputs and steps the node on ``/clock``; here with the
start-up calibration's hold on, as the node runs by default.
"""

import math

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import Log
from sensor_msgs.msg import Imu

from controller_rig import PERIOD, rig_factory_fixture, stamp

rig_factory = rig_factory_fixture()
GRAVITY = 9.80665


def still_imu(rig, t, yaw_rate=0.0):
    """A level IMU at rest (rates, accelerometer, orientation filled in), stamped ``t``."""
    msg = rig.imu(t)
    msg.linear_acceleration.z = GRAVITY
    msg.angular_velocity.z = yaw_rate
    return msg


def drive(rig, steps, yaw_rate=lambda t: 0.0):
    """``steps`` periods of cmd_vel 0.3 m/s with wheels following their command."""
    commands = []
    for _ in range(steps):
        t = rig.t + PERIOD
        rig.publish(imu_msg=still_imu(rig, t, yaw_rate(t)), cmd=(0.3, 0.0))
        commands.append(rig.tick())
        rig.wheel_velocities = tuple(commands[-1])
    return commands


def values_of(status):
    return {kv.key: kv.value for kv in status.values}


def test_the_wheels_are_held_with_a_countdown_until_the_gyro_is_calibrated(rig_factory):
    rig = rig_factory(odom_startup_calibration=True)
    rig.wheel_velocities = (0.0,) * 4
    commands = drive(rig, 260)
    assert all(not command.any() for command in commands)
    status = rig.wire_status()
    assert status.level == DiagnosticStatus.WARN
    assert status.message == 'calibrating gyro: keep still, 5 s left: wheels held'
    assert values_of(status)['gyro_calibration'] == 'calibrating gyro: keep still, 5 s left'
    commands = drive(rig, 300)
    first = next(k for k, command in enumerate(commands) if command.any())
    assert 10.0 <= (260 + first) * PERIOD <= 10.1              # a 10 s still window
    status = rig.wire_status()
    assert status.level == DiagnosticStatus.OK
    assert values_of(status)['gyro_calibration'] == 'gyro calibrated'


def test_a_turn_by_hand_during_the_calibration_restarts_it_and_says_so(rig_factory):
    rig = rig_factory(odom_startup_calibration=True)
    rig.wheel_velocities = (0.0,) * 4

    def by_hand(t):          # turned at 0.1 rad/s for 1 s, 4 s into the calibration
        return 0.1 if 4.0 <= t < 5.0 else 0.0
    commands = drive(rig, 260, by_hand)
    assert all(not command.any() for command in commands)
    line = rig.wait_for_log('moved during calibration: restarting', Log.WARN)
    assert 'wheels held' in line
    commands = drive(rig, 500)
    first = next(k for k, command in enumerate(commands) if command.any())
    # A whole still window after the hand let go at 5 s: the rover drives at about 15 s.
    assert 14.9 <= (260 + first) * PERIOD <= 15.2
    assert int(values_of(rig.wire_status())['gyro_calibration_restarts']) >= 1


def test_a_noiseless_simulated_imu_at_rest_is_taken_and_the_rover_drives(rig_factory):
    # Identity orientation, every covariance zero, zero rates, gravity on the accelerometer:
    # refused before as "a default Imu message" (the wheels never turned).
    rig = rig_factory()
    rig.wheel_velocities = (0.0,) * 4
    commands = []
    for _ in range(20):
        msg = Imu()
        msg.header.stamp = stamp(rig.t + PERIOD)
        msg.linear_acceleration.z = GRAVITY
        rig.publish(imu_msg=msg, cmd=(0.3, 0.0))
        commands.append(rig.tick())
    assert commands[-1].any()
    assert rig.wire_status().level == DiagnosticStatus.OK
    # A message default in every field still is no orientation.
    rig.publish(imu_msg=Imu(), cmd=(0.3, 0.0))
    assert not rig.tick().any()
    assert 'every field of the Imu message is at its default' in rig.wire_status().message


def test_a_repeated_imu_stamp_is_skipped_logged_and_counted(rig_factory):
    rig = rig_factory()
    rig.wheel_velocities = (0.0,) * 4
    drive(rig, 20)
    repeated = still_imu(rig, rig.t)                            # the previous sample's stamp
    rig.publish(imu_msg=repeated, cmd=(0.3, 0.0))
    assert rig.tick().any()                                     # the rover keeps driving
    rig.wait_for_log('imu stamp not after the previous one', Log.WARN)
    assert values_of(rig.wire_status())['imu_stamps_skipped'] == '1'
    assert math.isfinite(rig.controller.runtime.tilt.estimator.roll)
