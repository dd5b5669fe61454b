"""A local terrain model from the wheels' own contact points (the paper's "terrain mapping").

The rover knows every step where its four wheels touch the ground: the contact points of
Eqs. 5-8, placed in ``odom`` by the odometry's position and heading and by the body tilt. This
module keeps them as a height profile of the ground along the wheel tracks and gives the
controller the ground it stands on (:class:`GroundEstimate`), in place of the paper's "flat
ground with obstacles" (heights above the two lowest contacts, tilt relative to the ground
plane last seen under all four wheels). Derivations and the choices made are in
``docs/model.md``, "Ground reference: the terrain model"; in short, per step:

1. **Contact points.** ``c_k`` in {EE} from the joints (:func:`~duaxel_control.kinematics.
   body_contact_points`), ``R(roll, pitch) c_k`` in the level frame at the body, and in
   ``odom`` ``p_xy + Rz(yaw) (R c_k)_xy``. Heights are ``H + (R c_k)_z``, ``H`` the body's own
   height, which is not measured.
2. **The body's height from the map** (the paper's ``dh_rover``). Driving forwards, each rear
   wheel rolls over the ground its front wheel touched about ``L`` earlier: ``H`` is the height
   of the front track under the rear contacts less ``(R c_rear)_z`` (the mean of the two rear
   wheels). The odometry's own height is not used: its normal rows (no climb off an Axel's
   plane) bias its vertical speed over a ramp by centimetres. At start-up the ground under
   the footprint is taken as planar (the segment between each side's rear and front contact
   is the first stretch of that side's track).
3. **Tracks.** The front contacts' heights ``H + (R c_front)_z`` are appended to each side's
   track every ``spacing`` of travel, ``track_length`` of travel kept (bounded memory).
4. **Each wheel's slope** along its own track: the least-squares fit of its height against
   its travel over ``slope_window`` (the estimator of :mod:`~duaxel_control.velocity_scaling`,
   on these heights).
5. **Alg. 2** (docs/model.md): an Axel yaws if its wheels' horizontal speeds along its heading
   differ, so within an Axel ``s_k = 1 / cos(slope_k)`` of the level slopes; and the two Axels
   are one rigid body along the body's x axis, which scales each Axel by
   ``f = 1 / (cos(beta) + sin(beta) mean(tan(slope_k)))`` (``beta`` the body's nose-up pitch).
   Flat ground and a uniform hill give ``s = 1`` on every wheel.

Uncertain ground (the estimate's ``valid`` False, the reason said): start-up (the rear wheels
still on the assumed footprint), no wheel speed, reversing (the rear wheels lead, over ground
nobody touched), a rear wheel more than ``anchor_tolerance`` sideways of the front track
(a tight turn, a skid), or the two rear wheels disagreeing with the map by more than
``step_tolerance`` (a step the tracks cannot explain: slip, a wheel off an edge).
"""

import math
from typing import NamedTuple

from duaxel_control.velocity_scaling import VelocityScaler


class GroundEstimate(NamedTuple):
    """The ground the rover stands on, for Algs. 1 and 2 (one control step's).

    ``valid`` False: the model cannot say (start-up, too few points, a step it cannot
    explain); the controller then uses the paper's reference and reports ``reason``.
    """

    valid: bool
    reason: str                 #: why not valid; '' when valid
    slopes: tuple = (0.0, 0.0, 0.0, 0.0)   #: each wheel's track slope, sin, level frame
    s_comp: tuple = (1.0, 1.0, 1.0, 1.0)   #: Alg. 2 scales from the terrain's slopes
    body_height: float = 0.0    #: H, the body origin's height in the model's frame, m


class _Settings(NamedTuple):
    geometry: object
    max_terrain_slope: float
    slope_min_travel: float
    slope_window: float


_new_tuple = tuple.__new__


