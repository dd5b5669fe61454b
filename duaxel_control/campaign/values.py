"""The value grammar of a campaign spec: fixed values, ranges and choices, and their sampling.

A sampled field of a spec is written as one of::

    0.03                      fixed
    [0.01, 0.05]              uniform on [lo, hi] (integers: every integer lo..hi, inclusive)
    {uniform: [0.01, 0.05]}   the same, spelled out (controller/follower ranges need it, since
                              there a plain list is a grid)
    {log: [1.0e-5, 1.0e-3]}   log-uniform on [lo, hi], lo > 0
    {choice: [right, left]}   one of the listed values, equally likely

:func:`parse_value` turns such a field into a :class:`Fixed`, :class:`Uniform`,
:class:`LogUniform`, :class:`IntRange` or :class:`Choice`, refusing an empty or reversed range
with an error that names the field. Each has ``sample(rng)`` (a ``numpy.random.Generator``) and
``extremes()`` (the values a check must accept: both ends of a range, every choice), so a range
is validated once, before anything is sampled.
"""

from dataclasses import dataclass
import math

from duaxel_control.sim.scenario_fields import shown


class SpecError(ValueError):
    """A campaign spec is malformed; the message names the field (``cases[1].rms_height``)."""


#: A value as an error message quotes it (the scenario files' wording).
show = shown


@dataclass(frozen=True)
class Fixed:
    """A value that is not sampled."""

    value: object

    def sample(self, rng):
        """The value itself (``rng`` is not drawn from)."""
        return self.value

    def extremes(self):
        """``(value,)``."""
        return (self.value,)


@dataclass(frozen=True)
class _Range:
    """A range ``[low, high]``: its extremes are its ends."""

    low: float
    high: float

    def extremes(self):
        """``(low, high)``."""
        return (self.low, self.high)


@dataclass(frozen=True)
class Uniform(_Range):
    """Uniform on ``[low, high]`` (floats)."""

    def sample(self, rng):
        """One draw, a float in ``[low, high]``.

        >>> import numpy as np
        >>> 0.1 <= Uniform(0.1, 0.2).sample(np.random.default_rng(0)) <= 0.2
        True
        """
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class LogUniform(_Range):
    """Log-uniform on ``[low, high]``, ``0 < low <= high``: every decade equally likely."""

    def sample(self, rng):
        """One draw, ``exp(U(ln low, ln high))``."""
        return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))


@dataclass(frozen=True)
class IntRange(_Range):
    """Every integer of ``low..high`` (inclusive), equally likely."""

    def sample(self, rng):
        """One draw, an int in ``[low, high]``."""
        return int(rng.integers(self.low, self.high + 1))


@dataclass(frozen=True)
class Choice:
    """One of ``options``, equally likely."""

    options: tuple

    def sample(self, rng):
        """One draw."""
        return self.options[int(rng.integers(len(self.options)))]

    def extremes(self):
        """Every option."""
        return tuple(self.options)


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _bounds(pair, where, integer):
    if not (isinstance(pair, (list, tuple)) and len(pair) == 2
            and all(_is_number(v) and math.isfinite(v) for v in pair)):
        raise SpecError(f'{where}: a range must be [low, high] (two finite numbers), '
                        f'got {show(pair)}')
    low, high = pair
    if integer and not all(isinstance(v, int) for v in pair):
        raise SpecError(f'{where}: must be a range of integers [low, high], got {show(pair)}')
    if low > high:
        raise SpecError(f'{where}: empty range [{low}, {high}] (low > high)')
    return low, high


def parse_value(data, where, *, kind='number', check=None, plain_list='range'):
    """The sampler of one spec field (see the module docstring); raises :class:`SpecError`.

    Args:
        data: the field as read from YAML.
        where: the field's name in messages (``cases[1].rms_height``).
        kind: ``'number'`` (floats), ``'integer'`` or ``'any'`` (strings, bools: fixed values
            and choices only).
        check: optional ``check(value) -> reason or None``, run on every extreme.
        plain_list: ``'range'`` (``[lo, hi]`` is a range) or ``'grid'`` (a plain list is not a
            sampled value here; the caller treats it as a grid and it is refused).

    >>> parse_value([0.01, 0.05], 'rms_height')
    Uniform(low=0.01, high=0.05)
    >>> parse_value({'choice': ['right', 'left']}, 'side', kind='any')
    Choice(options=('right', 'left'))
    >>> parse_value([0.05, 0.01], 'cases[0].rms_height')
    Traceback (most recent call last):
    ...
    duaxel_control.campaign.values.SpecError: cases[0].rms_height: empty range [0.05, 0.01] \
(low > high)
    """
    integer = kind == 'integer'
    if isinstance(data, dict):
        if len(data) != 1 or next(iter(data)) not in ('uniform', 'log', 'choice'):
            raise SpecError(f'{where}: a sampled value is one of {{uniform: [lo, hi]}}, '
                            f'{{log: [lo, hi]}} or {{choice: [...]}}, got {show(data)}')
        (form, body), = data.items()
        if form == 'choice':
            if not isinstance(body, (list, tuple)) or not body:
                raise SpecError(f'{where}.choice: must be a non-empty list, got {show(body)}')
            sampler = Choice(tuple(_scalar(v, f'{where}.choice[{i}]', kind)
                                   for i, v in enumerate(body)))
        elif kind == 'any':
            raise SpecError(f'{where}: takes a value or {{choice: [...]}}, not a {form} range')
        else:
            low, high = _bounds(body, f'{where}.{form}', integer)
            if form == 'log':
                if low <= 0:
                    raise SpecError(f'{where}.log: needs low > 0, got {show(body)}')
                sampler = LogUniform(float(low), float(high))
            else:
                sampler = IntRange(low, high) if integer else Uniform(float(low), float(high))
    elif isinstance(data, (list, tuple)):
        if plain_list != 'range' or kind == 'any':
            raise SpecError(f'{where}: a list here must be written {{choice: [...]}} (or '
                            f'{{uniform: [lo, hi]}} for a range), got {show(data)}')
        low, high = _bounds(data, where, integer)
        sampler = IntRange(low, high) if integer else Uniform(float(low), float(high))
    else:
        sampler = Fixed(_scalar(data, where, kind))
    if check is not None:
        for value in sampler.extremes():
            reason = check(value)
            if reason:
                raise SpecError(f'{where}: {reason}')
    return sampler


def _scalar(value, where, kind):
    if kind == 'any':
        if not isinstance(value, (str, bool, int, float)):
            raise SpecError(f'{where}: must be a string, bool or number, got {show(value)}')
        return value
    if not (_is_number(value) and math.isfinite(value)):
        raise SpecError(f'{where}: must be a finite number or a range [low, high], '
                        f'got {show(value)}')
    if kind == 'integer':
        if not isinstance(value, int):
            raise SpecError(f'{where}: must be an integer, got {show(value)}')
        return value
    return float(value)


def positive(value):
    """Check: > 0."""
    return None if value > 0 else f'must be > 0, got {show(value)}'


def non_negative(value):
    """Check: >= 0."""
    return None if value >= 0 else f'must be >= 0, got {show(value)}'


def one_of(*options):
    """Check factory: the value is one of ``options``."""
    def check(value):
        if value not in options:
            return f"must be one of {', '.join(map(str, options))}, got {show(value)}"
        return None
    return check
