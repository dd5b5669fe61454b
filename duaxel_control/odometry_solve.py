"""Steps 2, 3 and 5 of the 3D odometry in one compiled kernel: the weighted least squares.

:class:`~duaxel_control.odometry.Odometry3D` builds ``[A | y]`` (the contact rows of
:mod:`~duaxel_control.odometry_constraints`, the gyro rows and the joint-rate rows) and hands
it here with the rows' weights ``W``; :func:`solve_rows` returns the fused twist, its
covariance and the rows' misfit (``docs/odometry.md``):

- the normal equations ``N = A' W A``, ``b = A' W y`` and ``Sigma_x = N^-1`` by Cholesky
  (``N`` is symmetric positive definite: 9 unknowns, at least 13 independent rows), the
  solution ``x = Sigma_x b``;
- the misfit ``A x - y`` of every row, its squares summed per wheel over the contact rows (the
  slip residual) and weighted over every row but the gyro's (``chi^2`` of the kinematic rows);
- the misfit factor ``chi^2 / redundancy`` of those rows, averaged over time (step 5), and the
  twist covariance ``factor M + (w^2 N_g^2 - factor w) M E M`` (``M`` the twist block of
  ``Sigma_x``, ``E`` the gyro rows' ``A'A``, ``w`` their weight, ``N_g`` the gyro's white noise).

At 9 unknowns numpy's cost is its dispatch per call, about ten calls per step; one compiled
function does the same arithmetic in a few microseconds. The floats differ from numpy's BLAS
and LAPACK in the last bits (another order of the same sums).
"""

import math

import numpy as np

from duaxel_control.compiled import kernel

#: Unknowns ``x = [v (3), omega (3), qdot (3)]``; ``[A | y]`` has one column more.
UNKNOWNS = 9


@kernel('UniTuple(float64, 3)(float64[:, ::1], float64[::1], float64[:, ::1], '
        'float64[:, ::1], float64[::1], float64[::1], float64[:, ::1], float64, float64, '
        'float64, float64, float64)')
def solve_rows(system, weights, sums, covariance, solution, misfit, twist_covariance,
               redundancy, gyro_weight, gyro_white, factor, gain):
    """Fuse the rows ``system = [A | y]`` (rows x 10) of weights ``weights`` (per row).

    Writes ``covariance`` (9 x 9, ``Sigma_x``), ``solution`` (9, ``x``), ``misfit`` (per row,
    ``A x - y``) and ``twist_covariance`` (6 x 6). ``sums`` (rows x 2): per row, the factor of
    its misfit squared in the slip residual's sum and in ``chi^2``. ``redundancy``: rows less
    unknowns; ``factor``: the misfit factor so far, moved by ``gain`` (``min(1, dt /
    MISFIT_AVERAGING)``; 0: no step, the factor stays) towards this step's. Returns ``(sum of
    the squared wheel misfits (m^2/s^2), chi^2, the new factor)``. Raises ``ValueError`` where
    the rows do not fix the unknowns (``N`` not positive definite).
    """
    rows, n = system.shape[0], UNKNOWNS
    normal, rhs = np.empty((n, n)), np.empty(n)
    for i in range(n):                     # N = A' W A (lower triangle), b = A' W y
        for j in range(i + 1):
            total = 0.0
            for r in range(rows):
                total += system[r, i] * weights[r] * system[r, j]
            normal[i, j] = total
        total = 0.0
        for r in range(rows):
            total += system[r, i] * weights[r] * system[r, n]
        rhs[i] = total
    lower = np.zeros((n, n))               # Cholesky, N = L L'
    for j in range(n):
        pivot = normal[j, j]
        for k in range(j):
            pivot -= lower[j, k] * lower[j, k]
        if not pivot > 0.0:
            raise ValueError('the odometry rows do not fix the twist (normal matrix singular)')
        pivot = math.sqrt(pivot)
        lower[j, j] = pivot
        for i in range(j + 1, n):
            total = normal[i, j]
            for k in range(j):
                total -= lower[i, k] * lower[j, k]
            lower[i, j] = total / pivot
    inverse = np.zeros((n, n))             # L^-1, lower triangular
    for j in range(n):
        inverse[j, j] = 1.0 / lower[j, j]
        for i in range(j + 1, n):
            total = 0.0
            for k in range(j, i):
                total -= lower[i, k] * inverse[k, j]
            inverse[i, j] = total / lower[i, i]
    for i in range(n):                     # Sigma_x = L^-T L^-1
        for j in range(i + 1):
            total = 0.0
            for k in range(i, n):
                total += inverse[k, i] * inverse[k, j]
            covariance[i, j] = covariance[j, i] = total
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += covariance[i, j] * rhs[j]
        solution[i] = total
    wheel_sum = chi_square = 0.0
    for r in range(rows):                  # A x - y, its squares summed twice
        total = -system[r, n]
        for c in range(n):
            total += system[r, c] * solution[c]
        misfit[r] = total
        square = total * total
        wheel_sum += square * sums[r, 0]
        chi_square += square * sums[r, 1]
    if gain > 0.0:
        kinematic_redundancy = redundancy - 3.0 + gyro_weight * (
            covariance[3, 3] + covariance[4, 4] + covariance[5, 5])
        factor += gain * (chi_square / kinematic_redundancy - factor)
    gyro_factor = gyro_white - factor * gyro_weight
    for i in range(6):                     # factor M + (w^2 N_g^2 - factor w) M E M
        for j in range(6):
            share = (covariance[i, 3] * covariance[j, 3] + covariance[i, 4] * covariance[j, 4]
                     + covariance[i, 5] * covariance[j, 5])
            twist_covariance[i, j] = covariance[i, j] * factor + share * gyro_factor
    return wheel_sum, chi_square, factor


