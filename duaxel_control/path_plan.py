"""A path plan checked and prepared for a passively steered rover, no ROS.

The rover drives a planar path of waypoints (``odom`` frame, metres) forwards, within its turn
limit ``R_min = L / (2 tan(max_steer_angle))`` (docs/conventions.md: ``Psi_hat = atan(L / 2R)``).
When a plan arrives:

- **Checked** (:func:`check_path`). A path with a corner the rover cannot round is refused:
  at waypoint ``i`` turning by ``Delta_i``, an arc of radius ``R`` needs a tangent length
  ``R tan(|Delta_i| / 2)`` on both sides, and at most half of each adjacent segment is
  available, so ``R_i = min(s_(i-1), s_i) / (2 tan(|Delta_i| / 2))`` must be ``>= R_min``. On
  a densely sampled curve this is ``R_i = s / Delta_i``, the local radius.
- **Corners rounded** (:func:`round_corners`). No rover with a turn limit drives a polyline's
  corner: pursued as a corner, it is cut by about the lookahead times the sine of half the
  turn, and a short leg after it is not joined before the path ends. Each corner turning more
  than :data:`CORNER_ANGLE` is replaced by the arc of radius ``min(corner_radius, R_i)``
  tangent to both legs, sampled every :data:`ARC_SPACING`; the rover then pursues a path it
  can drive. The radius of each rounded corner is stated
  (:attr:`~duaxel_control.path_follower.PathFollower.rounded_corners`); a corner whose arc
  would be tighter than ``R_min`` is refused. Gentler corners, a densely sampled curve's, are
  left to the lookahead.

Bad input is a value, not an exception: :func:`check_path` returns the reason.
"""

import math

#: Waypoints closer than this are the same point (a repeated waypoint), m.
REPEAT_TOLERANCE = 1e-3
#: Corners turning more than this are rounded with an arc when the plan arrives, rad (10 deg):
#: a polyline's corner, not a step of a densely sampled curve.
CORNER_ANGLE = math.radians(10.0)
#: Spacing of the waypoints of a rounding arc, m (and at most 5 deg of turn apart).
ARC_SPACING = 0.05


def check_path(points, frame_id='odom', *, min_turn_radius, expected_frame='odom'):
    """The path as a tuple of ``(x, y)`` floats, or ``None`` and why it cannot be followed.

    Refused: no waypoint, a frame other than ``expected_frame``, a NaN/inf coordinate, two
    consecutive waypoints closer than :data:`REPEAT_TOLERANCE` (a repeated point has no
    direction), and a corner tighter than ``min_turn_radius`` (module docstring; the reason
    names the waypoint). A single waypoint is a goal to drive to.

    >>> check_path([(0, 0), (2, 0), (2, 2)], min_turn_radius=0.6)[0]
    ((0.0, 0.0), (2.0, 0.0), (2.0, 2.0))
    >>> check_path([(0, 0), (1, 0), (1, 0.2)], min_turn_radius=0.6)[1]
    'corner at waypoint 1 turns 90 deg within 0.1 m: it needs a turn radius of 0.1 m, \
tighter than the passive steering limit R_min = 0.6 m (space the waypoints out or round \
the corner)'
    """
    if frame_id != expected_frame:
        return None, f"path is in frame '{frame_id}', expected '{expected_frame}'"
    path = []
    for i, point in enumerate(points):
        try:
            x, y = float(point[0]), float(point[1])
        except (TypeError, ValueError, IndexError):
            return None, f'path waypoint {i} is not an (x, y) point: {point!r}'
        if not (math.isfinite(x) and math.isfinite(y)):
            return None, f'path waypoint {i} is not finite: ({x}, {y})'
        path.append((x, y))
    if not path:
        return None, 'path is empty: nothing to follow'
    for i in range(1, len(path)):
        if math.dist(path[i - 1], path[i]) < REPEAT_TOLERANCE:
            return None, (f'path waypoints {i - 1} and {i} repeat the same point '
                          f'({path[i][0]:.3f}, {path[i][1]:.3f}): remove the duplicate')
    for i in range(1, len(path) - 1):
        turn = abs(_turn(path[i - 1], path[i], path[i + 1]))
        if turn < 1e-9:
            continue
        available = min(math.dist(path[i - 1], path[i]), math.dist(path[i], path[i + 1])) / 2
        radius = available / math.tan(turn / 2) if turn < math.pi - 1e-9 else 0.0
        if radius < min_turn_radius * (1 - 1e-9):
            return None, (f'corner at waypoint {i} turns {math.degrees(turn):.0f} deg within '
                          f'{available:.2g} m: it needs a turn radius of {radius:.2g} m, '
                          'tighter than the passive steering limit R_min = '
                          f'{min_turn_radius:.2g} m (space the waypoints out or round the '
                          'corner)')
    return tuple(path), None


