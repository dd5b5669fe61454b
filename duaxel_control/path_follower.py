"""Pure pursuit for a passively steered rover, on the odometry pose, no ROS.

The rover follows a planar path of waypoints (``odom`` frame, metres) with the classic pure-pursuit
law: the goal point ``g`` is the point of the path a lookahead distance ``l_d`` ahead of the
rover's projection on it; in the body frame ``g = (x_g, y_g)`` and the arc through it has
curvature ``kappa = 2 y_g / |g|^2``. The command is ``(V, omega = V kappa)``. What passive
steering adds:

- **Turn limit and corners**: the tightest turn is ``R_min = L / (2 tan(max_steer_angle))``, so
  ``|kappa| <= 1 / R_min``; a plan is checked and its corners rounded when it arrives
  (:mod:`~duaxel_control.path_plan`).
- **Steer settling.** The steer follows its target with the Axel's feedback loop
  ``d(e)/dt = -(2 Kp / d) e`` (``Kp e`` on each wheel, opposite signs: docs/conventions.md),
  a time constant ``tau = d / (2 Kp)``. A curvature asked for now is reached ``~tau`` later,
  so the lookahead grows with speed: ``l_d = lookahead + k V tau``, ``k = settling_lookahead``
  (0.5 by default: pure pursuit's goal point already anticipates a turn, and on the simulated
  rover half the settling distance tracked corners best).
- **Curvature slows the rover**: ``V = min(cruise_speed, sqrt(max_lateral_acceleration /
  |kappa|))``, and near the goal ``V <= sqrt(2 approach_deceleration * remaining)``, never
  below ``min_speed`` while driving.
- **The heading the controller steers.** Pure pursuit's arc is tangent to the direction the
  rover travels. Under the 2D law that is the body yaw ``psi``. With steer compensation (Alg. 1)
  the controller steers the Axels' ground heading ``alpha = psi + delta`` instead, ``delta``
  being Eq. 9's offset of the contact lines from the body's x axis (``heading_offset`` of the
  controller's :class:`~duaxel_control.controller.StepResult`). ``delta`` is about
  ``(b + r) Phi_f / L`` for a front roll ``Phi_f``: a front roll yaws the body by ``-(b + r)
  Phi_f / L`` while the rolled Axel's contacts stay where they are, and the compensated law
  keeps the Axels on the contact lines' heading. Pursuing with ``psi``, the follower takes
  that swing of the body for a heading error and steers against it. On rough_course (3 cm RMS
  rough ground, ideal sensors) that made its own tracking worse than the 2D law's
  (docs/decisions.md). So :meth:`PathFollower.step` takes the
  offset and puts the goal point in the frame of ``alpha``; 0, the default, is the 2D law's
  case.
- **A goal point behind the rover** gets the tightest turn towards its side; pure pursuit's
  ``2 y_g / |g|^2`` would turn ever more gently the farther it is. A plan whose first goal
  point lies behind the rover is refused at its first step (``error``): the follower drives
  forwards only, and turning about at ``R_min`` to reach a path that starts behind takes the
  rover a metre off it. Reversing is not offered: the Axels are steered by their own wheels,
  and this follower and its tests know forward driving alone.
- **Odometry that jumps.** ``odom`` is continuous (REP-105); a pose more than
  ``max_pose_jump`` plus the distance the rover can travel at ``cruise_speed`` away from the
  previous one is a fault (a glitch in the estimate): the rover stops with ``jumped``, a
  warning, until a new plan arrives. Progress along the path advances at most by the distance
  the pose moved plus the lookahead per step, so no single pose can skip legs.
- **Off the path.** A rover farther than ``max_cross_track`` from the path is not following
  the plan, whatever the reason (its odometry gone wrong, progress latched past a leg, a
  push): it stops with ``off_path``, an ERROR, until a new plan arrives.
- **The end.** The braking profile brings the rover to ``min_speed`` at the goal, so it stops
  *at* the goal: the status is ``goal_reached`` (command zero) once the rover is within
  ``goal_tolerance`` of the last waypoint and its projection has reached the end of the path
  (a single waypoint: once within ``goal_tolerance``); stopping on entering the tolerance
  circle would leave it short by the radius less the distance it rolls while braking. Having
  passed the end farther
  away than ``goal_tolerance``, it stops too and says so (``ended``). Past the end the goal
  point lies on the last segment's line extended, so the last centimetres are driven
  straight instead of steering hard at a waypoint a few centimetres away.

Bad input is a value, not an exception: :func:`~duaxel_control.path_plan.check_path` and
:meth:`PathFollower.step` return a reason, and the command is then zero.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from duaxel_control.control_law import SteerLaw
from duaxel_control.geometry import Geometry
from duaxel_control.path_plan import check_path, round_corners
from duaxel_control.settings import check_fields, setting, shared_setting

_FROM_CONTROLLER = ' Take it from config/duaxel_controller.yaml (the same name).'


@dataclass(frozen=True)
class FollowerConfig:
    """Tuning of :class:`PathFollower`; invalid values raise ``ValueError`` with the reason.

    ``wheelbase``, ``wheel_separation``, ``kp`` and ``max_steer_angle`` are the controller's
    (``config/duaxel_controller.yaml``): they set the turn limit and the steer settling time.
    """

    cruise_speed: float = setting(
        0.3, 'V on a straight path, m/s, > 0. Too high for the steer to settle: the rover '
        'swings about the path.', unit='m/s', low=0.0, high=5.0, low_open=True)
    lookahead: float = setting(
        0.4, 'Lookahead distance at standstill, m, > 0; settling_lookahead * V * d / (2 kp) '
        'is added. Too short: the rover weaves; too long: it cuts corners.', unit='m',
        low=0.0, high=20.0, low_open=True)
    settling_lookahead: float = setting(
        0.5, 'Share of the steer settling distance V d / (2 kp) added to the lookahead, in '
        '[0, 2]. Too small: the rover weaves with a slow steer; too large: it cuts corners.',
        low=0.0, high=2.0)
    goal_tolerance: float = setting(
        0.05, 'Distance to the last waypoint within which the goal counts as reached, m, > 0: '
        'the rover brakes to stop at the end of the path and reports goal_reached if it is '
        'that close.', unit='m', low=0.0, high=10.0, low_open=True)
    min_speed: float = setting(
        0.05, 'Slowest driving speed (curvature and goal slow-downs stop here), m/s, in '
        '(0, cruise_speed].', unit='m/s', low=0.0, high=5.0, low_open=True)
    max_lateral_acceleration: float = setting(
        0.1, 'V^2 |kappa| limit that slows the rover in turns, m/s^2, > 0.', unit='m/s^2',
        low=0.0, high=10.0, low_open=True)
    approach_deceleration: float = setting(
        0.2, 'Braking profile into the goal, m/s^2, > 0. Too high overshoots the goal '
        'tolerance.', unit='m/s^2', low=0.0, high=10.0, low_open=True)
    odom_timeout: float = setting(
        0.5, 'Age of the latest odom after which the rover is stopped with an ERROR, s, > 0. '
        'Too long drives blind.', unit='s', low=0.0, high=60.0, low_open=True)
    wheelbase: float = shared_setting(
        Geometry, 'wheelbase', description='L, between the steering joints, m: sets the '
        'passive limit R_min = L / (2 tan(max_steer_angle)).' + _FROM_CONTROLLER)
    wheel_separation: float = shared_setting(
        Geometry, 'wheel_separation', description='d, m: with kp sets the steer settling time '
        'd / (2 kp).' + _FROM_CONTROLLER)
    kp: float = shared_setting(
        SteerLaw, 'kp', low_open=True, description='The controller steering gain, (m/s)/rad, '
        '> 0: with wheel_separation sets the settling time.' + _FROM_CONTROLLER)
    max_steer_angle: float = shared_setting(
        SteerLaw, 'max_steer_angle', description='|Psi| limit of the controller, rad, in '
        '(0, pi/2): no command is tighter than the passive turn limit it allows, and a path '
        'corner that needs more is refused.' + _FROM_CONTROLLER)
    corner_radius: float = setting(
        1.0, 'Radius polyline corners are rounded at when a plan arrives (or the largest arc '
        'that fits, if smaller, down to the passive limit), m, > 0. Large enough that the '
        'steer settles on the arc; too large cuts the corner wide.', unit='m', low=0.0,
        high=100.0, low_open=True)
    max_pose_jump: float = setting(
        0.25, 'Distance an odom pose may lie from the previous one beyond what cruise_speed '
        'covers in the time between them, m, > 0: a farther one is an odometry fault and the '
        'rover stops (ERROR). Too small stops on a legitimate relocalisation; too large lets a '
        'bad pose skip legs of the path.', unit='m', low=0.0, high=100.0, low_open=True)
    max_path_poses: int = setting(
        2000, 'Most waypoints a plan may have, > 0; a longer one is refused (the rover stops, '
        'ERROR) before it is read, so reading it cannot stall the follower: a 100 m plan at 5 '
        "cm spacing. Too small refuses a planner's dense long plans; too large lets reading "
        'one plan hold the follower for seconds.', low=1, high=100000)
    max_cross_track: float = setting(
        1.0, 'Distance from the path beyond which the rover stops with an ERROR until a new '
        'plan arrives, m, > 0: a rover this far off is not following the plan (odometry gone '
        'wrong, progress latched past a leg, the rover pushed off). Too small stops a rover '
        'joining the path from beside it; too large lets it cut across a corner of the plan.',
        unit='m', low=0.0, high=100.0, low_open=True)

    def __post_init__(self):
        check_fields(self)
        if self.min_speed > self.cruise_speed:
            raise ValueError(f'min_speed must be in (0, cruise_speed] m/s, got '
                             f'{self.min_speed!r}')

    @property
    def min_turn_radius(self):
        """``R_min = L / (2 tan(max_steer_angle))``, m: the passive limit."""
        return self.wheelbase / (2 * math.tan(self.max_steer_angle))

    @property
    def steer_time_constant(self):
        """``tau = d / (2 Kp)``, s: how long the steer takes to settle on a new target."""
        return self.wheel_separation / (2 * self.kp)

    def lookahead_distance(self, speed):
        """``l_d = lookahead + settling_lookahead |V| tau``, m."""
        return self.lookahead + self.settling_lookahead * abs(speed) * self.steer_time_constant


class FollowerCommand(NamedTuple):
    """One decision of :meth:`PathFollower.step`; the command is zero unless ``following``."""

    linear: float               #: V, m/s
    angular: float              #: omega, rad/s
    #: 'idle' | 'following' | 'goal_reached' | 'ended' | 'jumped' | 'off_path' | 'error'
    status: str
    message: str                #: what a person reads on /diagnostics
    progress: float             #: distance along the path of the projection / path length
    cross_track_error: float    #: signed distance to the path, m (+ = rover left of it)
    distance_to_goal: float     #: straight-line distance to the last waypoint, m
    curvature: float            #: commanded kappa, 1/m (after the turn limit)
    goal_point: tuple           #: (x, y) pursued, odom frame


def stopped(status, message, progress=0.0, cross_track_error=0.0, distance_to_goal=math.nan,
            goal_point=(math.nan, math.nan)):
    """A zero :class:`FollowerCommand` with ``status`` and ``message``.

    >>> stopped('error', 'odom lost').linear
    0.0
    """
    return FollowerCommand(0.0, 0.0, status, message, progress, cross_track_error,
                           distance_to_goal, 0.0, goal_point)




class _Projection(NamedTuple):
    segment: int        # index of the segment's first waypoint
    fraction: float     # along that segment, [0, 1] (may exceed 1 on the last one)
    along: float        # arc length of the projection from the path start, m
    cross: float        # signed lateral offset, m (+ = left of the path direction)


class PathFollower:
    """Pure pursuit along one path at a time (module docstring); one instance per rover.

    >>> follower = PathFollower(FollowerConfig())
    >>> follower.set_path([(0.0, 0.0), (5.0, 0.0)])
    >>> command = follower.step((0.0, 0.0, 0.0))
    >>> command.status, command.linear, command.angular
    ('following', 0.3, 0.0)
    """

    def __init__(self, config=None):
        self._config = FollowerConfig() if config is None else config
        self._path = None
        self._plan = None
        self._error = None
        self._segment = 0
        #: ``((waypoint, radius m), ...)``: the corners of the plan rounded when it arrived.
        self.rounded_corners = ()

    @property
    def config(self):
        """The active :class:`FollowerConfig`."""
        return self._config

    def configure(self, config):
        """Use ``config`` from the next step; return None or the reason the path is refused.

        A loaded path is checked again (the turn limit may have changed) and restarts.
        """
        self._config = config
        if self._plan is not None:
            return self.set_path(self._plan)
        return None

    @property
    def path(self):
        """The waypoints followed (the plan with its corners rounded), or None."""
        return self._path

    def set_path(self, points, frame_id='odom'):
        """Load a new path (progress restarts); return None, or the reason it was refused.

        Its corners are rounded (:func:`~duaxel_control.path_plan.round_corners`,
        :attr:`rounded_corners`). A refused path clears the current one: the rover stops
        rather than follow an old plan the planner has replaced.
        """
        config = self._config
        if len(points) > config.max_path_poses:
            plan, reason = None, (f'{len(points)} waypoints, more than max_path_poses '
                                  f'{config.max_path_poses}: split the plan')
        else:
            plan, reason = check_path(points, frame_id, min_turn_radius=config.min_turn_radius)
        self._plan, self._error, self._segment = plan, reason, 0
        self._path, self.rounded_corners = None, ()
        if plan is not None:
            path, self.rounded_corners = round_corners(plan, config.corner_radius,
                                                       config.min_turn_radius)
            self._path = path
            self._lengths = [math.dist(path[i], path[i + 1]) for i in range(len(path) - 1)]
            self._starts = [0.0]
            for length in self._lengths:
                self._starts.append(self._starts[-1] + length)
            self._finished = None
            self._previous = None           # (x, y, along) of the previous step's pose
        return reason

    def clear(self):
        """Drop the path (the next step is 'idle')."""
        self._path, self._plan, self._error, self._segment = None, None, None, 0
        self.rounded_corners = ()

    def _project(self, x, y, reach=math.inf):
        """Closest point on the path from the current segment on (progress never goes back).

        ``reach``: the largest arc length the projection may take (the distance the rover can
        have travelled since the previous step, from where it was then).
        """
        path = self._path
        best = None
        last = len(path) - 2
        for i in range(self._segment, last + 1):
            (ax, ay), (bx, by) = path[i], path[i + 1]
            length = self._lengths[i]
            if self._starts[i] > reach and best is not None:
                break
            ux, uy = (bx - ax) / length, (by - ay) / length
            t = ((x - ax) * ux + (y - ay) * uy) / length
            t = max(0.0, t) if i == last else min(1.0, max(0.0, t))
            t = min(t, max(0.0, (reach - self._starts[i]) / length))
            px, py = ax + t * length * ux, ay + t * length * uy
            distance = math.hypot(x - px, y - py)
            if best is None or distance < best[0] - 1e-12:
                cross = ux * (y - ay) - uy * (x - ax)
                best = (distance, _Projection(i, t, self._starts[i] + t * length, cross))
            elif distance > best[0] + 2 * self._config.lookahead_distance(
                    self._config.cruise_speed):
                break               # far past the nearest stretch: stop searching
        self._segment = best[1].segment
        return best[1]

    def _point_at(self, along):
        """The path point at arc length ``along``; past the end, on the last segment's line.

        Extending the last segment keeps the goal point a lookahead ahead while the rover
        brakes into the goal: pursuing the last waypoint itself would, as it comes within a
        few centimetres, turn the least lateral offset into the tightest turn (``2 y_g /
        |g|^2``), and the rover would stop with its Axels steered.
        """
        path, starts = self._path, self._starts
        if along >= starts[-1]:
            (ax, ay), (bx, by) = path[-2], path[-1]
            beyond = (along - starts[-1]) / self._lengths[-1]
            return (bx + beyond * (bx - ax), by + beyond * (by - ay))
        i = self._segment
        while i < len(path) - 2 and starts[i + 1] <= along:
            i += 1
        t = (along - starts[i]) / self._lengths[i]
        (ax, ay), (bx, by) = path[i], path[i + 1]
        return (ax + t * (bx - ax), ay + t * (by - ay))

    def step(self, pose, odom_age=0.0, heading_offset=0.0, elapsed=None):
        """The command for the rover at ``pose = (x, y, yaw)`` (odom frame, m and rad).

        ``odom_age`` is how old that pose is (s); beyond ``odom_timeout`` the rover stops
        with an error, as for a NaN pose or a refused path. ``heading_offset`` is the angle
        (rad, CCW +) from the body yaw to the heading the controller steers, ``alpha - psi``
        (the controller's ``StepResult.heading_offset``: Eq. 9's offset with steer
        compensation, 0 without); the pursuit arc is tangent to ``yaw + heading_offset``
        (module docstring). A non-finite offset stops the rover with an error. ``elapsed``:
        s since the previous step (``None``: not known), for the pose jump test.
        """
        c = self._config
        if self._error is not None:
            return stopped('error', f'path refused: {self._error}')
        if self._path is None:
            return stopped('idle', 'no path: waiting for a plan')
        if odom_age is None:
            return stopped('error', 'no odometry received yet: stopped')
        if not (math.isfinite(odom_age) and odom_age <= c.odom_timeout):
            return stopped('error', f'odometry is stale: {odom_age:.2f} s old (odom_timeout '
                           f'{c.odom_timeout:g} s): stopped')
        x, y, yaw = (float(v) for v in pose)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(yaw)):
            return stopped('error', f'odometry pose is not finite: ({x}, {y}, {yaw}): stopped')
        heading_offset = float(heading_offset)
        if not math.isfinite(heading_offset):
            return stopped('error', f'heading offset is not finite: {heading_offset}: stopped')

        if self._finished in ('jumped', 'off_path'):
            return self._latched
        path = self._path
        goal = path[-1]
        to_goal = math.hypot(goal[0] - x, goal[1] - y)
        total = self._starts[-1]
        previous = self._previous
        reach = math.inf
        if previous is not None and self._finished is None:
            moved = math.hypot(x - previous[0], y - previous[1])
            known = elapsed is not None and math.isfinite(elapsed)
            travel = c.cruise_speed * max(0.0, elapsed) if known else 0.0
            allowed = c.max_pose_jump + travel
            if moved > allowed:
                self._finished = 'jumped'
                self._latched = stopped(
                    'jumped', f'odometry jumped {moved:.2f} m between two steps (more than '
                    f'{allowed:.2f} m): stopped, send a new plan', previous[2] / total
                    if total else 0.0, distance_to_goal=to_goal)
                return self._latched
            # No farther along than the rover can have rolled (at twice the cruise speed,
            # if the time is known), plus the lookahead (a corner cut moves the projection
            # ahead of the rover).
            rolled = min(moved, 2.0 * travel) if known else moved
            reach = previous[2] + rolled + c.lookahead_distance(c.cruise_speed)
        if len(path) == 1:
            projection = _Projection(0, 1.0, 0.0, 0.0)
        else:
            projection = self._project(x, y, reach)
        self._previous = (x, y, projection.along)
        progress = 1.0 if total == 0.0 else min(1.0, projection.along / total)
        if abs(projection.cross) > c.max_cross_track and self._finished is None:
            self._finished = 'off_path'
            self._latched = stopped(
                'off_path', f'{abs(projection.cross):.2f} m off the path (max_cross_track '
                f'{c.max_cross_track:g} m): stopped, send a new plan', progress,
                projection.cross, to_goal)
            return self._latched
        at_end = len(path) == 1 or projection.along >= total
        if (to_goal <= c.goal_tolerance and at_end) or self._finished == 'goal_reached':
            self._finished = 'goal_reached'
            return stopped('goal_reached', f'goal reached: {to_goal:.3f} m from the last '
                           f'waypoint (goal_tolerance {c.goal_tolerance:g} m)', 1.0,
                           projection.cross, to_goal, goal)
        if len(path) > 1 and projection.along > total:
            # Past the end without reaching it (e.g. beside the goal): stop and say where.
            self._finished = 'ended'
        if self._finished == 'ended':
            return stopped('ended', f'passed the end of the path {to_goal:.3f} m from the last '
                           f'waypoint (goal_tolerance {c.goal_tolerance:g} m): stopped', 1.0,
                           projection.cross, to_goal, goal)

        remaining = max(0.0, total - projection.along) if len(path) > 1 else to_goal
        lookahead = c.lookahead_distance(c.cruise_speed)
        target = self._point_at(projection.along + lookahead) if len(path) > 1 else goal
        dx, dy = target[0] - x, target[1] - y
        # The goal point in the frame of the heading the controller steers (module docstring).
        heading = yaw + heading_offset
        cos_yaw, sin_yaw = math.cos(heading), math.sin(heading)
        gx, gy = cos_yaw * dx + sin_yaw * dy, -sin_yaw * dx + cos_yaw * dy
        distance2 = gx * gx + gy * gy
        if previous is None and gx <= 0.0 and distance2 > c.goal_tolerance ** 2:
            bearing = math.degrees(math.atan2(gy, gx))
            self._error = (f'the path starts behind the rover (its first goal point is '
                           f'{math.sqrt(distance2):.2f} m away at {bearing:+.0f} deg from the '
                           'heading): the follower drives forwards only; plan from the '
                           "rover's pose and heading")
            return stopped('error', f'path refused: {self._error}')
        limit = 1 / c.min_turn_radius
        if gx > 0.0:
            curvature = 2 * gy / distance2
        else:       # the goal point is behind: turn towards it as tightly as the Axels can
            curvature = math.copysign(limit, gy) if distance2 > 1e-12 else 0.0
        curvature = max(-limit, min(limit, curvature))
        speed = c.cruise_speed
        if curvature:
            speed = min(speed, math.sqrt(c.max_lateral_acceleration / abs(curvature)))
        # Braking to stop at the goal: along the path, the distance left to its end.
        speed = min(speed, math.sqrt(2 * c.approach_deceleration * remaining))
        speed = max(c.min_speed, speed)
        return FollowerCommand(speed, speed * curvature, 'following',
                               f'following: {remaining:.2f} m to go, cross-track '
                               f'{projection.cross:+.3f} m', progress, projection.cross, to_goal,
                               curvature, target)
