"""The terrain model's per-step arithmetic, compiled (:mod:`~duaxel_control.compiled`).

:class:`~duaxel_control.terrain_model.TerrainModel` keeps its state in arrays and advances it
by three calls per control step: :func:`terrain_step` (the wheel centres in ``odom``, the
body's height from the tracks under the rear wheels, the front wheels' track samples), the
four slope windows (:func:`~duaxel_control.velocity_scaling.advance_windows`) and
:func:`rigid_axel_scales` (the model's steps 1-5, stated there). Each kernel does the
operations of the Python it replaces, in its order, so the floats are the same to the bit.

The arrays (indices below):

- ``params``: the model's settings;
- ``state``: the body's height ``H``, per front wheel its travel since its last sample, per
  rear wheel the index of its segment on its track, per track its number of samples, and the
  wheel centres of the latest step (``x, y, H + (R c_k)_z`` per wheel, ``[RL, RR, FL, FR]``);
- ``tracks`` (2 x capacity x ``(x, y, z, seed)``): each side's samples of its front wheel
  centre, oldest first, ``seed`` 1.0 for those of the assumed first footprint. Past
  ``max_samples`` the oldest 32 go at once and the rest move down (indices stay those of a
  list), so the capacity is ``max_samples + 32``.
"""

import math

from duaxel_control.compiled import kernel

# Indices into ``params``.
(HALF, DROP, HALF_BASE, RADIUS, STILL, SPACING, ANCHOR_TOLERANCE, STEP_TOLERANCE,
 MAX_SAMPLES) = range(9)
PARAMS = 9
# Indices into ``state``: H, the two front wheels' travel since their sample, the two rear
# wheels' segments, the two tracks' sample counts, then (x, y, z) of the four wheel centres.
HEIGHT, SINCE, CURSOR, COUNT, CENTRES = 0, 1, 3, 5, 7
STATE_FIELDS = 19
#: samples a track holds beyond ``max_samples`` before its oldest go
DROP_BLOCK = 32
# Why the ground is uncertain (TerrainModel's reasons, in this order); VALID: it is not.
(VALID, STANDING_STILL, REVERSING, OFF_TRACKS, ONE_OFF_TRACK, DISAGREEING,
 START_UP) = range(7)


@kernel('UniTuple(float64, 13)(float64[::1], float64, float64, float64, float64, float64, '
        'float64, float64, float64)')
def wheel_centres(params, x, y, yaw, roll, pitch, steer_rear, steer_front, front_roll):
    """The four wheel centres in ``odom``, ``(x, y, (R c_k)_z)`` each, then ``R[2, 0]``.

    ``R = Ry(pitch) Rx(roll)`` (kinematics.tilt_rows, written out); ``c_k`` the contact points
    of kinematics.body_contact_points with the drop b to the axle instead of b + r; ``R[2, 0]``
    is ``-sin(pitch)``, the body's nose-up pitch sine.
    """
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    r00, r01, r02 = cp, sp * sr, sp * cr
    r11, r12 = cr, -sr
    r20, r21, r22 = -sp, cp * sr, cp * cr
    cy, sy = math.cos(yaw), math.sin(yaw)
    half, drop, half_base = params[HALF], params[DROP], params[HALF_BASE]
    c, s = math.cos(steer_rear), math.sin(steer_rear)
    cs, ss = math.cos(steer_front), math.sin(steer_front)
    cf, sf = math.cos(front_roll), math.sin(front_roll)
    # The products both wheels of an Axel share, once (-a b is (-a) b to the bit).
    rear_x, rear_y = half * s, half * c
    front_x, front_y, front_z = half * ss, half * cs * cf, half * cs * sf
    drop_y, drop_z = drop * sf, drop * cf

    def placed(bx, by, bz):
        lx, ly = r00 * bx + r01 * by + r02 * bz, r11 * by + r12 * bz
        return x + cy * lx - sy * ly, y + sy * lx + cy * ly, r20 * bx + r21 * by + r22 * bz

    x0, y0, z0 = placed(-half_base - rear_x, rear_y, -drop)
    x1, y1, z1 = placed(-half_base + rear_x, -rear_y, -drop)
    x2, y2, z2 = placed(half_base - front_x, front_y + drop_y, front_z - drop_z)
    x3, y3, z3 = placed(half_base + front_x, -front_y + drop_y, -front_z - drop_z)
    return x0, y0, z0, x1, y1, z1, x2, y2, z2, x3, y3, z3, r20


@kernel('void(float64[::1], float64[::1], float64[:, :, ::1], int64, float64, float64, '
        'float64, float64)')
