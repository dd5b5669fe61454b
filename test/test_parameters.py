"""The parameter schema: checks, descriptors, the YAML file and the docs table agree with it."""

from dataclasses import fields, MISSING
import math
from pathlib import Path

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from duaxel_control.controller import ControllerConfig
from duaxel_control.geometry import Geometry
from duaxel_control.parameters import (check_values, coerce, controller_config,
                                       controller_parameters, default_values, DUAXEL_GEOMETRY,
                                       fixed_after_start, markdown_table, ParameterError,
                                       PARAMETERS, SPECS, validate_change)
from duaxel_control.ros_parameters import declare_parameters

ROOT = Path(__file__).resolve().parents[1]


def yaml_values():
    return controller_parameters(ROOT / 'config' / 'duaxel_controller.yaml')


def test_every_parameter_has_a_description_and_a_default_that_passes():
    for spec in PARAMETERS:
        assert len(spec.description) > 30, spec.name
        assert spec.check is None or spec.check(spec.default) is None, spec.name
    assert check_values(default_values()) == []


def test_yaml_lists_exactly_the_schema_and_its_values_pass():
    values = yaml_values()
    assert set(values) == set(SPECS)
    for name, value in values.items():   # same ROS type as the schema (50.0, not 50)
        assert type(value) is type(SPECS[name].default), name
    assert check_values(values) == []


def test_yaml_defaults_equal_the_schema_defaults():
    # One source of truth: a node started without the file behaves as with it.
    assert yaml_values() == default_values()


def test_docs_parameter_table_is_generated_from_the_schema():
    docs = (ROOT / 'docs' / 'controller.md').read_text()
    assert markdown_table() in docs


def test_schema_defaults_are_the_library_defaults_where_they_overlap():
    # The source is ControllerConfig's field defaults: a change there reaches the node.
    library = {f.name: f.default for f in fields(ControllerConfig) if f.default is not MISSING}
    assert library and set(library) <= set(SPECS)
    config = controller_config(default_values())
    for name, default in library.items():
        assert SPECS[name].default == default and getattr(config, name) == default, name
    assert config.geometry == Geometry(**DUAXEL_GEOMETRY)


@pytest.mark.parametrize('changes, words', [
    ({'wheelbase': 0.0}, 'wheelbase must be > 0'),
    ({'wheel_radius': -0.25}, 'wheel_radius must be > 0'),
    ({'axle_drop': math.nan}, 'axle_drop must be > 0'),
    ({'wheel_separation': math.inf}, 'wheel_separation must be > 0'),
    ({'wheel_radius': 0.02}, 'wheel_radius must be in [0.05, 1] m for a rover of this class'),
    ({'wheel_separation': 1e-300}, 'wheel_separation must be in [0.2, 3] m'),
    ({'wheelbase': 50.0}, 'wheelbase must be in [0.3, 5] m'),
    ({'cmd_vel_timeout': -1.0}, 'cmd_vel_timeout must be in (0, 10] s'),
    ({'cmd_vel_timeout': 1.8e308}, 'cmd_vel_timeout must be in (0, 10] s'),
    ({'sensor_timeout': 0.0}, 'sensor_timeout must be in (0, 10] s'),
    ({'sensor_timeout': 0.01}, 'must exceed one control period'),
    ({'max_steer_angle': math.pi / 2}, 'max_steer_angle must be in (0, 1.571) rad'),
    ({'kp': -0.1}, 'kp must be in [0, 10]'),
    ({'kp': 100.0001}, 'kp must be in [0, 10]'),
    ({'kp': 1.0, 'control_rate': 1.0}, 'kp 1 (m/s)/rad must be at most wheel_separation'),
    ({'newton_max_iterations': 0}, 'newton_max_iterations must be in [1, 1000]'),
    ({'linear.x.max_acceleration': 0.0}, 'linear.x.max_acceleration must be in (0, 100]'),
    ({'angular.z.max_jerk': -1.0}, 'angular.z.max_jerk must be in [0, 1000]'),
    ({'max_tilt': 2.0}, 'max_tilt must be in (0, 1.571] rad'),
    ({'fault_hold_time': 11.0}, 'fault_hold_time must be in [0, 10] s'),
    ({'sensor_freshness': 'never'}, "sensor_freshness must be one of 'stamp', 'arrival'"),
    ({'wheel_tracking_error_time': 0.1}, 'must be at least wheel_tracking_warn_time'),
    ({'max_message_size': 10}, 'max_message_size must be in [1024, 16777216] bytes'),
    ({'front_roll_joint': ''}, 'front_roll_joint must be a non-empty joint name'),
    ({'rear_steer_joint': 'front_steer_joint'}, "'front_steer_joint' is used twice"),
    ({'wheel_joints': ['a', 'b', 'c']}, 'wheel_joints must list 4 joints'),
    ({'wheel_joints': ['a', 'a', 'b', 'c']}, "'a' is used twice"),
    ({'wheel_joints': ['a', 'b', 'c', '']}, 'wheel_joints entry must be a non-empty'),
    ({'control_trigger': 'clock'}, "control_trigger must be one of 'timer'"),
    ({'diagnostics_rate': 0.5}, 'diagnostics_rate must be in [1, 100] Hz'),
    ({'roll_compensation': 1}, 'roll_compensation must be a bool'),
    ({'wheelbase': True}, 'wheelbase must be a double'),
])
def test_invalid_values_are_refused_with_a_reason_and_the_old_values_kept(changes, words):
    current = default_values()
    candidate, reason = validate_change(current, changes)
    assert candidate is None and words in reason
    assert current == default_values()


