"""3D kinematic odometry against analytic motions, the contact-point model, and its baseline.

Geometry L = 1.2 m, d = 1.0 m, r = 0.25 m, b = 0.15 m (h = b + r = 0.4 m), so the expected values
below can be worked out by hand from the formulas in the comments.
"""

import dataclasses
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import contact_points, rot_x, rot_z, rotation_zyx
from duaxel_control.odometry import (constraint_system, Odometry3D, OdometryConfig, OdometryState,
                                     PlanarOdometry)
from duaxel_control.ros_conversions import quaternion_to_rpy
from duaxel_control.rotations import quaternion_from_rpy

GEOMETRY = Geometry(1.2, 1.0, 0.25, 0.15)
L, D, R_WHEEL = 1.2, 1.0, 0.25
STILL = (0.0, 0.0, 0.0)


def steady_turn(radius, yaw_rate):
    """Steer angles and wheel rates of a steady flat turn about a centre at (0, radius).

    Each steering joint is at sqrt(R^2 + (L/2)^2) from the centre and its Axel points across the
    radius (steer atan(L / 2R), rear the opposite); its wheels are d/2 nearer / farther, so they
    roll at yaw_rate * (rho -+ d/2).
    """
    rho = math.hypot(radius, L / 2)
    steer = math.atan2(L / 2, radius)
    left, right = yaw_rate * (rho - D / 2) / R_WHEEL, yaw_rate * (rho + D / 2) / R_WHEEL
    return -steer, steer, (left, right, left, right)


def drive(odometry, steps, dt, wheel_rates, steer=(0.0, 0.0), front_roll=0.0, tilt=(0.0, 0.0),
          gyro=STILL):
    states = []
    for _ in range(steps):
        states.append(odometry.update(dt, wheel_rates, steer[0], steer[1], front_roll, tilt[0],
                                      tilt[1], gyro))
    return states


# --- the model ----------------------------------------------------------------------------
def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def rodrigues(w):
    angle = np.linalg.norm(w)
    if angle < 1e-15:
        return np.eye(3)
    k = skew(w / angle)
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def axel_axes(joints):
    """Per wheel, the rolling / lateral / normal axes of its Axel in the body frame (4, 3, 3)."""
    rear = rot_z(joints[0])
    front = rot_x(joints[2]) @ rot_z(joints[1])
    return np.stack([rear, rear, front, front])


def contact_velocities(joints, linear, angular, joint_rates, h=1e-6):
    """Body-frame velocity of each Axel-fixed contact point under ``(v, omega, qdot)`` (4, 3).

    Central differences of the kinematics module's contact points.
    """
    def world_points(t):
        rotation = rodrigues(np.asarray(angular) * t)
        q = np.asarray(joints) + np.asarray(joint_rates) * t
        body = contact_points(GEOMETRY, 0.0, 0.0, 0.0, q[0], q[1], q[2])
        return np.asarray(linear) * t + body @ rotation.T
    return (world_points(h) - world_points(-h)) / (2 * h)


def test_constraint_rows_are_the_contact_point_velocities_of_the_kinematics_model():
    rng = np.random.default_rng(0)
    for _ in range(20):
        joints = rng.uniform([-0.7, -0.7, -0.4], [0.7, 0.7, 0.4])
        motion = rng.normal(size=9)
        velocities = contact_velocities(joints, motion[:3], motion[3:6], motion[6:])
        axes = axel_axes(joints)
        # local[k, i]: component of wheel k's contact velocity along its Axel's axis i
        local = np.einsum('kji,kj->ki', axes, velocities)
        expected = []
        for left, right in ((0, 1), (2, 3)):
            xl, xr, yl, yr, zl, zr = (local[left, 0], local[right, 0], local[left, 1],
                                      local[right, 1], local[left, 2], local[right, 2])
            assert yl == pytest.approx(yr, abs=1e-6)   # one lateral row per Axel
            expected += [(xl + xr) / 2, (xr - xl) / D, (yl + yr) / 2, (zl + zr) / 2,
                         (zl - zr) / D]
        system = constraint_system(GEOMETRY, (0.0,) * 4, *joints)
        np.testing.assert_allclose(system[:, :9] @ motion, expected, atol=1e-6)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.lists(st.floats(-30.0, 30.0), min_size=4, max_size=4), st.floats(-1.5, 1.5),
       st.floats(-1.5, 1.5), st.floats(-0.8, 0.8),
       st.tuples(st.floats(0.3, 3.0), st.floats(0.3, 3.0), st.floats(0.05, 0.5),
                 st.floats(0.0, 0.5)))