def _turn(a, b, c):
    """Signed turn at ``b`` of the polyline ``a -> b -> c``, rad (CCW +)."""
    (ax, ay), (bx, by), (cx, cy) = a, b, c
    return math.atan2((bx - ax) * (cy - by) - (by - ay) * (cx - bx),
                      (bx - ax) * (cx - bx) + (by - ay) * (cy - by))


def round_corners(path, radius, min_turn_radius):
    """``path`` with each corner turning more than :data:`CORNER_ANGLE` replaced by an arc.

    At waypoint ``i`` turning by ``Delta_i`` the arc has the radius ``R = min(radius, R_i)``
    (``R_i`` the largest arc within half of each adjacent leg, :func:`check_path`), is tangent
    to both legs at ``R tan(|Delta_i| / 2)`` from the waypoint, and is sampled every
    :data:`ARC_SPACING` (at most 5 deg apart). The path must have passed :func:`check_path`
    (so ``R >= min_turn_radius``). Returns the new waypoints and ``((i, R), ...)``, the corners
    rounded with their radii.

    >>> points, rounded = round_corners([(0, 0), (2, 0), (2, 2)], 1.0, 0.6)
    >>> rounded, points[1], [round(v, 12) for v in points[-2]]
    (((1, 1.0),), (1.0, 0.0), [2.0, 1.0])
    """
    if len(path) < 3:
        return tuple(path), ()
    points = [path[0]]
    rounded = []
    for i in range(1, len(path) - 1):
        a, b, c = path[i - 1], path[i], path[i + 1]
        turn = _turn(a, b, c)
        if abs(turn) <= CORNER_ANGLE:
            points.append(b)
            continue
        half = abs(turn) / 2
        available = min(math.dist(a, b), math.dist(b, c)) / 2
        arc_radius = max(min_turn_radius, min(radius, available / math.tan(half)))
        tangent = arc_radius * math.tan(half)
        incoming = ((b[0] - a[0]) / math.dist(a, b), (b[1] - a[1]) / math.dist(a, b))
        start = (b[0] - tangent * incoming[0], b[1] - tangent * incoming[1])
        side = math.copysign(1.0, turn)          # the centre is left of the leg for a CCW turn
        centre = (start[0] - side * arc_radius * incoming[1],
                  start[1] + side * arc_radius * incoming[0])
        steps = max(1, math.ceil(max(abs(turn) / math.radians(5.0),
                                     arc_radius * abs(turn) / ARC_SPACING)))
        outgoing = ((c[0] - b[0]) / math.dist(b, c), (c[1] - b[1]) / math.dist(b, c))
        end = (b[0] + tangent * outgoing[0], b[1] + tangent * outgoing[1])
        heading = math.atan2(incoming[1], incoming[0])
        arc = [start] + [
            (centre[0] + side * arc_radius * math.sin(heading + turn * k / steps),
             centre[1] - side * arc_radius * math.cos(heading + turn * k / steps))
            for k in range(1, steps)] + [end]
        for point in arc:
            if math.dist(point, points[-1]) >= REPEAT_TOLERANCE:
                points.append(point)
        rounded.append((i, arc_radius))
    if math.dist(path[-1], points[-1]) >= REPEAT_TOLERANCE:
        points.append(path[-1])
    else:
        points[-1] = path[-1]
    return tuple(points), tuple(rounded)
