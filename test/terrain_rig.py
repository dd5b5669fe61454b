"""A kinematic rover on a height function, for the terrain model's tests (no physics, no ROS).

:func:`drive` moves DuAxel straight along x at a constant speed over ``ground(x, y)`` (m; ``x``
an array) and yields, each control period, the pose that puts every wheel on the ground: the
body height, roll and pitch and the front roll for which each wheel centre (the kinematic
model's contact point raised by r along its Axel's z axis) lies on the curve a wheel of
radius r traces rolling along its track, ``max_u ground(u, y) + sqrt(r^2 - (x - u)^2)``
(the centre stays r from the ground along its normal, as the plant's sphere wheels do). A
wheel rolling without slip turns at its centre's speed over r: the wheel speeds are each
centre's travel over the period.
"""

from typing import NamedTuple

import numpy as np

from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import contact_points, rot_x, rotation_zyx

DUAXEL = Geometry(1.2, 1.0, 0.25, 0.15)
PERIOD = 0.02
#: Points over a wheel's diameter at which the rolling curve is sampled.
_SAMPLES = np.linspace(-1.0, 1.0, 201)


class Sample(NamedTuple):
    """One control period of a drive (SI units; wheel order ``[RL, RR, FL, FR]``)."""

    x: float                #: body origin along the drive, m
    height: float           #: body origin height, m
    roll: float
    pitch: float
    front_roll: float
    centres: np.ndarray     #: (4, 3) wheel centres, world, m
    wheel_speeds: tuple     #: rad/s: each centre's travel over the period / (r PERIOD)
    travel: np.ndarray      #: (4,) each wheel centre's travel over the period, m


def ramp_profile(start, up, top, down, height):
    """``z(x)`` (arrays) of a trapezoidal ramp starting at ``start`` (m)."""
    knots = [start, start + up, start + up + top, start + up + top + down]
    return lambda x: np.interp(x, knots, [0.0, height, height, 0.0])


def rolling_height(ground, x, y, radius):
    """Height of the centre of a wheel of ``radius`` at ``x`` rolling along ``ground(., y)``."""
    u = x + radius * _SAMPLES
    return float(np.max(ground(u, y) + radius * np.sqrt(np.maximum(0.0, 1.0 - _SAMPLES ** 2))))


def wheel_centres(geometry, height, roll, pitch, front_roll, x):
    """The four wheel centres (m) of the body pose: contacts raised r along each Axel's z."""
    points = contact_points(geometry, roll, pitch, 0.0, 0.0, 0.0, front_roll) + \
        [x, 0.0, height]
    tilt = rotation_zyx(roll, pitch, 0.0)
    up = [tilt @ [0.0, 0.0, 1.0]] * 2 + [tilt @ rot_x(front_roll) @ [0.0, 0.0, 1.0]] * 2
    return points + geometry.wheel_radius * np.array(up)


def _jacobian(misfit, unknowns, residual):
    """Forward-difference Jacobian (4 x 4) of ``misfit`` at ``unknowns``."""
    jacobian = np.empty((4, 4))
    for j in range(4):
        step = np.zeros(4)
        step[j] = 1e-7
        jacobian[:, j] = (misfit(unknowns + step) - residual) / 1e-7
    return jacobian


def pose_on(ground, x, guess, geometry=DUAXEL, jacobian=None):
    """``(height, roll, pitch, front_roll)`` with all four wheels on ``ground`` at body ``x``.

    Newton's method to 1e-11 m; ``jacobian`` (a list holding one 4 x 4 matrix, or empty) is
    reused from the previous period while it still contracts the misfit (the chord method:
    the pose changes little between periods), and refreshed where it does not.
    """
    unknowns = np.array(guess, dtype=float)
    r = geometry.wheel_radius
    jacobian = [] if jacobian is None else jacobian

    def misfit(u):
        centres = wheel_centres(geometry, *u, x)
        return np.array([c[2] - rolling_height(ground, c[0], c[1], r) for c in centres])

    residual = misfit(unknowns)
    for _ in range(30):
        size = np.max(np.abs(residual))
        if size < 1e-11:
            break
        fresh = not jacobian
        if fresh:
            jacobian.append(_jacobian(misfit, unknowns, residual))
        trial = unknowns - np.linalg.solve(jacobian[0], residual)
        trial_residual = misfit(trial)
        trial_size = np.max(np.abs(trial_residual))
        if trial_size > 0.5 * size:
            jacobian.clear()  # stale: a fresh one at the next iteration
            if trial_size >= size and not fresh:
                continue      # the stale step is not taken
        unknowns, residual = trial, trial_residual
    return unknowns


def drive(ground, x_end, *, speed=0.1, x_start=0.0, geometry=DUAXEL):
    """Yield a :class:`Sample` every control period from ``x_start`` to ``x_end`` (m)."""
    unknowns = np.array([geometry.contact_drop, 0.0, 0.0, 0.0])
    previous = None
    jacobian = []
    x = x_start
    while x < x_end:
        unknowns = pose_on(ground, x, unknowns, geometry, jacobian)
        height, roll, pitch, front_roll = unknowns
        centres = wheel_centres(geometry, height, roll, pitch, front_roll, x)
        travel = (np.zeros(4) if previous is None
                  else np.linalg.norm(centres - previous, axis=1))
        previous = centres
        rate = travel / (geometry.wheel_radius * PERIOD) if x > x_start else \
            np.full(4, speed / geometry.wheel_radius)
        yield Sample(x, height, roll, pitch, front_roll, centres, tuple(rate), travel)
        x += speed * PERIOD
