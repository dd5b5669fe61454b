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

Every step's arithmetic runs as one compiled kernel on the model's arrays
(:mod:`~duaxel_control.terrain_kernels`: the same operations, the same floats).
"""

import math
from typing import NamedTuple

import numpy as np

from duaxel_control import terrain_kernels as kernels
from duaxel_control.velocity_scaling import advance_windows, VelocityScaler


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

#: The reasons of the kernels' codes (terrain_kernels.VALID, ...); DISAGREEING's is formatted.
_REASONS = ('', 'standing still', 'reversing: the rear wheels lead over unmapped ground',
            'the rear wheels are off the mapped tracks', 'one rear wheel is off its mapped track',
            None, 'start-up: the ground under the first footprint is assumed planar')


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

    The settings are read once, here.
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
        max_samples = int(math.ceil(track_length / spacing)) + 2
        self._radius = geometry.wheel_radius
        params = [0.0] * kernels.PARAMS
        params[kernels.HALF] = geometry.wheel_separation / 2
        params[kernels.DROP] = geometry.axle_drop
        params[kernels.HALF_BASE] = geometry.wheelbase / 2
        params[kernels.RADIUS] = geometry.wheel_radius
        params[kernels.STILL] = still_speed
        params[kernels.SPACING] = spacing
        params[kernels.ANCHOR_TOLERANCE] = anchor_tolerance
        params[kernels.STEP_TOLERANCE] = step_tolerance
        params[kernels.MAX_SAMPLES] = max_samples
        self._params = np.array(params)
        self._state = np.zeros(kernels.STATE_FIELDS)
        # Per side: samples (x, y, z, seed) of the front contact, oldest first (as many as
        # the state's count; the terrain_kernels module says how the oldest go).
        self._tracks = np.zeros((2, max_samples + kernels.DROP_BLOCK, 4))
        # Alg. 2's windows: the kernel steps the scaler's arrays itself.
        self._scaler = VelocityScaler(geometry.wheel_radius, max_slope=max_slope,
                                      min_travel=min_travel, window=slope_window,
                                      still_speed=still_speed)
        self._windows = self._scaler.windows
        self.reset()

    def reset(self):
        """Forget the ground (a restart, a jump of the pose)."""
        self._scaler.reset()
        self._state[:] = 0.0
        self._started = False
        self.estimate = GroundEstimate(False, 'start-up: no contact points yet')

    @property
    def contacts(self):
        """The ground under the four wheels now (their centres, ``r`` lower), ``(x, y, z)``.

        In ``odom``, m; () before the first update.
        """
        if not self._started:
            return ()
        first = kernels.CENTRES
        centres = self._state[first:first + 12].tolist()
        r = self._radius
        return tuple((centres[i], centres[i + 1], centres[i + 2] - r) for i in range(0, 12, 3))

    def track_points(self):
        """The ground under the left and the right track, ``(x, y, z)`` in ``odom`` (m).

        The samples of the front wheel centres' tracks, ``r`` lower: where a wheel on level
        ground touches it (on a slope the contact lies ``r sin(slope)`` along it).
        """
        r = self.geometry.wheel_radius
        counts = self._state[kernels.COUNT:kernels.COUNT + 2].tolist()
        return tuple([(x, y, z - r) for x, y, z, _ in track[:int(count)].tolist()]
                     for track, count in zip(self._tracks, counts))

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
        if not self._started:
            self._seed(x, y, yaw, roll, pitch, steer_rear, steer_front, front_roll)
        w0, w1, w2, w3 = wheel_speeds
        code, disagreement, height, (z0, z1, z2, z3), sin_pitch_up, _ = kernels.terrain_step(
            self._state, self._params, self._tracks, x, y, yaw, roll, pitch, steer_rear,
            steer_front, front_roll, w0, w1, w2, w3, dt)
        windows, samples, window_params = self._windows
        fitted = advance_windows(windows, samples, window_params, z0, z1, z2, z3, w0, w1, w2,
                                 w3, dt)
        slopes = fitted[4:]
        scales = (kernels.rigid_axel_scales(*fitted, sin_pitch_up) if code == kernels.VALID
                  else fitted[:4])
        reason = _REASONS[code]
        if reason is None:
            reason = (f'the rear wheels disagree with the tracks by {100 * disagreement:.1f} '
                      f'cm: a step the model cannot explain')
        # GroundEstimate(...) by tuple.__new__, every field given (the named tuple's own
        # __new__ is a Python call more).
        self.estimate = _new_tuple(GroundEstimate, (not reason, reason, slopes, scales, height))
        return self.estimate

    def _seed(self, *pose_and_joints):
        """The first footprint: each side's track starts with the segment rear -> front."""
        self._started = True
        centres = kernels.wheel_centres(self._params, *pose_and_joints)
        for side in (0, 1):
            rear, front = centres[3 * side:3 * side + 3], centres[6 + 3 * side:9 + 3 * side]
            length = math.hypot(front[0] - rear[0], front[1] - rear[1])
            count = max(2, int(length / self.spacing) + 1)
            kernels.seed_track(self._state, self._params, self._tracks, side, count,
                               *rear, *front)
