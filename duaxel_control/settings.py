"""Settings: configuration fields that describe themselves, once; every check derives from that.

A configuration is a frozen dataclass whose fields are declared with :func:`setting`: the
default, the unit, the range or choices and the text saying what the value is and what goes
wrong when it is wrong sit beside the field, in one place. From that declaration come

- the field's check (:func:`check_setting`), which the dataclass runs when it is built
  (:func:`check_fields` in its ``__post_init__``), so a library object cannot hold a value its
  parameter would refuse;
- the ROS parameter of the field (:func:`~duaxel_control.parameter_schema.parameter_specs`:
  name, type, default, range, unit, read-only), from which the nodes declare their parameters
  (:class:`~duaxel_control.parameter_schema.ParameterSchema`), build the descriptors that
  ``ros2 param describe`` shows, generate their ``--help`` and the docs tables
  (:mod:`duaxel_control.parameter_docs`);
- the campaign sweeps' validation of sampled values (the same checks).

Rules that span several fields (``kp`` below the stability bound of ``wheel_separation`` and
``control_rate``) stay in the configuration's own ``__post_init__``; rules that span several
configurations live where those are combined (:mod:`duaxel_control.parameters`).

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Pump:
...     rate: float = setting(1.0, 'Flow', unit='l/s', low=0.0, high=10.0, low_open=True)
...     def __post_init__(self):
...         check_fields(self)
>>> Pump(rate=0.0)
Traceback (most recent call last):
...
ValueError: rate must be in (0, 10] l/s, got 0.0
>>> Pump().rate
1.0
"""

from array import array
from dataclasses import dataclass, field, fields, MISSING
import math
import numbers

import numpy as np

#: The key of a field's :class:`Setting` in ``dataclasses.field(metadata=...)``.
METADATA_KEY = 'duaxel_setting'


@dataclass(frozen=True)
class Setting:
    """What a configuration field is, for people and for the checks.

    ``description`` says what the value is, its unit and what goes wrong when it is wrong.
    ``low``/``high`` bound a number (inclusive unless ``low_open``/``high_open``); ``choices``
    lists the values a string may take; ``check`` is an extra ``value -> reason or None``
    (joint names, frame ids). ``read_only``: fixed after a node starts. ``parameter``: the
    ROS parameter's name where it is not the field's (``linear.x.max_velocity``). ``bound``:
    the words after a range in a refusal (``' m for a rover of this class'``).
    """

    description: str
    unit: str = ''
    low: float = None
    high: float = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    check: object = None
    read_only: bool = False
    parameter: str = None
    bound: str = None

    @property
    def range(self):
        """``(low, high)`` for a parameter descriptor, or None when unbounded."""
        if self.low is None and self.high is None:
            return None
        return (-math.inf if self.low is None else self.low,
                math.inf if self.high is None else self.high)


def setting(default, description, **kwargs):
    """A dataclass field with its :class:`Setting` (keywords as :class:`Setting`'s fields).

    A list default is copied for each instance (``default_factory``).
    """
    metadata = {METADATA_KEY: Setting(description, **kwargs)}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=metadata)
    return field(default=default, metadata=metadata)


def shared_setting(config_class, name, default=None, **changes):
    """A field declared with the :class:`Setting` of ``config_class.name`` (``changes`` applied).

    For a parameter two configurations share (the follower's ``wheelbase`` is the geometry's):
    the range and meaning stay in one place. ``default``: the other field's, unless given.
    """
    from dataclasses import replace
    (original,) = [f for f in fields(config_class) if f.name == name]
    described = replace(original.metadata[METADATA_KEY], **changes)
    default = field_default(original) if default is None else default
    return field(default=default, metadata={METADATA_KEY: described})


def described_fields(config_class):
    """``[(field, Setting)]`` of the fields of ``config_class`` declared with :func:`setting`."""
    return [(f, f.metadata[METADATA_KEY]) for f in fields(config_class)
            if METADATA_KEY in f.metadata]


