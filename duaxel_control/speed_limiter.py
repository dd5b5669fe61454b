"""Velocity, acceleration and jerk limits of a commanded twist (after ros2_controllers' limiter).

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

**The twist is limited as one vector** (:func:`limit_twist`, :class:`TwistLimiter`): this is
where the package departs from diff_drive_controller, which limits ``linear.x`` and
``angular.z`` independently. For a skid-steer base that only distorts the path while a ramp
lasts; for passive steering it is worse: the Axels steer to the curvature ``omega / V``, so
while the two axes ramp at their own rates the curvature swings (starting an R = 4 m arc from
rest with 0.5 m/s^2 and 1 rad/s^2 asks for R = 0.5 m at first: the steer saturates and the
Axels swing towards their stops, then back). Here each axis' limits give the interval the
next output may lie in, and the output is the furthest point on the straight line from the
last output towards the desired twist that lies in every interval:
``out = prev + eta (desired - prev)`` with one ``eta`` in [0, 1] (the approach of nav2's
velocity smoother with ``scale_velocities``). From rest, and when braking to rest (also on a
``cmd_vel`` timeout), the curvature is exactly the commanded one throughout; between two
commands it moves smoothly from one to the other. The velocity limits scale the twist by one
factor too. If a jerk limit leaves no such point (it can forbid keeping the last output), the
jerk limit yields for that step and the acceleration limits alone apply.
"""

from dataclasses import dataclass
import math

from duaxel_control.settings import check_fields, setting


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

    def reachable(self, dt):
        """Interval ``(low, high)`` (unit/s) of outputs the limits allow after ``dt`` seconds.

        The acceleration/deceleration interval around the last output ``v0``, intersected with
        the jerk interval when a jerk limit is set and the two overlap (velocity not included:
        :func:`limit_twist` scales for it). ``limit_acceleration(v, v0, ...)`` is ``v`` clamped
        to the acceleration interval.

        >>> limiter = SpeedLimiter(1.0, 1.0, 4.0)
        >>> limiter.reset(0.1)
        >>> [round(x, 12) for x in limiter.reachable(0.1)]   # brake 0.025 s, reverse 0.075 s
        [-0.075, 0.2]
        """
        if dt <= 0.0:
            return self.v0, self.v0
        low, high = _acceleration_interval(self.v0, dt, self.max_acceleration,
                                           self.max_deceleration)
        if self.max_jerk > 0.0:
            centre = 2.0 * self.v0 - self.v1
            bound = self.max_jerk * 2.0 * dt * dt
            jerk_low, jerk_high = max(low, centre - bound), min(high, centre + bound)
            if jerk_low <= jerk_high:
                return jerk_low, jerk_high
        return low, high

    def reset(self, value=0.0):
        """Take ``value`` (unit/s) as the last two outputs: the next output ramps from it."""
        self.v0 = self.v1 = float(value)

    def keep_history(self, previous):
        """Take the last two outputs of ``previous`` (new limits, the same motion); ``self``.

        >>> old = SpeedLimiter(1.0, 0.5)
        >>> _ = old.limit(1.0, 1.0)
        >>> SpeedLimiter(2.0, 0.5).keep_history(old).v0
        0.5
        """
        self.v0, self.v1 = previous.v0, previous.v1
        return self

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


def _acceleration_interval(v0, dt, max_acceleration, max_deceleration):
    """Interval of outputs reachable from ``v0`` within ``dt`` (s).

    Speeding up at ``max_acceleration``; slowing down (and through zero) at
    ``max_deceleration``, then the other way at ``max_acceleration``.
    """
    if v0 == 0.0:
        return -max_acceleration * dt, max_acceleration * dt
    speed = abs(v0)
    faster = speed + max_acceleration * dt
    stop_time = speed / max_deceleration
    slower = (speed - max_deceleration * dt if stop_time >= dt
              else -max_acceleration * (dt - stop_time))
    return (slower, faster) if v0 > 0.0 else (-faster, -slower)


def _line_fraction(intervals, start, change):
    """Largest ``eta`` in [0, 1] with ``start + eta * change`` in every interval, or None."""
    low_eta, high_eta = 0.0, 1.0
    for (low, high), v0, dv in zip(intervals, start, change):
        if dv == 0.0:
            if not low <= v0 <= high:
                return None
            continue
        a, b = (low - v0) / dv, (high - v0) / dv
        if a > b:
            a, b = b, a
        low_eta, high_eta = max(low_eta, a), min(high_eta, b)
    return high_eta if low_eta <= high_eta else None