def test_sensor_timeout_rule_does_not_apply_when_steps_follow_joint_states():
    assert validate_change(default_values(), {'sensor_timeout': 0.01,
                                              'control_trigger': 'joint_states'})[1] is None


def test_node_gets_descriptors_with_ranges(context):
    node = Node('schema_probe', context=context)
    try:
        declare_parameters(node)
        steer, kp = node.describe_parameters(['max_steer_angle', 'kp'])
        assert steer.floating_point_range[0].to_value == pytest.approx(math.pi / 2)
        assert 'passive steer' in steer.description
        assert kp.floating_point_range[0].to_value == SPECS['kp'].range[1]
    finally:
        node.destroy_node()


def test_read_only_parameters_refuse_a_change_not_their_own_value():
    # The descriptors carry no read_only flag (rclpy would refuse even the unchanged value of
    # a `ros2 param load` of a dump); the node's set callback asks fixed_after_start.
    values = default_values()
    assert fixed_after_start(values, {'use_stamped_vel': False, 'control_rate': 50.0}) is None
    assert 'use_stamped_vel is fixed after start-up' in fixed_after_start(
        values, {'use_stamped_vel': True})
    assert fixed_after_start(values, {'kp': 3.0}) is None


@pytest.mark.parametrize('spec', [s for s in PARAMETERS if s.range is not None],
                         ids=lambda s: s.name)
def test_declared_range_and_check_agree(spec):
    low, high = spec.range
    step = 1 if isinstance(spec.default, int) else max(abs(high), 1.0) * 1e-9
    both_open = spec.name in OPEN_AT_BOTH_ENDS
    assert (spec.check(high) is None) != both_open
    assert (spec.check(low) is None) != (spec.low_open or both_open)
    assert spec.check(high + step) is not None     # also what rclpy's tolerance lets through
    assert spec.check(low - step) is not None
    assert spec.check((low + high) / 2) is None and spec.check(spec.default) is None


#: Declared as the closed range the descriptor can express; the check excludes both ends.
OPEN_AT_BOTH_ENDS = {'max_steer_angle', 'max_terrain_slope', 'steer_joint_limit',
                     'roll_joint_limit'}


def test_every_numeric_parameter_declares_a_range():
    for spec in PARAMETERS:
        if isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool):
            assert spec.range is not None, spec.name


def test_integer_for_a_double_is_coerced_and_nothing_else():
    assert coerce('kp', 1) == 1.0 and isinstance(coerce('kp', 1), float)
    assert coerce('newton_max_iterations', 3) == 3
    assert coerce('roll_compensation', 1) == 1 and coerce('kp', True) is True
    assert coerce('use_sim_time', 1) == 1
    # ros2 param load of a dump sends 1.0e-10 as the string '1e-10' (YAML 1.1)
    assert coerce('newton_tolerance', '1e-10') == 1e-10 and coerce('kp', 'fast') == 'fast'
    assert coerce('rear_steer_joint', '1.0') == '1.0'


def test_wrong_type_override_names_the_parameter(context):
    node = Node('schema_probe', context=context,
                parameter_overrides=[Parameter('control_rate', value=50)])
    try:
        with pytest.raises(ParameterError, match=r'control_rate must be a double'):
            declare_parameters(node)
    finally:
        node.destroy_node()


def test_all_problems_are_reported_at_once(context):
    node = Node('schema_probe', context=context, parameter_overrides=[
        Parameter('wheelbase', value=-1.0), Parameter('wheel_joints', value=['x'])])
    try:
        with pytest.raises(ParameterError) as error:
            declare_parameters(node)
        assert 'wheelbase must be > 0' in str(error.value)
        assert 'wheel_joints must list 4 joints' in str(error.value)
        assert str(error.value).count('wheelbase') == 1          # once, no repeated range
    finally:
        node.destroy_node()


def test_out_of_range_override_is_reported_once_in_the_schema_words(context):
    node = Node('schema_probe', context=context,
                parameter_overrides=[Parameter('wheel_radius', value=0.02)])
    try:
        with pytest.raises(ParameterError) as error:
            declare_parameters(node)
        text = str(error.value)
        assert 'wheel_radius must be in [0.05, 1] m for a rover of this class, got 0.02' in text
        assert text.count('0.05') == 1 and 'Min' not in text
    finally:
        node.destroy_node()
