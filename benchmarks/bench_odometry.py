"""Benchmark of one 3D odometry update against a naive numpy least-squares baseline.

Both estimate the same thing on the same inputs (a drive over rough ground with steer, roll,
tilt and gyro changing every step): the package's :class:`Odometry3D` (the 10 reduced rows, the
normal equations and one 9x9 inverse, the pose in plain floats) and a straightforward version
written for the comparison (Alg. 2's slopes by ``VelocityScaler``, the 12 per-wheel contact rows
built from the kinematics module with numpy, plus the gyro and joint-rate rows,
``np.linalg.lstsq``, the covariance by ``inv(A'WA)``, the pose with ``rotation_zyx``). The run
checks that the two trajectories agree, then prints median times per update and their ratio;
the last line is one JSON object.

Run: ``scripts/run.sh bench odometry [--steps N] [--repeat N]``.
"""

import argparse
import json
import math
import time

import numpy as np

from duaxel_control.geometry import Geometry
from duaxel_control.gyro_bias import GyroBias
from duaxel_control.kinematics import contact_heights, contact_points, rot_x, rot_z, rotation_zyx
from duaxel_control.odometry import Odometry3D, OdometryConfig
from duaxel_control.planar_odometry import _chord_factor
from duaxel_control.velocity_scaling import VelocityScaler

GEOMETRY = Geometry(wheelbase=1.2, wheel_separation=1.0, wheel_radius=0.25, axle_drop=0.15)
DT = 0.02


