"""3D kinematic odometry of DuAxel from wheel rates, joint angles and the IMU, no ROS.

The pose of ``base_link`` (the body frame {EE}) in ``odom`` (REP-105) is integrated from the body
twist that best explains, in the least-squares sense, the wheels' rolling constraints on the
contact-point model of :mod:`duaxel_control.kinematics` (the velocity kinematics of Seegmiller &
Kelly's wmrde, on DuAxel's two chains). The derivation and the symbol table are in
``docs/odometry.md``; in short, per step:

1. **Contact constraints.** The contact point ``c_k`` of wheel k is fixed in its Axel at
   ``[0, +-d/2, -(b + r)]`` (left +). Rolling without slip on ground tangent to the Axel's x-y
   plane, its velocity in the Axel frame is ``[r omega_k, 0, 0]``: rolling, lateral and normal
   components (``r omega_k cos(slope_k)`` with ``slope_k`` the wheel's own terrain slope from
   Alg. 2, ``slope_correction``). With the Axel's joint velocity ``u`` and angular velocity
   ``Omega`` (Axel frame, ``h = b + r``), the six rows of one Axel combine (sums and
   differences of its two wheels, an orthogonal change of rows that leaves the weighted least
   squares unchanged) into five::

       u_x - h Omega_y = V_a = r (omega_l + omega_r) / 2      (rolling, mean)
       Omega_z         = W_a = r (omega_r - omega_l) / d      (rolling, difference)
       u_y + h Omega_x = 0                                    (lateral)
       u_z             = 0,      Omega_x = 0                  (normal: flat contact plane)

   ``u = R_a^T (v + omega x p_j)`` and ``Omega = R_a^T omega + (joint axes) qdot`` are linear in
   the unknowns ``x = [v (3), omega (3), qdot = (dPsi_r, dPsi_f, dPhi_f)]`` (body frame), with
   ``R_a = Rz(Psi_r)`` (rear) and ``Rx(Phi_f) Rz(Psi_f)`` (front), ``p_j = [-+L/2, 0, 0]``.
2. **Fusion.** The gyro ``omega = g`` and the joint rates measured by differencing the joint
   angles are rows too (the gyro less its bias estimate, :mod:`~duaxel_control.gyro_bias`;
   while the rover stands still, the wheels, joints, gyro and accelerometer still, the gyro row
   says zero rotation and its reading updates the bias), each weighted by its inverse variance:
   ``x = (A^T W A)^-1 A^T W y``, ``Sigma_x = (A^T W A)^-1``. The heading rate is the fused
   one; the IMU orientation's yaw is never used.
   **2b.** While driving, the gyro's z disagreement with the rate the contact and joint-rate
   rows alone give (``omega_kin - g = (I - w C)^-1 (omega - g)``, ``C`` the omega block of
   ``Sigma_x``) goes to the bias estimate, which follows it where a bias could be the cause
   and refuses it where it is slip (:meth:`GyroBias.track
   <duaxel_control.gyro_bias.GyroBias.track>`).
   **2c. Level ground.** Where the wheels have agreed for a tracking window (the slip
   residual's mean square over the last 10 s of driving within a clean window's), the flat
   contact plane holds: the body's roll and pitch rates are ``omega_kin``'s, and its yaw rate
   is the gyro's and the wheels' fused by their errors (the gyro's white noise against a slip
   all four wheels share, which no residual shows, times the turn rate): the wheels' driving
   straight, the gyro's in a turn. The velocity is the least squares' given that rate, so
   neither the gyro's x/y bias (through the contact rows) nor, driving straight, its z bias
   and white noise reach the pose.
3. **Slip indicator.** ``residual``: RMS over the 12 per-wheel constraint rows (m/s) of
   ``A x - y``. A slipping wheel, a skidding Axel or a contact far from the modelled one
   (an obstacle's edge) makes the wheels disagree with each other and with the gyro.
4. **Pose.** Roll and pitch are the IMU's (absolute, drift-free). Yaw:
   ``dpsi/dt = (omega_y sin(phi) + omega_z cos(phi)) / cos(theta)`` (ZYX Euler rates).
   Position: ``p += sinc(dpsi/2) R(phi_m, theta_m, psi_m) v dt`` at the step's mid angles (exact
   arc integration of ros2_controllers' odometry on flat ground, second order in 3D).
5. **Covariance.** The twist covariance is the least squares' under the rows' own errors,
   ``M A'W R W A M`` (``M = Sigma_x``): the gyro rows' its white noise ``N_g``, every other
   row its figure times their misfit over its expectation (``chi^2 / redundancy`` of those
   rows, averaged over :data:`MISFIT_AVERAGING`): the velocity's grows with slip, the rates'
   stay the gyro's. The covariance of ``(pose, b_z, s)``, the pose with the z gyro bias error
   and the wheels' scale error, propagates as
   ``P = J blockdiag(P, Sigma_(v,omega), sigma_tilt^2 I2) J^T`` (+ the bias's wander) with
   ``J`` the Jacobian of step 4 in the previous state, the twist and the IMU tilt; each window
   step 2b folds into the bias measures ``b_z`` in ``P`` too; the
   roll/pitch block is the IMU's ``tilt_noise^2``.

:class:`PlanarOdometry` is the baseline: ros2_controllers' diff_drive formulas on the averages of
both Axels, flat-ground exact arc integration, the same ``update`` signature.

The parts have modules of their own, their public names importable from here:
:mod:`~duaxel_control.odometry_constraints` (step 1's rows), :mod:`~duaxel_control.
odometry_config` (the noise model), :mod:`~duaxel_control.planar_odometry` (the estimate, what
both odometries keep, the baseline); steps 2-5's arithmetic is compiled in
:mod:`~duaxel_control.odometry_solve`.
"""

