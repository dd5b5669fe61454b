"""Settings: configuration fields that describe themselves, once; every check derives from that.

A configuration is a frozen dataclass whose fields are declared with :func:`setting`: the
default, the unit, the range or choices and the text saying what the value is and what goes
wrong when it is wrong sit beside the field, in one place. From that declaration come

- the field's check (:func:`check_setting`), which the dataclass runs when it is built
  (:func:`check_fields` in its ``__post_init__``), so a library object cannot hold a value its
  parameter would refuse;
- the ROS parameter of the field (:func:`parameter_specs`: name, type, default, range, unit,
  read-only), from which the nodes declare their parameters, build the descriptors that
  ``ros2 param describe`` shows, generate their ``--help`` and the docs tables;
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
>>> [spec.name for spec in parameter_specs(Pump)]
['rate']
"""

from array import array
from dataclasses import dataclass, field, fields, is_dataclass, MISSING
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


def _is_bool(value):
    return isinstance(value, (bool, np.bool_))


def _is_number(value):
    """A real number that is not a bool (numpy scalars included)."""
    return isinstance(value, numbers.Real) and not _is_bool(value)


def _is_integer(value):
    return isinstance(value, numbers.Integral) and not _is_bool(value)


def _shown(value):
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
        ok = _is_bool(value)
    elif kind == 'int':
        ok = _is_integer(value)
    elif kind == 'double':
        ok = _is_number(value)
    elif kind == 'string':
        ok = isinstance(value, str)
    else:
        item = float if kind == 'double[]' else str
        ok = isinstance(value, (list, tuple, array)) and all(
            isinstance(v, item) or (item is float and _is_number(v)) for v in value)
    if not ok:
        article = 'an' if kind[0] in 'aeiou' else 'a'
        return f'must be {article} {kind} (e.g. {default!r}), got {value!r}'
    if _is_number(value):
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
        return (f"must be in {'(' if described.low_open else '['}{_shown(low)}, "
                f"{_shown(high)}{')' if described.high_open else ']'}{unit}, got {value!r}")
    if low is not None:
        return f"must be {'>' if described.low_open else '>='} {_shown(low)}{unit}, got {value!r}"
    if high is not None:
        return f"must be {'<' if described.high_open else '<='} {_shown(high)}{unit}, got {value!r}"
    return f'must be finite, got {value!r}'


def check_fields(config):
    """Raise ``ValueError`` naming the first described field of ``config`` whose value is refused.

    Nested configurations are checked when they are built, not again here.
    """
    for f, described in described_fields(type(config)):
        reason = check_setting(described, field_default(f), getattr(config, f.name))
        if reason:
            raise ValueError(f'{f.name} {reason}')


@dataclass(frozen=True)
class ParameterSpec:
    """One ROS parameter: name, default (its Python type is the ROS type), description, check.

    ``field`` is the configuration field it sets (``None`` for a node-only parameter built
    by hand); ``read_only`` parameters are fixed after start-up. ``range`` (inclusive; for the
    ``ParameterDescriptor``) and ``unit`` are the setting's.
    """

    name: str
    default: object
    description: str
    setting: Setting
    field: str = None

    @property
    def read_only(self):
        """Fixed after start-up."""
        return self.setting.read_only

    @property
    def range(self):
        """``(low, high)`` of the descriptor, or None."""
        return self.setting.range

    @property
    def unit(self):
        """The unit, as text."""
        return self.setting.unit

    @property
    def type_name(self):
        """ROS type of the parameter, as written in the docs table."""
        return type_name(self.default)

    def check(self, value):
        """The reason ``value`` is refused, or None."""
        return check_setting(self.setting, self.default, value)


def parameter_specs(config_class, *, prefix=''):
    """The :class:`ParameterSpec` of every described field of ``config_class``, in order.

    Nested dataclass fields without a :class:`Setting` are walked into (their parameters keep
    their own names); ``prefix`` is put before every name.
    """
    specs = []
    for f in fields(config_class):
        described = f.metadata.get(METADATA_KEY)
        if described is None:
            if isinstance(f.type, type) and is_dataclass(f.type):
                specs += parameter_specs(f.type, prefix=prefix)
            continue
        name = prefix + (described.parameter or f.name)
        specs.append(ParameterSpec(name, field_default(f), described.description, described,
                                   f.name))
    return specs


def values_for(config_class, values, **fixed):
    """The keyword arguments of ``config_class`` from parameter ``values`` (``{name: value}``).

    Every described field takes its parameter's value (a double parameter's integer becomes a
    float); ``fixed`` gives the others (nested configurations).
    """
    kwargs = dict(fixed)
    for f, described in described_fields(config_class):
        value = values[described.parameter or f.name]
        if isinstance(field_default(f), float) and _is_number(value):
            value = float(value)
        elif isinstance(value, (tuple, array)):
            value = list(value)
        kwargs[f.name] = value
    return kwargs


def markdown_table(specs):
    """A Markdown table of ``specs``: name, type, default, read-only, description."""
    rows = ['| name | type | default | read-only | description |',
            '|---|---|---|---|---|']
    for spec in specs:
        default = spec.default
        shown = ('[' + ', '.join(str(v) for v in default) + ']' if isinstance(default, list)
                 else str(default).lower() if isinstance(default, bool) else repr(default)
                 if isinstance(default, str) else f'{default:g}')
        rows.append(f"| `{spec.name}` | {spec.type_name} | `{shown}` | "
                    f"{'yes' if spec.read_only else 'no'} | {spec.description} |")
    return '\n'.join(rows)