def append_sample(state, params, tracks, side, x, y, z, seed):
    """Add a sample to ``side``'s track; past ``max_samples``, drop the oldest block of them."""
    track = tracks[side]
    n = int(state[COUNT + side])
    track[n, 0], track[n, 1], track[n, 2], track[n, 3] = x, y, z, seed
    n += 1
    excess = n - int(params[MAX_SAMPLES])
    if excess >= DROP_BLOCK:
        for i in range(n - excess):
            for field in range(4):
                track[i, field] = track[i + excess, field]
        n -= excess
        cursor = int(state[CURSOR + side]) - excess
        state[CURSOR + side] = cursor if cursor > 0 else 0
    state[COUNT + side] = n


@kernel('void(float64[::1], float64[::1], float64[:, :, ::1], int64, int64, float64, float64, '
        'float64, float64, float64, float64)')
def seed_track(state, params, tracks, side, count, rear_x, rear_y, rear_z, front_x, front_y,
               front_z):
    """``count`` samples (>= 2) evenly from the rear to the front contact: the first footprint."""
    for i in range(count):
        u = i / (count - 1)
        append_sample(state, params, tracks, side, rear_x + u * (front_x - rear_x),
                      rear_y + u * (front_y - rear_y), rear_z + u * (front_z - rear_z), 1.0)


@kernel('Tuple((boolean, float64, boolean))(float64[::1], float64[::1], float64[:, :, ::1], '
        'int64, float64, float64)')
def track_height(state, params, tracks, side, px, py):
    """Height of ``side``'s track at the point nearest to ``(px, py)``: ``(found, z, seed)``.

    The track is a polyline of samples; the rear wheel's segment is searched from the one
    found last (it moves forwards along the track), and the point must project inside it and
    lie within ``anchor_tolerance`` of it.
    """
    n = int(state[COUNT + side])
    if n < 2:
        return False, 0.0, False
    track = tracks[side]
    i, last = int(state[CURSOR + side]), n - 2
    i = i if i > 0 else 0
    i = i if i < last else last
    searched_back = False       # searched backwards once; do not oscillate
    for _ in range(n):
        ax, ay, az = track[i, 0], track[i, 1], track[i, 2]
        bx, by, bz = track[i + 1, 0], track[i + 1, 1], track[i + 1, 2]
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        if not length2 > 1e-12:         # two samples at one place: the next segment
            if i < last:
                i += 1
                continue
            return False, 0.0, False
        ex, ey = px - ax, py - ay
        u = (ex * dx + ey * dy) / length2
        if u > 1.0 and i < last:
            i += 1
            continue
        if u < 0.0 and i > 0 and not searched_back:
            i -= 1
            searched_back = True
            continue
        if not 0.0 <= u <= 1.0:
            return False, 0.0, False
        gap = abs(ex * dy - ey * dx) / math.sqrt(length2)
        state[CURSOR + side] = i
        if gap > params[ANCHOR_TOLERANCE]:
            return False, 0.0, False
        return True, az + u * (bz - az), track[i, 3] != 0.0 and track[i + 1, 3] != 0.0
    return False, 0.0, False


@kernel('Tuple((int64, float64, float64, boolean))(float64[::1], float64[::1], '
        'float64[:, :, ::1], float64, float64, float64, float64, float64, float64)')
def anchor(state, params, tracks, left_x, left_y, left_z, right_x, right_y, right_z):
    """The body's height from the tracks under the rear wheel centres.

    ``(reason, H, disagreement, seeded)``: ``reason`` VALID, OFF_TRACKS (no H), ONE_OFF_TRACK
    (H from the other wheel) or DISAGREEING (the two wheels' H differ by ``disagreement`` m,
    more than ``step_tolerance``; H their mean); ``seeded``: a rear wheel is still on the
    assumed first footprint.
    """
    left_hit, left_track, left_seed = track_height(state, params, tracks, 0, left_x, left_y)
    right_hit, right_track, right_seed = track_height(state, params, tracks, 1, right_x,
                                                      right_y)
    # The heights summed from 0 over their count, as sum() / len() (0 + h is h, -0.0 is 0.0).
    if not left_hit:
        if not right_hit:
            return OFF_TRACKS, 0.0, 0.0, False
        return ONE_OFF_TRACK, (0.0 + (right_track - right_z)) / 1.0, 0.0, right_seed
    left_height = left_track - left_z
    if not right_hit:
        return ONE_OFF_TRACK, (0.0 + left_height) / 1.0, 0.0, left_seed
    right_height = right_track - right_z
    seeded = left_seed or right_seed
    height = (0.0 + left_height + right_height) / 2.0
    disagreement = abs(left_height - right_height)
    if disagreement > params[STEP_TOLERANCE]:
        return DISAGREEING, height, disagreement, seeded
    return VALID, height, 0.0, seeded


@kernel('UniTuple(float64, 4)(float64, float64, float64, float64, float64, float64, float64, '
        'float64, float64)')
