"""Compensated steer angles Psi_comp by Newton's method (paper Alg. 1, Eqs. 9-10).

Constraint (paper Fig. 5): with the compensated steer, the rear-to-front contact vectors of the
left and right side are aligned with DuAxel's heading, and each Axel's ground-projected heading
equals the flat-terrain command ``Psi_hat``. With the contact points ``P`` in {W} (body roll and
pitch, measured front roll, candidate steer; yaw is irrelevant and taken as zero):

- Eq. 9, heading offset ``psi - alpha`` (the paper's text is garbled; this is the project's
  reading): ``delta = (dh_l a_r + dh_r a_l) / (dh_l + dh_r)`` where
  ``a_side = atan2(y_front - y_rear, x_front - x_rear)`` of that side's rear-to-front vector and
  ``dh_side = |z_front - z_rear|``: the flatter side weighs more. Both weights get ``eps`` added
  (``flat_tolerance``, m), so on flat ground the offset is the plain mean and stays smooth.
- Rotating all points by ``-delta`` makes the heading the x axis. Rotation about z turns every
  ground-projected direction by the same angle, so Eq. 10's Axel heading after the rotation is
  ``alpha_axel = beta_axel - delta`` with ``beta_axel = atan2(x_right - x_left, y_left - y_right)``
  of the unrotated points.
- Error ``e = Psi_hat - alpha_axel`` (2-vector, [rear, front]); Newton step
  ``Psi_comp <- Psi_comp - J^-1 e`` with the analytic Jacobian ``J = de/dPsi_comp``::

      J = diag(-dbeta_r/dPsi_r, -dbeta_f/dPsi_f) + [ddelta/dPsi_r, ddelta/dPsi_f] (each row)

  built from ``dP/dPsi`` in closed form (see ``kinematics.contact_point_steer_derivatives``).

The formulas are written once (``_error_terms``, ``_jacobian``) on plain arithmetic, so the same
code runs on Python floats (one state, the controller's hot path) and on numpy arrays (a batch).
"""

import math
from typing import NamedTuple

import numpy as np

from duaxel_control.geometry import finite_float, require_finite
from duaxel_control.kinematics import contact_points_dh, rot_z, tilt_rows

#: Default weight regulariser of Eq. 9, m: below this height difference a side counts as flat.
FLAT_TOLERANCE = 1e-4
_SINGULAR_DETERMINANT = 1e-12


class SteerCompensation(NamedTuple):
    """Outcome of Alg. 1 (arrays of shape ``(..., 2)`` / ``(...)`` for a batch)."""

    steer: np.ndarray          #: [Psi_comp_rear, Psi_comp_front], rad (the fallback if failed)
    iterations: int            #: Newton updates performed
    converged: bool            #: |e| < tolerance reached with a regular Jacobian
    heading_offset: float      #: psi - alpha of Eq. 9 at the returned steer, rad
    residual: float            #: max |e| at the returned steer, rad


def _math_sign(value):
    return math.copysign(1.0, value) if value else 0.0


_MATH_OPS = (math.atan2, math.cos, math.sin, _math_sign, abs)
_NUMPY_OPS = (np.arctan2, np.cos, np.sin, np.sign, np.abs)


def _state(geometry, tilt, front_roll, ops):
    """What stays fixed during one solve: rotation rows, d/2, b + r, L, cos/sin of Phi_f."""
    cos, sin = ops[1], ops[2]
    return (tilt, geometry.wheel_separation / 2, geometry.contact_drop, geometry.wheelbase,
            cos(front_roll), sin(front_roll))


