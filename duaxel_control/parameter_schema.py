"""A node's parameters: its settings dataclass seen as flat, checked ROS parameters.

:func:`parameter_specs` turns the fields declared with :func:`~duaxel_control.settings.setting`
into one :class:`ParameterSpec` each (name, default, description, the check); a
:class:`ParameterSchema` holds a node's, checks a set of values or a run-time change against
them and builds the settings object. No ROS here: :mod:`duaxel_control.ros_parameters`
declares them on a node.
"""

from array import array
from dataclasses import dataclass, fields, is_dataclass

from duaxel_control import parameter_docs
from duaxel_control.settings import (check_setting, described_fields, field_default, is_bool,
                                     is_integer, is_number, METADATA_KEY, Setting, type_name)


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
        if isinstance(field_default(f), float) and is_number(value):
            value = float(value)
        elif isinstance(value, (tuple, array)):
            value = list(value)
        kwargs[f.name] = value
    return kwargs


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
        self._built = (None, None)          # the latest build: (values key, settings)

    def defaults(self):
        """Every parameter at its default, ``{name: value}`` (lists copied)."""
        return {spec.name: list(spec.default) if isinstance(spec.default, list) else spec.default
                for spec in self.specs}

    def build(self, values):
        """The settings object of ``values`` (``{name: value}``); ``ValueError`` if refused.

        The latest build is kept: validating a change and applying it build once (the
        settings are frozen dataclasses, safe to share).
        """
        key = tuple((name, _frozen(v)) for name, v in values.items())
        if self._built[0] == key:
            return self._built[1]
        settings = _build(self.settings_class, values)
        reasons = [reason for rule in self.rules for reason in rule(settings)]
        if reasons:
            raise ValueError('; '.join(reasons))
        self._built = (key, settings)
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
        all the other current values, so a rule spanning two parameters is enforced too;
        ``current`` is a valid set (the node's), so only the changed values are checked
        alone.
        """
        ours = {name: value for name, value in changes.items() if name in self.by_name}
        candidate = {**current, **ours}
        reasons = [f'{name} {reason}' for name, value in ours.items()
                   if (reason := self.by_name[name].check(value))]
        if not reasons:
            try:
                self.build(candidate)
            except ValueError as error:
                reasons = [str(error)]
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
        if spec is None or not isinstance(spec.default, float) or is_bool(value):
            return value
        if is_integer(value):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                return value
        return value

    def markdown_table(self):
        """The parameters table of the node's docs page."""
        return parameter_docs.markdown_table(self.specs)

    def help_lines(self):
        """The parameter lines of the node's ``--help``."""
        return parameter_docs.help_lines(self.specs)


def _frozen(value):
    """``value`` as a hashable key that tells ``1``, ``1.0`` and ``True`` apart."""
    if isinstance(value, (list, tuple)):
        return (list, tuple(_frozen(v) for v in value))
    return (type(value), value)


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
