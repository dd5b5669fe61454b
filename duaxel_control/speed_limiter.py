"""Velocity, acceleration and jerk limits of one command axis (like ros2_controllers' limiter).

The same unit as diff_drive_controller's ``speed_limiter.hpp``, for one axis (``linear.x`` in
m/s or ``angular.z`` in rad/s), with two differences a rover engineer asks for:

- limits are magnitudes, symmetric for forward and reverse (a limit <= 0 is refused, a jerk
  limit of ``0`` means "no jerk limit");
- speeding up (``|v|`` growing) and slowing down (``|v|`` shrinking, towards zero) have their own
  rates, ``max_acceleration`` and ``max_deceleration``, so braking on a timeout can be harder than
  starting. A step that crosses zero brakes to zero at ``max_deceleration`` and spends the rest of
  ``dt`` speeding up the other way at ``max_acceleration``.

Order within one step, as in ``speed_limiter.hpp``: jerk, then acceleration, then velocity.
:class:`SpeedLimiter` keeps the two previous outputs it needs (``v0`` the last, ``v1`` the one
before); :meth:`SpeedLimiter.reset` sets them (to zero by default), e.g. after a sensor fault, so
that the next commands ramp up again from standstill.

>>> limiter = SpeedLimiter(max_velocity=1.0, max_acceleration=0.5, max_deceleration=1.0)
>>> [limiter.limit(2.0, 0.5) for _ in range(3)]      # 0.5 m/s^2 for 0.5 s steps, then capped
[0.25, 0.5, 0.75]
>>> limiter.limit(0.0, 0.5)                           # brake at 1 m/s^2
0.25
"""

import math


def clamp(value, low, high):
    """``value`` limited to ``[low, high]``.

    >>> clamp(3.0, -1.0, 1.0), clamp(-3.0, -1.0, 1.0), clamp(0.5, -1.0, 1.0)
    (1.0, -1.0, 0.5)
    """
    return min(high, max(low, value))


def limit_velocity(v, max_velocity):
    """``v`` clamped to ``[-max_velocity, +max_velocity]``.

    Args:
        v: desired velocity, axis unit (m/s or rad/s), signed.
        max_velocity: largest magnitude, same unit, > 0.

    >>> limit_velocity(-3.0, 1.0)
    -1.0
    """
    return clamp(v, -max_velocity, max_velocity)


def limit_acceleration(v, v0, dt, max_acceleration, max_deceleration):
    """Velocity reachable from ``v0`` towards ``v`` within ``dt``.

    Args:
        v: desired velocity (unit/s, signed). v0: the previous output (unit/s, signed).
        dt: time since the previous output, s (>= 0; 0 keeps ``v0``).
        max_acceleration: rate at which ``|v|`` may grow, unit/s^2, > 0.
        max_deceleration: rate at which ``|v|`` may shrink, unit/s^2, > 0.

    >>> limit_acceleration(1.0, 0.0, 0.1, 2.0, 4.0)     # speeding up: 2 * 0.1
    0.2
    >>> limit_acceleration(0.0, 1.0, 0.1, 2.0, 4.0)     # braking: 1 - 4 * 0.1
    0.6
    >>> round(limit_acceleration(-1.0, 0.2, 0.1, 2.0, 4.0), 12)  # brake 0.05 s, reverse 0.05 s
    -0.1
    """
    if dt <= 0.0:
        return v0
    if v0 == 0.0 or (v * v0 > 0.0 and abs(v) >= abs(v0)):       # speeding up (or from rest)
        return v0 + clamp(v - v0, -max_acceleration * dt, max_acceleration * dt)
    if v * v0 >= 0.0:                                              # slowing, same direction
        return v0 + clamp(v - v0, -max_deceleration * dt, max_deceleration * dt)
    # Crossing zero: brake to rest first, then speed up the other way with the time left.
    stop_time = abs(v0) / max_deceleration
    if stop_time >= dt:
        return v0 - math.copysign(max_deceleration * dt, v0)
    return math.copysign(min(abs(v), max_acceleration * (dt - stop_time)), v)


def limit_jerk(v, v0, v1, dt, max_jerk):
    """``v`` with the change of acceleration limited (``speed_limiter.hpp``'s formula).

    Args:
        v: desired velocity (unit/s). v0, v1: the last and the one-before outputs (unit/s).
        dt: step, s (> 0 to have an effect). max_jerk: unit/s^3, > 0.

    >>> limit_jerk(1.0, 0.0, 0.0, 0.1, 10.0)   # from rest: dv limited to jerk * 2 dt^2
    0.2
    """
    if dt <= 0.0:
        return v0
    dv, dv0 = v - v0, v0 - v1
    bound = max_jerk * 2.0 * dt * dt
    return v0 + dv0 + clamp(dv - dv0, -bound, bound)


class SpeedLimiter:
    """Limits of one axis and the history they need.

    Args (all magnitudes, > 0):
        max_velocity: unit/s (m/s for ``linear.x``, rad/s for ``angular.z``).
        max_acceleration: unit/s^2 while ``|v|`` grows.
        max_deceleration: unit/s^2 while ``|v|`` shrinks; defaults to ``max_acceleration``.
        max_jerk: unit/s^3; ``0`` (default) = no jerk limit.
    """

    def __init__(self, max_velocity, max_acceleration, max_deceleration=None, max_jerk=0.0):
        max_deceleration = max_acceleration if max_deceleration is None else max_deceleration
        for name, value in (('max_velocity', max_velocity),
                            ('max_acceleration', max_acceleration),
                            ('max_deceleration', max_deceleration)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a finite limit > 0, got {value!r}')
        if not (math.isfinite(max_jerk) and max_jerk >= 0.0):
            raise ValueError(f'max_jerk must be >= 0 (0 = no jerk limit), got {max_jerk!r}')
        self.max_velocity = float(max_velocity)
        self.max_acceleration = float(max_acceleration)
        self.max_deceleration = float(max_deceleration)
        self.max_jerk = float(max_jerk)
        self.reset()

    def reset(self, value=0.0):
        """Take ``value`` (unit/s) as the last two outputs: the next output ramps from it."""
        self.v0 = self.v1 = float(value)

    def limit(self, v, dt):
        """Limited velocity for the desired ``v`` (unit/s, signed) after ``dt`` seconds.

        Non-finite ``v`` raises ``ValueError`` and leaves the history untouched.

        >>> SpeedLimiter(1.0, 10.0).limit(float('nan'), 0.1)
        Traceback (most recent call last):
        ...
        ValueError: desired velocity must be finite, got nan
        """
        v, dt = float(v), float(dt)
        if not math.isfinite(v):
            raise ValueError(f'desired velocity must be finite, got {v}')
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f'dt must be finite and >= 0 s, got {dt}')
        if self.max_jerk > 0.0:
            v = limit_jerk(v, self.v0, self.v1, dt, self.max_jerk)
        v = limit_acceleration(v, self.v0, dt, self.max_acceleration, self.max_deceleration)
        v = limit_velocity(v, self.max_velocity)
        self.v1, self.v0 = self.v0, v
        return v
