"""The rclpy side of the parameter schemas: declare a node's parameters and watch their changes.

:mod:`duaxel_control.parameter_schema` holds the schemas (names, defaults, ranges, checks) without
ROS; :func:`declare_and_watch`, used by every node of the package, declares a schema's
parameters with the ``rcl_interfaces/ParameterDescriptor`` that ``ros2 param describe`` shows,
reports every invalid override at once naming the parameter, warns about overrides that name
no parameter (a typo rclpy would silently ignore) and about a ``--params-file`` with no section
for the node (a namespaced node, a file keyed by the bare node name: rclpy silently uses the
defaults), and validates every run-time change before handing it to the node.
"""

from array import array
import math
import sys
import time

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from duaxel_control.parameter_files import params_files, unmatched_sections
from duaxel_control.parameter_schema import ParameterError

#: Parameters every node has that are rclpy's, not the schema's.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: Log lines about parameter changes (made or refused) per wall second at most: a client
#: setting hundreds per second would otherwise spend the node's time in its logger. The lines
#: left out are counted in the next one; every answer still carries its reason.
PARAMETER_LOG_LINES_PER_S = 10
#: Parameter changes judged per wall second at most (each is validated, built and applied:
#: about a millisecond); more are refused at once with the reason. A client setting hundreds
#: per second would otherwise keep the node's one thread from its control timer. Above a
#: ``ros2 param load`` of every parameter (one change each).
PARAMETER_CHANGES_PER_S = 150


def wall_clock():
    """Monotonic wall seconds (the windows' clock; a test may replace it)."""
    return time.monotonic()


class PerSecond:
    """Admits at most ``limit`` events per wall second (a fixed one-second window).

    >>> window = PerSecond(2, clock=lambda: 0.0)
    >>> [window.admit() for _ in range(3)], window.refused
    ([True, True, False], 1)
    """

    def __init__(self, limit, clock=None):
        self.limit = limit
        self.clock = wall_clock if clock is None else clock
        self._start, self._count = None, 0
        self.refused = 0        #: events refused since the last admitted one

    def admit(self):
        """True if this event fits in the current second (then counted)."""
        now = self.clock()
        if self._start is None or now - self._start >= 1.0:
            self._start, self._count = now, 0
        if self._count >= self.limit:
            self.refused += 1
            return False
        self._count += 1
        return True


class LogBudget:
    """At most ``per_second`` lines per wall second; the next line says how many were left out.

    Calling it with a line returns the text to log, or None (left out): the caller logs, so
    each severity keeps a call site of its own (rclpy refuses a change at one).

    >>> budget = LogBudget(2, clock=lambda: 0.0)
    >>> [budget(f'line {k}') for k in range(4)]
    ['line 0', 'line 1', None, None]
    >>> budget.clock = lambda: 1.0
    >>> budget('line 4')
    'line 4 (2 more parameter log lines left out)'
    """

    def __init__(self, per_second, clock=None):
        self._window = PerSecond(per_second, clock)

    @property
    def clock(self):
        """The wall clock, s."""
        return self._window.clock

    @clock.setter
    def clock(self, clock):
        self._window.clock = clock

    def __call__(self, text):
        """``text`` (with the count left out before it) if this second allows it, else None."""
        window = self._window
        left_out = window.refused
        if not window.admit():
            return None
        window.refused = 0
        return text + (f' ({left_out} more parameter log lines left out)' if left_out else '')


def descriptor(spec):
    """The ``rcl_interfaces/ParameterDescriptor`` of ``spec``: description, range, read-only.

    ``read_only`` is the descriptor's, so ``ros2 param describe`` says "Read only: true" and
    rqt_reconfigure offers no editing; rclpy then refuses any set of it ("Trying to set a
    read-only parameter: NAME."), its own value included, before the node's callbacks run.
    A string's choices are its ``additional_constraints``.
    """
    result = ParameterDescriptor(name=spec.name, description=spec.description,
                                 read_only=spec.read_only)
    if spec.setting.choices:
        result.additional_constraints = 'one of ' + ', '.join(spec.setting.choices)
    bounds = spec.range
    if bounds is not None and not all(map(math.isfinite, bounds)):
        bounds = None                     # half-open: the check alone says it
    if bounds is not None and isinstance(spec.default, float):
        result.floating_point_range = [FloatingPointRange(
            from_value=float(bounds[0]), to_value=float(bounds[1]), step=0.0)]
    elif bounds is not None and isinstance(spec.default, int) and not isinstance(
            spec.default, bool):
        result.integer_range = [IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]),
                                             step=1)]
    return result


def _plain(value):
    """A parameter value as the schema's checks take it (double arrays as lists)."""
    return list(value) if isinstance(value, (list, tuple, array)) else value


def node_arguments(node_kwargs):
    """The command line a node's parameters come from: the global ROS arguments, then its own.

    ``node_kwargs`` are the keyword arguments given to ``rclpy.node.Node``: its ``cli_args``,
    and the global arguments (``sys.argv``, what ``rclpy.init()`` parses when given none)
    unless ``use_global_arguments`` is false.
    """
    own = list(node_kwargs.get('cli_args') or ())
    return (list(sys.argv) if node_kwargs.get('use_global_arguments', True) else []) + own