def _error_terms(state, steer, nominal, flat_tolerance, ops):
    """Eq. 9-10 error e (rear, front) and heading offset, plus the terms the Jacobian reuses.

    ``state`` is :func:`_state`'s. Vectors are written out component by component (``R v``
    inline with the rotation's rows): this runs two or three times per control step, and
    function calls are most of its cost.
    """
    atan2, cos, sin, _, fabs = ops
    tilt, half, h, base, cf, sf = state
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = tilt
    cr, sr = cos(steer[0]), sin(steer[0])
    cs, ss = cos(steer[1]), sin(steer[1])
    # Rear-to-front vectors of the left and right contact points
    # (kinematics.body_contact_points), body frame, then rotated into {W}.
    bx, by, bz = base - half * ss + half * sr, half * cs * cf + h * sf - half * cr, \
        half * cs * sf - h * cf + h
    left = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
            r20 * bx + r21 * by + r22 * bz)
    bx, by, bz = base + half * ss - half * sr, -half * cs * cf + h * sf + half * cr, \
        -half * cs * sf - h * cf + h
    right = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
             r20 * bx + r21 * by + r22 * bz)
    # Left-to-right vectors of each Axel (x, y in {W}: Eq. 10 needs no z).
    bx, by = 2 * half * sr, -2 * half * cr
    axle_rear = (r00 * bx + r01 * by, r10 * bx + r11 * by)
    bx, by, bz = 2 * half * ss, -2 * half * cs * cf, -2 * half * cs * sf
    axle_front = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz)

    # Eq. 9: the left angle weighs by the right side's height difference and vice versa.
    a_left, a_right = atan2(left[1], left[0]), atan2(right[1], right[0])
    weight_left = fabs(right[2]) + flat_tolerance
    weight_right = fabs(left[2]) + flat_tolerance
    offset = (weight_left * a_left + weight_right * a_right) / (weight_left + weight_right)
    # Eq. 10 before the rotation: beta = atan2(Bx, -By) of B = P_right - P_left.
    beta_rear = atan2(axle_rear[0], -axle_rear[1])
    beta_front = atan2(axle_front[0], -axle_front[1])
    error = (nominal[0] - beta_rear + offset, nominal[1] - beta_front + offset)
    terms = (cr, sr, cs, ss, cf, sf, left, right, axle_rear, axle_front, a_left, a_right,
             weight_left, weight_right, offset)
    return error, offset, terms


def _jacobian(state, terms, ops):
    """Analytic ``de/dsteer`` (2x2 nested tuple) from :func:`_error_terms`' terms.

    ``d atan2(y, x) = (x dy - y dx) / (x^2 + y^2)`` for every angle, with the contact points'
    steer derivatives ``dP_RL/dPsi_r`` and ``dP_FL/dPsi_f`` (the right wheels move opposite).
    """
    sign = ops[3]
    tilt, half = state[0], state[1]
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = tilt
    (cr, sr, cs, ss, cf, sf, left, right, axle_rear, axle_front, a_left, a_right,
     weight_left, weight_right, offset) = terms
    bx, by = -half * cr, -half * sr
    rx, ry, rz = r00 * bx + r01 * by, r10 * bx + r11 * by, r20 * bx + r21 * by
    bx, by, bz = -half * cs, -half * ss * cf, -half * ss * sf
    fx, fy, fz = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
                  r20 * bx + r21 * by + r22 * bz)
    # Side angles: the left vector moves by (-dP_RL, +dP_FL), the right one by (+dP_RL, -dP_FL).
    lx, ly = left[0], left[1]
    left_norm = lx * lx + ly * ly
    da_left = ((-lx * ry + ly * rx) / left_norm, (lx * fy - ly * fx) / left_norm)
    qx, qy = right[0], right[1]
    right_norm = qx * qx + qy * qy
    da_right = ((qx * ry - qy * rx) / right_norm, (-qx * fy + qy * fx) / right_norm)
    sign_left, sign_right = sign(left[2]), sign(right[2])
    ddh_left = (-sign_left * rz, sign_left * fz)
    ddh_right = (sign_right * rz, -sign_right * fz)
    left_gap, right_gap = a_left - offset, a_right - offset
    total = weight_left + weight_right
    d_offset = ((ddh_right[0] * left_gap + ddh_left[0] * right_gap
                 + weight_left * da_left[0] + weight_right * da_right[0]) / total,
                (ddh_right[1] * left_gap + ddh_left[1] * right_gap
                 + weight_left * da_left[1] + weight_right * da_right[1]) / total)
    # Axel headings beta = atan2(Bx, -By); B moves by -2 dP_left.
    ux, uy = -axle_rear[1], axle_rear[0]
    dbeta_rear = (ux * -2 * rx - uy * 2 * ry) / (ux * ux + uy * uy)
    ux, uy = -axle_front[1], axle_front[0]
    dbeta_front = (ux * -2 * fx - uy * 2 * fy) / (ux * ux + uy * uy)
    return ((d_offset[0] - dbeta_rear, d_offset[1]),
            (d_offset[0], d_offset[1] - dbeta_front))


