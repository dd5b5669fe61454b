"""Compensated steer angles Psi_comp by Newton's method (paper Alg. 1, Eqs. 9-10).

Constraint (paper Fig. 5): with the compensated steer, the rear-to-front contact vectors of the
left and right side are aligned with DuAxel's heading, and each Axel's ground-projected heading
equals the flat-terrain command ``Psi_hat``. With the contact points ``P`` in {W} (body roll and
pitch, measured front roll, candidate steer; yaw is irrelevant and taken as zero):

- Eq. 9, heading offset (the paper's text is garbled; this is the project's reading):
  ``delta = (w_l a_r + w_r a_l) / (w_l + w_r)`` where ``a_side = atan2(y_front - y_rear,
  x_front - x_rear)`` of that side's rear-to-front vector and the weight of a side is the other
  side's height difference ``dh_side = |z_front - z_rear|``: the flatter side weighs more. The
  ``|dh|`` is smoothed to ``sqrt(dh^2 + eps^2)`` (``eps = flat_tolerance``, m): on flat ground
  the offset is the plain mean, and the weights have no kink at ``dh = 0``, where Newton's
  method would otherwise stall (a non-differentiable residual has no Newton step that helps).
- ``delta`` is the ground heading alpha measured from the body's yaw psi: ``delta = alpha -
  psi``, CCW positive (the paper names the quantity ``psi - alpha``; the value it uses, and
  this package reports as ``heading_offset``, is the angle of the contact lines in the yaw-free
  frame, i.e. ``alpha - psi``).
- Rotating all points by ``-delta`` makes the heading the x axis. Rotation about z turns every
  ground-projected direction by the same angle, so Eq. 10's Axel heading after the rotation is
  ``alpha_axel = beta_axel - delta`` with ``beta_axel = atan2(x_right - x_left, y_left - y_right)``
  of the unrotated points.
- Error ``e = Psi_hat - alpha_axel`` (2-vector, [rear, front]); Newton step
  ``Psi_comp <- Psi_comp - t J^-1 e`` with the analytic Jacobian ``J = de/dPsi_comp``::

      J = diag(-dbeta_r/dPsi_r, -dbeta_f/dPsi_f) + [ddelta/dPsi_r, ddelta/dPsi_f] (each row)

  built from ``dP/dPsi`` in closed form (see ``kinematics.contact_point_steer_derivatives``),
  and a backtracking line search on ``|e|^2``: ``t = 1, 1/2, 1/4, ...`` until the error
  shrinks (damped Newton; the full step is taken whenever it helps, so the usual quadratic
  convergence is unchanged).

Singularities (a tipped-over rover, pitch +-90 deg; degenerate contact vectors; det J -> 0)
are detected before any division and end the solve as not converged: the caller gets its
fallback, never an exception or a non-finite value.

The formulas are written once (``_error_terms``, ``_jacobian``) on plain arithmetic, so the same
code runs on Python floats (one state, the controller's hot path) and on numpy arrays (a batch).
"""

import math
from typing import NamedTuple

import numpy as np

from duaxel_control.geometry import finite_float, require_finite
from duaxel_control.kinematics import contact_points_dh, rot_z, tilt_rows

#: Default weight regulariser of Eq. 9, m: below this height difference a side counts as flat
#: (1 mm: about what 0.001-0.005 rad of IMU tilt noise makes of a contact height 0.5 m away).
FLAT_TOLERANCE = 1e-3
#: |det J| at or below this is singular (J's entries are O(1) for a plausible geometry).
_SINGULAR_DETERMINANT = 1e-12
#: Squared length (m^2) below which a ground-projected contact vector has no direction.
_DEGENERATE_LENGTH2 = 1e-12
#: Step halvings of the line search before a step is taken as it is.
_MAX_HALVINGS = 8
#: Projected Gauss-Newton updates of the solve under the steer limit.
_BOUNDED_ITERATIONS = 8


