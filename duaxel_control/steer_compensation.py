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

The formulas are written once on plain arithmetic (:mod:`~duaxel_control.steer_kernels`): the
one-state solves (:func:`newton_steer`, :func:`bounded_steer`: the controller's hot path) run
them on floats as machine code, the batch (:func:`compensated_steer_batch`) on numpy arrays.
"""

import math
from typing import NamedTuple

import numpy as np

from duaxel_control.geometry import finite_float, require_finite
from duaxel_control.kinematics import contact_points_dh, rot_z, tilt_rows
from duaxel_control.steer_kernels import (DEGENERATE_LENGTH2, MAX_HALVINGS, SINGULAR_DETERMINANT,
                                          bounded_solve, error_terms, jacobian, newton_solve,
                                          newton_step)

#: Default weight regulariser of Eq. 9, m: below this height difference a side counts as flat
#: (1 mm: about what 0.001-0.005 rad of IMU tilt noise makes of a contact height 0.5 m away).
FLAT_TOLERANCE = 1e-3


class SteerCompensation(NamedTuple):
    """Outcome of Alg. 1 (arrays of shape ``(..., 2)`` / ``(...)`` for a batch)."""

    steer: tuple               #: [Psi_comp_rear, Psi_comp_front], rad (the fallback if failed)
    iterations: int            #: Newton updates performed
    converged: bool            #: |e| < tolerance reached with a regular Jacobian
    heading_offset: float      #: alpha - psi of Eq. 9 at the last iterate, rad (CCW +)
    residual: float            #: max |e| at the last iterate, rad
    bounded: bool = False      #: an Axel's solution was beyond ``max_steer``: held at it


_NUMPY_OPS = (np.arctan2, np.cos, np.sin, np.sqrt)


def _state(geometry, tilt, front_roll, ops):
    """What stays fixed during one solve: rotation rows, d/2, b + r, L, cos/sin of Phi_f."""
    cos, sin = ops[1], ops[2]
    return (tilt, geometry.wheel_separation / 2, geometry.contact_drop, geometry.wheelbase,
            cos(front_roll), sin(front_roll))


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
    error, offset, terms = error_terms(state, (steer[..., 0], steer[..., 1]),
                                       (nominal[..., 0], nominal[..., 1]), flat_tolerance,
                                       _NUMPY_OPS)
    with np.errstate(divide='ignore', invalid='ignore'):
        rows = jacobian(state, terms)
    error = np.stack(np.broadcast_arrays(*error), -1)
    return (error, np.stack([np.stack(np.broadcast_arrays(*row), -1) for row in rows], -2),
            np.asarray(offset))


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
    # The loop, and bounded_steer's, run compiled (steer_kernels.newton_solve).
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = tilt
    solved0, solved1, iterations, converged, offset, residual, bounded = newton_solve(
        r00, r01, r02, r10, r11, r12, r20, r21, r22, geometry.wheel_separation / 2,
        geometry.contact_drop, geometry.wheelbase, math.cos(front_roll), math.sin(front_roll),
        nominal[0], nominal[1], steer0, steer1, tolerance, max_iterations, max_step,
        flat_tolerance, math.inf if max_steer is None else max_steer)
    if converged:
        return SteerCompensation((solved0, solved1), iterations, True, offset, residual, bounded)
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
        state: ``_state(geometry, tilt, front_roll, steer_kernels.MATH_OPS)`` of the solve.
        steer: the unconstrained solution ``(Psi_rear, Psi_front)``, rad.
        nominal: ``Psi_hat`` of the solve, rad.
        limit: ``max_steer_angle``, rad (> 0).
        iterations: updates already spent (added to the count reported).

    Returns:
        :class:`SteerCompensation` with ``converged`` True and ``bounded`` True.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = state[0]
    steer0, steer1, iterations, offset, residual = bounded_solve(
        r00, r01, r02, r10, r11, r12, r20, r21, r22, *state[1:], steer[0], steer[1],
        nominal[0], nominal[1], limit, flat_tolerance, iterations)
    return SteerCompensation((steer0, steer1), iterations, True, offset, residual, True)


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
        evaluated = error_terms(state, steer, nominal_pair, flat_tolerance, _NUMPY_OPS)
        for _ in range(max_iterations + 1):
            error, offset, terms = evaluated
            residual = np.maximum(np.abs(error[0]), np.abs(error[1]))
            active &= ~(residual < tolerance)
            updating = active & (iterations < max_iterations)
            if not updating.any():
                break
            det, step0, step1 = newton_step(error, jacobian(state, terms))
            singular = updating & ~((np.abs(det) > SINGULAR_DETERMINANT)
                                    & (_shortest_length2_array(terms) > DEGENERATE_LENGTH2)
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
            for _ in range(MAX_HALVINGS + 1):
                trial = [steer[0] - step0, steer[1] - step1]
                evaluated = error_terms(state, trial, nominal_pair, flat_tolerance, _NUMPY_OPS)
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
