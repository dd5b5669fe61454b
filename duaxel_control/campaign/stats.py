"""Statistics of a campaign's runs: paired comparisons with bootstrap intervals (numpy only).

Pairing: two modes are compared on the same terrain (same sampled scenario and grid
combination) and the same plant seed, so the terrain's own difficulty cancels. Every metric is
an error (smaller is better): mode A *wins* a pair when its value is smaller (a tie counts half).

Intervals are percentile bootstraps over *terrains*, not pairs: the pairs of one terrain (its
seeds) are resampled together, since they share the ground and, with compensation OFF, even
the figures (OFF reads no IMU, so its runs are the same on every seed). The resampling
generator is seeded, so a report is reproducible.
"""

from dataclasses import dataclass
import math

import numpy as np

#: Bootstrap resamples.
RESAMPLES = 2000
#: Confidence level of the intervals.
LEVEL = 0.95


@dataclass(frozen=True)
class Paired:
    """``a`` vs ``b`` on one metric over ``pairs`` pairs from ``terrains`` terrains.

    ``win_rate``: share of pairs ``a`` wins (ties half), with its interval ``win_ci``;
    ``median_a``, ``median_b``, ``p95_a``, ``p95_b``: of each side; ``median_gain``: the median
    of ``b - a`` (> 0: ``a`` is better), with ``gain_ci``.
    """

    a: str
    b: str
    metric: str
    pairs: int
    terrains: int
    win_rate: float
    win_ci: tuple
    median_a: float
    median_b: float
    p95_a: float
    p95_b: float
    median_gain: float
    gain_ci: tuple


def percentile(values, q):
    """The ``q``-th percentile (0-100) of the finite values (NaN if none).

    >>> percentile([1.0, 2.0, 3.0, float('nan')], 50)
    2.0
    """
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.percentile(values, q)) if values.size else math.nan


def wins(a, b):
    """Per pair: 1 if ``a < b``, 0.5 on a tie, 0 else.

    >>> wins(np.array([1.0, 2.0, 3.0]), np.array([2.0, 2.0, 1.0])).tolist()
    [1.0, 0.5, 0.0]
    """
    return np.where(a < b, 1.0, np.where(a == b, 0.5, 0.0))


def pair_values(rows, metric, a, b):
    """``(a values, b values, terrain index per pair)`` of the ok runs paired by terrain, seed.

    Pairs where either value is missing or not finite are left out.
    """
    sides = {a: {}, b: {}}
    for row in rows:
        value = row.get(metric)
        if row.get('status') != 'ok' or row.get('mode') not in sides or value is None:
            continue
        if isinstance(value, bool) or not math.isfinite(float(value)):
            continue
        sides[row['mode']][(row.get('split'), row['terrain'], row['seed'])] = float(value)
    keys = sorted(set(sides[a]) & set(sides[b]), key=str)
    terrains = {}
    index = [terrains.setdefault(key[:2], len(terrains)) for key in keys]
    return (np.array([sides[a][k] for k in keys]), np.array([sides[b][k] for k in keys]),
            np.array(index, dtype=int))


def bootstrap(statistic, groups, count, *, seed=0, resamples=RESAMPLES, level=LEVEL):
    """Percentile interval of ``statistic(indices)`` resampling whole groups.

    ``groups`` ``(N,)`` gives each item's group (0..count-1); a resample draws ``count`` groups
    with replacement and takes all of their items. Returns ``(low, high)``.
    """
    rng = np.random.default_rng(seed)
    members = [np.flatnonzero(groups == g) for g in range(count)]
    values = []
    for _ in range(resamples):
        chosen = rng.integers(count, size=count)
        values.append(statistic(np.concatenate([members[g] for g in chosen])))
    tail = 100 * (1 - level) / 2
    return float(np.percentile(values, tail)), float(np.percentile(values, 100 - tail))


def paired(rows, metric, a='on', b='off', *, seed=0):
    """:class:`Paired` of modes ``a`` vs ``b`` on ``metric``, or None without any pair."""
    va, vb, groups = pair_values(rows, metric, a, b)
    if not va.size:
        return None
    count = int(groups.max()) + 1
    won = wins(va, vb)
    gain = vb - va
    return Paired(
        a=a, b=b, metric=metric, pairs=int(va.size), terrains=count,
        win_rate=float(won.mean()),
        win_ci=bootstrap(lambda i: won[i].mean(), groups, count, seed=seed),
        median_a=percentile(va, 50), median_b=percentile(vb, 50),
        p95_a=percentile(va, 95), p95_b=percentile(vb, 95),
        median_gain=float(np.median(gain)),
        gain_ci=bootstrap(lambda i: np.median(gain[i]), groups, count, seed=seed + 1))


def statistic(values, name):
    """``mean``, ``median``, ``p90``, ``p95`` or ``max`` of the finite values (NaN if none).

    >>> statistic([1.0, 2.0, 3.0, 4.0], 'p95') > 3.8
    True
    """
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if not values.size:
        return math.nan
    if name == 'mean':
        return float(values.mean())
    if name == 'max':
        return float(values.max())
    q = {'median': 50, 'p90': 90, 'p95': 95}[name]
    return float(np.percentile(values, q))
