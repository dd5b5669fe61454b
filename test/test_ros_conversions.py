"""Message-field checks: quaternion to ZYX angles, joint selection, stamps."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from duaxel_control.kinematics import rotation_zyx
from duaxel_control.ros_conversions import (finite_twist, imu_specific_force, imu_tilt,
                                            is_zero_stamp, quaternion_to_rpy, select_joints,
                                            stamp_to_ns)


def quaternion_of_matrix(m):
    """(x, y, z, w) of a rotation matrix (Shepperd's method, w > 0 branch suffices here)."""
    w = math.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2.0
    return ((m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w),
            (m[1, 0] - m[0, 1]) / (4 * w), w)


def test_quaternion_gives_the_zyx_angles_of_the_project_rotation():
    rng = np.random.default_rng(3)
    for _ in range(50):
        roll, pitch, yaw = rng.uniform(-1.2, 1.2, 3)
        q = quaternion_of_matrix(np.asarray(rotation_zyx(roll, pitch, yaw)))
        tilt, reason = quaternion_to_rpy(*q)
        assert reason is None
        assert tilt == pytest.approx((roll, pitch, yaw), abs=1e-9)


def test_near_unit_quaternion_is_normalised():
    half = 0.05
    q = [1.005 * v for v in (math.sin(half), 0.0, 0.0, math.cos(half))]
    tilt, reason = quaternion_to_rpy(*q)
    assert reason is None and tilt.roll == pytest.approx(0.1)


@pytest.mark.parametrize('q, words', [
    ((0.0, 0.0, 0.0, 0.0), 'zero'),
    ((math.nan, 0.0, 0.0, 1.0), 'NaN'),
    ((0.0, 0.0, 0.0, math.inf), 'NaN/inf'),
    ((0.0, 0.0, 0.0, 1.5), 'not unit'),
    ((math.sin(1.0), 0.0, 0.0, math.cos(1.0)), 'upside down'),   # roll 2 rad
])
def test_unusable_quaternion_is_refused_with_a_reason(q, words):
    tilt, reason = quaternion_to_rpy(*q)
    assert tilt is None and words in reason


def test_imu_without_orientation_estimate_is_refused():
    imu = SimpleNamespace(orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0),
                          orientation_covariance=[-1.0] + [0.0] * 8)
    assert 'no orientation' in imu_tilt(imu)[1]
    imu.orientation_covariance = [0.0] * 9            # a default Imu: nothing filled in
    assert 'no orientation' in imu_tilt(imu)[1]
    imu.orientation_covariance = [1e-6, 0.0, 0.0, 0.0, 1e-6, 0.0, 0.0, 0.0, 1e-6]
    assert imu_tilt(imu) == ((0.0, 0.0, 0.0), None)


def test_a_noiseless_simulated_imu_at_rest_is_not_taken_for_a_default_message():
    # Gazebo's IMU without noise, level and still: the exact identity, every covariance zero,
    # no rotation, and gravity on the accelerometer. Refused before ("a default Imu
    # message": the wheels never turned); only a message default in every field is.
    from sensor_msgs.msg import Imu
    imu = Imu()
    assert 'every field' in imu_tilt(imu)[1]
    imu.linear_acceleration.z = 9.80665
    assert imu_tilt(imu) == ((0.0, 0.0, 0.0), None)
    for field in ('angular_velocity', 'linear_acceleration'):
        other = Imu()
        getattr(other, field).x = 1e-3
        assert imu_tilt(other)[1] is None, field
    for field in ('orientation_covariance', 'angular_velocity_covariance',
                  'linear_acceleration_covariance'):
        other = Imu()
        getattr(other, field)[4] = 1e-6
        assert imu_tilt(other)[1] is None, field


def _accelerometer(x, y, z, covariance0=0.0):
    return SimpleNamespace(linear_acceleration=SimpleNamespace(x=x, y=y, z=z),
                           linear_acceleration_covariance=[covariance0] + [0.0] * 8)


@pytest.mark.parametrize('imu, expected', [
    (_accelerometer(0.1, -0.2, 9.8), (0.1, -0.2, 9.8)),
    (_accelerometer(0.1, -0.2, 9.8, covariance0=-1.0), None),   # the driver has none
    (_accelerometer(0.0, 0.0, 0.0), None),                      # nobody filled it in
    (_accelerometer(0.0, math.nan, 9.8), None),
    (_accelerometer(0.0, 0.0, math.inf), None),
])
def test_accelerometer_reading_or_none(imu, expected):
    assert imu_specific_force(imu) == expected


WANTED = ['rs', 'fs', 'fr', 'w0', 'w1', 'w2', 'w3']


def test_joints_are_picked_in_the_configured_order_among_others():
    names = ['w3', 'extra', 'fr', 'w0', 'rs', 'w2', 'fs', 'w1']
    positions = [7.0, 99.0, 3.0, 4.0, 1.0, 6.0, 2.0, 5.0]
    velocities = [17.0, math.nan, 13.0, 14.0, 11.0, 16.0, 12.0, 15.0]
    selection, reason = select_joints(names, positions, velocities, WANTED,
                                      velocities_needed=WANTED[3:])
    assert reason is None
    assert selection.positions == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    assert selection.velocities == (11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0)


def test_nan_in_an_unconfigured_joint_is_ignored_but_not_in_a_configured_one():
    names = WANTED + ['other']
    ok = select_joints(names, [0.0] * 7 + [math.nan], [], WANTED)
    assert ok[1] is None and ok[0].velocities is None
    bad = select_joints(names, [0.0, math.nan] + [0.0] * 6, [], WANTED)
    assert bad == (None, "joint 'fs' position is nan")


def test_nan_wheel_velocity_is_refused():
    velocities = [0.0] * 4 + [math.nan] + [0.0] * 2
    selection, reason = select_joints(WANTED, [0.0] * 7, velocities, WANTED,
                                      velocities_needed=WANTED[3:])
    assert selection is None and "'w1' velocity is nan" in reason


@pytest.mark.parametrize('names, positions, velocities, words', [
    (WANTED[:-1], [0.0] * 6, [], "joint 'w3' missing"),
    (WANTED, [0.0] * 6, [], '7 names but 6 positions'),
    (WANTED, [0.0] * 7, [0.0] * 3, '7 names but 3 velocities'),
    ([], [], [], 'no joints'),
])
def test_malformed_joint_states_give_a_reason(names, positions, velocities, words):
    selection, reason = select_joints(names, positions, velocities, WANTED)
    assert selection is None and words in reason


def test_stamp_helpers():
    assert stamp_to_ns(SimpleNamespace(sec=3, nanosec=7)) == 3_000_000_007
    assert is_zero_stamp(SimpleNamespace(sec=0, nanosec=0))
    assert not is_zero_stamp(SimpleNamespace(sec=1, nanosec=0))


def test_finite_twist():
    assert finite_twist(0.1, -0.2) == ((0.1, -0.2), None)
    assert finite_twist(math.nan, 0.0)[0] is None
