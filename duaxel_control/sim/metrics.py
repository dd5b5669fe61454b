"""Trajectory-following errors of a recorded run, against the scenario's desired path.

Pure functions on numpy arrays (no ROS, no pybullet). A run is judged at its end, once all four
wheels are back on flat ground: while an Axel is tilted, body yaw and the body origin's lateral
position swing by geometry alone (the steering joints shift sideways over the tilted axle), so a
mid-obstacle value says little about where the rover is going.

Definitions (angles in degrees, distances in centimetres in :func:`summarise`):
- heading error: body yaw minus the desired heading (the path tangent at the closest point);
- lateral offset: signed distance of the body origin from the desired path (+ = left of it);
- steer misalignment: the larger, over the two Axels, of |ground-projected Axel heading minus
  the path's tangent at that Axel|; an Axel's ground heading is the direction normal to its
  wheel axis, Eq. 10 (``steer_compensation.axel_headings``) on the true wheel centres (on a
  straight path the tangent is the desired heading everywhere);
- cross-track error (path following): signed distance of the body origin from a waypoint
  polyline (+ = left of it), :func:`polyline_cross_track`;
- odometry drift: final position error of an estimated track over the distance travelled
  (ground truth), :func:`odom_drift_pct`; yaw error :func:`odom_yaw_error_deg`.

Over several seeds, :func:`aggregate` gives the mean of each figure, its worst seed
(``<metric>_worst``) and the per-seed dicts (``per_seed``).
"""

import math

import numpy as np

from duaxel_control.geometry import wrap_angle


