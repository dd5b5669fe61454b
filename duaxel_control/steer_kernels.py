"""Alg. 1's formulas (Eqs. 9-10 error, analytic Jacobian) and its scalar solves, compiled.

The formulas (:func:`error_terms`, :func:`jacobian`, :func:`shortest_length2`,
:func:`newton_step`; the math in :mod:`~duaxel_control.steer_compensation`) are written once on
plain arithmetic, with the functions ``atan2, cos, sin, sqrt`` passed in as ``ops``: the batch
solve runs them on numpy arrays with numpy's ufuncs, and the one-state solves
(:func:`newton_solve`, :func:`bounded_solve`) run them on floats with :data:`MATH_OPS` as
machine code (:func:`~duaxel_control.compiled.formula`), the same operations in the same order
as the interpreter would do them, so the same floats. The formulas sit in the module of the
kernels that inline them: numba's cache of a kernel is keyed on its own source file.

A state is :func:`~duaxel_control.steer_compensation._state`'s tuple ``(tilt, d/2, b + r, L,
cos Phi_f, sin Phi_f)``, ``tilt`` the rotation's rows (``kinematics.tilt_rows``); the kernels
take it as 14 floats, ``tilt`` row by row.
"""

import math

from duaxel_control.compiled import formula, kernel

#: |det J| at or below this is singular (J's entries are O(1) for a plausible geometry).
SINGULAR_DETERMINANT = 1e-12
#: Squared length (m^2) below which a ground-projected contact vector has no direction.
DEGENERATE_LENGTH2 = 1e-12
#: Step halvings of the line search before a step is taken as it is.
MAX_HALVINGS = 8
#: Projected Gauss-Newton updates of the solve under the steer limit.
BOUNDED_ITERATIONS = 8
#: ``ops`` of the float path (a kernel builds its own: numba types no global tuple of functions).
MATH_OPS = (math.atan2, math.cos, math.sin, math.sqrt)


@formula
def error_terms(state, steer, nominal, flat_tolerance, ops):
    """Eq. 9-10 error e (rear, front) and heading offset, plus the terms the Jacobian reuses.

    Vectors are written out component by component (``R v`` inline with the rotation's rows):
    in Python, function calls would be most of its cost.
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


@formula
def shortest_length2(terms):
    """Smallest squared ground-projected length (m^2) of the four vectors the angles use."""
    left, right, axle_rear, axle_front = terms[6:10]
    return min(left[0] * left[0] + left[1] * left[1], right[0] * right[0] + right[1] * right[1],
               axle_rear[0] * axle_rear[0] + axle_rear[1] * axle_rear[1],
               axle_front[0] * axle_front[0] + axle_front[1] * axle_front[1])


@formula
def jacobian(state, terms):
    """Analytic ``de/dsteer`` (2x2 nested tuple) from :func:`error_terms`' terms.

    The caller checks :func:`shortest_length2` first: the divisions are by those lengths.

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


@formula
def newton_step(error, jacobian):
    """Determinant of J and the Newton step ``J^-1 e`` by Cramer's rule (``det`` checked first).

    Float inputs: ``(det, None, None)`` when J is singular (``|det| <= 1e-12`` or not finite).
    Arrays: the step is computed everywhere; the caller masks the singular entries.
    """
    (j00, j01), (j10, j11) = jacobian
    det = j00 * j11 - j01 * j10
    if isinstance(det, float) and not (SINGULAR_DETERMINANT < abs(det) < math.inf):
        return det, None, None
    step0 = (j11 * error[0] - j01 * error[1]) / det
    step1 = (-j10 * error[0] + j00 * error[1]) / det
    return det, step0, step1


# A state as the kernels take it (after `tilt` row by row: d/2, b + r, L, cos/sin Phi_f).
_STATE = ', '.join(['float64'] * 14)


@formula
def _check_steer(steer0, steer1):
    """``math.cos``'s error for an infinite angle, which machine code's ``cos`` turns into NaN."""
    if math.isinf(steer0) or math.isinf(steer1):
        raise ValueError('math domain error')


@kernel(f'Tuple((float64, float64, int64, float64, float64))({_STATE}, float64, float64, '
        'float64, float64, float64, float64, int64)')
