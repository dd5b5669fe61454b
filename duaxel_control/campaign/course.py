"""The nominal course of a run: its path as a polyline, poses along it, where terrain may go.

A campaign places terrain *along the path* of a scenario, so one family spec fits a straight
line, an arc of either direction and a waypoint course alike. :func:`nominal_course` samples
the path the rover is asked to drive (the scenario's ``path`` from its ``start``, over the
distance it drives) every :data:`STEP` m; :meth:`Course.pose` gives the position and tangent
at a distance ``s`` along it, :meth:`Course.offset` a point ``lateral`` m to its left (+) or
right (-). :meth:`Course.wheel_points` approximates where the four wheels touch the ground
with the body at ``s`` (each Axel on the course ``L/2`` ahead of or behind the body, its wheels
``d/2`` to either side), which is what a terrain must stay clear of at the start and the end
of a run: the final figures are taken with every wheel back on flat ground.

Frames and units: world frame (x forward, y left), metres, radians.
"""

from dataclasses import dataclass
import math

import numpy as np

#: Spacing (m) of the course's polyline.
STEP = 0.05


@dataclass(frozen=True)
class Course:
    """A polyline ``points`` ``(N, 2)`` (m) with cumulative distances ``s`` ``(N,)`` (m)."""

    points: np.ndarray
    s: np.ndarray

    @property
    def length(self):
        """Length of the course (m)."""
        return float(self.s[-1])

    def pose(self, s):
        """``(x, y, tangent yaw)`` at distance ``s`` (clamped to the course).

        >>> course = nominal_course({'type': 'straight', 'heading': 0.0}, {}, 10.0)
        >>> [round(v, 9) for v in course.pose(2.5)]
        [2.5, 0.0, 0.0]
        """
        s = min(max(float(s), 0.0), self.length)
        i = int(np.clip(np.searchsorted(self.s, s, side='right') - 1, 0, len(self.s) - 2))
        a, b = self.points[i], self.points[i + 1]
        t = (s - self.s[i]) / (self.s[i + 1] - self.s[i])
        x, y = a + t * (b - a)
        return float(x), float(y), math.atan2(b[1] - a[1], b[0] - a[0])

    def offset(self, s, lateral):
        """The point ``lateral`` m left (+) of the course at ``s``, and the tangent yaw there."""
        x, y, yaw = self.pose(s)
        return x - lateral * math.sin(yaw), y + lateral * math.cos(yaw), yaw

    def wheel_points(self, s, wheelbase, wheel_separation):
        """Approximate ``(4, 2)`` ground contacts with the body at ``s``: rear then front, L, R.

        Past either end of the course the Axel is extended along the end tangent.
        """
        points = []
        for along in (-wheelbase / 2, wheelbase / 2):
            x, y, yaw = self._extended_pose(s + along)
            for side in (1.0, -1.0):
                lateral = side * wheel_separation / 2
                points.append((x - lateral * math.sin(yaw), y + lateral * math.cos(yaw)))
        return np.array(points)

    def _extended_pose(self, s):
        end = 0.0 if s < 0 else self.length if s > self.length else None
        x, y, yaw = self.pose(s)
        if end is None:
            return x, y, yaw
        extra = s - end
        return x + extra * math.cos(yaw), y + extra * math.sin(yaw), yaw

    def box(self, s_from, s_to, half_width):
        """The axis-aligned box ``(x_min, x_max, y_min, y_max)`` around a band of the course.

        The band lies ``half_width`` m either side of the course between ``s_from`` and ``s_to``.

        >>> course = nominal_course({'type': 'straight'}, {}, 10.0)
        >>> [round(v, 9) for v in course.box(1.0, 8.0, 2.0)]
        [1.0, 8.0, -2.0, 2.0]
        """
        ss = np.concatenate([[s_from], self.s[(self.s > s_from) & (self.s < s_to)], [s_to]])
        corners = [self.offset(s, side * half_width)[:2] for s in ss for side in (1.0, -1.0)]
        corners = np.array(corners)
        return (float(corners[:, 0].min()), float(corners[:, 0].max()),
                float(corners[:, 1].min()), float(corners[:, 1].max()))


def nominal_course(path, start, distance):
    """The course of ``path`` (a scenario's ``path:`` mapping) from ``start`` over ``distance``.

    Straight: along ``heading`` from the start position; arc: the circle of signed ``radius``
    (+ = CCW) tangent to the start yaw; waypoints: the polyline itself (``distance`` is ignored:
    the course ends at the last point).

    >>> arc = nominal_course({'type': 'arc', 'radius': 2.0}, {}, math.pi)   # a quarter circle
    >>> [round(v, 2) for v in arc.pose(math.pi)]      # the tangent: of the last 5 cm chord
    [2.0, 2.0, 1.56]
    """
    kind = path.get('type', 'straight')
    x0, y0 = float(start.get('x', 0.0)), float(start.get('y', 0.0))
    yaw0 = float(start.get('yaw', 0.0))
    if kind == 'waypoints':
        points = np.asarray(path['points'], dtype=float)
        dense = [points[0]]
        for a, b in zip(points[:-1], points[1:]):
            n = max(1, int(math.ceil(np.hypot(*(b - a)) / STEP)))
            dense += [a + (b - a) * k / n for k in range(1, n + 1)]
        points = np.array(dense)
    else:
        n = max(2, int(math.ceil(distance / STEP)) + 1)
        s = np.linspace(0.0, distance, n)
        if kind == 'arc':
            radius = float(path['radius'])
            angle = s / radius
            points = np.column_stack([
                x0 + radius * (np.sin(yaw0 + angle) - math.sin(yaw0)),
                y0 - radius * (np.cos(yaw0 + angle) - math.cos(yaw0))])
        else:
            heading = float(path.get('heading', 0.0))
            points = np.column_stack([x0 + s * math.cos(heading), y0 + s * math.sin(heading)])
    steps = np.hypot(*np.diff(points, axis=0).T)
    return Course(points, np.concatenate([[0.0], np.cumsum(steps)]))


def outside(points, box, margin):
    """True when every point ``(N, 2)`` lies at least ``margin`` m outside ``box``.

    >>> outside(np.array([[0.0, 0.0]]), (1.0, 2.0, -1.0, 1.0), 0.5)
    True
    """
    x_min, x_max, y_min, y_max = box
    inside = ((points[:, 0] > x_min - margin) & (points[:, 0] < x_max + margin)
              & (points[:, 1] > y_min - margin) & (points[:, 1] < y_max + margin))
    return not bool(inside.any())