@kernel('void(float64[:, ::1], float64[:, ::1], float64[:, ::1], float64, boolean, float64, '
        'float64, float64[:, ::1])')
def propagate_covariance(jacobian, state_covariance, twist_covariance, tilt_variance, standing,
                         bias_variance, bias_walk, out):
    """Step 5: ``P' = J blockdiag(P, Sigma_(v,omega), tilt_variance I2) J'`` into ``out``.

    ``jacobian`` (8 x 16): the step's derivatives in the previous state (8), the twist (6) and
    the IMU tilt (2); ``state_covariance`` ``P`` (8 x 8: the pose, the z gyro bias error, the
    wheels' scale error); ``twist_covariance`` (6 x 6). ``standing``: a zero-velocity update
    measured the bias afresh, apart from the pose's errors (its row and column of ``P``
    replaced by ``bias_variance`` alone). ``bias_walk``: the bias's wander over the step, added
    to ``P'_bb``. ``out`` is exactly symmetric.
    """
    n = 8
    blocks = np.empty((n, 16))                  # J blockdiag(...)
    for i in range(n):
        for c in range(n):
            total = 0.0
            for k in range(n):
                entry = state_covariance[k, c]
                if standing and (k == 6 or c == 6):
                    entry = bias_variance if k == c else 0.0
                total += jacobian[i, k] * entry
            blocks[i, c] = total
        for c in range(6):
            total = 0.0
            for k in range(6):
                total += jacobian[i, n + k] * twist_covariance[k, c]
            blocks[i, n + c] = total
        blocks[i, 14] = jacobian[i, 14] * tilt_variance
        blocks[i, 15] = jacobian[i, 15] * tilt_variance
    for i in range(n):
        for j in range(i + 1):
            total = 0.0
            for c in range(16):
                total += blocks[i, c] * jacobian[j, c]
            out[i, j] = out[j, i] = total
    out[6, 6] += bias_walk


@kernel('UniTuple(float64, 4)(float64, float64, float64, float64, float64, float64, float64, '
        'float64, float64, float64, float64, float64, float64, float64, float64, float64, '
        'float64, float64[:, ::1], float64[:, ::1], float64, boolean, float64, float64, '
        'float64[:, ::1])')
