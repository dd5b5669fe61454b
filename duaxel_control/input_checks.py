"""Checks the supervisor runs on its inputs over time, each a small state machine, no ROS.

:class:`TrackingMonitor` (the wheels against their commands), :class:`JointRateCheck` (no
joint moves faster than it can between two readings) and :class:`ClockWatch` (a node clock
that stands still while the wall clock runs). Times are integer nanoseconds on the node clock,
wall times seconds.
"""

from duaxel_control.interface import NS_PER_S, WHEELS
from duaxel_control.status import ERROR, WARN


class TrackingMonitor:
    """Measured wheel speeds against the commands the wheels were given.

    :meth:`update` takes the command in force over the last period and the wheel speeds
    measured at its end (rad/s, command order); a wheel more than ``wheel_tracking_tolerance``
    away for ``wheel_tracking_warn_time`` is a WARN, for ``wheel_tracking_error_time`` an
    ERROR (a stalled, spinning or disconnected drive), each naming the wheel.

    >>> from types import SimpleNamespace
    >>> config = SimpleNamespace(wheel_tracking_tolerance=1.0, wheel_tracking_warn_time=0.2,
    ...                          wheel_tracking_error_time=0.5)    # a SupervisorConfig's fields
    >>> monitor = TrackingMonitor(config)
    >>> [monitor.update(k * 10**8, (2.0, 2.0, 2.0, 2.0), (2.0, 0.0, 2.0, 2.0)) for k in (0, 3)]
    [[], [(1, 'wheel rear_right not following: 0 rad/s measured, 2 rad/s commanded, for 0.3 s \
(wheel_tracking_tolerance 1 rad/s): stalled, spinning or disconnected drive?')]]
    """

    def __init__(self, config):
        self.configure(config)
        self.reset()

    def configure(self, config):
        """Take the tolerance and the times of a ``SupervisorConfig``."""
        self.tolerance = config.wheel_tracking_tolerance
        self.warn_ns = round(config.wheel_tracking_warn_time * NS_PER_S)
        self.error_ns = round(config.wheel_tracking_error_time * NS_PER_S)

    def reset(self):
        """Forget when each wheel started to deviate."""
        self._since = [None] * len(WHEELS)

    def update(self, now_ns, commanded, measured):
        """``[(level, reason), ...]`` for the wheels that do not follow (empty: all do)."""
        if commanded is None or measured is None:
            self.reset()
            return []
        verdicts = []
        for k, (wheel, want, got) in enumerate(zip(WHEELS, commanded, measured)):
            if not abs(got - want) > self.tolerance:
                self._since[k] = None
                continue
            if self._since[k] is None or self._since[k] > now_ns:
                self._since[k] = now_ns
            lasted = now_ns - self._since[k]
            if lasted < self.warn_ns:
                continue
            level = ERROR if lasted >= self.error_ns else WARN
            verdicts.append((level, f'wheel {wheel} not following: {got:.3g} rad/s measured, '
                             f'{want:.3g} rad/s commanded, for {lasted / NS_PER_S:.1f} s '
                             f'(wheel_tracking_tolerance {self.tolerance:g} rad/s): stalled, '
                             'spinning or disconnected drive?'))
        return verdicts


#: Change of a joint angle (rad) allowed on top of its rate limit between two readings: the
#: encoders' resolution, their noise and the stamps' jitter.
JOINT_RATE_MARGIN = 0.02


class JointRateCheck:
    """Steer and roll readings against the last accepted one: no joint moves faster than it can.

    ``limits`` is ``[(index in the selection, name, (rate limit rad/s, parameter)), ...]``.
    :meth:`check` takes a reading's stamp (ns) and its selected positions; a joint whose angle
    changed by more than ``limit * dt + JOINT_RATE_MARGIN`` since the last accepted reading
    (``dt`` between their stamps, 0 for a stamp not after it) refuses the reading, with the
    reason; an accepted reading becomes the reference. A refused one does not, so a second,
    hung driver interleaving a frozen angle with fresh stamps is refused each time, and the
    real readings are judged against each other.

    >>> check = JointRateCheck([(0, 'rear_steer_joint', (10.0, 'steer_rate_limit'))])
    >>> check.check(0, (0.0,)), check.check(20_000_000, (0.05,))
    (None, None)
    >>> check.check(40_000_000, (0.9,))
    "joint 'rear_steer_joint' moved 0.85 rad in 0.020 s (42.5 rad/s) beyond steer_rate_limit \
10 rad/s: a second driver or a bad encoder?"
    """

    def __init__(self, limits):
        self.limits = list(limits)
        self.reset()

    def reset(self):
        """Forget the reference reading (the next one is accepted as it is)."""
        self._stamp_ns = None
        self._positions = None

    def check(self, stamp_ns, positions):
        """The reason to refuse the reading, or None (it becomes the reference)."""
        if self._positions is not None:
            dt = max(0.0, (stamp_ns - self._stamp_ns) / NS_PER_S)
            for k, name, (limit, parameter) in self.limits:
                moved = abs(positions[k] - self._positions[k])
                if moved > limit * dt + JOINT_RATE_MARGIN:
                    rate = f' ({moved / dt:.3g} rad/s)' if dt > 0.0 else ''
                    return (f'joint {name!r} moved {moved:.2f} rad in {dt:.3f} s{rate} beyond '
                            f'{parameter} {limit:g} rad/s: a second driver or a bad encoder?')
        self._stamp_ns, self._positions = stamp_ns, tuple(positions)
        return None


class ClockWatch:
    """Notices a node clock that does not move while the wall clock does (no ``/clock``).

    Call :meth:`check` with the node time (ns) and a wall time (s) now and then; it returns
    the wall seconds the node clock has stood still once that reaches ``after``, else None.

    >>> watch = ClockWatch(after=3.0)
    >>> watch.check(0, 0.0), watch.check(0, 2.0), watch.check(0, 3.5), watch.check(5, 4.0)
    (None, None, 3.5, None)
    """

    def __init__(self, after=3.0):
        self.after = after
        self._node_ns = None
        self._since = None

    def check(self, node_ns, wall_s):
        """Seconds the node clock stood still, once at least ``after``; else None."""
        if self._node_ns is None or node_ns != self._node_ns:
            self._node_ns, self._since = node_ns, wall_s
            return None
        still = wall_s - self._since
        return still if still >= self.after else None