class SteerCompensation(NamedTuple):
    """Outcome of Alg. 1 (arrays of shape ``(..., 2)`` / ``(...)`` for a batch)."""

    steer: tuple               #: [Psi_comp_rear, Psi_comp_front], rad (the fallback if failed)
    iterations: int            #: Newton updates performed
    converged: bool            #: |e| < tolerance reached with a regular Jacobian
    heading_offset: float      #: alpha - psi of Eq. 9 at the last iterate, rad (CCW +)
    residual: float            #: max |e| at the last iterate, rad
    bounded: bool = False      #: an Axel's solution was beyond ``max_steer``: held at it


_MATH_OPS = (math.atan2, math.cos, math.sin, math.sqrt)
_NUMPY_OPS = (np.arctan2, np.cos, np.sin, np.sqrt)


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
    atan2, cos, sin, sqrt = ops
    tilt, half, h, base, cf, sf = state
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = tilt
    cr, sr = cos(steer[0]), sin(steer[0])
    cs, ss = cos(steer[1]), sin(steer[1])
    # Rear-to-front vectors of the left and right contact points
    # (kinematics.body_contact_points), body frame, then rotated into {W}.
    # Each product once (negating one is exact, so -(a b) is (-a) b to the bit).
    half_ss, half_sr, half_cr, half_cs = half * ss, half * sr, half * cr, half * cs
    roll_y, roll_z, drop_y, drop_z = half_cs * cf, half_cs * sf, h * sf, h * cf
    bx, by, bz = base - half_ss + half_sr, roll_y + drop_y - half_cr, roll_z - drop_z + h
    left = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
            r20 * bx + r21 * by + r22 * bz)
    bx, by, bz = base + half_ss - half_sr, -roll_y + drop_y + half_cr, -roll_z - drop_z + h
    right = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
             r20 * bx + r21 * by + r22 * bz)
    # Left-to-right vectors of each Axel (x, y in {W}: Eq. 10 needs no z); width = 2 (d/2).
    width = 2 * half
    bx, by = width * sr, -width * cr
    axle_rear = (r00 * bx + r01 * by, r10 * bx + r11 * by)
    width_cs = width * cs
    bx, by, bz = width * ss, -width_cs * cf, -width_cs * sf
    axle_front = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz)

    # Eq. 9: the left angle weighs by the right side's (smoothed) height difference and v.v.
    a_left, a_right = atan2(left[1], left[0]), atan2(right[1], right[0])
    eps2 = flat_tolerance * flat_tolerance
    weight_left = sqrt(right[2] * right[2] + eps2)
    weight_right = sqrt(left[2] * left[2] + eps2)
    offset = (weight_left * a_left + weight_right * a_right) / (weight_left + weight_right)
    # Eq. 10 before the rotation: beta = atan2(Bx, -By) of B = P_right - P_left.
    beta_rear = atan2(axle_rear[0], -axle_rear[1])
    beta_front = atan2(axle_front[0], -axle_front[1])
    error = (nominal[0] - beta_rear + offset, nominal[1] - beta_front + offset)
    terms = (cr, sr, cs, ss, cf, sf, left, right, axle_rear, axle_front, a_left, a_right,
             weight_left, weight_right, offset)
    return error, offset, terms


def _shortest_length2(terms):
    """Smallest squared ground-projected length (m^2) of the four vectors the angles use."""
    left, right, axle_rear, axle_front = terms[6:10]
    return min(left[0] * left[0] + left[1] * left[1], right[0] * right[0] + right[1] * right[1],
               axle_rear[0] * axle_rear[0] + axle_rear[1] * axle_rear[1],
               axle_front[0] * axle_front[0] + axle_front[1] * axle_front[1])