def heading_offset(points, flat_tolerance=FLAT_TOLERANCE):
    """Eq. 9 from contact points: ``psi - alpha``, the flatter side weighing more, rad.

    Args:
        points: ``(..., 4, 3)`` contact points in {W}, order ``[RL, RR, FL, FR]``.

    >>> p = np.array([[-1, 1, 0], [-1, -1, 0], [1, 1, 0.2], [1, -1, 0.0]], float)
    >>> round(float(heading_offset(p, 0.0)), 12)   # the right side is flat: its angle wins
    0.0
    """
    points = np.asarray(points, dtype=float)
    left = points[..., 2, :] - points[..., 0, :]
    right = points[..., 3, :] - points[..., 1, :]
    a_left = np.arctan2(left[..., 1], left[..., 0])
    a_right = np.arctan2(right[..., 1], right[..., 0])
    weight_left = np.abs(right[..., 2]) + flat_tolerance
    weight_right = np.abs(left[..., 2]) + flat_tolerance
    return (weight_left * a_left + weight_right * a_right) / (weight_left + weight_right)


def axel_headings(points):
    """Eq. 10: ``alpha_axel = atan2(x_right - x_left, y_left - y_right)`` per Axel, ``(..., 2)``.

    >>> p = np.array([[0, 1, 0], [0, -1, 0], [-0.1, 1, 0], [0.1, -1, 0]], float)
    >>> axel_headings(p).round(6)
    array([0.      , 0.099669])
    """
    points = np.asarray(points, dtype=float)
    rear = np.arctan2(points[..., 1, 0] - points[..., 0, 0], points[..., 0, 1] - points[..., 1, 1])
    front = np.arctan2(points[..., 3, 0] - points[..., 2, 0],
                       points[..., 2, 1] - points[..., 3, 1])
    return np.stack([rear, front], -1)


def steer_error_literal(geometry, roll, pitch, front_roll, steer, steer_nominal,
                        flat_tolerance=FLAT_TOLERANCE):
    """Alg. 1 lines 4-7 written out literally, for checking: returns ``(error, heading_offset)``.

    Contact points by the DH products (Eqs. 7-8), rotated about z by ``-(psi - alpha)`` so the
    heading is the x axis (line 6), then Eq. 10 and ``e = Psi_hat - alpha_axel`` (line 7).
    :func:`steer_error_and_jacobian` computes the same error without the explicit rotation.
    """
    steer = np.asarray(steer, dtype=float)
    points = contact_points_dh(geometry, roll, pitch, 0.0, steer[..., 0], steer[..., 1],
                               front_roll)
    offset = heading_offset(points, flat_tolerance)
    aligned = np.einsum('...ij,...kj->...ki', rot_z(-offset), points)
    return np.asarray(steer_nominal, dtype=float) - axel_headings(aligned), offset


