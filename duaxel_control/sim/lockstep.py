"""When things happen on a lockstep clock: the control periods and a node's rate timer.

The plant steps at ``physics_rate``, the controller at ``control_rate``; both loops advance
one control period at a time (:func:`period_steps`) and fire the path follower's rate timer
where rcl would (:class:`RateTimer`).
"""

import math

from duaxel_control.interface import NS_PER_S


def period_steps(k, physics_rate, control_rate):
    """Physics steps from control period ``k`` to ``k + 1``; period k is at ceil(k rate / f).

    >>> [period_steps(k, 240.0, 50.0) for k in range(5)]
    [5, 5, 5, 5, 4]
    """
    return (math.ceil((k + 1) * physics_rate / control_rate)
            - math.ceil(k * physics_rate / control_rate))


class RateTimer:
    """When a node's rate timer fires on a lockstep clock, as rcl fires it.

    The first time is one period after the clock's start (0), then every multiple of the
    period the clock reaches; periods the clock skipped over are missed, not made up.

    >>> timer = RateTimer(20.0)
    >>> [timer.due(t * 10**7) for t in (0, 4, 5, 6, 10, 25)]
    [False, False, True, False, True, True]
    """

    def __init__(self, rate_hz):
        self.period_ns = round(NS_PER_S / rate_hz)
        self._due_ns = self.period_ns

    def due(self, now_ns):
        """Whether the timer fires at ``now_ns`` (the node's clock); advances it if so."""
        if now_ns < self._due_ns:
            return False
        period = self.period_ns
        self._due_ns += ((now_ns - self._due_ns) // period + 1) * period
        return True