def test_the_entries_written_in_place_equal_the_reference_system(rates, steer_rear, steer_front,
                                                                 front_roll, lengths):
    # Odometry3D writes constraint_system's constant entries once and _contact_entries'
    # others every step: together they must be constraint_system at any input and geometry.
    from duaxel_control.odometry import (_CONTACT_CELLS, _contact_entries, _contact_lengths,
                                         _trig)
    geometry = Geometry(*lengths)
    system = constraint_system(geometry, (0.0,) * 4, 0.0, 0.0, 0.0)
    entries = _contact_entries(_contact_lengths(geometry), rates,
                               _trig(steer_rear, steer_front, front_roll))
    assert len(entries) == len(_CONTACT_CELLS)
    for (row, column), value in zip(_CONTACT_CELLS, entries):
        system[row, column] = value
    np.testing.assert_allclose(
        system, constraint_system(geometry, rates, steer_rear, steer_front, front_roll),
        rtol=1e-13, atol=1e-12)


def per_wheel_least_squares(joints, wheel_rates, gyro, joint_rates, config, h=1e-6):
    """The wmrde formulation written out naively: 12 per-wheel rows + gyro + joint rows."""
    body = contact_points(GEOMETRY, 0.0, 0.0, 0.0, *joints)
    derivative = np.stack([
        (contact_points(GEOMETRY, 0, 0, 0, *(joints + h * e))
         - contact_points(GEOMETRY, 0, 0, 0, *(joints - h * e))) / (2 * h)
        for e in np.eye(3)], -1)                                       # (4, 3 xyz, 3 joints)
    axes = axel_axes(joints)
    rows, targets, sigmas = [], [], []
    for k in range(4):
        for i, sigma in enumerate((config.wheel_speed_noise, config.lateral_noise,
                                   config.normal_noise)):
            n = axes[k][:, i]
            rows.append(np.concatenate([n, np.cross(body[k], n), n @ derivative[k]]))
            targets.append(R_WHEEL * wheel_rates[k] if i == 0 else 0.0)
            sigmas.append(sigma)
    for i in range(3):
        rows.append(np.eye(9)[3 + i])
        targets.append(gyro[i])
        sigmas.append(config.gyro_noise)
    for i in range(3):
        rows.append(np.eye(9)[6 + i])
        targets.append(joint_rates[i])
        sigmas.append(config.joint_rate_noise)
    weights = 1 / np.array(sigmas)
    solution = np.linalg.lstsq(np.array(rows) * weights[:, None], np.array(targets) * weights,
                               rcond=None)[0]
    misfit = (np.array(rows) @ solution - targets)[:12]
    return solution, math.sqrt(np.mean(misfit ** 2))


def test_twist_and_residual_equal_the_per_wheel_least_squares():
    rng = np.random.default_rng(1)
    config = OdometryConfig(slope_correction=False)   # random joint jumps are no terrain
    dt = 0.02
    for _ in range(10):
        previous = rng.uniform([-0.6, -0.6, -0.3], [0.6, 0.6, 0.3])
        joint_rates = rng.normal(scale=0.3, size=3)
        joints = previous + joint_rates * dt
        wheel_rates = rng.normal(2.0, 0.5, size=4)
        gyro = rng.normal(scale=0.1, size=3)
        odometry = Odometry3D(GEOMETRY, config)
        odometry.update(dt, wheel_rates, *previous, 0.05, -0.1, gyro)
        state = odometry.update(dt, wheel_rates, *joints, 0.05, -0.1, gyro)
        expected, residual = per_wheel_least_squares(joints, wheel_rates, gyro, joint_rates,
                                                     config)
        np.testing.assert_allclose(state.linear + state.angular, expected[:6], atol=1e-7)
        assert state.residual == pytest.approx(residual, rel=1e-6, abs=1e-9)