def steer_error_and_jacobian(geometry, roll, pitch, front_roll, steer, steer_nominal,
                             flat_tolerance=FLAT_TOLERANCE):
    """Alg. 1 line 7 error ``Psi_hat - alpha_axel``, its analytic Jacobian and ``psi - alpha``.

    Args:
        geometry: :class:`~duaxel_control.geometry.Geometry`.
        roll, pitch: body roll phi and pitch theta (rad), shape ``(...)``.
        front_roll: Phi_f (rad), shape ``(...)``.
        steer: candidate ``[Psi_comp_rear, Psi_comp_front]`` (rad), shape ``(..., 2)``.
        steer_nominal: ``[Psi_hat_rear, Psi_hat_front]`` (rad), shape ``(..., 2)``.

    Returns:
        ``(error (..., 2), jacobian (..., 2, 2), heading_offset (...))``.

    On flat ground the nominal steer is already the solution:

    >>> from duaxel_control.geometry import Geometry
    >>> e, J, offset = steer_error_and_jacobian(Geometry(1.2, 1.0, 0.25, 0.15), 0, 0, 0,
    ...                                         [-0.2, 0.2], [-0.2, 0.2])
    >>> bool(np.abs(e).max() < 1e-15), bool(abs(offset) < 1e-15)
    (True, True)
    """
    steer = np.asarray(steer, dtype=float)
    nominal = np.asarray(steer_nominal, dtype=float)
    tilt = tilt_rows(np.asarray(roll, float), np.asarray(pitch, float), np.cos, np.sin)
    state = _state(geometry, tilt, np.asarray(front_roll, float), _NUMPY_OPS)
    error, offset, terms = _error_terms(state, (steer[..., 0], steer[..., 1]),
                                        (nominal[..., 0], nominal[..., 1]), flat_tolerance,
                                        _NUMPY_OPS)
    jacobian = _jacobian(state, terms, _NUMPY_OPS)
    error = np.stack(np.broadcast_arrays(*error), -1)
    jacobian = np.stack([np.stack(np.broadcast_arrays(*row), -1) for row in jacobian], -2)
    return error, jacobian, np.asarray(offset)


def _newton_step(error, jacobian):
    """Determinant of J and the Newton step ``J^-1 e`` by Cramer's rule."""
    (j00, j01), (j10, j11) = jacobian
    det = j00 * j11 - j01 * j10
    step0 = (j11 * error[0] - j01 * error[1]) / det
    step1 = (-j10 * error[0] + j00 * error[1]) / det
    return det, step0, step1


def newton_steer(geometry, tilt, front_roll, nominal, initial, tolerance, max_iterations,
                 max_step, flat_tolerance):
    """Alg. 1's Newton loop on plain floats, inputs unchecked (see :func:`compensated_steer`).

    ``tilt`` is ``kinematics.tilt_rows(roll, pitch, math.cos, math.sin)``. Returns
    ``(steer, iterations, converged, heading_offset, residual)`` with ``steer`` the last iterate.
    """
    steer0, steer1 = initial
    iterations = 0
    state = _state(geometry, tilt, front_roll, _MATH_OPS)
    while True:
        error, offset, terms = _error_terms(state, (steer0, steer1), nominal, flat_tolerance,
                                            _MATH_OPS)
        residual = max(abs(error[0]), abs(error[1]))
        if residual < tolerance:
            return (steer0, steer1), iterations, True, offset, residual
        if iterations >= max_iterations:
            return (steer0, steer1), iterations, False, offset, residual
        det, step0, step1 = _newton_step(error, _jacobian(state, terms, _MATH_OPS))
        if not abs(det) > _SINGULAR_DETERMINANT:
            return (steer0, steer1), iterations, False, offset, residual
        largest = max(abs(step0), abs(step1))
        if largest > max_step:
            step0, step1 = step0 * max_step / largest, step1 * max_step / largest
        steer0 -= step0
        steer1 -= step1
        iterations += 1


