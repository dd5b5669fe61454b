"""DuAxel geometry (paper Table 1) and the input checks every core function shares."""

from dataclasses import dataclass
import math

import numpy as np

from duaxel_control.settings import check_fields, setting


def require_finite(name, value):
    """Return ``value`` as a float array, or raise ``ValueError`` naming ``name`` if any is NaN/inf.

    >>> require_finite('front_roll', 0.1)
    array(0.1)
    >>> require_finite('front_roll', float('nan'))
    Traceback (most recent call last):
    ...
    ValueError: front_roll must be finite, got nan
    """
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        shown = array if array.size <= 8 else f'array of shape {array.shape} with NaN/inf'
        raise ValueError(f'{name} must be finite, got {shown}')
    return array


def finite_float(name, value):
    """``float(value)``, or ``ValueError`` naming ``name`` if it is NaN/inf (scalar fast path).

    >>> finite_float('kp', 0.5)
    0.5
    >>> finite_float('kp', float('inf'))
    Traceback (most recent call last):
    ...
    ValueError: kp must be finite, got inf
    """
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value}')
    return value


def finite_floats(name, values):
    """``values`` as a tuple of floats, or ``ValueError`` naming the first NaN/inf element.

    >>> finite_floats('wheel_speeds', [1, 2.5])
    (1.0, 2.5)
    >>> finite_floats('wheel_speeds', [1.0, float('nan')])
    Traceback (most recent call last):
    ...
    ValueError: wheel_speeds[1] must be finite, got nan
    """
    values = tuple(map(float, values))
    if not math.isfinite(sum(values)):  # NaN and inf propagate through the sum; check which
        for i, value in enumerate(values):
            if not math.isfinite(value):
                raise ValueError(f'{name}[{i}] must be finite, got {value}')
    return values


_MUST_MATCH = ('m. Must match the rover (urdf/duaxel.urdf): a wrong value biases the steer '
               'feedforward (1/cos term, turn speeds) and the roll compensation geometry.')
#: The plausible range of every dimension, for a rover of DuAxel's class (a small lab Axel,
#: DuAxel L = 1.2, d = 1.0, r = 0.25; Zoe L = 1.91, d = 1.64, r = 0.325, up to a large field
#: rover): outside it a value is a unit mistake (mm for m) or a typo, and the law's divisions
#: by d and r would amplify it (r = 0.02 m drives every wheel to its cap).
_CLASS = (" Bounds: a rover of DuAxel's class; outside them the value is a unit mistake or a "
          'typo.')


def _length(default, what, low, high):
    return setting(default, what + _MUST_MATCH + _CLASS, unit='m', low=low, high=high,
                   bound=' m for a rover of this class')


@dataclass(frozen=True)
class Geometry:
    """Rigid dimensions of DuAxel, metres (paper Table 1); the defaults are DuAxel's.

    Each dimension's plausible range is its :func:`~duaxel_control.settings.setting` (for a
    rover of DuAxel's class); a value outside raises ``ValueError``.

    >>> Geometry(1.2, 1.0, 0.25, 0.15).contact_drop
    0.4
    >>> Geometry(1.2, -1.0, 0.25, 0.15)
    Traceback (most recent call last):
    ...
    ValueError: wheel_separation must be in [0.2, 5] m for a rover of this class, got -1.0
    """

    wheelbase: float = _length(1.2, 'L, distance between the rear and front steering joints, ',
                               0.2, 5.0)
    wheel_separation: float = _length(
        1.0, 'd, distance between the two wheel centres of one Axel, ', 0.2, 5.0)
    wheel_radius: float = _length(0.25, 'r, wheel radius (also scales every wheel speed: rad/s '
                                  '= m/s / r), ', 0.05, 1.0)
    axle_drop: float = _length(0.15, 'b, height of a steering joint above its wheel axis (0 '
                               'allowed), ', 0.0, 1.0)

    def __post_init__(self):
        check_fields(self)

    @property
    def contact_drop(self):
        """b + r: height of a steering joint above its wheels' ground contact points, m."""
        return self.axle_drop + self.wheel_radius


def wrap_angle(angle):
    """Wrap an angle (rad, scalar or array) to (-pi, pi], as ROS's ``angles::normalize_angle``.

    A plain float stays a float (and skips numpy: the odometry wraps one angle per step).

    >>> float(wrap_angle(3 * math.pi / 2)), wrap_angle(math.pi), wrap_angle(-math.pi)
    (-1.5707963267948966, 3.141592653589793, 3.141592653589793)
    """
    if isinstance(angle, float):
        angle = math.remainder(angle, 2 * math.pi)
        return math.pi if angle == -math.pi else angle
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2 * np.pi)