class TerrainModel:
    """Height profile of the ground along the wheel tracks, from the contact points.

    Args:
        geometry: :class:`~duaxel_control.geometry.Geometry`.
        max_slope, min_travel, slope_window: Alg. 2's estimator settings (the controller's
            ``max_terrain_slope``, ``slope_min_travel``, ``slope_window``).
        spacing: travel between two samples of a track, m.
        track_length: travel of each track kept, m (at least the wheelbase plus a margin);
            the oldest samples go 32 at a time.
        anchor_tolerance: a rear contact farther sideways of its front track than this (m)
            is not over mapped ground.
        step_tolerance: the two rear wheels' heights of the body disagreeing by more than
            this (m) is a step the tracks cannot explain.
        still_speed: below this wheel speed (rad/s) a wheel counts as still.
    """

    def __init__(self, geometry, *, max_slope=0.6, min_travel=0.005, slope_window=0.1,
                 spacing=0.01, track_length=3.0, anchor_tolerance=0.05, step_tolerance=0.02,
                 still_speed=1e-3):
        if not track_length > geometry.wheelbase + slope_window:
            raise ValueError(f'track_length must exceed the wheelbase plus the slope window '
                             f'({geometry.wheelbase + slope_window:g} m), got {track_length!r}')
        if not 0.0 < spacing <= slope_window / 4:
            raise ValueError(f'spacing must be in (0, slope_window / 4], got {spacing!r}')
        self.geometry = geometry
        #: the estimator's settings (``geometry, max_slope, min_travel, slope_window``)
        self.config = _Settings(geometry, max_slope, min_travel, slope_window)
        self.spacing = spacing
        self.track_length = track_length
        self.anchor_tolerance = anchor_tolerance
        self.step_tolerance = step_tolerance
        self.still_speed = still_speed
        self._max_samples = int(math.ceil(track_length / spacing)) + 2
        self._radius = geometry.wheel_radius
        self._half, self._drop = geometry.wheel_separation / 2, geometry.axle_drop
        self._half_base = geometry.wheelbase / 2
        self._scaler = VelocityScaler(geometry.wheel_radius, max_slope=max_slope,
                                      min_travel=min_travel, window=slope_window,
                                      still_speed=still_speed)
        self.reset()

    def reset(self):
        """Forget the ground (a restart, a jump of the pose)."""
        self._scaler.reset()
        # Per side: samples (x, y, z, seed) of the front contact, oldest first.
        # Lists (indexing a deque is O(n)); the oldest samples are dropped in blocks.
        self._tracks = ([], [])
        self._cursor = [0, 0]             # per rear wheel: index of its segment on its track
        self._since_sample = [0.0, 0.0]   # per front wheel: travel since its last sample, m
        self._height = 0.0
        self._started = False
        self._centres = None
        self.estimate = GroundEstimate(False, 'start-up: no contact points yet')

    @property
    def contacts(self):
        """The ground under the four wheels now (their centres, ``r`` lower), ``(x, y, z)``.

        In ``odom``, m; () before the first update.
        """
        if self._centres is None:
            return ()
        points, z = self._centres
        r = self._radius
        return tuple((p[0], p[1], h - r) for p, h in zip(points, z))

    def track_points(self):
        """The ground under the left and the right track, ``(x, y, z)`` in ``odom`` (m).

        The samples of the front wheel centres' tracks, ``r`` lower: where a wheel on level
        ground touches it (on a slope the contact lies ``r sin(slope)`` along it).
        """
        r = self.geometry.wheel_radius
        return tuple([(x, y, z - r) for x, y, z, _ in track] for track in self._tracks)

    def update(self, pose, steer_rear, steer_front, front_roll, wheel_speeds, dt):
        """Fold in one control step; returns the :class:`GroundEstimate`.

        Args:
            pose: ``(x, y, yaw, roll, pitch)`` of the body in ``odom`` (m, rad): the
                odometry's position and heading and the body tilt the controller uses.
            steer_rear, steer_front, front_roll: joint angles, rad.
            wheel_speeds: measured wheel speeds, rad/s, order ``[RL, RR, FL, FR]``.
            dt: time since the previous update, s.

        Inputs are finite floats (the controller's checked state); ``dt <= 0`` changes
        nothing.
        """
        if dt <= 0.0:
            return self.estimate
        x, y, yaw, roll, pitch = pose
        # Rows of Ry(pitch) Rx(roll) (kinematics.tilt_rows), written out: this runs every step.
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        r00, r01, r02 = cp, sp * sr, sp * cr
        r11, r12 = cr, -sr
        r20, r21, r22 = -sp, cp * sr, cp * cr
        cy, sy = math.cos(yaw), math.sin(yaw)
        # Wheel centres in {EE}: the contact points of kinematics.body_contact_points with the
        # drop b to the axle instead of b + r to the ground.
        half, drop, half_base = self._half, self._drop, self._half_base
        c, s = math.cos(steer_rear), math.sin(steer_rear)
        cs, ss = math.cos(steer_front), math.sin(steer_front)
        cf, sf = math.cos(front_roll), math.sin(front_roll)
        # The products both wheels of an Axel share, once (-a b is (-a) b to the bit).
        rear_x, rear_y = half * s, half * c
        front_x, front_y, front_z = half * ss, half * cs * cf, half * cs * sf
        drop_y, drop_z = drop * sf, drop * cf
        body = ((-half_base - rear_x, rear_y, -drop),
                (-half_base + rear_x, -rear_y, -drop),
                (half_base - front_x, front_y + drop_y, front_z - drop_z),
                (half_base + front_x, -front_y + drop_y, -front_z - drop_z))
        points = []
        for bx, by, bz in body:
            lx, ly = r00 * bx + r01 * by + r02 * bz, r11 * by + r12 * bz
            points.append((x + cy * lx - sy * ly, y + sy * lx + cy * ly,
                           r20 * bx + r21 * by + r22 * bz))
        if not self._started:
            self._seed(points)
        # Plain comparisons, not comprehensions: this runs every step.
        w0, w1, w2, w3 = wheel_speeds
        still = self.still_speed
        m0, m1, m2, m3 = abs(w0) >= still, abs(w1) >= still, abs(w2) >= still, abs(w3) >= still
        reason = ''
        if not (m0 or m1 or m2 or m3):
            reason = 'standing still'
        elif (m0 and w0 < 0.0) or (m1 and w1 < 0.0) or (m2 and w2 < 0.0) or (m3 and w3 < 0.0):
            reason = 'reversing: the rear wheels lead over unmapped ground'
        heights, anchor_reason, seeded = self._anchor(points)
        reason = reason or anchor_reason
        if heights is not None:
            self._height = heights
        height = self._height
        # The front wheels' travel, m; a sample per spacing of it while rolling forwards.
        since, radius = self._since_sample, self._radius
        for side, speed, moving in ((0, w2, m2), (1, w3, m3)):
            since[side] += radius * abs(speed) * dt
            if moving and speed > 0.0 and since[side] >= self.spacing:
                since[side] = 0.0
                px, py, pz = points[2 + side]
                self._append(side, (px, py, height + pz, False))
        z = (height + points[0][2], height + points[1][2], height + points[2][2],
             height + points[3][2])
        self._centres = points, z
        scales = self._scaler.advance_heights(z, wheel_speeds, dt)
        slopes = self._scaler.slope_sines
        if not reason and seeded:
            reason = 'start-up: the ground under the first footprint is assumed planar'
        if not reason:
            scales = _rigid_axel_scales(scales, slopes, r20)
        # GroundEstimate(...) by tuple.__new__, every field given (the named tuple's own
        # __new__ is a Python call more).
        self.estimate = _new_tuple(GroundEstimate, (not reason, reason, slopes, scales, height))
        return self.estimate

    def _seed(self, points):
        """The first footprint: each side's track starts with the segment rear -> front."""
        self._started = True
        for side, (rear, front) in enumerate(((points[0], points[2]), (points[1], points[3]))):
            length = math.hypot(front[0] - rear[0], front[1] - rear[1])
            count = max(2, int(length / self.spacing) + 1)
            for i in range(count):
                u = i / (count - 1)
                self._append(side, (rear[0] + u * (front[0] - rear[0]),
                                    rear[1] + u * (front[1] - rear[1]),
                                    rear[2] + u * (front[2] - rear[2]), True))

    def _append(self, side, sample):
        """Add a sample to a track; past ``track_length``, drop the oldest block of them."""
        track = self._tracks[side]
        track.append(sample)
        excess = len(track) - self._max_samples
        if excess >= 32:
            del track[:excess]
            self._cursor[side] = max(0, self._cursor[side] - excess)

    def _anchor(self, points):
        """The body's height from the tracks under the rear contacts: ``(H or None, reason)``.

        Also whether a rear wheel is still on the assumed first footprint.
        """
        left, right = points[0], points[1]
        left_hit = self._track_height(0, left[0], left[1], 0)
        right_hit = self._track_height(1, right[0], right[1], 1)
        if left_hit is None:
            if right_hit is None:
                return None, 'the rear wheels are off the mapped tracks', False
            # sum() of one height over its count, as the general case below: 0 + h.
            return ((0 + (right_hit[0] - right[2])) / 1, 'one rear wheel is off its mapped track',
                    right_hit[1])
        left_height = left_hit[0] - left[2]
        if right_hit is None:
            return ((0 + left_height) / 1, 'one rear wheel is off its mapped track',
                    left_hit[1])
        right_height = right_hit[0] - right[2]
        seeded = left_hit[1] or right_hit[1]
        # sum() of the two heights, from 0, over 2.
        height = (0 + left_height + right_height) / 2
        if abs(left_height - right_height) > self.step_tolerance:
            return (height, f'the rear wheels disagree with the tracks by '
                    f'{100 * abs(left_height - right_height):.1f} cm: a step the model cannot '
                    f'explain', seeded)
        return height, '', seeded

    def _track_height(self, side, px, py, wheel):
        """Height of ``side``'s track at the point nearest to ``(px, py)``: ``(z, seed)``.

        The track is a polyline of samples; the rear wheel's segment is searched from the one
        found last (it moves forwards along the track), and the point must project inside
        it and lie within ``anchor_tolerance`` of it.
        """
        track = self._tracks[side]
        n = len(track)
        if n < 2:
            return None
        i, last = self._cursor[wheel], n - 2     # min(max(cursor, 0), n - 2), without calls
        i = i if i > 0 else 0
        i = i if i < last else last
        best = None
        for _ in range(n):
            ax, ay, az, a_seed = track[i]
            bx, by, bz, b_seed = track[i + 1]
            dx, dy = bx - ax, by - ay
            length2 = dx * dx + dy * dy
            if not length2 > 1e-12:         # two samples at one place: the next segment
                if i < last:
                    i += 1
                    continue
                return None
            ex, ey = px - ax, py - ay
            u = (ex * dx + ey * dy) / length2
            if u > 1.0 and i < last:
                i += 1
                continue
            if u < 0.0 and i > 0 and best is None:
                i -= 1
                best = False        # searched backwards once; do not oscillate
                continue
            if not 0.0 <= u <= 1.0:
                return None
            gap = abs(ex * dy - ey * dx) / math.sqrt(length2)
            self._cursor[wheel] = i
            if gap > self.anchor_tolerance:
                return None
            return az + u * (bz - az), a_seed and b_seed
        return None