import math
import struct

import numpy as np

from duaxel_control.geometry import Geometry  # noqa: F401 (doctests)
from duaxel_control.gyro_bias import (BIAS_SIGMAS, CLEAN_RESIDUAL, GyroBias, STILL_SIGMAS,
                                      TRACKING_PART, TRACKING_WINDOW)
# The constraint rows (step 1), the noise model, and what both odometries share: their own
# modules, their names importable from here as well.
from duaxel_control.odometry_config import OdometryConfig
from duaxel_control.odometry_constraints import (_CONTACT_CELLS, _contact_entries,
                                                 _contact_lengths, _residual_scales,
                                                 _row_weights, _trig, constraint_system)
from duaxel_control.odometry_solve import integrate, solve_rows
from duaxel_control.planar_odometry import (_ARC_EPSILON, _checked, _checked_force,
                                            _PoseKeeper, OdometryState, PlanarOdometry)
from duaxel_control.velocity_scaling import VelocityScaler

#: det(I - w C) below this: the wheels and joints alone do not fix the body rate (step 2b).
_SINGULAR_KINEMATICS = 1e-12
#: Time over which the rows' misfit is averaged to scale the twist covariance, s.
MISFIT_AVERAGING = 1.0

_new_tuple = tuple.__new__
_FULL_TURN = 2 * math.pi