def compensated_steer(geometry, roll, pitch, front_roll, steer_nominal, *, tolerance=1e-10,
                      max_iterations=10, max_step=0.5, flat_tolerance=FLAT_TOLERANCE,
                      initial=None, fallback=None):
    """Alg. 1 for one state: ``Psi_comp`` with Newton's method and the analytic Jacobian.

    Starts from ``Psi_hat`` (Alg. 1 line 1), or from ``initial`` when given (a controller
    warm-starts from its previous solution: the same answer in fewer iterations), and stops
    when ``max |e| < tolerance`` (rad). Each step is shortened to ``max_step`` rad in its largest
    component. If the error does not reach the tolerance in ``max_iterations`` updates, or the
    Jacobian is singular, the result is not converged and ``steer`` is ``fallback`` (the
    caller's last good solution; ``Psi_hat`` if None), so a bad state never yields a wild
    steer target. The heading offset and residual are those of the last iterate.

    Args:
        geometry: :class:`~duaxel_control.geometry.Geometry`.
        roll, pitch: body roll phi and pitch theta from the IMU, rad.
        front_roll: Phi_f from the front roll joint, rad.
        steer_nominal: ``[Psi_hat_rear, Psi_hat_front]``, rad.

    Returns:
        :class:`SteerCompensation`.

    On flat ground no update is needed:

    >>> from duaxel_control.geometry import Geometry
    >>> g = Geometry(1.2, 1.0, 0.25, 0.15)
    >>> compensated_steer(g, 0.0, 0.0, 0.0, [-0.1, 0.1]).iterations
    0

    With the front Axel rolled right-side-up, both Axels steer to the right of the body:

    >>> result = compensated_steer(g, 0.0, 0.0, -0.1, [0.0, 0.0])
    >>> result.converged, bool(np.all(result.steer < 0)), result.iterations <= 5
    (True, True, True)
    """
    nominal = (finite_float('steer_nominal[0]', steer_nominal[0]),
               finite_float('steer_nominal[1]', steer_nominal[1]))
    tilt = tilt_rows(finite_float('roll', roll), finite_float('pitch', pitch),
                     math.cos, math.sin)
    front_roll = finite_float('front_roll', front_roll)
    start = nominal if initial is None else (finite_float('initial[0]', initial[0]),
                                             finite_float('initial[1]', initial[1]))
    steer, iterations, converged, offset, residual = newton_steer(
        geometry, tilt, front_roll, nominal, start, tolerance, max_iterations, max_step,
        flat_tolerance)
    if not converged:
        steer = nominal if fallback is None else fallback
    return SteerCompensation(np.array(steer, dtype=float), iterations, converged, offset,
                             residual)


def compensated_steer_batch(geometry, roll, pitch, front_roll, steer_nominal, *,
                            tolerance=1e-10, max_iterations=10, max_step=0.5,
                            flat_tolerance=FLAT_TOLERANCE):
    """Alg. 1 for a batch of N states, vectorised; same semantics as :func:`compensated_steer`.

    Args have shapes ``(N,)`` (roll, pitch, front_roll) and ``(N, 2)`` (steer_nominal). A state
    stops updating once converged; a failed state falls back to its ``Psi_hat``. Returns a
    :class:`SteerCompensation` of arrays: steer ``(N, 2)``, the rest ``(N,)``.
    """
    roll, pitch, front_roll = (require_finite(n, v) for n, v in
                               (('roll', roll), ('pitch', pitch), ('front_roll', front_roll)))
    nominal = require_finite('steer_nominal', steer_nominal)
    tilt = tilt_rows(roll, pitch, np.cos, np.sin)
    state = _state(geometry, tilt, front_roll, _NUMPY_OPS)
    steer = [nominal[..., 0].copy(), nominal[..., 1].copy()]
    shape = np.broadcast_shapes(roll.shape, pitch.shape, front_roll.shape, nominal.shape[:-1])
    iterations = np.zeros(shape, dtype=int)
    active = np.ones(shape, dtype=bool)
    failed = np.zeros(shape, dtype=bool)
    with np.errstate(divide='ignore', invalid='ignore'):
        for _ in range(max_iterations + 1):
            error, offset, terms = _error_terms(
                state, steer, (nominal[..., 0], nominal[..., 1]), flat_tolerance, _NUMPY_OPS)
            residual = np.maximum(np.abs(error[0]), np.abs(error[1]))
            active &= ~(residual < tolerance)
            updating = active & (iterations < max_iterations)
            if not updating.any():
                break
            det, step0, step1 = _newton_step(error, _jacobian(state, terms, _NUMPY_OPS))
            singular = updating & ~(np.abs(det) > _SINGULAR_DETERMINANT)
            failed |= singular
            active &= ~singular
            updating &= ~singular
            largest = np.maximum(np.abs(step0), np.abs(step1))
            shrink = np.where(largest > max_step, max_step / largest, 1.0)
            steer[0] = np.where(updating, steer[0] - step0 * shrink, steer[0])
            steer[1] = np.where(updating, steer[1] - step1 * shrink, steer[1])
            iterations = iterations + updating
    converged = (residual < tolerance) & ~failed
    steer = np.stack([np.where(converged, steer[0], nominal[..., 0]),
                      np.where(converged, steer[1], nominal[..., 1])], -1)
    return SteerCompensation(steer, iterations, converged, np.asarray(offset), residual)
