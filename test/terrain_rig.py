"""A kinematic rover on a height function, for the terrain model's tests (no physics, no ROS).

:func:`drive` moves DuAxel straight along x at a constant speed over ``ground(x, y)`` (m) and
yields, each control period, the pose that puts all four contact points of the kinematic model
(:func:`duaxel_control.kinematics.contact_points`) on the ground: the body height, roll and
pitch and the front roll, found by Newton's method on the four contact heights. The wheel
speeds are each contact's true travel over the period, as a rolling wheel's encoder reads it.
"""

from typing import NamedTuple

import numpy as np

from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import contact_points

DUAXEL = Geometry(1.2, 1.0, 0.25, 0.15)
PERIOD = 0.02


class Sample(NamedTuple):
    """One control period of a drive (SI units; wheel order ``[RL, RR, FL, FR]``)."""

    x: float                #: body origin along the drive, m
    height: float           #: body origin height, m
    roll: float
    pitch: float
    front_roll: float
    contacts: np.ndarray    #: (4, 3) true contact points, world, m
    wheel_speeds: tuple     #: rad/s: each contact's travel over the period / (r PERIOD)
    travel: np.ndarray      #: (4,) each contact's travel over the period, m


def ramp_profile(start, up, top, down, height):
    """``z(x)`` of a trapezoidal ramp starting at ``start`` (m)."""
    def z(x):
        u = x - start
        if u <= 0.0 or u >= up + top + down:
            return 0.0
        if u < up:
            return height * u / up
        if u < up + top:
            return height
        return height * (up + top + down - u) / down
    return z


def pose_on(ground, x, guess, geometry=DUAXEL):
    """``(height, roll, pitch, front_roll)`` with all four contacts on ``ground`` at body ``x``."""
    unknowns = np.array(guess, dtype=float)

    def misfit(u):
        height, roll, pitch, front_roll = u
        points = contact_points(geometry, roll, pitch, 0.0, 0.0, 0.0, front_roll)
        return np.array([height + p[2] - ground(x + p[0], p[1]) for p in points])

    for _ in range(30):
        residual = misfit(unknowns)
        if np.max(np.abs(residual)) < 1e-12:
            break
        jacobian = np.empty((4, 4))
        for j in range(4):
            step = np.zeros(4)
            step[j] = 1e-7
            jacobian[:, j] = (misfit(unknowns + step) - residual) / 1e-7
        unknowns = unknowns - np.linalg.solve(jacobian, residual)
    return unknowns


def drive(ground, x_end, *, speed=0.1, x_start=0.0, geometry=DUAXEL):
    """Yield a :class:`Sample` every control period from ``x_start`` to ``x_end`` (m)."""
    unknowns = np.array([geometry.contact_drop, 0.0, 0.0, 0.0])
    previous = None
    x = x_start
    while x < x_end:
        unknowns = pose_on(ground, x, unknowns, geometry)
        height, roll, pitch, front_roll = unknowns
        points = contact_points(geometry, roll, pitch, 0.0, 0.0, 0.0, front_roll) + \
            [x, 0.0, height]
        travel = (np.zeros(4) if previous is None
                  else np.linalg.norm(points - previous, axis=1))
        previous = points
        rate = travel / (geometry.wheel_radius * PERIOD) if x > x_start else \
            np.full(4, speed / geometry.wheel_radius)
        yield Sample(x, height, roll, pitch, front_roll, points, tuple(rate), travel)
        x += speed * PERIOD