def inputs(n, seed=0):
    """Per step: (dt, wheel rates, steer_rear, steer_front, front_roll, roll, pitch, gyro)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    steer = 0.3 * np.sin(0.07 * t)
    front_roll = 0.2 * np.sin(0.23 * t + 2.0)
    roll = 0.1 * np.sin(0.31 * t)
    pitch = 0.08 * np.sin(0.17 * t + 1.0)
    speeds = 2.0 + 0.05 * rng.standard_normal((n, 4))
    gyro = 0.01 * rng.standard_normal((n, 3)) + [0.0, 0.0, 0.05]
    return [(DT, tuple(speeds[i]), float(-steer[i]), float(steer[i]), float(front_roll[i]),
             float(roll[i]), float(pitch[i]), tuple(gyro[i])) for i in range(n)]


class NaiveOdometry:
    """The same estimator written the obvious way with numpy (the baseline)."""

    def __init__(self, geometry, config):
        self.g, self.c = geometry, config
        sigmas = [config.wheel_speed_noise, config.lateral_noise, config.normal_noise] * 4
        self.sigmas = np.array(sigmas + [config.gyro_noise] * 3 + [config.joint_rate_noise] * 3)
        self.pose = np.zeros(6)
        self.bias = GyroBias(config)
        # (x, y, z, roll, pitch, yaw, z gyro bias error, wheel scale error)
        self.covariance = np.diag([0.0] * 6 + [self.bias.z_variance,
                                                config.wheel_scale_noise ** 2])
        self.misfit_factor = 1.0
        self.joints = None
        self.first = True
        self.slopes = VelocityScaler(geometry.wheel_radius, max_slope=config.max_terrain_slope,
                                     min_travel=config.slope_min_travel)

    def update(self, dt, wheel_rates, steer_rear, steer_front, front_roll, roll, pitch, gyro):
        g = self.g
        scales = self.slopes.update(contact_heights(g, roll, pitch, steer_rear, steer_front,
                                                    front_roll), wheel_rates, dt)
        wheel_rates = np.asarray(wheel_rates) / scales
        joints = np.array([steer_rear, steer_front, front_roll])
        body = contact_points(g, 0.0, 0.0, 0.0, *joints)
        rear_axes, front_axes = rot_z(steer_rear), rot_x(front_roll) @ rot_z(steer_front)
        joint_points = np.array([[-g.wheelbase / 2, 0, 0]] * 2 + [[g.wheelbase / 2, 0, 0]] * 2)
        steer_axes = np.array([[0, 0, 1.0]] * 2 + [rot_x(front_roll) @ [0, 0, 1.0]] * 2)
        rows, targets = [], []
        for k in range(4):
            axes = rear_axes if k < 2 else front_axes
            arm = body[k] - joint_points[k]
            derivative = np.zeros((3, 3))
            derivative[:, 0 if k < 2 else 1] = np.cross(steer_axes[k], arm)
            if k >= 2:
                derivative[:, 2] = np.cross([1.0, 0, 0], arm)
            for i in range(3):
                n = axes[:, i]
                rows.append(np.concatenate([n, np.cross(body[k], n), n @ derivative]))
                targets.append(g.wheel_radius * wheel_rates[k] if i == 0 else 0.0)
        rows = np.vstack([np.array(rows), np.eye(9)[3:]])
        rates = np.zeros(3) if self.joints is None else (joints - self.joints) / dt
        gyro = np.asarray(gyro) - self.bias.bias
        targets = np.concatenate([targets, gyro, rates])
        weights = 1.0 / self.sigmas
        first = self.joints is None
        if first:
            weights = weights.copy()
            weights[-3:] = 0.0
        self.joints = joints
        weighted = rows * weights[:, None]
        solution = np.linalg.lstsq(weighted, targets * weights, rcond=None)[0]
        if not first:   # step 2b: the rate of the wheels and joints alone (no gyro rows)
            kinematic = np.delete(np.arange(len(targets)), [12, 13, 14])
            alone = np.linalg.lstsq(weighted[kinematic], (targets * weights)[kinematic],
                                    rcond=None)[0]
            self.bias.track(dt, gyro[2] - alone[5],
                            math.sqrt(np.mean((rows[:12] @ solution - targets[:12]) ** 2)),
                            solution[5])
        # The misfit factor: the weighted misfit of every row but the gyro's over their
        # redundancy (18 rows less the duplicated lateral row of each Axel, 9 unknowns, less
        # the gyro rows' own: the trace of I - H over them), averaged over 1 s. The twist
        # covariance M A' W R W A M with the rows' errors R: the gyro rows' the gyro's white
        # noise, the others' their noise figures times the factor.
        covariance = np.linalg.inv(weighted.T @ weighted)
        kinematic = np.delete(np.arange(len(targets)), [12, 13, 14])
        chi_square = float(np.sum((weighted @ solution - targets * weights)[kinematic] ** 2))
        hat = weighted @ covariance @ weighted.T
        redundancy = len(targets) - 2 - 9 - (3 if first else 0) - (3 - np.trace(hat[12:15, 12:15]))
        self.misfit_factor += min(1.0, dt / 1.0) * (chi_square / redundancy
                                                    - self.misfit_factor)
        errors = self.misfit_factor * self.sigmas ** 2
        errors[12:15] = self.c.gyro_white_noise ** 2
        weighted_rows = rows * (weights ** 2)[:, None]
        twist_covariance = (covariance @ weighted_rows.T @ np.diag(errors) @ weighted_rows
                            @ covariance)[:6, :6]
        shares = covariance[4:6, 5] / self.c.gyro_noise ** 2   # d omega_(y, z) / d g_z
        residual = math.sqrt(np.mean((rows[:12] @ solution - targets[:12]) ** 2))
        v, w = solution[:3], solution[3:6]
        x, y, z, roll0, pitch0, yaw0 = self.pose
        if self.first:
            roll0, pitch0, self.first = roll, pitch, False
        e = np.array([0.0, math.sin(roll), math.cos(roll)]) / math.cos(pitch)
        dyaw = float(e @ w) * dt
        mid = rotation_zyx((roll0 + roll) / 2, (pitch0 + pitch) / 2, yaw0 + dyaw / 2)
        step = _chord_factor(dyaw) * dt * (mid @ v)
        jacobian = np.zeros((8, 16))
        jacobian[:3, :3] = np.eye(3)
        jacobian[5, 5] = jacobian[6, 6] = jacobian[7, 7] = 1.0
        jacobian[:2, 5] = [-step[1], step[0]]
        jacobian[:3, 7] = step                                  # the wheels' scale
        jacobian[5, 6] = -dt * float(e[1:] @ shares)            # the z gyro bias
        jacobian[:3, 8:11] = _chord_factor(dyaw) * dt * mid
        jacobian[:3, 14] = _chord_factor(dyaw) * dt * (mid @ np.cross([1.0, 0, 0], v))
        h = 1e-7
        plus = rotation_zyx((roll0 + roll) / 2, (pitch0 + pitch) / 2 + h, yaw0 + dyaw / 2)
        jacobian[:3, 15] = _chord_factor(dyaw) * dt * ((plus - mid) / h @ v)
        jacobian[3, 14] = jacobian[4, 15] = 1.0
        jacobian[5, 11:14] = dt * e
        for gain, heading_time in self.bias.measurements:
            # A window of the tracking: e_b' = (1 - g) e_b + g n, e_psi' = e_psi + g D (e_b -
            # n), var(n) = (1 - g) P_bb / g.
            transform = np.eye(8)
            transform[6, 6], transform[5, 6] = 1.0 - gain, gain * heading_time
            noise = np.zeros(8)                         # g n, per unit of g n
            noise[5], noise[6] = -heading_time, 1.0
            self.covariance = (transform @ self.covariance @ transform.T + np.outer(noise, noise)
                               * gain * (1.0 - gain) * self.covariance[6, 6])
        self.bias.measurements.clear()
        blocks = np.zeros((16, 16))
        blocks[:8, :8] = self.covariance
        blocks[8:14, 8:14] = twist_covariance
        blocks[14, 14] = blocks[15, 15] = self.c.tilt_noise ** 2
        self.covariance = jacobian @ blocks @ jacobian.T
        self.covariance[6, 6] += 2 * self.c.gyro_bias_stability ** 2 / (
            self.c.gyro_bias_tracking_time) * dt
        correction, self.bias.heading_correction = self.bias.heading_correction, 0.0
        self.pose = np.array([x + step[0], y + step[1], z + step[2], roll, pitch,
                              math.remainder(yaw0 + dyaw + correction, 2 * math.pi)])
        return self.pose, self.covariance[:6, :6], residual


def median_time(update, samples, repeat):
    """Median wall time of one update (s) over ``repeat`` passes through ``samples``."""
    times = []
    for _ in range(repeat):
        for sample in samples:
            start = time.perf_counter()
            update(*sample)
            times.append(time.perf_counter() - start)
    return float(np.median(times))


def agreement(fast, naive, samples):
    """Largest pose (m/rad), relative covariance and residual (m/s) differences over a drive."""
    pose_error = covariance_error = residual_error = 0.0
    for sample in samples:
        state = fast.update(*sample)
        pose, covariance, residual = naive.update(*sample)
        pose_error = max(pose_error, float(np.max(np.abs(
            np.array([state.x, state.y, state.z, state.roll, state.pitch, state.yaw]) - pose))))
        covariance_error = max(covariance_error, float(np.max(np.abs(
            state.pose_covariance - covariance)) / max(np.max(np.abs(covariance)), 1e-300)))
        residual_error = max(residual_error, abs(state.residual - residual))
    return pose_error, covariance_error, residual_error


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=2000, help='updates per pass')
    parser.add_argument('--repeat', type=int, default=5, help='passes per implementation')
    args = parser.parse_args()
    samples = inputs(args.steps)
    # Calibrated from the start (the drive has no standstill), so step 2b runs every step.
    config = OdometryConfig(startup_calibration=False)

    pose_error, covariance_error, residual_error = agreement(
        Odometry3D(GEOMETRY, config), NaiveOdometry(GEOMETRY, config), samples)
    print(f'agreement over {args.steps} steps: pose {pose_error:.2e} m/rad, covariance '
          f'{covariance_error:.2e} (relative), residual {residual_error:.2e} m/s')

    fast_time = median_time(Odometry3D(GEOMETRY, config).update, samples, args.repeat)
    naive_time = median_time(NaiveOdometry(GEOMETRY, config).update, samples, args.repeat)
    plain_time = median_time(Odometry3D(GEOMETRY, OdometryConfig(
        startup_calibration=False, slope_correction=False)).update, samples, args.repeat)
    print(f'Odometry3D.update        median {fast_time * 1e6:8.2f} us')
    print(f'  without slope_correction      {plain_time * 1e6:8.2f} us')
    print(f'naive numpy lstsq update median {naive_time * 1e6:8.2f} us')
    print(f'ratio naive / Odometry3D        {naive_time / fast_time:8.2f} x')
    print(json.dumps({'odometry_update_median_us': round(fast_time * 1e6, 3),
                      'odometry_update_no_slope_correction_median_us': round(plain_time * 1e6, 3),
                      'naive_update_median_us': round(naive_time * 1e6, 3),
                      'speedup': round(naive_time / fast_time, 3),
                      'pose_agreement': pose_error, 'covariance_agreement': covariance_error}))


if __name__ == '__main__':
    main()