def rigid_axel_scales(scale0, scale1, scale2, scale3, slope0, slope1, slope2, slope3,
                      sin_pitch_up):
    """Alg. 2's within-Axel scales times each Axel's rigid-body factor (the model's step 5).

    ``f = 1 / (cos(beta) + sin(beta) mean(tan(slope)))`` with ``sin(beta)`` the body's
    nose-up pitch sine.
    """
    sqrt = math.sqrt
    cos_pitch = 1.0 - sin_pitch_up * sin_pitch_up
    cos_pitch = sqrt(cos_pitch if cos_pitch > 0.0 else 0.0)
    c0, c1 = 1.0 - slope0 * slope0, 1.0 - slope1 * slope1
    c2, c3 = 1.0 - slope2 * slope2, 1.0 - slope3 * slope3
    # The tangents summed from 0.0, as a loop would (a -0.0 slope then counts as +0.0).
    rear = (0.0 + slope0 / sqrt(c0 if c0 > 1e-12 else 1e-12)
            + slope1 / sqrt(c1 if c1 > 1e-12 else 1e-12))
    front = (0.0 + slope2 / sqrt(c2 if c2 > 1e-12 else 1e-12)
             + slope3 / sqrt(c3 if c3 > 1e-12 else 1e-12))
    rear = 1.0 / (cos_pitch + sin_pitch_up * rear / 2.0)
    front = 1.0 / (cos_pitch + sin_pitch_up * front / 2.0)
    return (scale0 * rear, scale1 * rear, scale2 * front, scale3 * front)


@kernel('Tuple((int64, float64, float64, UniTuple(float64, 4), float64, boolean))('
        'float64[::1], float64[::1], float64[:, :, ::1], float64, float64, float64, float64, '
        'float64, float64, float64, float64, float64, float64, float64, float64, float64)')
def terrain_step(state, params, tracks, x, y, yaw, roll, pitch, steer_rear, steer_front,
                 front_roll, w0, w1, w2, w3, dt):
    """A control step of the terrain model up to Alg. 2's windows (dt > 0, seeded).

    :meth:`TerrainModel.update` steps the windows next, on the heights returned.

    Returns ``(reason, disagreement, H, heights, sin_pitch_up, seeded)``: the reason code
    (VALID or why not), the rear wheels' disagreement with the tracks (m; with DISAGREEING),
    the body's height, the four wheel centres' heights on the tracks, the sine of the body's
    pitch up the tracks (for :func:`rigid_axel_scales`) and whether the anchor still stands on
    the seeded footprint. (A kernel of another module is not called from here: numba's disk
    cache of a kernel does not see a change of another file's code it calls.)
    """
    centres = wheel_centres(params, x, y, yaw, roll, pitch, steer_rear, steer_front,
                            front_roll)
    still = params[STILL]
    m0, m1, m2, m3 = abs(w0) >= still, abs(w1) >= still, abs(w2) >= still, abs(w3) >= still
    reason = VALID
    if not (m0 or m1 or m2 or m3):
        reason = STANDING_STILL
    elif (m0 and w0 < 0.0) or (m1 and w1 < 0.0) or (m2 and w2 < 0.0) or (m3 and w3 < 0.0):
        reason = REVERSING
    anchored, height, disagreement, seeded = anchor(state, params, tracks, centres[0],
                                                    centres[1], centres[2], centres[3],
                                                    centres[4], centres[5])
    if reason == VALID:
        reason = anchored
    if anchored != OFF_TRACKS:
        state[HEIGHT] = height
    height = state[HEIGHT]
    # The front wheels' travel, m; a sample per spacing of it while rolling forwards.
    radius, spacing = params[RADIUS], params[SPACING]
    for side in range(2):
        speed, moving = (w2, m2) if side == 0 else (w3, m3)
        since = state[SINCE + side] + radius * abs(speed) * dt
        if moving and speed > 0.0 and since >= spacing:
            since = 0.0
            k = 3 * (2 + side)
            append_sample(state, params, tracks, side, centres[k], centres[k + 1],
                          height + centres[k + 2], 0.0)
        state[SINCE + side] = since
    z0, z1 = height + centres[2], height + centres[5]
    z2, z3 = height + centres[8], height + centres[11]
    for k in range(4):
        state[CENTRES + 3 * k] = centres[3 * k]
        state[CENTRES + 3 * k + 1] = centres[3 * k + 1]
    state[CENTRES + 2], state[CENTRES + 5], state[CENTRES + 8], state[CENTRES + 11] = (
        z0, z1, z2, z3)
    if reason == VALID and seeded:
        reason = START_UP
    return reason, disagreement, height, (z0, z1, z2, z3), centres[12], seeded