def limit_twist(linear_limiter, angular_limiter, linear, angular, dt):
    """The twist ``(linear m/s, angular rad/s)`` limited as one vector; updates both histories.

    Args:
        linear_limiter, angular_limiter: the :class:`SpeedLimiter` of ``linear.x`` and of
            ``angular.z`` (their limits, and their last outputs as the start of the ramp).
        linear, angular: desired V (m/s) and omega (rad/s), signed.
        dt: time since the previous output, s (>= 0; 0 keeps the last output).

    Returns:
        ``(linear, angular)``: on the line from the last output to the desired twist (the
        desired one scaled into the velocity limits), as far as every limit allows. From rest,
        or braking to rest, its curvature ``angular / linear`` is the commanded one.

    Non-finite input raises ``ValueError`` and leaves both histories untouched.

    >>> lin, ang = SpeedLimiter(1.0, 0.5), SpeedLimiter(1.0, 1.0)
    >>> limit_twist(lin, ang, 0.4, 0.1, 0.1)       # R = 4 m from rest: both ramp together
    (0.05, 0.0125)
    >>> limit_twist(lin, ang, 0.0, 0.0, 0.1)       # braking keeps R = 4 m too
    (0.0, 0.0)
    """
    linear, angular, dt = float(linear), float(angular), float(dt)
    if not (math.isfinite(linear) and math.isfinite(angular)):
        raise ValueError(f'desired twist must be finite, got ({linear}, {angular})')
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ValueError(f'dt must be finite and >= 0 s, got {dt}')
    limiters = (linear_limiter, angular_limiter)
    desired = _into_velocity_limits((linear, angular), limiters)
    start = (linear_limiter.v0, angular_limiter.v0)
    change = (desired[0] - start[0], desired[1] - start[1])
    eta = _line_fraction([limiter.reachable(dt) for limiter in limiters], start, change)
    if eta is None:          # the jerk limits forbid this line: acceleration limits only
        intervals = [_acceleration_interval(limiter.v0, dt, limiter.max_acceleration,
                                            limiter.max_deceleration) if dt > 0.0
                     else (limiter.v0, limiter.v0) for limiter in limiters]
        eta = _line_fraction(intervals, start, change)
    out = _into_velocity_limits((start[0] + eta * change[0], start[1] + eta * change[1]),
                                limiters)
    for limiter, value in zip(limiters, out):
        limiter.v1, limiter.v0 = limiter.v0, value
    return out


def _into_velocity_limits(twist, limiters):
    """``twist`` scaled by one factor so each axis is within its ``max_velocity``."""
    scale = 1.0
    for value, limiter in zip(twist, limiters):
        if abs(value) > limiter.max_velocity:
            scale = min(scale, limiter.max_velocity / abs(value))
    if scale == 1.0:
        return twist
    return (twist[0] * scale, twist[1] * scale)


class TwistLimiter:
    """:func:`limit_twist` with the two axis limiters it owns.

    >>> twist = TwistLimiter(SpeedLimiter(1.0, 0.5), SpeedLimiter(1.0, 1.0))
    >>> twist.limit(0.4, 0.1, 0.1)
    (0.05, 0.0125)
    """

    def __init__(self, linear, angular):
        self.linear, self.angular = linear, angular

    def limit(self, linear, angular, dt):
        """Limited ``(linear m/s, angular rad/s)`` for the desired twist after ``dt`` s."""
        return limit_twist(self.linear, self.angular, linear, angular, dt)

    def reset(self):
        """Both axes restart from rest."""
        self.linear.reset()
        self.angular.reset()


#: Longest braking from ``max_velocity`` to rest that the limits may ask for, s: a teleop lost
#: at full speed (``cmd_vel_timeout``) must bring the rover to rest this soon after.
MAX_STOP_TIME = 2.0


def stop_time(velocity, deceleration, jerk=0.0):
    """Seconds to brake from ``velocity`` to rest at ``deceleration`` (with ``jerk``: 0 = none).

    The jerk ramps the deceleration up from zero and back down: ``v / a + a / j``, an upper
    bound of the jerk-limited stop (which reaches ``a`` only when ``v >= a^2 / j``).

    >>> stop_time(1.0, 0.5), stop_time(1.0, 1.0, 4.0)
    (2.0, 1.25)
    """
    return velocity / deceleration + (deceleration / jerk if jerk > 0.0 else 0.0)