def path_errors(path, start, x, y):
    """Desired heading and lateral offset along a path, for positions ``x, y`` (arrays, m).

    Args:
        path: an object with ``type`` (``'straight'``, ``'arc'`` or ``'waypoints'``),
            ``heading`` (rad, straight paths), ``radius`` (m, signed, + = CCW, arcs tangent to
            the start heading) or ``points`` (the polyline's vertices in the world frame,
            waypoint paths: the heading of the closest segment, the offset of
            :func:`polyline_cross_track`).
        start: an object with ``x``, ``y``, ``yaw`` (the scenario's start pose).

    Returns:
        ``(desired_heading, lateral_offset)`` arrays (rad, m).

    >>> from types import SimpleNamespace as S
    >>> heading, offset = path_errors(S(type='straight', heading=0.0, radius=None),
    ...                               S(x=0.0, y=0.0, yaw=0.0), np.array([1.0]), np.array([0.2]))
    >>> float(heading[0]), float(offset[0])
    (0.0, 0.2)
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if path.type == 'straight':
        heading = path.heading
        offset = -(x - start.x) * math.sin(heading) + (y - start.y) * math.cos(heading)
        return np.full_like(x, heading), offset
    if path.type == 'arc':
        radius = path.radius
        # Centre on the left of the start pose for a CCW (positive) radius.
        cx = start.x - radius * math.sin(start.yaw)
        cy = start.y + radius * math.cos(start.yaw)
        bearing = np.arctan2(y - cy, x - cx)
        distance = np.hypot(x - cx, y - cy)
        heading = wrap_angle(bearing + math.copysign(math.pi / 2, radius))
        # Inside a CCW circle is its left side.
        offset = math.copysign(1.0, radius) * (abs(radius) - distance)
        return heading, offset
    if path.type == 'waypoints':
        closest, offset = _polyline_closest(path.points, x, y)
        vertices = np.asarray(path.points, dtype=float)
        segment = vertices[1:] - vertices[:-1]
        heading = np.arctan2(segment[closest, 1], segment[closest, 0])
        return heading, offset
    raise ValueError(f'unknown path type {path.type!r}: expected straight, arc or waypoints')


def polyline_cross_track(points, x, y):
    """Signed distance (m) of each position ``(x, y)`` from a polyline; + = left of it.

    Args:
        points: the polyline's vertices ``(M, 2)``, M >= 2, in driving order (m, world frame).
        x, y: positions, arrays of shape ``(N,)`` (m).

    Returns:
        ``(N,)`` distances to the closest point of the polyline; the sign is that of the 2D
        cross product ``(b - a) x (p - a)`` of the closest segment ``a -> b``.

    >>> float(polyline_cross_track([[0, 0], [10, 0]], [5.0], [-0.2])[0])
    -0.2
    """
    return _polyline_closest(points, x, y)[1]


def _polyline_closest(points, x, y):
    """``(closest segment index, signed distance)`` arrays of :func:`polyline_cross_track`."""
    vertices = np.asarray(points, dtype=float)
    if vertices.ndim != 2 or vertices.shape[1] != 2 or len(vertices) < 2:
        raise ValueError(f'polyline: expected (M >= 2, 2) points, got shape {vertices.shape}')
    a, b = vertices[:-1], vertices[1:]
    segment = b - a
    length2 = np.einsum('ij,ij->i', segment, segment)
    if np.any(length2 == 0.0):
        raise ValueError('polyline: repeated consecutive points')
    p = np.stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)], axis=-1)
    rel = p[:, None, :] - a[None, :, :]                                   # (N, M-1, 2)
    t = np.clip(np.einsum('nmj,mj->nm', rel, segment) / length2, 0.0, 1.0)
    gap = rel - t[..., None] * segment[None]
    distance = np.hypot(gap[..., 0], gap[..., 1])
    closest = np.argmin(distance, axis=1)
    rows = np.arange(len(p))
    cross = (segment[closest, 0] * rel[rows, closest, 1]
             - segment[closest, 1] * rel[rows, closest, 0])
    # On a vertex shared by two segments the cross product of either can be 0: keep the sign
    # of the (signed) distance nonetheless, with 0 for points on the line.
    return closest, np.where(cross < 0.0, -1.0, 1.0) * distance[rows, closest]


def path_following_metrics(points, x, y):
    """Cross-track RMS and max and the final position error against a waypoint path (cm).

    ``points`` the planned path's vertices ``(M, 2)`` (m); ``x, y`` the ground-truth body
    origin over the run. The final position error is the distance from the last position to the
    last waypoint (the goal).

    >>> m = path_following_metrics([[0, 0], [4, 0]], [0.0, 2.0, 4.0], [0.0, 0.03, 0.04])
    >>> {k: round(v, 6) for k, v in m.items()}
    {'cross_track_rms_cm': 2.886751, 'cross_track_max_cm': 4.0, 'final_position_error_cm': 4.0}
    """
    cross = polyline_cross_track(points, x, y)
    goal = np.asarray(points, dtype=float)[-1]
    final = math.hypot(float(np.asarray(x)[-1]) - goal[0], float(np.asarray(y)[-1]) - goal[1])
    return {
        'cross_track_rms_cm': 100 * float(np.sqrt(np.mean(cross ** 2))),
        'cross_track_max_cm': 100 * float(np.max(np.abs(cross))),
        'final_position_error_cm': 100 * final,
    }


def path_length(track):
    """Length (m) of a track ``(N, D)`` of positions, the sum of its steps."""
    track = np.asarray(track, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(track, axis=0), axis=1)))


def odom_drift_pct(estimated, truth):
    """Final position error of an odometry track, in % of the distance travelled.

    Args:
        estimated: the odometry's positions ``(N, D)`` (m), D = 3 for a 3D odometry, D = 2 for
            a planar one (which knows no height: its error is then the horizontal one).
        truth: ground-truth positions ``(N, 3)`` or ``(N, 2)`` at the same instants; the
            distance travelled is its path length in all of its dimensions (what the wheels
            rolled over), so a planar odometry that counts slope distance as horizontal shows
            its ``1 - cos(slope)`` error here.

    >>> truth = np.array([[0.0, 0, 0], [3.0, 0, 4.0]])           # 5 m up a 53 deg slope
    >>> round(odom_drift_pct(np.array([[0.0, 0, 0], [3.0, 0, 3.9]]), truth), 6)
    2.0
    >>> round(odom_drift_pct(np.array([[0.0, 0], [5.0, 0]]), truth), 6)   # planar: 5 m flat
    40.0
    """
    estimated, truth = np.asarray(estimated, dtype=float), np.asarray(truth, dtype=float)
    if estimated.ndim != 2 or truth.ndim != 2 or len(estimated) != len(truth):
        raise ValueError(f'odom_drift_pct: expected (N, D) tracks of equal length, got '
                         f'{estimated.shape} and {truth.shape}')
    travelled = path_length(truth)
    if travelled <= 0.0:
        return math.nan
    dims = min(estimated.shape[1], truth.shape[1])
    error = np.linalg.norm(estimated[-1, :dims] - truth[-1, :dims])
    return 100 * float(error) / travelled


def odom_yaw_error_deg(estimated_yaw, true_yaw):
    """|final estimated yaw - final true yaw| (deg), wrapped to at most 180.

    >>> round(odom_yaw_error_deg([0.0, 3.1], [0.0, -3.1]), 4)
    4.7662
    """
    error = wrap_angle(float(np.asarray(estimated_yaw)[-1]) - float(np.asarray(true_yaw)[-1]))
    return abs(math.degrees(float(error)))


#: Record columns of the two odometries (positions m, yaw rad), same samples as the truth.
ODOMETRY_COLUMNS = ('odom_x', 'odom_y', 'odom_z', 'odom_yaw', 'planar_odom_x', 'planar_odom_y',
                    'planar_odom_yaw')


def odometry_metrics(record):
    """``odom_drift_pct``, ``planar_odom_drift_pct``, ``odom_yaw_error_deg`` of a record.

    Also ``odom_horizontal_drift_pct``: the 3D odometry's final error in ``x, y`` only, the
    planar baseline's terms (its height error comes from the IMU's roll/pitch bias, which no
    wheel or gyro reading observes: 0.5 deg of pitch bias is 0.9 % of the distance in height).

    Uses the ground truth ``x, y, z, yaw`` and, where present, the 3D odometry's columns
    ``odom_x, odom_y, odom_z, odom_yaw`` and the planar baseline's ``planar_odom_x,
    planar_odom_y`` (same samples). Figures whose columns are missing are left out.
    """
    truth = np.column_stack([record[k] for k in ('x', 'y', 'z')]) if 'z' in record else \
        np.column_stack([record['x'], record['y']])
    metrics = {}
    if all(f'odom_{k}' in record for k in ('x', 'y', 'z')):
        odom = np.column_stack([record[f'odom_{k}'] for k in ('x', 'y', 'z')])
        metrics['odom_drift_pct'] = odom_drift_pct(odom, truth)
        # On the planar baseline's terms (x, y only): the height error is the IMU's pitch bias.
        metrics['odom_horizontal_drift_pct'] = odom_drift_pct(odom[:, :2], truth)
    if 'odom_yaw' in record:
        metrics['odom_yaw_error_deg'] = odom_yaw_error_deg(record['odom_yaw'], record['yaw'])
    if all(f'planar_odom_{k}' in record for k in ('x', 'y')):
        planar = np.column_stack([record['planar_odom_x'], record['planar_odom_y']])
        metrics['planar_odom_drift_pct'] = odom_drift_pct(planar, truth)
    return metrics


def summarise(record, waypoints=None):
    """The experiment's figures of one run from its time series (a mapping of arrays).

    Needs ``heading_error``, ``lateral_offset``, ``rear_axel_heading_error``,
    ``front_axel_heading_error`` (rad, m) and ``all_on_ground`` (bool). Final values are taken
    at the last sample, which must have all four wheels on flat ground (else they are NaN).
    With ``waypoints`` (the planned path's ``(M, 2)`` vertices) the path-following figures of
    :func:`path_following_metrics` are added, over the samples from ``record['follow_start']``
    on (the first sample the follower drove; default 0): the standstill before it, however
    long, says nothing about the following. Odometry figures (:func:`odometry_metrics`) are
    added when the record has the odometry's columns.
    """
    settled = bool(record['all_on_ground'][-1])
    final = (lambda key: float(record[key][-1])) if settled else (lambda key: math.nan)
    misalignment = max(abs(final('rear_axel_heading_error')),
                       abs(final('front_axel_heading_error')))
    summary = {
        'final_heading_error_deg': math.degrees(abs(final('heading_error'))),
        'max_lateral_offset_cm': 100 * float(np.max(np.abs(record['lateral_offset']))),
        'final_lateral_offset_cm': 100 * abs(final('lateral_offset')),
        'final_steer_misalignment_deg': math.degrees(misalignment),
        'settled_on_flat_ground': settled,
    }
    if waypoints is not None:
        start = int(record.get('follow_start', 0))
        summary.update(path_following_metrics(waypoints, record['x'][start:],
                                              record['y'][start:]))
    summary.update(odometry_metrics(record))
    return summary


def aggregate(per_seed):
    """Figures over several seeds: the mean of each, ``<metric>_worst`` and ``per_seed``.

    ``per_seed`` is a list of :func:`summarise` dicts (same keys). Every numeric figure is an
    error, so its worst seed is the largest value (NaN if any seed is NaN); booleans such as
    ``settled_on_flat_ground`` are true only if true for every seed.

    >>> out = aggregate([{'e_cm': 1.0, 'ok': True}, {'e_cm': 3.0, 'ok': False}])
    >>> out['e_cm'], out['e_cm_worst'], out['ok'], len(out['per_seed'])
    (2.0, 3.0, False, 2)
    """
    if not per_seed:
        raise ValueError('aggregate: no runs')
    out = {}
    for key in per_seed[0]:
        values = [run[key] for run in per_seed]
        if all(isinstance(v, bool) for v in values):
            out[key] = all(values)
            continue
        array = np.asarray(values, dtype=float)
        out[key] = float(np.mean(array))
        out[f'{key}_worst'] = math.nan if np.isnan(array).any() else float(np.max(array))
    out['per_seed'] = list(per_seed)
    return out
