"""The rclpy side of the parameter schemas: descriptors and the declaration of a node's specs.

:mod:`duaxel_control.parameters` holds the schema (names, defaults, ranges, checks) without ROS;
this module turns a :class:`~duaxel_control.parameters.ParameterSpec` into the
``rcl_interfaces/ParameterDescriptor`` that ``ros2 param describe`` and rqt_reconfigure show,
and declares a node's parameters with errors that name the parameter.
"""

from array import array

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from duaxel_control.parameters import (check_values, default_values, ParameterError,
                                       PARAMETERS, SPECS)


def descriptor(spec):
    """The ``rcl_interfaces/ParameterDescriptor`` of ``spec`` (its range, its description).

    ``read_only`` is enforced by the node's set callback, not by the descriptor: rclpy
    refuses a read-only parameter even when it is set to its own value.
    """
    result = ParameterDescriptor(name=spec.name, description=spec.description)
    if spec.range is not None and isinstance(spec.default, float):
        result.floating_point_range = [
            FloatingPointRange(from_value=float(spec.range[0]), to_value=float(spec.range[1]),
                               step=0.0)]
    elif spec.range is not None and isinstance(spec.default, int):
        result.integer_range = [
            IntegerRange(from_value=int(spec.range[0]), to_value=int(spec.range[1]), step=1)]
    return result


def declare_parameters(node):
    """Declare every parameter on ``node``; return the values, or raise :class:`ParameterError`.

    Overrides (``--params-file``, ``parameter_overrides``) of the wrong type or outside a
    descriptor range are reported with the parameter's name instead of rclpy's bare exception;
    overrides naming no parameter of this schema (a typo such as ``wheel_base``) are logged as
    a warning, since rclpy would silently ignore them.
    """
    problems = []
    values = {}
    overrides = getattr(node, '_parameter_overrides', {})
    for spec in PARAMETERS:
        try:
            values[spec.name] = node.declare_parameter(
                spec.name, spec.default, descriptor(spec)).value
        except InvalidParameterTypeException:
            given = overrides[spec.name].value if spec.name in overrides else None
            problems.append(f'{spec.name} must be a {spec.type_name} (e.g. {spec.default!r}), '
                            f'got {given!r}')
        except InvalidParameterValueException:
            # rclpy's text repeats the range; the check's own reason says it once.
            given = overrides[spec.name].value
            problems.append(f'{spec.name} {spec.check(given) or "is outside its range"}')
    # The others are still checked (with defaults in place of the refused ones): all problems
    # are reported at once.
    checked = {**default_values(), **values}
    values = {name: list(v) if isinstance(v, (list, tuple, array)) else v
              for name, v in checked.items()}
    problems += [reason for reason in check_values(values) if reason not in problems]
    unknown = sorted(set(overrides) - set(SPECS)
                     - {'use_sim_time', 'start_type_description_service'})
    if unknown:
        node.get_logger().warning(
            f'ignoring unknown parameters {unknown} (typo? known: see docs/controller.md)')
    if problems:
        raise ParameterError('invalid parameters of duaxel_controller:\n  - '
                             + '\n  - '.join(problems))
    return values