def field_default(f):
    """The default of a dataclass field (a fresh copy for a factory)."""
    return f.default_factory() if f.default is MISSING else f.default


def is_bool(value):
    """A bool (numpy's included)."""
    return isinstance(value, (bool, np.bool_))


def is_number(value):
    """A real number that is not a bool (numpy scalars included)."""
    return isinstance(value, numbers.Real) and not is_bool(value)


def is_integer(value):
    """An integer that is not a bool."""
    return isinstance(value, numbers.Integral) and not is_bool(value)


def shown(value):
    """A bound as a refusal writes it (a float to 4 significant digits)."""
    return f'{value:.4g}' if isinstance(value, float) else str(value)


def type_name(default):
    """ROS type of a parameter with this default: ``bool``, ``int``, ``double``, ``string``, ...

    >>> type_name(1.0), type_name(['a']), type_name([0.1])
    ('double', 'string[]', 'double[]')
    """
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'int'
    if isinstance(default, float):
        return 'double'
    if isinstance(default, str):
        return 'string'
    if default and all(isinstance(v, float) for v in default):
        return 'double[]'
    return 'string[]'


def check_setting(described, default, value):
    """The reason ``value`` is refused for a field (``described``, ``default``), or None.

    The reason completes the sentence "<name> ...". The type is the default's (an integer is
    a double's value too); a number must be finite and within the range.

    >>> check_setting(Setting('', unit='s', low=0.0, high=10.0, low_open=True), 1.0, 0.0)
    'must be in (0, 10] s, got 0.0'
    >>> check_setting(Setting('', choices=('a', 'b')), 'a', 'c')
    "must be one of 'a', 'b', got 'c'"
    >>> check_setting(Setting(''), 1.0, True)
    'must be a double (e.g. 1.0), got True'
    """
    kind = type_name(default)
    if kind == 'bool':
        ok = is_bool(value)
    elif kind == 'int':
        ok = is_integer(value)
    elif kind == 'double':
        ok = is_number(value)
    elif kind == 'string':
        ok = isinstance(value, str)
    else:
        item = float if kind == 'double[]' else str
        ok = isinstance(value, (list, tuple, array)) and all(
            isinstance(v, item) or (item is float and is_number(v)) for v in value)
    if not ok:
        article = 'an' if kind[0] in 'aeiou' else 'a'
        return f'must be {article} {kind} (e.g. {default!r}), got {value!r}'
    if is_number(value):
        reason = _range_reason(described, value)
        if reason:
            return reason
    if described.choices and value not in described.choices:
        return (f"must be one of {', '.join(repr(c) for c in described.choices)}, "
                f'got {value!r}')
    return described.check(value) if described.check is not None else None


def _range_reason(described, value):
    low, high = described.low, described.high
    inside = math.isfinite(value)
    if inside and low is not None:
        inside = value > low if described.low_open else value >= low
    if inside and high is not None:
        inside = value < high if described.high_open else value <= high
    if inside:
        return None
    unit = described.bound if described.bound is not None else (
        f' {described.unit}' if described.unit else '')
    if low is not None and high is not None:
        return (f"must be in {'(' if described.low_open else '['}{shown(low)}, "
                f"{shown(high)}{')' if described.high_open else ']'}{unit}, got {value!r}")
    if low is not None:
        return f"must be {'>' if described.low_open else '>='} {shown(low)}{unit}, got {value!r}"
    if high is not None:
        return f"must be {'<' if described.high_open else '<='} {shown(high)}{unit}, got {value!r}"
    return f'must be finite, got {value!r}'


def check_fields(config):
    """Raise ``ValueError`` naming the first described field of ``config`` whose value is refused.

    Nested configurations are checked when they are built, not again here.
    """
    for f, described in described_fields(type(config)):
        reason = check_setting(described, field_default(f), getattr(config, f.name))
        if reason:
            raise ValueError(f'{f.name} {reason}')