def integrate(roll0, pitch0, yaw0, roll, pitch, sin_roll, cos_roll, cos_pitch, vx, vy, vz, wy,
              wz, dt, share_y, share_z, arc_epsilon, state_covariance, twist_covariance,
              tilt_variance, standing, bias_variance, bias_walk, out):
    """Steps 4-5: the pose's change over ``dt`` and its covariance ``P'`` into ``out``.

    From the previous tilt and heading ``(roll0, pitch0, yaw0)``, this step's IMU tilt (its
    sine and cosine of roll, cosine of pitch) and the fused twist ``v``, ``omega_y,z``:
    ``dpsi = (omega_y sin(phi) + omega_z cos(phi)) / cos(theta) dt`` (ZYX Euler rates,
    ``|cos(theta)|`` at least 1e-6) and ``dp = sinc(dpsi / 2) R(phi_m, theta_m, psi_m) v dt``
    at the mid angles (``sinc`` 1 below ``arc_epsilon``). Returns ``(dx, dy, dz, dpsi)``.
    The Jacobian ``J`` of the step in the state (x, y, z, roll, pitch, yaw, b_z, scale), the
    twist and the tilt: a z gyro bias error ``b_z`` turns the yaw by ``-(e_y s_y + e_z s_z)
    b_z dt`` (``share_y, share_z``: how much of a gyro z error the fused rates carry), a scale
    error of the wheels stretches the step; then :func:`propagate_covariance`.
    """
    if abs(cos_pitch) < 1e-6:             # copysign(max(|cos|, 1e-6), cos)
        cos_pitch = math.copysign(1e-6, cos_pitch)
    e_y, e_z = sin_roll / cos_pitch, cos_roll / cos_pitch
    dyaw = (wy * e_y + wz * e_z) * dt
    half = dyaw / 2
    k = (1.0 if abs(half) < arc_epsilon else math.sin(half) / half) * dt
    # Mid-step rotation R = Rz(psi) Ry(theta) Rx(phi).
    r_m, p_m, y_m = (roll0 + roll) / 2, (pitch0 + pitch) / 2, yaw0 + dyaw / 2
    c1, s1 = math.cos(r_m), math.sin(r_m)
    c2, s2 = math.cos(p_m), math.sin(p_m)
    c3, s3 = math.cos(y_m), math.sin(y_m)
    r00, r01, r02 = c3 * c2, c3 * s2 * s1 - s3 * c1, c3 * s2 * c1 + s3 * s1
    r10, r11, r12 = s3 * c2, s3 * s2 * s1 + c3 * c1, s3 * s2 * c1 - c3 * s1
    r20, r21, r22 = -s2, c2 * s1, c2 * c1
    # Rx v, then Ry Rx v, for the tilt derivatives.
    az = s1 * vy + c1 * vz
    bx, bz = c2 * vx + s2 * az, -s2 * vx + c2 * az
    dx = k * (r00 * vx + r01 * vy + r02 * vz)
    dy = k * (r10 * vx + r11 * vy + r12 * vz)
    dz = k * (r20 * vx + r21 * vy + r22 * vz)
    # J = [F (8x8) | G_v (3) | G_omega (3) | G_tilt (2)]. d(dp)/d(roll) = R (e_x x v) k,
    # e_x x v = (0, -vz, vy); d(dp)/d(pitch) = Rz (dRy/dtheta) Rx v k = Rz (bz, 0, -bx) k (half
    # of each tilt is the previous sample's; both errors count as one white error on the mid
    # value). x, y, z, yaw, b_z and scale carry over; roll and pitch are measured.
    jacobian = np.zeros((8, 16))
    for state in (0, 1, 2, 5, 6, 7):
        jacobian[state, state] = 1.0
    jacobian[3, 14] = jacobian[4, 15] = 1.0
    jacobian[0, 5], jacobian[0, 7] = -dy, dx
    jacobian[0, 8], jacobian[0, 9], jacobian[0, 10] = k * r00, k * r01, k * r02
    jacobian[0, 14], jacobian[0, 15] = k * (r02 * vy - r01 * vz), k * c3 * bz
    jacobian[1, 5], jacobian[1, 7] = dx, dy
    jacobian[1, 8], jacobian[1, 9], jacobian[1, 10] = k * r10, k * r11, k * r12
    jacobian[1, 14], jacobian[1, 15] = k * (r12 * vy - r11 * vz), k * s3 * bz
    jacobian[2, 7] = dz
    jacobian[2, 8], jacobian[2, 9], jacobian[2, 10] = k * r20, k * r21, k * r22
    jacobian[2, 14], jacobian[2, 15] = k * (r22 * vy - r21 * vz), -k * bx
    jacobian[5, 6] = -dt * (e_y * share_y + e_z * share_z)
    jacobian[5, 12], jacobian[5, 13] = dt * e_y, dt * e_z
    propagate_covariance(jacobian, state_covariance, twist_covariance, tilt_variance, standing,
                         bias_variance, bias_walk, out)
    return dx, dy, dz, dyaw