def bounded_solve(r00, r01, r02, r10, r11, r12, r20, r21, r22, half, drop, base, cos_front,
                  sin_front, steer0, steer1, nominal0, nominal1, limit, flat_tolerance,
                  iterations):
    """Alg. 1 under the steer limit (``steer_compensation.bounded_steer``), from ``steer``.

    Returns the steer ``(Psi_rear, Psi_front)``, the iteration count (``iterations`` plus the
    updates made), the heading offset and ``max |e|`` of the result.
    """
    state = (((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), half, drop, base, cos_front,
             sin_front)
    nominal, ops = (nominal0, nominal1), (math.atan2, math.cos, math.sin, math.sqrt)
    x0, x1 = min(limit, max(-limit, steer0)), min(limit, max(-limit, steer1))
    _check_steer(x0, x1)
    error, offset, terms = error_terms(state, (x0, x1), nominal, flat_tolerance, ops)
    merit = error[0] * error[0] + error[1] * error[1]
    for _ in range(BOUNDED_ITERATIONS):
        if not shortest_length2(terms) > DEGENERATE_LENGTH2:
            break
        (j00, j01), (j10, j11) = jacobian(state, terms)
        gradient0, gradient1 = j00 * error[0] + j10 * error[1], j01 * error[0] + j11 * error[1]
        # Descent moves each steer along -gradient: held where that leaves the box.
        held0 = (x0 >= limit and gradient0 < 0.0) or (x0 <= -limit and gradient0 > 0.0)
        held1 = (x1 >= limit and gradient1 < 0.0) or (x1 <= -limit and gradient1 > 0.0)
        if held0 and held1:
            break
        if not (held0 or held1):
            _, newton0, newton1 = newton_step(error, ((j00, j01), (j10, j11)))
            if newton0 is None:
                break
            step0, step1 = -newton0, -newton1
        else:
            # One Axel held: the 1D Gauss-Newton step of the other along its column of J.
            column0, column1 = (j01, j11) if held0 else (j00, j10)
            norm2 = column0 * column0 + column1 * column1
            if not norm2 > SINGULAR_DETERMINANT:
                break
            along = -(column0 * error[0] + column1 * error[1]) / norm2
            step0, step1 = (0.0, along) if held0 else (along, 0.0)
        if not math.isfinite(step0 + step1):
            break
        improved = False
        for _ in range(MAX_HALVINGS + 1):
            trial0 = min(limit, max(-limit, x0 + step0))
            trial1 = min(limit, max(-limit, x1 + step1))
            found, found_offset, found_terms = error_terms(state, (trial0, trial1), nominal,
                                                           flat_tolerance, ops)
            trial_merit = found[0] * found[0] + found[1] * found[1]
            if trial_merit < merit:
                improved = True
                break
            step0, step1 = 0.5 * step0, 0.5 * step1
        if not improved:
            break
        x0, x1, error, offset, terms, merit = (trial0, trial1, found, found_offset, found_terms,
                                               trial_merit)
        iterations += 1
    return x0, x1, iterations, offset, max(abs(error[0]), abs(error[1]))


@kernel(f'Tuple((float64, float64, int64, boolean, float64, float64, boolean))({_STATE}, '
        'float64, float64, float64, float64, float64, float64, float64, float64, float64)')
def newton_solve(r00, r01, r02, r10, r11, r12, r20, r21, r22, half, drop, base, cos_front,
                 sin_front, nominal0, nominal1, steer0, steer1, tolerance, max_iterations,
                 max_step, flat_tolerance, max_steer):
    """Alg. 1's damped Newton loop (``steer_compensation.newton_steer``) from ``steer``.

    ``max_steer`` is ``inf`` for no limit. Returns the steer ``(Psi_rear, Psi_front)`` (the
    last iterate if not converged), the updates made, converged, the heading offset and
    ``max |e|`` of the last iterate, and whether the steer limit holds the result.
    """
    state = (((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), half, drop, base, cos_front,
             sin_front)
    nominal, ops = (nominal0, nominal1), (math.atan2, math.cos, math.sin, math.sqrt)
    _check_steer(steer0, steer1)
    iterations = 0
    error, offset, terms = error_terms(state, (steer0, steer1), nominal, flat_tolerance, ops)
    while True:
        residual = max(abs(error[0]), abs(error[1]))
        if residual < tolerance:
            if not (abs(steer0) <= max_steer and abs(steer1) <= max_steer):
                x0, x1, iterations, offset, residual = bounded_solve(
                    r00, r01, r02, r10, r11, r12, r20, r21, r22, half, drop, base, cos_front,
                    sin_front, steer0, steer1, nominal0, nominal1, max_steer, flat_tolerance,
                    iterations)
                return x0, x1, iterations, True, offset, residual, True
            return steer0, steer1, iterations, True, offset, residual, False
        if iterations >= max_iterations or not shortest_length2(terms) > DEGENERATE_LENGTH2:
            break
        _, step0, step1 = newton_step(error, jacobian(state, terms))
        if step0 is None or not math.isfinite(step0 + step1):
            break
        largest = max(abs(step0), abs(step1))
        if largest > max_step:
            step0, step1 = step0 * max_step / largest, step1 * max_step / largest
        merit = error[0] * error[0] + error[1] * error[1]
        for _ in range(MAX_HALVINGS + 1):      # backtracking: the first step that helps
            trial0, trial1 = steer0 - step0, steer1 - step1
            error, offset, terms = error_terms(state, (trial0, trial1), nominal,
                                               flat_tolerance, ops)
            if error[0] * error[0] + error[1] * error[1] < merit:
                break
            step0, step1 = 0.5 * step0, 0.5 * step1
        steer0, steer1 = trial0, trial1
        iterations += 1
    return steer0, steer1, iterations, False, offset, residual, False
