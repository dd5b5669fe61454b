"""The performance goals a benchmark judges its figures by, and how it prints the verdict.

A goal is a bound on one figure of the run, most of them ratios against a baseline measured in
the same run (a loaded or slower machine scales both sides alike; docs/performance.md):

    GOALS = [Goal('step_speedup_median', '>=', 300, 'step vs the 4x4-DH baseline', 'x')]
    verdicts, met = judge(figures, GOALS)
"""

from dataclasses import dataclass
import math


@dataclass(frozen=True)
class Goal:
    """``figure op bound``: ``op`` is ``'>='`` or ``'<='``; ``unit`` is printed after values."""

    figure: str
    op: str
    bound: float
    what: str
    unit: str = ''

    def met(self, value):
        """Whether ``value`` meets the bound (a missing or NaN figure never does)."""
        if value is None or not math.isfinite(value):
            return False
        return value >= self.bound if self.op == '>=' else value <= self.bound


def judge(figures, goals):
    """``({figure: {'goal', 'value', 'met'}}, all met)`` for ``goals`` on ``figures``."""
    verdicts = {}
    for goal in goals:
        value = figures.get(goal.figure)
        verdicts[goal.figure] = {'goal': f'{goal.op} {goal.bound:g}{goal.unit}',
                                 'value': value, 'met': goal.met(value)}
    return verdicts, all(v['met'] for v in verdicts.values())


def print_verdicts(verdicts, goals):
    """One line per goal: what, bound, measured, met or NOT met."""
    for goal in goals:
        verdict = verdicts[goal.figure]
        value = verdict['value']
        shown = 'missing' if value is None else f'{value:.3g}{goal.unit}'
        print(f"goal  {goal.what:<56} {verdict['goal']:>10}  measured {shown:>10}  "
              f"{'met' if verdict['met'] else 'NOT met'}")