def _rigid_axel_scales(scales, slopes, sin_pitch_up):
    """Alg. 2's within-Axel scales times each Axel's rigid-body factor (module docstring, 5).

    ``f = 1 / (cos(beta) + sin(beta) mean(tan(slope)))`` with ``sin(beta)`` the body's
    nose-up pitch sine.
    """
    sqrt = math.sqrt
    # max(floor, v) as a conditional expression (the same value, NaN included, without a call).
    cos_pitch = 1.0 - sin_pitch_up * sin_pitch_up
    cos_pitch = sqrt(cos_pitch if cos_pitch > 0.0 else 0.0)
    s0, s1, s2, s3 = slopes
    c0, c1, c2, c3 = 1.0 - s0 * s0, 1.0 - s1 * s1, 1.0 - s2 * s2, 1.0 - s3 * s3
    # The tangents summed from 0.0, as a loop would (a -0.0 slope then counts as +0.0).
    rear = (0.0 + s0 / sqrt(c0 if c0 > 1e-12 else 1e-12)
            + s1 / sqrt(c1 if c1 > 1e-12 else 1e-12))
    front = (0.0 + s2 / sqrt(c2 if c2 > 1e-12 else 1e-12)
             + s3 / sqrt(c3 if c3 > 1e-12 else 1e-12))
    rear = 1.0 / (cos_pitch + sin_pitch_up * rear / 2)
    front = 1.0 / (cos_pitch + sin_pitch_up * front / 2)
    return (scales[0] * rear, scales[1] * rear, scales[2] * front, scales[3] * front)