class Odometry3D(_PoseKeeper):
    """3D kinematic odometry (module docstring, steps 1-5); one instance per rover.

    Args:
        geometry: :class:`~duaxel_control.geometry.Geometry` (L, d, r, b).
        config: :class:`OdometryConfig` noise model.
        pose: initial ``(x, y, z, roll, pitch, yaw)``, zeros if None.

    Straight and level at 1 m/s for 1 s:

    >>> odometry = Odometry3D(Geometry(1.2, 1.0, 0.25, 0.15))
    >>> for _ in range(50):
    ...     state = odometry.update(0.02, (4.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,) * 3)
    >>> round(state.x, 9), round(state.yaw, 9), round(state.residual, 9)
    (1.0, 0.0, 0.0)
    """

    def __init__(self, geometry, config=None, pose=None):
        self._set_model(geometry, config)
        contact = _row_weights(geometry, self._config)
        gyro_w = 1 / self._config.gyro_noise ** 2
        joint_w = 1 / self._config.joint_rate_noise ** 2
        # Rows: 10 contact rows, 3 gyro rows, 3 joint-rate rows (not before a joint history).
        weights = np.concatenate([contact, [gyro_w] * 3, [joint_w] * 3])
        self._scales = _residual_scales(geometry)
        self._lengths = _contact_lengths(geometry)
        h = geometry.contact_drop
        # [A | y] of steps 1-2, kept from step to step: the contact rows' constant entries
        # come from constraint_system, _contact_entries rewrites the others in place, then
        # the targets of the gyro rows and the joint-rate rows. With the joint-rate rows (16)
        # and without (13).
        self._system = np.zeros((16, 10))
        self._system[:10] = constraint_system(geometry, (0.0,) * 4, 0.0, 0.0, 0.0)
        self._system[10:, 3:9] = np.eye(6)
        self._system_first = self._system[:13].copy()
        self._system_flat = self._system.reshape(-1)
        self._system_first_flat = self._system_first.reshape(-1)
        cells = _CONTACT_CELLS + tuple((row, 9) for row in range(10, 16))
        self._index = np.array([10 * row + column for row, column in cells], dtype=np.intp)
        self._index_first = self._index[:-3]
        # The entries are packed into a buffer first, then scattered: numpy's conversion of a
        # list of floats costs more than packing and scattering an array.
        self._entries = np.empty(len(self._index))
        self._entries_first = np.empty(len(self._index_first))
        self._pack_entries = struct.Struct(f'{len(self._index)}d').pack_into
        self._pack_entries_first = struct.Struct(f'{len(self._index_first)}d').pack_into
        # Steps 2, 3 and 5's buffers (odometry_solve): Sigma_x, A x - y per row, and per row
        # the factors of its squared misfit in the two sums of steps 3 and 5: [per-wheel factor
        # of the contact rows (0 for the others) | the weight of every row but the gyro's].
        self._sigma_x = np.empty((9, 9))
        self._misfit, self._misfit_first = np.empty(16), np.empty(13)
        kinematic = weights.copy()
        kinematic[10:13] = 0.0
        self._sums = np.column_stack([np.concatenate([self._scales, np.zeros(6)]), kinematic])
        self._sums_first = np.ascontiguousarray(self._sums[:13])
        # Per case (with the joint-rate rows, without): [A | y] (and flat), W, A x - y, the sums.
        self._rows = (self._system, self._system_flat, weights, self._misfit, self._sums)
        self._rows_first = (self._system_first, self._system_first_flat, weights[:13].copy(),
                            self._misfit_first, self._sums_first)
        base, half = geometry.wheelbase / 2, geometry.wheel_separation / 2
        self._slope_lengths = (half, h, base, -base)
        self._slopes = VelocityScaler(geometry.wheel_radius,
                                      max_slope=self._config.max_terrain_slope,
                                      min_travel=self._config.slope_min_travel,
                                      window=self._config.slope_window)
        # Step 5: P (8: the pose, the z gyro bias error, the wheels' scale error) propagates
        # with the twist covariance (6) and the IMU tilt's noise (2).
        self._tilt_variance = self._config.tilt_noise ** 2
        self._bias_walk = 2.0 * self._config.gyro_bias_stability ** 2 / (
            self._config.gyro_bias_tracking_time)
        self._scale_variance = self._config.wheel_scale_noise ** 2
        self._misfit_factor = 1.0            # chi^2 / redundancy, averaged (step 5)
        # Step 2c with step 2b: the level-ground fusion and its record of the slip residual.
        self._level_fusion = math.isfinite(self._config.gyro_bias_tracking_time)
        self._level_band = (STILL_SIGMAS * self._config.gyro_white_noise + BIAS_SIGMAS
                            * math.sqrt(2.0) * self._config.gyro_bias_stability)
        # The gyro rows' own errors: the gyro's white noise (step 5), times w^2 (w M E M).
        self._gyro_white = (gyro_w * self._config.gyro_white_noise) ** 2
        self._bias = GyroBias(self._config)
        self._gyro_weight = gyro_w
        self._standstill_limit = self._config.standstill_wheel_rate
        self._slope_correction = self._config.slope_correction
        self._standing = False
        # joints count as still below 3 sigma of the differenced-angle noise, each
        self._joint_still = 9 * self._config.joint_rate_noise
        self._augmented = np.full(10, -1.0)       # [x, -1], so [A | y] @ it = A x - y
        self._solution, self._twist = self._augmented[:9], self._augmented[:6]
        self.reset(pose)

    @property
    def geometry(self):
        """The :class:`~duaxel_control.geometry.Geometry` of the model."""
        return self._geometry

    @property
    def config(self):
        """The :class:`OdometryConfig` noise model."""
        return self._config

    @property
    def gyro_bias(self):
        """The :class:`~duaxel_control.gyro_bias.GyroBias` estimate subtracted from the gyro."""
        return self._bias

    @property
    def calibration(self):
        """The start-up calibration's :class:`~duaxel_control.gyro_bias.CalibrationStatus`."""
        return self._bias.calibration

    def reset(self, pose=None):
        """Restart at ``pose`` (see ``_PoseKeeper.reset``) and forget the joint history.

        The gyro bias estimate is kept: it belongs to the sensor, not to the pose; its
        variance and the wheels' scale variance start the covariance of step 5 afresh.
        """
        super().reset(pose)
        self._state_covariance = np.zeros((8, 8))
        self._state_covariance[6, 6] = self._bias.z_variance
        self._state_covariance[7, 7] = self._scale_variance
        self._joints = None
        # Step 2c: driving time, mean square slip residual, yaw rate averaged over 1 s.
        self._level_time = self._level_misfit = self._level_turn = 0.0
        self._slopes.reset()
        self._cosines = (1.0,) * 4           # cos(slope) per wheel

    def with_model(self, geometry, config):
        """A new estimator of ``geometry`` and ``config`` at this pose, with this gyro bias.

        For a parameter change at run time: the pose and what was learnt of the sensor stay
        (the :class:`~duaxel_control.gyro_bias.GyroBias` itself, calibration included; its own
        settings are fixed after start-up, so only the geometry and Alg. 2's change here).
        """
        state = self.state
        other = Odometry3D(geometry, config,
                           pose=(state.x, state.y, state.z, state.roll, state.pitch, state.yaw))
        other._bias = self._bias
        other._state_covariance[6, 6] = self._bias.z_variance
        return other

    def update(self, dt, wheel_rates, steer_rear, steer_front, front_roll, body_roll,
               body_pitch, gyro, specific_force=None):
        """Advance the estimate by one step of ``dt`` seconds; return the :class:`OdometryState`.

        Args:
            dt: time since the previous update, s (>= 0; 0 updates the twist only).
            wheel_rates: ``[rear_left, rear_right, front_left, front_right]`` wheel joint
                rates, rad/s (+ = rolling forward).
            steer_rear, steer_front: Psi_r, Psi_f, rad (CCW +, relative to the body).
            front_roll: Phi_f, rad.
            body_roll, body_pitch: the IMU's phi, theta, rad (its yaw is not an input).
            gyro: body angular rates ``(x, y, z)`` in base_link, rad/s (raw: the bias
                estimate is subtracted here).
            specific_force: the accelerometer ``(x, y, z)``, m/s^2, or ``None``: with it a
                standstill must be still to the accelerometer too (``gyro_bias``).

        Raises ``ValueError`` on a non-finite or malformed input, before changing any state.
        """
        # A plain tuple, unpacked at once: this runs every control step.
        dt, rates, steer_rear, steer_front, front_roll, roll, pitch, g = _checked(
            dt, wheel_rates, steer_rear, steer_front, front_roll, body_roll, body_pitch, gyro)
        force = None if specific_force is None else _checked_force(specific_force)
        joints = (steer_rear, steer_front, front_roll)
        previous = self._joints
        self._joints = joints
        # Standstill: the wheels and joints are still, and the IMU agrees (a hand on the
        # rover moves the gyro and the tilt while the wheels stay still): the gyro reads its
        # bias alone.
        limit = self._standstill_limit
        rl, rr, fl, fr = rates
        kinematic_still = (previous is not None and dt > 0.0 and abs(rl) < limit
                           and abs(rr) < limit and abs(fl) < limit and abs(fr) < limit
                           and abs(steer_rear - previous[0]) + abs(steer_front - previous[1])
                           + abs(front_roll - previous[2]) < self._joint_still * dt)
        bias_estimate = self._bias
        standing = self._standing = (bias_estimate.update(dt, kinematic_still, g, force)
                                     if kinematic_still or bias_estimate.watching else False)
        if standing:
            g = (0.0, 0.0, 0.0)          # standing wheels on the ground: no rotation
        else:
            bias = bias_estimate.bias
            g = (g[0] - bias[0], g[1] - bias[1], g[2] - bias[2])
        trig = _trig(steer_rear, steer_front, front_roll)
        tilt = (math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch))
        if self._slope_correction:
            # Alg. 2's per-wheel terrain slope: a wheel on a slope of its own rolls r omega
            # along it, r omega cos(slope) along its Axel (step 1's rolling targets).
            c0, c1, c2, c3 = self._slope_cosines(trig, tilt, rates, dt)
            rates = (rl * c0, rr * c1, fl * c2, fr * c3)
        entries = _contact_entries(self._lengths, rates, trig)
        joint_rows = previous is not None and dt > 0.0
        if joint_rows:
            # the gyro rows' targets, then the joint-rate rows'
            buffer = self._entries
            self._pack_entries(buffer, 0, *entries, g[0], g[1], g[2],
                               (steer_rear - previous[0]) / dt, (steer_front - previous[1]) / dt,
                               (front_roll - previous[2]) / dt)
            system, flat, weights, misfit_rows, sums = self._rows
            flat[self._index] = buffer
            redundancy = 7                      # 16 rows, 9 unknowns
        else:                                   # no joint history yet: no joint-rate rows
            buffer = self._entries_first
            self._pack_entries_first(buffer, 0, *entries, g[0], g[1], g[2])
            system, flat, weights, misfit_rows, sums = self._rows_first
            flat[self._index_first] = buffer
            redundancy = 4
        # Steps 2, 3 and 5 (odometry_solve): Sigma_x = (A'WA)^-1, the solution x, the slip
        # residual (RMS per wheel, m/s) and the rows' misfit factor, the twist covariance.
        covariance, twist_covariance = self._sigma_x, np.empty((6, 6))
        wheel_sum, _, factor = solve_rows(
            system, weights, sums, covariance, self._solution, misfit_rows, twist_covariance,
            redundancy, self._gyro_weight, self._gyro_white, self._misfit_factor,
            min(1.0, dt / MISFIT_AVERAGING) if dt > 0.0 else 0.0)
        self._misfit_factor = factor
        residual = math.sqrt(wheel_sum / 12.0)
        c55 = covariance.item(50)
        vx, vy, vz, wx, wy, wz = self._twist.tolist()
        w = self._gyro_weight               # the fused rates' share of the gyro's z
        shares = (w * covariance.item(41), w * c55)
        if joint_rows and not kinematic_still and bias_estimate.calibrated:
            kinematic = self._kinematic_rates(covariance, (wx, wy, wz), g)
            if kinematic is not None:
                share = self._level_share(dt, residual, wz, g)
                bias_estimate.track(dt, g[2] - kinematic[2], residual, wz,
                                    1.0 if share is None else share)
                if share is not None:
                    (vx, vy, vz), (wx, wy, wz) = self._level_rates(covariance, (wx, wy, wz),
                                                                   g, kinematic, share)
                    shares = (0.0, share)
        return self._integrate(dt, roll, pitch, tilt, (vx, vy, vz), (wx, wy, wz),
                               twist_covariance, residual, shares)

    def _kinematic_rates(self, covariance, angular, gyro):
        """Step 2b: the body rate ``omega_kin`` of the contact and joint-rate rows alone.

        The gyro rows (weight ``w``, targets ``g``, the bias-corrected rates) taken out of the
        normal equations leave the body rate that the contact and joint-rate rows alone give.
        In information form ``C^-1 = J_k + w I`` (``C`` the fused twist covariance's omega
        block, ``J_k`` the kinematic rows' information about omega) and ``C^-1 omega = J_k
        omega_kin + w g``, so ``omega_kin - g = (I - w C)^-1 (omega - g)``: one symmetric 3x3
        solve, by its adjugate. ``g_z - omega_kin,z`` is the bias left in the gyro's z rate
        plus the kinematics' own error (slip); :meth:`GyroBias.track
        <duaxel_control.gyro_bias.GyroBias.track>` judges which. None where the wheels and
        joints alone do not fix the rate (``I - w C`` singular).
        """
        entry = covariance.item          # C is symmetric: its upper triangle
        w = self._gyro_weight
        m00, m11, m22 = 1.0 - w * entry(30), 1.0 - w * entry(40), 1.0 - w * entry(50)
        p01, p02, p12 = w * entry(31), w * entry(32), w * entry(41)   # M_ij = -p_ij
        r0, r1, r2 = angular[0] - gyro[0], angular[1] - gyro[1], angular[2] - gyro[2]
        shared = p01 * p12 + m11 * p02
        det = m00 * (m11 * m22 - p12 * p12) - p01 * (p01 * m22 + p12 * p02) - p02 * shared
        if not abs(det) > _SINGULAR_KINEMATICS:
            return None
        # (I - w C)^-1 r by the adjugate of M = [[m00, -p01, -p02], [-p01, m11, -p12], ...]
        a01, a12 = p01 * m22 + p02 * p12, m00 * p12 + p01 * p02
        x0 = ((m11 * m22 - p12 * p12) * r0 + a01 * r1 + shared * r2) / det
        x1 = (a01 * r0 + (m00 * m22 - p02 * p02) * r1 + a12 * r2) / det
        x2 = (shared * r0 + a12 * r1 + (m00 * m11 - p01 * p01) * r2) / det
        return gyro[0] + x0, gyro[1] + x1, gyro[2] + x2

    def _level_share(self, dt, residual, yaw_rate, gyro):
        """Step 2c: the gyro's share of the yaw rate on level ground, or None (elsewhere).

        Level ground is where the wheels agree with each other and with the flat contact
        plane: the slip residual's mean square over the last ``TRACKING_WINDOW`` of driving
        (:mod:`~duaxel_control.gyro_bias`, 10 s) within ``CLEAN_RESIDUAL`` squared, as in a
        clean window of step 2b, after that much driving since the reset. There the yaw rates
        of the gyro and of the wheels are fused by their errors over such a window: the
        gyro's white noise averaged over it, ``N_g^2 dt / W``, against the wheels' error
        from a slip that all four share (which no residual shows), ``(uniform_slip_noise
        omega_z)^2``, ``omega_z`` the yaw rate averaged over ``TRACKING_PART`` (1 s). The
        encoders' own errors are angles (quantisation), which do not integrate. Straight, the
        wheels' rate; in a turn, the gyro's. A gyro (less its bias) that reads a roll or pitch
        rate beyond its noise and what its bias can have moved (``K N_g + K_b sqrt 2
        sigma_b``, the still test's band) says the ground under the rover is not one plane:
        the window starts afresh.
        """
        if not self._level_fusion or dt <= 0.0:
            return None
        if abs(gyro[0]) > self._level_band or abs(gyro[1]) > self._level_band:
            self._level_time = 0.0
            return None
        self._level_time += dt
        gain = dt / min(self._level_time, TRACKING_WINDOW)
        self._level_misfit += gain * (residual * residual - self._level_misfit)
        turn = self._level_turn = self._level_turn + min(1.0, dt / TRACKING_PART) * (
            yaw_rate - self._level_turn)
        if self._level_time < TRACKING_WINDOW or self._level_misfit > CLEAN_RESIDUAL ** 2:
            return None
        wheels = (self._config.uniform_slip_noise * turn) ** 2
        gyro = self._config.gyro_white_noise ** 2 * dt / TRACKING_WINDOW
        return wheels / (wheels + gyro)

    def _level_rates(self, covariance, angular, gyro, kinematic, share):
        """Step 2c: the twist on level ground, from the wheels' body rates and the gyro's yaw.

        On level ground the flat contact plane holds: the wheels' roll and pitch rates are the
        body's (``omega_kin,x``, ``omega_kin,y``), and its yaw rate is ``share g_z + (1 -
        share) omega_kin,z``. The velocity follows as the least squares' given that rate:
        ``v + M_v,omega M_omega,omega^-1 Delta omega`` (``M = Sigma_x``), the kinematic rows'
        own regression of ``v`` on ``omega`` (the gyro rows inform ``omega`` alone).
        """
        wx, wy, wz = angular
        fused = (kinematic[0], kinematic[1], share * gyro[2] + (1.0 - share) * kinematic[2])
        d0, d1, d2 = fused[0] - wx, fused[1] - wy, fused[2] - wz
        entry = covariance.item          # symmetric: M_omega,omega^-1 by its adjugate
        c00, c01, c02, c11, c12, c22 = (entry(30), entry(31), entry(32), entry(40), entry(41),
                                        entry(50))
        a00, a01, a02 = c11 * c22 - c12 * c12, c02 * c12 - c01 * c22, c01 * c12 - c02 * c11
        a11, a12, a22 = c00 * c22 - c02 * c02, c01 * c02 - c00 * c12, c00 * c11 - c01 * c01
        det = c00 * a00 + c01 * a01 + c02 * a02
        if not abs(det) > 0.0:
            return tuple(self._twist[:3].tolist()), angular
        k0 = (a00 * d0 + a01 * d1 + a02 * d2) / det
        k1 = (a01 * d0 + a11 * d1 + a12 * d2) / det
        k2 = (a02 * d0 + a12 * d1 + a22 * d2) / det
        vx, vy, vz = self._twist[:3].tolist()
        return ((vx + entry(3) * k0 + entry(4) * k1 + entry(5) * k2,
                 vy + entry(12) * k0 + entry(13) * k1 + entry(14) * k2,
                 vz + entry(21) * k0 + entry(22) * k1 + entry(23) * k2), fused)

    def _measured_bias(self):
        """Step 5: the windows step 2b folded into the z bias, into the covariance ``P``.

        A window of gain ``g`` leaves the bias error ``e_b' = (1 - g) e_b + g n``, its noise
        ``n`` of the variance that gain implies, ``R = (1 - g) P_bb / g``; one that also took
        ``D`` s of the bias change off the heading leaves ``e_psi' = e_psi + g D (e_b - n)``.
        So ``P' = T P T' + g (1 - g) P_bb u u'``, ``T`` the identity but ``T_bb = 1 - g``,
        ``T_psi,b = g D``, and ``u`` zero but ``u_b = 1``, ``u_psi = -D``.
        """
        covariance = self._state_covariance
        for gain, heading_time in self._bias.measurements:
            transform = np.eye(8)
            transform[6, 6] = 1.0 - gain
            transform[5, 6] = gain * heading_time
            noise = np.zeros(8)
            noise[6], noise[5] = 1.0, -heading_time
            covariance = (transform @ covariance @ transform.T
                          + gain * (1.0 - gain) * covariance[6, 6] * np.outer(noise, noise))
        self._bias.measurements.clear()
        self._state_covariance = covariance

    def _slope_cosines(self, trig, tilt, rates, dt):
        """``cos(slope)`` per wheel from Alg. 2 (``velocity_scaling.VelocityScaler``).

        Heights of the contact points in {W} (``kinematics.contact_heights``, inline) feed the
        same slope fit the controller uses, over ``slope_window`` of each wheel's travel; a
        still wheel keeps its slope.
        """
        if dt <= 0.0:
            return self._cosines
        c, s, cf, sf, cr, sr = trig
        half, h, base, neg_base = self._slope_lengths
        # Third row of Ry(pitch) Rx(roll) times the body contact points (kinematics);
        # tilt = (sin, cos) of roll, then of pitch.
        sin_roll, cos_roll, sin_pitch, cp = tilt
        t0 = -sin_pitch
        t1, t2 = cp * sin_roll, cp * cos_roll
        rear_x, rear_y = half * s, half * c
        front_x, front_y, front_z = half * sf, half * cf * cr, half * cf * sr
        t2h, hsr, hcr = t2 * h, h * sr, h * cr       # products both wheels of an Axel use
        z0 = t0 * (neg_base - rear_x) + t1 * rear_y - t2h
        z1 = t0 * (neg_base + rear_x) - t1 * rear_y - t2h
        z2 = t0 * (base - front_x) + t1 * (front_y + hsr) + t2 * (front_z - hcr)
        z3 = t0 * (base + front_x) + t1 * (hsr - front_y) + t2 * (-front_z - hcr)
        # The controller's own Alg. 2 estimator (a height-vs-travel fit that noise cannot
        # bias) on the heights above the two lowest contacts (VelocityScaler.advance, inline):
        # cos(slope) = 1 / s_comp.
        low = sorted((z0, z1, z2, z3))
        ground = 0.5 * (low[0] + low[1])
        scales = self._slopes.advance_heights((z0 - ground, z1 - ground, z2 - ground,
                                               z3 - ground), rates, dt)
        cosines = self._cosines = (1.0 / scales[0], 1.0 / scales[1], 1.0 / scales[2],
                                   1.0 / scales[3])
        return cosines

    def _integrate(self, dt, roll, pitch, tilt, linear, angular, twist_covariance, residual,
                   shares):
        """Steps 4-5: pose and covariance from the fused twist (``tilt``: see :meth:`update`).

        ``shares``: ``d omega_(y, z) / d g_z``, how much of a gyro z error the fused rates carry.
        The step's change and ``P'`` are compiled (:func:`~duaxel_control.odometry_solve.
        integrate`); the heading's wrap and the bias's correction of it are here.
        """
        x, y, z, roll0, pitch0, yaw0 = self._pose
        if self._last is None:            # the first tilt measured replaces the reset one
            roll0, pitch0 = roll, pitch
        vx, vy, vz = linear
        if self._bias.measurements:
            self._measured_bias()
        covariance = np.empty((8, 8))
        dx, dy, dz, dyaw = integrate(
            roll0, pitch0, yaw0, roll, pitch, tilt[0], tilt[1], tilt[3], vx, vy, vz, angular[1],
            angular[2], dt, shares[0], shares[1], _ARC_EPSILON, self._state_covariance,
            twist_covariance, self._tilt_variance, self._standing, self._bias.z_variance,
            self._bias_walk * dt, covariance)
        correction = self._bias.heading_correction
        if correction:
            self._bias.heading_correction = 0.0
        yaw = math.remainder(yaw0 + dyaw + correction, _FULL_TURN)   # wrap_angle, inline
        pose = self._pose = [x + dx, y + dy, z + dz, roll, pitch,
                             math.pi if yaw == -math.pi else yaw]
        self._distance += dt * math.sqrt(vx * vx + vy * vy + vz * vz)
        self._state_covariance = covariance
        # OdometryState(...) by tuple.__new__, every field given: the named tuple's own
        # __new__ is a Python function call more.
        self._last = _new_tuple(OdometryState, (
            pose[0], pose[1], pose[2], roll, pitch, pose[5], linear, angular,
            covariance[:6, :6], twist_covariance, residual, self._distance, self._bias.bias,
            self._standing))
        return self._last


__all__ = ['constraint_system', 'MISFIT_AVERAGING', 'Odometry3D', 'OdometryConfig',
           'OdometryState', 'PlanarOdometry']