def warn_unmatched_params_files(node, arguments):
    """WARN for each ``--params-file`` of ``arguments`` with no section for ``node``; the texts.

    rclpy takes from a file only the sections whose key matches the node's fully qualified
    name (:func:`~duaxel_control.parameter_files.section_applies`); any other file is ignored
    without a word, and the node runs on its defaults.
    """
    name = node.get_fully_qualified_name()
    warnings = []
    for path in params_files(arguments):
        keys = unmatched_sections(path, name)
        if keys is None:
            continue
        warnings.append(
            f"--params-file {path} has no section for {name} (its sections: "
            f"{', '.join(keys) or 'none'}): none of its parameters apply, the node runs on "
            f'its defaults; key the section /**/{node.get_name()}: (any namespace) or {name}:')
        node.get_logger().warning(warnings[-1])
    return warnings


def declare(node, schema, arguments=()):
    """Declare every parameter of ``schema`` on ``node``; its ``{name: value}``.

    An integer given for a double parameter (``-p kp:=1``, ``kp: 1`` in a file) is taken as
    that double. Raises :class:`~duaxel_control.parameter_schema.ParameterError` listing every
    invalid override and every rule the values break; overrides naming no parameter of the
    schema, and each ``--params-file`` in ``arguments`` (:func:`node_arguments`) without a
    section for the node, are logged as warnings.
    """
    warn_unmatched_params_files(node, arguments)
    overrides = getattr(node, '_parameter_overrides', {})
    for spec in schema.specs:
        given = overrides.get(spec.name)
        if given is not None:
            coerced = schema.coerce(spec.name, given.value)
            if coerced is not given.value:
                overrides[spec.name] = Parameter(spec.name, value=coerced)
    problems, values = [], {}
    for spec in schema.specs:
        try:
            values[spec.name] = node.declare_parameter(spec.name, spec.default,
                                                       descriptor(spec)).value
        except (InvalidParameterTypeException, InvalidParameterValueException):
            given = overrides[spec.name].value if spec.name in overrides else None
            # rclpy's text repeats the range; the check's own reason says it once.
            problems.append(f'{spec.name} {spec.check(given) or "is outside its range"}')
    # The others are still checked (with defaults in place of the refused ones): every
    # problem is reported at once.
    values = {name: _plain(value) for name, value in {**schema.defaults(), **values}.items()}
    problems += [reason for reason in schema.check(values) if reason not in problems]
    unknown = sorted(set(overrides) - set(schema.by_name) - set(ROS_PARAMETERS))
    if unknown:
        node.get_logger().warning(
            f'ignoring unknown parameters {unknown} (typo? `{schema.node_name} --help` lists '
            'every parameter)')
    if problems:
        raise ParameterError(f'invalid parameters of {schema.node_name}:\n  - '
                             + '\n  - '.join(problems))
    return values


def declare_and_watch(node, schema, on_change, arguments=()):
    """:func:`declare` the parameters, then validate every run-time change; the values.

    ``arguments``: the node's command line (:func:`node_arguments`), for the warning about a
    ``--params-file`` without a section for the node.

    A change is refused (with the reason, as ``ros2 param set`` shows it, and a WARN) when the
    schema refuses the new set; otherwise
    ``on_change(values, changed)`` takes the whole new ``{name: value}`` set and the changed
    names, and the change is logged. ``on_change`` may refuse it by raising ``ValueError``.
    """
    state = {'values': declare(node, schema, arguments)}
    budget = LogBudget(PARAMETER_LOG_LINES_PER_S)
    judged = PerSecond(PARAMETER_CHANGES_PER_S)
    logger = node.get_logger()

    def coerce(parameters):
        # rclpy refuses a read-only parameter after this callback, in words of its own: the
        # node's log says what to do instead.
        reason = schema.fixed_after_start(
            state['values'], {p.name: _plain(p.value) for p in parameters})
        line = None if reason is None else budget(f'parameter change refused: {reason}')
        if line:
            logger.warning(line)
        coerced = []
        for parameter in parameters:
            value = schema.coerce(parameter.name, parameter.value)
            coerced.append(parameter if value is parameter.value
                           else Parameter(parameter.name, value=value))
        return coerced

    def on_set(parameters):
        current = state['values']
        changes = {p.name: _plain(p.value) for p in parameters if p.name in schema.by_name}
        if not changes:
            return SetParametersResult(successful=True)
        if not judged.admit():
            # Refused before any work: the control timer keeps the node's thread.
            reason = (f'more than {PARAMETER_CHANGES_PER_S} parameter changes in the last '
                      'second (a parameter storm?): refused, set it again later')
            line = budget(f'parameter change refused: {reason}')
            if line:
                logger.warning(line)
            return SetParametersResult(successful=False, reason=reason)
        candidate, reason = schema.validate_change(current, changes)
        changed = {} if candidate is None else {
            name: value for name, value in changes.items() if value != current[name]}
        if reason is None and changed:
            try:
                on_change(candidate, changed)
            except Exception as error:  # noqa: BLE001 - a service callback must not raise
                reason = str(error) if isinstance(error, ValueError) else (
                    f'could not be applied ({type(error).__name__}: {error})')
        if reason is not None:
            line = budget(f'parameter change refused: {reason}')
            if line:
                logger.warning(line)
            return SetParametersResult(successful=False, reason=reason)
        if changed:                  # nothing changed: e.g. ros2 param load of a dump
            state['values'] = candidate
            line = budget(f'parameters changed: {changed}')
            if line:
                logger.info(line)
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(coerce)
    node.add_on_set_parameters_callback(on_set)
    return state['values']