def _jacobian(state, terms):
    """Analytic ``de/dsteer`` (2x2 nested tuple) from :func:`_error_terms`' terms.

    The caller checks :func:`_shortest_length2` first: the divisions are by those lengths.

    ``d atan2(y, x) = (x dy - y dx) / (x^2 + y^2)`` for every angle, with the contact points'
    steer derivatives ``dP_RL/dPsi_r`` and ``dP_FL/dPsi_f`` (the right wheels move opposite).
    """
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
    # d sqrt(dh^2 + eps^2) = dh / sqrt(dh^2 + eps^2) d dh (weight_right holds the left dh)
    sign_left, sign_right = left[2] / weight_right, right[2] / weight_left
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
    """Eq. 9 from contact points: ``alpha - psi``, the flatter side weighing more, rad.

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
    weight_left = np.hypot(right[..., 2], flat_tolerance)
    weight_right = np.hypot(left[..., 2], flat_tolerance)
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


def travel_heading_offset(axle, slope):
    """Heading of an Axel's travel on ground rising along it, less Eq. 10's heading, rad (CCW +).

    Eq. 10 takes an Axel's heading as the normal of its axle projected onto the level plane:
    the direction a wheel rolls on level ground. A wheel rolls perpendicular to its axle and
    tangent to its ground, ``t = n x B`` (``B`` the axle, ``n`` the ground normal), and when the
    axle is tilted (an Axel rolled by ``a_z / d``) on ground that rises along the travel by
    ``slope``, ``t``'s horizontal heading differs from Eq. 10's by about ``slope * B_z / |B|``:
    the Axel moves sideways of the heading Eq. 10 assigns it, as long as both last (both
    Axels' share is what Alg. 1 must steer against; docs/model.md, "Ground reference").

    Args:
        axle: ``B = P_right - P_left`` of the Axel's contact points in {W} (m), 3 floats.
        slope: rise of the ground along the Axel's travel, rad (+ climbing; a plane's slope
            in the direction of Eq. 10's heading, ``n = cos(slope) e_z - sin(slope) f``).

    Level ground or a level axle gives 0; an Axel rolled left-side-up climbing drifts right:

    >>> travel_heading_offset((0.0, -1.0, 0.0), 0.2)
    0.0
    >>> round(travel_heading_offset((0.0, -math.cos(0.1), -math.sin(0.1)), 0.2), 6)
    -0.020336
    """
    bx, by, bz = axle
    length = math.hypot(bx, by)
    fx, fy = -by / length, bx / length          # Eq. 10's forward direction
    sine, cosine = math.sin(slope), math.cos(slope)
    nx, ny, nz = -sine * fx, -sine * fy, cosine
    tx, ty = ny * bz - nz * by, nz * bx - nx * bz  # t = n x B, horizontal part
    return math.atan2(fx * ty - fy * tx, fx * tx + fy * ty)


def steer_error_literal(geometry, roll, pitch, front_roll, steer, steer_nominal,
                        flat_tolerance=FLAT_TOLERANCE):
    """Alg. 1 lines 4-7 written out literally, for checking: returns ``(error, heading_offset)``.

    Contact points by the DH products (Eqs. 7-8), rotated about z by ``-(alpha - psi)`` so the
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
    """Alg. 1 line 7 error ``Psi_hat - alpha_axel``, its analytic Jacobian and ``alpha - psi``.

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
    with np.errstate(divide='ignore', invalid='ignore'):
        jacobian = _jacobian(state, terms)
    error = np.stack(np.broadcast_arrays(*error), -1)
    jacobian = np.stack([np.stack(np.broadcast_arrays(*row), -1) for row in jacobian], -2)
    return error, jacobian, np.asarray(offset)


def _newton_step(error, jacobian):
    """Determinant of J and the Newton step ``J^-1 e`` by Cramer's rule (``det`` checked first).

    Float inputs: ``(det, None, None)`` when J is singular (``|det| <= 1e-12`` or not finite).
    Arrays: the step is computed everywhere; the caller masks the singular entries.
    """
    (j00, j01), (j10, j11) = jacobian
    det = j00 * j11 - j01 * j10
    if isinstance(det, float) and not (_SINGULAR_DETERMINANT < abs(det) < math.inf):
        return det, None, None
    step0 = (j11 * error[0] - j01 * error[1]) / det
    step1 = (-j10 * error[0] + j00 * error[1]) / det
    return det, step0, step1


def newton_steer(geometry, tilt, front_roll, nominal, *, initial=None, fallback=None,
                 tolerance=1e-10, max_iterations=10, max_step=0.5,
                 flat_tolerance=FLAT_TOLERANCE, max_steer=None):
    """Alg. 1's damped Newton loop on floats, inputs unchecked (see :func:`compensated_steer`).

    With ``max_steer`` (rad), a solution with an Axel beyond ``+-max_steer`` is replaced by
    the best feasible one (:func:`bounded_steer`): the least ``|e|^2`` over the box, never more
    than that of the two Axels clipped independently.

    Args:
        geometry: :class:`~duaxel_control.geometry.Geometry`.
        tilt: ``kinematics.tilt_rows(roll, pitch, math.cos, math.sin)``.
        front_roll: Phi_f, rad (float).
        nominal: ``(Psi_hat_rear, Psi_hat_front)``, rad.
        initial: start of the iteration (``nominal`` if None).
        fallback: the steer returned when the solve fails (``nominal`` if None).
        tolerance: on ``max |e|``, rad. max_iterations: Newton updates at most.
        max_step: largest change of a steer in one update, rad. flat_tolerance: Eq. 9's eps, m.

    Returns:
        :class:`SteerCompensation` with ``steer`` a tuple: the solution if converged, else
        ``fallback`` (one fallback path for every caller).
    """
    steer0, steer1 = nominal if initial is None else initial
    iterations = 0
    state = _state(geometry, tilt, front_roll, _MATH_OPS)
    error, offset, terms = _error_terms(state, (steer0, steer1), nominal, flat_tolerance,
                                        _MATH_OPS)
    while True:
        residual = max(abs(error[0]), abs(error[1]))
        if residual < tolerance:
            if max_steer is not None and not (abs(steer0) <= max_steer
                                              and abs(steer1) <= max_steer):
                return bounded_steer(state, (steer0, steer1), nominal, max_steer,
                                     flat_tolerance, iterations)
            return SteerCompensation((steer0, steer1), iterations, True, offset, residual)
        if iterations >= max_iterations or not _shortest_length2(terms) > _DEGENERATE_LENGTH2:
            break
        _, step0, step1 = _newton_step(error, _jacobian(state, terms))
        if step0 is None or not math.isfinite(step0 + step1):
            break
        largest = max(abs(step0), abs(step1))
        if largest > max_step:
            step0, step1 = step0 * max_step / largest, step1 * max_step / largest
        merit = error[0] * error[0] + error[1] * error[1]
        for _ in range(_MAX_HALVINGS + 1):      # backtracking: the first step that helps
            trial = (steer0 - step0, steer1 - step1)
            error, offset, terms = _error_terms(state, trial, nominal, flat_tolerance,
                                                _MATH_OPS)
            if error[0] * error[0] + error[1] * error[1] < merit:
                break
            step0, step1 = 0.5 * step0, 0.5 * step1
        steer0, steer1 = trial
        iterations += 1
    return SteerCompensation(nominal if fallback is None else tuple(fallback), iterations,
                             False, offset, residual)


def bounded_steer(state, steer, nominal, limit, flat_tolerance=FLAT_TOLERANCE, iterations=0):
    """Alg. 1 under the steer limit: least ``|e|^2`` with ``|Psi| <= limit``, from ``steer``.

    Projected Gauss-Newton on the box: at each update the Axels held at a bound whose gradient
    ``J^T e`` pushes them further out stay there, the others take the Gauss-Newton step (the
    Newton step when both are free; with one held, the 1D step of the other,
    ``-(J_j . e) / |J_j|^2``), the step is projected onto the box and halved until ``|e|^2``
    decreases. Every accepted point is feasible and better than the last, so the result is
    never worse than the independently clipped pair it starts from.

    Args:
        state: :func:`_state` of the solve (float path).
        steer: the unconstrained solution ``(Psi_rear, Psi_front)``, rad.
        nominal: ``Psi_hat`` of the solve, rad.
        limit: ``max_steer_angle``, rad (> 0).
        iterations: updates already spent (added to the count reported).

    Returns:
        :class:`SteerCompensation` with ``converged`` True and ``bounded`` True.
    """
    x = (min(limit, max(-limit, steer[0])), min(limit, max(-limit, steer[1])))
    error, offset, terms = _error_terms(state, x, nominal, flat_tolerance, _MATH_OPS)
    merit = error[0] * error[0] + error[1] * error[1]
    for _ in range(_BOUNDED_ITERATIONS):
        if not _shortest_length2(terms) > _DEGENERATE_LENGTH2:
            break
        (j00, j01), (j10, j11) = _jacobian(state, terms)
        gradient = (j00 * error[0] + j10 * error[1], j01 * error[0] + j11 * error[1])
        # Descent moves each steer along -gradient: held where that leaves the box.
        held = [(x[k] >= limit and gradient[k] < 0.0) or (x[k] <= -limit and gradient[k] > 0.0)
                for k in (0, 1)]
        if held[0] and held[1]:
            break
        if not (held[0] or held[1]):
            _, step0, step1 = _newton_step(error, ((j00, j01), (j10, j11)))
            if step0 is None:
                break
            step = (-step0, -step1)
        else:
            k = 1 if held[0] else 0
            column = (j00, j10) if k == 0 else (j01, j11)
            norm2 = column[0] * column[0] + column[1] * column[1]
            if not norm2 > _SINGULAR_DETERMINANT:
                break
            along = -(column[0] * error[0] + column[1] * error[1]) / norm2
            step = (along, 0.0) if k == 0 else (0.0, along)
        if not math.isfinite(step[0] + step[1]):
            break
        for _ in range(_MAX_HALVINGS + 1):
            trial = (min(limit, max(-limit, x[0] + step[0])),
                     min(limit, max(-limit, x[1] + step[1])))
            found = _error_terms(state, trial, nominal, flat_tolerance, _MATH_OPS)
            trial_merit = found[0][0] * found[0][0] + found[0][1] * found[0][1]
            if trial_merit < merit:
                break
            step = (0.5 * step[0], 0.5 * step[1])
        else:
            break
        x, (error, offset, terms), merit = trial, found, trial_merit
        iterations += 1
    return SteerCompensation(x, iterations, True, offset, max(abs(error[0]), abs(error[1])),
                             True)


def compensated_steer(geometry, roll, pitch, front_roll, steer_nominal, *, tolerance=1e-10,
                      max_iterations=10, max_step=0.5, flat_tolerance=FLAT_TOLERANCE,
                      initial=None, fallback=None, max_steer=None):
    """Alg. 1 for one state: ``Psi_comp`` with Newton's method and the analytic Jacobian.

    Starts from ``Psi_hat`` (Alg. 1 line 1), or from ``initial`` when given (a controller
    warm-starts from its previous solution: the same answer in fewer iterations), and stops
    when ``max |e| < tolerance`` (rad). Each step is shortened to ``max_step`` rad in its largest
    component, then halved until ``|e|`` shrinks (line search). If the error does not reach the
    tolerance in ``max_iterations`` updates, or the geometry is singular (det J -> 0, a
    contact vector seen end-on as at pitch +-90 deg), the result is not converged and ``steer``
    is ``fallback`` (the caller's last good solution; ``Psi_hat`` if None), so a bad state
    never yields a wild steer target. The heading offset and residual are those of the last
    iterate.

    Args:
        geometry: :class:`~duaxel_control.geometry.Geometry`.
        roll, pitch: body roll phi and pitch theta from the IMU, rad.
        front_roll: Phi_f from the front roll joint, rad.
        steer_nominal: ``[Psi_hat_rear, Psi_hat_front]``, rad.
        max_steer: the steer limit, rad, or None: with it, a solution beyond the limit is
            replaced by the best one within it (:func:`bounded_steer`, ``bounded`` True).

    Returns:
        :class:`SteerCompensation` (``steer`` as a ``(2,)`` array).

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
    start = None if initial is None else (finite_float('initial[0]', initial[0]),
                                          finite_float('initial[1]', initial[1]))
    result = newton_steer(geometry, tilt, front_roll, nominal, initial=start, fallback=fallback,
                          tolerance=tolerance, max_iterations=max_iterations,
                          max_step=max_step, flat_tolerance=flat_tolerance,
                          max_steer=max_steer)
    return result._replace(steer=np.array(result.steer, dtype=float))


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
    nominal_pair = (nominal[..., 0], nominal[..., 1])
    tilt = tilt_rows(roll, pitch, np.cos, np.sin)
    state = _state(geometry, tilt, front_roll, _NUMPY_OPS)
    shape = np.broadcast_shapes(roll.shape, pitch.shape, front_roll.shape, nominal.shape[:-1])
    steer = [np.broadcast_to(nominal[..., 0], shape).copy(),
             np.broadcast_to(nominal[..., 1], shape).copy()]
    iterations = np.zeros(shape, dtype=int)
    active = np.ones(shape, dtype=bool)
    failed = np.zeros(shape, dtype=bool)
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        evaluated = _error_terms(state, steer, nominal_pair, flat_tolerance, _NUMPY_OPS)
        for _ in range(max_iterations + 1):
            error, offset, terms = evaluated
            residual = np.maximum(np.abs(error[0]), np.abs(error[1]))
            active &= ~(residual < tolerance)
            updating = active & (iterations < max_iterations)
            if not updating.any():
                break
            det, step0, step1 = _newton_step(error, _jacobian(state, terms))
            singular = updating & ~((np.abs(det) > _SINGULAR_DETERMINANT)
                                    & (_shortest_length2_array(terms) > _DEGENERATE_LENGTH2)
                                    & np.isfinite(step0 + step1))
            failed |= singular
            active &= ~singular
            updating &= ~singular
            largest = np.maximum(np.abs(step0), np.abs(step1))
            shrink = np.where(largest > max_step, max_step / largest, 1.0)
            # A state that does not update takes a zero step: its trial is its steer, and the
            # trial's error (identical) serves the next iteration for every state.
            step0, step1 = np.where(updating, step0 * shrink, 0.0), \
                np.where(updating, step1 * shrink, 0.0)
            merit = error[0] * error[0] + error[1] * error[1]
            searching = updating.copy()
            for _ in range(_MAX_HALVINGS + 1):
                trial = [steer[0] - step0, steer[1] - step1]
                evaluated = _error_terms(state, trial, nominal_pair, flat_tolerance, _NUMPY_OPS)
                trial_error = evaluated[0]
                searching &= ~(trial_error[0] * trial_error[0]
                               + trial_error[1] * trial_error[1] < merit)
                if not searching.any():
                    break
                step0 = np.where(searching, 0.5 * step0, step0)
                step1 = np.where(searching, 0.5 * step1, step1)
            steer = trial
            iterations = iterations + updating
    converged = (residual < tolerance) & ~failed
    steer = np.stack([np.where(converged, steer[0], nominal[..., 0]),
                      np.where(converged, steer[1], nominal[..., 1])], -1)
    return SteerCompensation(steer, iterations, converged, np.asarray(offset), residual)


def _shortest_length2_array(terms):
    """:func:`_shortest_length2` element-wise for a batch."""
    left, right, axle_rear, axle_front = terms[6:10]
    return np.minimum.reduce([left[0] ** 2 + left[1] ** 2, right[0] ** 2 + right[1] ** 2,
                              axle_rear[0] ** 2 + axle_rear[1] ** 2,
                              axle_front[0] ** 2 + axle_front[1] ** 2])