def _axis_settings(parameter, unit, what, velocity, acceleration, deceleration):
    """The four settings of one axis (``parameter``: ``linear.x`` or ``angular.z``)."""
    return dict(
        max_velocity=setting(
            velocity, f'Largest |{what}| sent to the law, {unit}. Higher commands are clamped; '
            'too high lets a bad cmd_vel drive the rover fast.', unit=unit, low=0.0, high=10.0,
            low_open=True, parameter=f'{parameter}.max_velocity'),
        max_acceleration=setting(
            acceleration, f'Rate at which |{what}| may grow, {unit}/s. Too high jerks the Axels '
            'and slips the wheels; too low makes the rover sluggish.', unit=f'{unit}/s',
            low=0.0, high=100.0, low_open=True, parameter=f'{parameter}.max_acceleration'),
        max_deceleration=setting(
            deceleration, f'Rate at which |{what}| may shrink (braking, also on a cmd_vel '
            f'timeout), {unit}/s, such that braking from max_velocity takes at most '
            f'{MAX_STOP_TIME:g} s (max_velocity / max_deceleration, + max_deceleration / '
            'max_jerk with a jerk limit). Too low lengthens the stopping distance.',
            unit=f'{unit}/s',
            low=0.0, high=100.0, low_open=True, parameter=f'{parameter}.max_deceleration'),
        max_jerk=setting(
            0.0, f'Limit of the change of acceleration, {unit}/s^2; 0 = no jerk limit. Too low '
            'makes braking overshoot the deceleration ramp and lengthens the stop (bounded '
            'with max_deceleration, above).', unit=f'{unit}/s^2', low=0.0,
            high=1000.0, parameter=f'{parameter}.max_jerk'),
    )


_LINEAR = _axis_settings('linear.x', 'm/s', 'V', 1.0, 0.5, 1.0)
_ANGULAR = _axis_settings('angular.z', 'rad/s', 'omega', 1.0, 1.0, 2.0)


@dataclass(frozen=True)
class TwistLimits:
    """The limits of both axes (diff_drive_controller's parameter names), magnitudes.

    >>> TwistLimits().limiter('linear.x').max_deceleration
    1.0
    """

    linear_max_velocity: float = _LINEAR['max_velocity']                 #: m/s
    linear_max_acceleration: float = _LINEAR['max_acceleration']         #: m/s^2
    linear_max_deceleration: float = _LINEAR['max_deceleration']         #: m/s^2
    linear_max_jerk: float = _LINEAR['max_jerk']                         #: m/s^3
    angular_max_velocity: float = _ANGULAR['max_velocity']               #: rad/s
    angular_max_acceleration: float = _ANGULAR['max_acceleration']       #: rad/s^2
    angular_max_deceleration: float = _ANGULAR['max_deceleration']       #: rad/s^2
    angular_max_jerk: float = _ANGULAR['max_jerk']                       #: rad/s^3

    def __post_init__(self):
        check_fields(self)
        problems = []
        for side, axis in (('linear', 'linear.x'), ('angular', 'angular.z')):
            velocity, deceleration, jerk = (getattr(self, f'{side}_max_{kind}') for kind in (
                'velocity', 'deceleration', 'jerk'))
            seconds = stop_time(velocity, deceleration, jerk)
            if seconds > MAX_STOP_TIME:
                jerk_part = f' + {axis}.max_deceleration / max_jerk' if jerk > 0.0 else ''
                problems.append(
                    f'{axis}: braking from max_velocity takes {seconds:.3g} s ({axis}.max_velocity'
                    f' / max_deceleration{jerk_part}), more than {MAX_STOP_TIME:g} s: a lost '
                    f'teleop would drive on; raise {axis}.max_deceleration'
                    + (' or max_jerk' if jerk > 0.0 else ''))
        if problems:
            raise ValueError('; '.join(problems))

    def limiter(self, axis):
        """A fresh :class:`SpeedLimiter` of ``axis`` (``'linear.x'`` or ``'angular.z'``)."""
        side = {'linear.x': 'linear', 'angular.z': 'angular'}[axis]
        return SpeedLimiter(*(getattr(self, f'{side}_max_{kind}') for kind in (
            'velocity', 'acceleration', 'deceleration', 'jerk')))