def _bounds_text(described):
    """``[0, 10] (m/s)/rad``, ``one of 'a', 'b'`` or ``''`` for a setting."""
    if described.choices:
        return 'one of ' + ', '.join(repr(c) for c in described.choices)
    if described.low is None and described.high is None:
        return described.unit
    low = '-inf' if described.low is None else _shown(described.low)
    high = 'inf' if described.high is None else _shown(described.high)
    text = (f"{'(' if described.low_open or described.low is None else '['}{low}, {high}"
            f"{')' if described.high_open or described.high is None else ']'}")
    return f'{text} {described.unit}'.rstrip()


def help_lines(specs, width=99):
    """``--help`` lines of ``specs``: name, type, default, read-only, then the description."""
    import textwrap
    lines = []
    for spec in specs:
        flags = ', read-only' if spec.read_only else ''
        bounds = _bounds_text(spec.setting)
        lines.append(f'  {spec.name} ({spec.type_name}, default {spec.default!r}'
                     f"{', ' + bounds if bounds else ''}{flags})")
        lines += textwrap.wrap(spec.description, width, initial_indent=' ' * 6,
                               subsequent_indent=' ' * 6)
    return lines


class ParameterError(ValueError):
    """Invalid parameter values; the message lists every problem, one per line."""


class ParameterSchema:
    """The parameters of one node: a settings dataclass seen as flat ROS parameters.

    ``settings_class`` is a dataclass whose fields are configurations (dataclasses whose
    fields are declared with :func:`setting`, walked into, nested ones too) or settings of
    its own. ``rules`` are functions ``settings -> [reason, ...]`` for what spans several
    configurations. :meth:`build` turns ``{name: value}`` into the settings object.
    """

    def __init__(self, node_name, settings_class, rules=()):
        self.node_name = node_name
        self.settings_class = settings_class
        self.rules = tuple(rules)
        #: Every parameter, in the order of the YAML file and the docs table.
        self.specs = tuple(parameter_specs(settings_class))
        #: ``{name: ParameterSpec}``.
        self.by_name = {spec.name: spec for spec in self.specs}

    def defaults(self):
        """Every parameter at its default, ``{name: value}`` (lists copied)."""
        return {spec.name: list(spec.default) if isinstance(spec.default, list) else spec.default
                for spec in self.specs}

    def build(self, values):
        """The settings object of ``values`` (``{name: value}``); ``ValueError`` if refused."""
        settings = _build(self.settings_class, values)
        reasons = [reason for rule in self.rules for reason in rule(settings)]
        if reasons:
            raise ValueError('; '.join(reasons))
        return settings

    def check(self, values):
        """Every problem of a complete ``{name: value}`` set, as reasons (empty = fine).

        Each parameter's own check first (all of them are reported); when those pass, the
        rules of the configurations and of :attr:`rules`.
        """
        reasons = []
        for spec in self.specs:
            if spec.name not in values:
                reasons.append(f'{spec.name} is missing')
                continue
            reason = spec.check(values[spec.name])
            if reason:
                reasons.append(f'{spec.name} {reason}')
        if reasons:
            return reasons
        try:
            self.build(values)
        except ValueError as error:
            return [str(error)]
        return []

    def validate_change(self, current, changes):
        """Candidate values after ``changes`` (``{name: value}``), or ``None`` and the reason.

        Names not in the schema (e.g. ``use_sim_time``) pass through. A change is judged with
        all the other current values, so a rule spanning two parameters is enforced too.
        """
        candidate = dict(current)
        candidate.update({name: value for name, value in changes.items()
                          if name in self.by_name})
        reasons = self.check(candidate)
        if reasons:
            return None, '; '.join(reasons)
        return candidate, None

    def fixed_after_start(self, current, changes):
        """The reason a run-time change touches a read-only parameter, or None.

        Setting a read-only parameter to the value it has is not a change (``ros2 param
        load`` of a ``ros2 param dump`` sets them all). The reason says what to do instead.
        """
        fixed = [f'{name} is fixed after start-up ({current[name]!r}): restart the node with '
                 'the new value (-p or its --params-file)' for name, value in changes.items()
                 if name in self.by_name and self.by_name[name].read_only
                 and value != current[name]]
        return '; '.join(fixed) or None

    def coerce(self, name, value):
        """``value`` as a double parameter's type where the intent is unambiguous.

        ``ros2 param set`` with ``1`` sends an INTEGER; ``ros2 param load`` of a dump sends
        ``1.0e-10`` as the STRING ``'1e-10'`` (YAML 1.1 has no float without a dot). Both
        become the DOUBLE the schema wants; everything else is left for the checks to judge.
        """
        spec = self.by_name.get(name)
        if spec is None or not isinstance(spec.default, float) or _is_bool(value):
            return value
        if _is_integer(value):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                return value
        return value

    def markdown_table(self):
        """The parameters table of the node's docs page."""
        return markdown_table(self.specs)

    def help_lines(self):
        """The parameter lines of the node's ``--help``."""
        return help_lines(self.specs)


def _build(config_class, values):
    kwargs = {}
    for f in fields(config_class):
        described = f.metadata.get(METADATA_KEY)
        if described is not None:
            continue
        if isinstance(f.type, type) and is_dataclass(f.type):
            kwargs[f.name] = _build(f.type, values)
    kwargs.update(values_for(config_class, values))
    return config_class(**kwargs)