# --- analytic motions ---------------------------------------------------------------------
def test_a_steady_flat_turn_integrates_to_its_circle():
    radius, steps, dt = 3.0, 1000, 0.02
    yaw_rate = 2 * math.pi / (steps * dt)          # one lap in 20 s
    rear, front, rates = steady_turn(radius, yaw_rate)
    odometry = Odometry3D(GEOMETRY)
    states = drive(odometry, steps, dt, rates, (rear, front), gyro=(0.0, 0.0, yaw_rate))
    points = np.array([(s.x, s.y) for s in states])
    # Every pose on the circle of centre (0, R), radius R; half a lap is the far side.
    np.testing.assert_allclose(np.hypot(points[:, 0], points[:, 1] - radius), radius,
                               atol=1e-9)
    np.testing.assert_allclose(points[steps // 2 - 1], (0.0, 2 * radius), atol=1e-9)
    np.testing.assert_allclose(points[-1], (0.0, 0.0), atol=1e-9)
    # A circle fitted to the poses: x^2 + y^2 + a x + b y + c = 0 gives centre and radius.
    a, b, c = np.linalg.lstsq(np.column_stack([points, np.ones(steps)]),
                              -(points ** 2).sum(1), rcond=None)[0]
    assert (-a / 2, -b / 2) == pytest.approx((0.0, radius), abs=1e-9)
    assert math.sqrt(a * a / 4 + b * b / 4 - c) == pytest.approx(radius, abs=1e-9)
    assert states[steps // 4 - 1].yaw == pytest.approx(math.pi / 2, abs=1e-12)
    assert states[-1].linear == pytest.approx((yaw_rate * radius, 0.0, 0.0), abs=1e-12)
    assert max(s.residual for s in states) < 1e-12
    assert states[-1].distance == pytest.approx(2 * math.pi * radius, rel=1e-12)


def test_the_turn_rate_comes_from_the_wheels_when_the_gyro_says_nothing():
    # A gyro reading zero against consistent wheels: the fused yaw rate lies between the two,
    # weighted by the model's variances, and the conflict shows in the residual.
    rear, front, rates = steady_turn(3.0, 0.2)
    state = drive(Odometry3D(GEOMETRY), 2, 0.02, rates, (rear, front))[-1]
    assert 0.0 < state.angular[2] < 0.2
    stiff_gyro = drive(Odometry3D(GEOMETRY, OdometryConfig(gyro_noise=1e3)), 2, 0.02, rates,
                       (rear, front))[-1]
    assert stiff_gyro.angular[2] == pytest.approx(0.2, rel=1e-4)
    assert state.residual > 10 * stiff_gyro.residual


@pytest.mark.parametrize('slope_deg', [10.0, 20.0])
def test_a_uniform_slope_gives_horizontal_distance_s_cos_and_height_s_sin(slope_deg):
    theta = math.radians(slope_deg)
    speed, steps, dt = 0.5, 1000, 0.02              # s = 10 m along the slope
    distance = speed * steps * dt
    rates = (speed / R_WHEEL,) * 4
    uphill = drive(Odometry3D(GEOMETRY), steps, dt, rates, tilt=(0.0, -theta))[-1]
    assert (uphill.x, uphill.y, uphill.z) == pytest.approx(
        (distance * math.cos(theta), 0.0, distance * math.sin(theta)), abs=1e-9)
    assert uphill.distance == pytest.approx(distance, abs=1e-9)
    assert uphill.pitch == -theta and uphill.yaw == 0.0
    planar = drive(PlanarOdometry(GEOMETRY), steps, dt, rates, tilt=(0.0, -theta))[-1]
    # The baseline counts the slope length as horizontal travel: (1/cos - 1) too far.
    assert planar.x == pytest.approx(distance)
    assert planar.x / uphill.x - 1 == pytest.approx(1 / math.cos(theta) - 1, rel=1e-9)
    assert planar.z == 0.0
    # Across the slope (rolled), the rover stays level: no height gain, full distance.
    across = drive(Odometry3D(GEOMETRY), steps, dt, rates, tilt=(theta, 0.0))[-1]
    assert (across.x, across.y, across.z) == pytest.approx((distance, 0.0, 0.0), abs=1e-9)


def test_straight_flat_drive_equals_the_planar_baseline():
    rates = (3.0, 3.0, 3.0, 3.0)
    three_d = drive(Odometry3D(GEOMETRY, pose=(1.0, 2.0, 0.0, 0.0, 0.0, 0.7)), 200, 0.02, rates)
    planar = drive(PlanarOdometry(GEOMETRY, pose=(1.0, 2.0, 0.0, 0.0, 0.0, 0.7)), 200, 0.02,
                   rates)
    for a, b in zip(three_d, planar):
        assert (a.x, a.y, a.z, a.yaw) == pytest.approx((b.x, b.y, b.z, b.yaw), abs=1e-12)
        assert a.residual == pytest.approx(0.0, abs=1e-12) and b.residual == 0.0
    assert three_d[-1].x == pytest.approx(1.0 + 0.75 * 4.0 * math.cos(0.7))


def test_a_slipping_wheel_raises_the_residual():
    rear, front, rates = steady_turn(4.0, 0.15)
    clean = drive(Odometry3D(GEOMETRY), 5, 0.02, rates, (rear, front),
                  gyro=(0.0, 0.0, 0.15))[-1].residual
    residuals = []
    for slip in (0.05, 0.2, 0.5):                  # rear right spins 5, 20, 50 % fast
        slipping = list(rates)
        slipping[1] *= 1 + slip
        residuals.append(drive(Odometry3D(GEOMETRY), 5, 0.02, slipping, (rear, front),
                               gyro=(0.0, 0.0, 0.15))[-1].residual)
    assert clean < 1e-12
    assert residuals[0] > 1e-3                       # m/s: visible at 5 %
    assert residuals == sorted(residuals)            # and growing with the slip


# --- covariance, API, inputs --------------------------------------------------------------
def test_covariances_are_symmetric_and_grow_with_travel_and_time():
    rear, front, rates = steady_turn(5.0, 0.1)
    states = drive(Odometry3D(GEOMETRY), 300, 0.02, rates, (rear, front), tilt=(0.05, -0.1),
                   gyro=(0.0, 0.0, 0.1))
    for state in (states[0], states[-1]):
        for matrix in (state.pose_covariance, state.twist_covariance):
            np.testing.assert_allclose(matrix, matrix.T, atol=1e-15)
            assert np.all(np.linalg.eigvalsh(matrix) > -1e-15)
    variances = np.array([np.diag(s.pose_covariance) for s in states])
    for column in (0, 1, 2, 5):                      # x, y, z, yaw accumulate
        assert np.all(np.diff(variances[:, column]) > 0)
    assert variances[-1, 3] == variances[-1, 4] == pytest.approx(0.005 ** 2)  # the IMU's
    assert states[-1].twist_covariance[5, 5] < 0.002 ** 2                  # gyro-bounded


def test_every_state_has_all_its_fields_and_arrays_the_next_update_leaves_alone():
    # The state is built field by field for speed: a field added to OdometryState must be
    # filled there too, and its covariances must not be buffers the next step rewrites.
    rear, front, rates = steady_turn(4.0, 0.1)
    odometry = Odometry3D(GEOMETRY)
    first = drive(odometry, 5, 0.02, rates, (rear, front), gyro=(0.0, 0.0, 0.1))[-1]
    assert len(first) == len(OdometryState._fields)
    pose, twist = first.pose_covariance.copy(), first.twist_covariance.copy()
    later = drive(odometry, 5, 0.02, rates, (rear, front), gyro=(0.0, 0.0, 0.1))[-1]
    assert not np.array_equal(later.pose_covariance, pose)
    np.testing.assert_array_equal(first.pose_covariance, pose)
    np.testing.assert_array_equal(first.twist_covariance, twist)


def test_wheel_positions_give_the_same_odometry_as_their_rates():
    rear, front, rates = steady_turn(3.0, 0.2)
    by_rate = drive(Odometry3D(GEOMETRY), 50, 0.02, rates, (rear, front), gyro=(0, 0, 0.2))
    odometry = Odometry3D(GEOMETRY)
    positions = np.zeros(4)
    odometry.update_from_positions(0.0, positions, rear, front, 0.0, 0.0, 0.0, (0, 0, 0.2))
    for _ in range(50):
        positions = positions + np.array(rates) * 0.02
        state = odometry.update_from_positions(0.02, positions, rear, front, 0.0, 0.0, 0.0,
                                               (0, 0, 0.2))
    assert (state.x, state.y, state.yaw) == pytest.approx(
        (by_rate[-1].x, by_rate[-1].y, by_rate[-1].yaw), abs=1e-9)


def test_reset_starts_at_the_given_pose_and_the_quaternion_round_trips():
    odometry = Odometry3D(GEOMETRY, pose=(1.0, -2.0, 0.5, 0.0, 0.0, 4.0))
    assert odometry.state.position == (1.0, -2.0, 0.5)
    assert odometry.state.yaw == pytest.approx(4.0 - 2 * math.pi)
    drive(odometry, 10, 0.02, (4.0,) * 4)
    odometry.reset()
    assert odometry.state.position == (0.0, 0.0, 0.0) and odometry.state.distance == 0.0
    tilt, _ = quaternion_to_rpy(*quaternion_from_rpy(0.1, -0.2, 3.0))
    assert tilt == pytest.approx((0.1, -0.2, 3.0), abs=1e-12)
    state = drive(Odometry3D(GEOMETRY), 1, 0.02, (1.0,) * 4, tilt=(0.1, -0.2))[-1]
    q = np.array(state.orientation)
    assert np.linalg.norm(q) == pytest.approx(1.0)


@pytest.mark.parametrize('odometry_class', [Odometry3D, PlanarOdometry])
@pytest.mark.parametrize('argument, value, message', [
    (0, float('nan'), 'dt must be finite'),
    (0, -0.1, 'dt must be >= 0'),
    (1, (1.0, float('nan'), 1.0, 1.0), r'wheel_rates\[1\] must be finite'),
    (1, (1.0, 1.0, 1.0), 'wheel_rates must be 4 values'),
    (3, float('inf'), 'steer_front must be finite'),
    (4, float('nan'), 'front_roll must be finite'),
    (6, float('nan'), 'body_pitch must be finite'),
    (7, (0.0, float('nan'), 0.0), r'gyro\[1\] must be finite'),
    (7, (0.0, 0.0), 'gyro must be 3 body rates'),
])
def test_bad_input_is_refused_with_its_name_and_the_state_is_kept(odometry_class, argument,
                                                                   value, message):
    odometry = odometry_class(GEOMETRY)
    before = drive(odometry, 3, 0.02, (4.0,) * 4)[-1]
    args = [0.02, (4.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0, STILL]
    args[argument] = value
    with pytest.raises(ValueError, match=message):
        odometry.update(*args)
    assert odometry.state is before
    after = odometry.update(0.02, (4.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0, STILL)
    assert after.x == pytest.approx(before.x + 0.02)


def test_configuration_errors_say_what_is_wrong():
    with pytest.raises(ValueError, match='gyro_noise must be a finite standard deviation'):
        OdometryConfig(gyro_noise=0.0)
    with pytest.raises(ValueError, match='gyro_bias_tracking_time must be > 0 s'):
        OdometryConfig(gyro_bias_tracking_time=0.0)
    with pytest.raises(TypeError, match='geometry must be a Geometry'):
        Odometry3D((1.2, 1.0, 0.25, 0.15))
    with pytest.raises(ValueError, match='pose must be'):
        Odometry3D(GEOMETRY, pose=(0.0, 0.0, 0.0))


def test_pose_follows_the_tilt_and_yaw_ignores_it_when_standing():
    # Standing still on a slope while the gyro reads a tilt change: no translation, no yaw.
    state = drive(Odometry3D(GEOMETRY), 20, 0.02, (0.0,) * 4, tilt=(0.2, 0.1))[-1]
    assert (state.x, state.y, state.z, state.yaw) == pytest.approx((0, 0, 0, 0), abs=1e-12)
    assert (state.roll, state.pitch) == (0.2, 0.1)
    rotation = rotation_zyx(state.roll, state.pitch, state.yaw)
    assert np.allclose(rotation @ rotation.T, np.eye(3))


def test_the_gyro_bias_is_learnt_while_standing_and_keeps_the_heading_while_driving():
    bias = (0.001, -0.002, 0.003)                    # rad/s, a poorly calibrated MEMS gyro
    learning = Odometry3D(GEOMETRY)
    assert learning.calibration.message == 'calibrating gyro: keep still, 10 s left'
    standing = drive(learning, 501, 0.02, (0.0,) * 4, gyro=bias)     # 10 s still
    assert standing[-1].standing and standing[-1].gyro_bias == pytest.approx(bias, rel=1e-6)
    assert learning.calibration.calibrated
    # No rotation while standing; only the very first step (no joint history yet to tell a
    # standstill) integrates the raw gyro.
    assert standing[-1].yaw == pytest.approx(0.003 * 0.02, rel=0.01)
    before = standing[-1].yaw
    driving = drive(learning, 500, 0.02, (2.0,) * 4, gyro=bias)       # 10 s at 0.5 m/s
    # Driving straight, the wheels agree with the calibrated gyro: the tracked z bias stays.
    assert not driving[-1].standing
    assert driving[-1].gyro_bias == pytest.approx(standing[-1].gyro_bias, abs=1e-12)
    assert driving[-1].yaw == pytest.approx(before, abs=1e-12)
    ignorant = Odometry3D(GEOMETRY, OdometryConfig(gyro_bias_time=math.inf,
                                                   gyro_bias_tracking_time=math.inf))
    assert ignorant.calibration.calibrated            # nothing to calibrate
    drive(ignorant, 250, 0.02, (0.0,) * 4, gyro=bias)
    drifted = drive(ignorant, 500, 0.02, (2.0,) * 4, gyro=bias)[-1]
    assert drifted.gyro_bias == (0.0, 0.0, 0.0)
    assert drifted.yaw > 0.02                        # most of 0.003 rad/s over 10 s


def test_while_driving_the_z_bias_follows_the_wheels_window_by_window():
    # A z bias left after the calibration, within what the gyro's stability allows, on a
    # steady flat turn: the wheels and steer angles give the true yaw rate, so each 10 s
    # window's mean disagreement is the bias left. The wheels agree (no slip residual) and the
    # bias could be that: each window counts at once, a measurement of the bias with the
    # variance of the gyro's white noise over it and of the wheels' scale (0.05 %) over the
    # turn; the Kalman gain takes half of it at first, more as the windows add up.
    steer_rear, steer_front, rates = steady_turn(3.0, 0.1)
    bias, dt = 1e-4, 0.02
    gyro = (0.0, 0.0, 0.1 + bias)
    config = OdometryConfig(startup_calibration=False)
    odometry = Odometry3D(GEOMETRY, config)
    tracked = drive(odometry, 6001, dt, rates, (steer_rear, steer_front), gyro=gyro)
    assert tracked[round(9.9 / dt)].gyro_bias[2] == 0.0        # the first window: 10 s
    assert 0.3 * bias < tracked[round(10.1 / dt)].gyro_bias[2] < 0.7 * bias
    assert tracked[-1].gyro_bias[2] == pytest.approx(bias, rel=0.1)
    assert tracked[-1].gyro_bias[:2] == (0.0, 0.0)
    assert odometry.gyro_bias.windows_refused == 0
    untracked = drive(Odometry3D(GEOMETRY, dataclasses.replace(
        config, gyro_bias_tracking_time=math.inf)), 6001, dt, rates, (steer_rear, steer_front),
        gyro=gyro)
    true_yaw = 0.1 * dt * 6001

    def yaw_error(state):
        return abs(math.remainder(state.yaw - true_yaw, math.tau))
    # Without tracking nearly all of b t (1.2e-2 rad over 120 s) is heading error; with it,
    # the part integrated before the windows had it, a fifth.
    assert yaw_error(untracked[-1]) > 0.9 * bias * 120
    assert yaw_error(tracked[-1]) < 0.3 * yaw_error(untracked[-1])


def test_on_level_ground_the_wheels_keep_the_gyro_bias_out_of_the_pose():
    # A gyro bias on all three axes left after the calibration (1e-4 rad/s each, twice the
    # gyro's in-run stability), driving straight on level ground at 0.1 m/s for 60 s. With
    # the gyro alone the z bias turns the heading by b t and the x/y bias moves the track
    # sideways and along it by h b (the contact rows: u_x - h Omega_y = V, u_y + h Omega_x =
    # 0). Once the wheels have agreed for a tracking window (10 s), the body rates are
    # theirs (step 2c): the heading and the track stop taking the bias in.
    bias, dt, steps = 1e-4, 0.02, 3000
    rates = (0.1 / GEOMETRY.wheel_radius,) * 4
    config = OdometryConfig(startup_calibration=False)
    gyro_only = dataclasses.replace(config, gyro_bias_tracking_time=math.inf)
    fused, plain = (drive(Odometry3D(GEOMETRY, c), steps, dt, rates, gyro=(bias,) * 3)[-1]
                    for c in (config, gyro_only))
    assert abs(plain.yaw) == pytest.approx(bias * dt * steps, rel=0.02)
    h, distance = GEOMETRY.contact_drop, 0.1 * dt * steps
    assert plain.x - distance == pytest.approx(h * bias * dt * steps, rel=0.05)
    # What the fused estimate let in: the first window's (10 s of 60) and no more.
    assert abs(fused.yaw) < 0.05 * abs(plain.yaw)
    assert abs(fused.x - distance) < 0.25 * abs(plain.x - distance)
    assert math.hypot(fused.x - distance, fused.y) < 0.1 * math.hypot(plain.x - distance,
                                                                      plain.y)


def test_the_tracked_disagreement_is_the_rate_of_the_wheels_and_joints_alone():
    # With T = W (a window moves the estimate by its whole mean) and a bound wide enough to
    # accept anything, the first window of identical steps (these wheels disagree: judged
    # once the 30 s from its start are in) sets b_g,z = g_z - omega_kin,z. The kinematic rate
    # omega_kin is what an odometry that (nearly) ignores its gyro estimates from the same
    # rows.
    rng = np.random.default_rng(3)
    for _ in range(5):
        first, second = rng.uniform(0.3, 1.0, 4), rng.uniform(0.3, 1.0, 4)
        joints = rng.normal(0.0, 0.2, 3)
        roll, pitch = rng.normal(0.0, 0.1, 2)
        gyro = tuple(rng.normal(0.0, 0.05, 3))
        config = OdometryConfig(startup_calibration=False, gyro_bias_tracking_time=10.0,
                                gyro_bias_stability=10.0, gyro_turn_on_bias=1.0,
                                slope_correction=False)
        one_window = Odometry3D(GEOMETRY, config)
        wheels_only = Odometry3D(GEOMETRY, OdometryConfig(gyro_noise=1e5,
                                                          slope_correction=False))
        for odometry in (one_window, wheels_only):
            odometry.update(0.02, tuple(first), *joints, roll, pitch, gyro)
        for _ in range(1500):
            one_window.update(0.02, tuple(second), *joints, roll, pitch, gyro)
        assert one_window.gyro_bias.windows_accepted == 1
        wheels_only.update(0.02, tuple(second), *joints, roll, pitch, gyro)
        assert one_window.state.gyro_bias[:2] == (0.0, 0.0)
        assert gyro[2] - one_window.state.gyro_bias[2] == pytest.approx(
            wheels_only.state.angular[2], abs=1e-9)


# --- against the simulator's ground truth -------------------------------------------------
def library_run(scenario, odometries, seconds=None, measured=False):
    """Drive ``scenario`` with the library controller on the pybullet plant; feed odometries.

    ``odometries(geometry, start_pose)`` returns the odometries to update each period from the
    plant's joint readings (ground truth, or the encoders' with ``measured``) and IMU
    (:class:`library_rig.LibraryLoop`). Returns their last states and the plant's true
    ``(position, yaw)`` at the end.
    """
    from library_rig import LibraryLoop

    from duaxel_control.sim.plant import DuAxelPlant

    with DuAxelPlant(scenario) as plant:
        loop = LibraryLoop(plant, (scenario.controller or {}).get('kp', 0.1), measured=measured)
        estimators = odometries(plant.geometry,
                                (*plant.base_pose().position, *plant.roll_pitch_yaw()))
        seconds = scenario.drive.duration if seconds is None else seconds
        for _ in range(round(seconds / loop.dt)):
            reading = loop.read()
            states = [estimator.update(*reading.odometry_args()) for estimator in estimators]
            loop.drive(scenario.drive.linear, scenario.drive.angular, reading)
        return states, plant.base_pose().position, plant.roll_pitch_yaw()[2]


def ground_truth_run(name, sensors='ideal'):
    """Final 3D, planar and horizontal 3D position errors against ground truth, and distance.

    The library controller drives the pybullet plant through a shipped scenario; both
    odometries run on the plant's joint and IMU readings (sensor profile ``sensors``).
    """
    from duaxel_control.resources import scenario_path
    from duaxel_control.sim.scenario import load_scenario
    from duaxel_control.sim.sensor_profiles import Sensors

    scenario = dataclasses.replace(load_scenario(scenario_path(name)),
                                   sensors=Sensors.from_profile(sensors))
    (state, baseline), truth, _ = library_run(scenario, lambda geometry, start: (
        Odometry3D(geometry, pose=start), PlanarOdometry(geometry, pose=start)))
    error = math.dist((state.x, state.y, state.z), truth)
    planar_error = math.dist((baseline.x, baseline.y), truth[:2])
    return error, planar_error, math.dist((state.x, state.y), truth[:2]), state.distance


@pytest.mark.sim
@pytest.mark.parametrize('name', ['ramp_right', 'arc_over_obstacle'])
def test_the_simulated_rover_is_tracked_to_a_fraction_of_a_percent(name):
    error, planar_error, _, distance = ground_truth_run(name)
    assert distance > 7.0
    assert error / distance < 0.0015
    assert planar_error > 10 * error


@pytest.mark.sim
@pytest.mark.parametrize('name', ['ramp_right', 'arc_over_obstacle'])
def test_with_a_realistic_imu_the_horizontal_track_stays_within_a_quarter_percent(name):
    # The height drifts with the IMU's pitch bias (0.5 deg 1 sigma), a limit no wheel odometry
    # can remove: the wheels measure along the ground, the IMU says how that ground is tilted.
    error, planar_error, horizontal, distance = ground_truth_run(name, sensors='mems_vn100')
    assert horizontal / distance < 0.0025
    assert planar_error > 5 * horizontal


#: The replay below: obstacle_course for this long (s), and the injected z gyro bias, a
#: Gauss-Markov process of this sigma (rad/s: 100 deg/h, a gyro ten times worse in-run than the
#: VN-100 class) and correlation time (s), tracked (step 2b) with the same time constant; one
#: realisation per seed.
REPLAY_SECONDS = 180.0
REPLAY_BIAS_SIGMA = math.radians(100.0) / 3600.0
REPLAY_BIAS_TIME = 90.0
REPLAY_SEEDS = range(8)


@pytest.fixture(scope='module')
def obstacle_course_inputs():
    """The odometry's inputs over obstacle_course, recorded once, and the true final yaw.

    The library controller drives the plant on the scenario's VN-100 class sensors, encoders
    as measured, the gyro without its slowly varying bias (the replay injects its own).
    """
    from duaxel_control.resources import scenario_path
    from duaxel_control.sim.scenario import load_scenario

    scenario = load_scenario(scenario_path('obstacle_course'))
    assert scenario.sensors.profile == 'mems_vn100'
    scenario = dataclasses.replace(scenario, sensors=dataclasses.replace(scenario.sensors,
                                                                         gyro_bias=0.0))
    recorder = _Recorder()
    (_,), truth, true_yaw = library_run(scenario, lambda geometry, start: (recorder,),
                                        seconds=REPLAY_SECONDS, measured=True)
    return recorder.inputs, true_yaw, truth


class _Recorder:
    """Stands in for an odometry in :func:`library_run`: keeps each update's arguments."""

    def __init__(self):
        self.inputs = []

    def update(self, *args):
        self.inputs.append(args)
        return None


def wandering_bias(seed, steps, dt):
    """A stationary first-order Gauss-Markov bias (rad/s) sampled every ``dt`` s."""
    rng = np.random.default_rng(seed)
    decay = math.exp(-dt / REPLAY_BIAS_TIME)
    bias = np.empty(steps)
    bias[0] = REPLAY_BIAS_SIGMA * rng.standard_normal()
    for k in range(1, steps):
        bias[k] = decay * bias[k - 1] + REPLAY_BIAS_SIGMA * math.sqrt(
            1.0 - decay * decay) * rng.standard_normal()
    return bias


def replayed_yaw_error(inputs, bias, true_yaw, config):
    """|final yaw - true yaw| (rad) of an Odometry3D fed ``inputs`` with ``bias`` on gyro z."""
    odometry = Odometry3D(GEOMETRY, config)
    for args, b in zip(inputs, bias):
        gyro = args[7]
        state = odometry.update(*args[:7], (gyro[0], gyro[1], gyro[2] + b))
    return abs(math.remainder(state.yaw - true_yaw, math.tau)), state


@pytest.mark.sim
def test_on_obstacles_the_wheels_keep_a_wandering_gyro_bias_out_of_the_heading(
        obstacle_course_inputs):
    # obstacle_course's alternating one-sided obstacles, no start-up calibration (the drive
    # starts at once): a wandering bias integrates into the gyro's heading, while the wheels'
    # own heading error stays bounded; step 2b follows the bias from the wheels. Judged over
    # the bias realisations, as RMS heading errors.
    inputs, true_yaw, truth = obstacle_course_inputs
    assert truth[0] > 17.0                                   # six obstacles passed
    # The tracking knows the gyro's class: its in-run stability is the injected sigma.
    tracked = OdometryConfig(gyro_bias_tracking_time=REPLAY_BIAS_TIME, startup_calibration=False,
                             gyro_bias_stability=REPLAY_BIAS_SIGMA)
    gyro_only = OdometryConfig(gyro_bias_tracking_time=math.inf, startup_calibration=False,
                               gyro_bias_stability=REPLAY_BIAS_SIGMA)
    errors, drifts = [], []
    for seed in REPLAY_SEEDS:
        bias = wandering_bias(seed, len(inputs), inputs[0][0])
        error, state = replayed_yaw_error(inputs, bias, true_yaw, tracked)
        drift, plain = replayed_yaw_error(inputs, bias, true_yaw, gyro_only)
        assert state.gyro_bias[2] != 0.0 and plain.gyro_bias == (0.0, 0.0, 0.0)
        errors.append(error)
        drifts.append(drift)
    rms_error, rms_drift = (math.sqrt(np.mean(np.square(values))) for values in (errors, drifts))
    assert rms_drift > math.radians(2.0)                     # the bias did reach the heading
    # The tracking takes a window only where it could be a bias (wheels that agree, or a mean
    # that stays within the bias's possible excursion over 30 s), so slip cannot drag it: here
    # it removes a quarter of the drift (measured 0.74 of it, RMS over the realisations).
    assert rms_error < 0.8 * rms_drift
    # Without a bias the tracking costs little: the wheels' heading error it lets in.
    clean, _ = replayed_yaw_error(inputs, np.zeros(len(inputs)), true_yaw, tracked)
    assert clean < math.radians(0.3)
