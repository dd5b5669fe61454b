"""The parameter schemas: one source that checks, descriptors, YAML, docs and --help follow."""

import math
from pathlib import Path

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from duaxel_control.controller import ControllerConfig
from duaxel_control.geometry import Geometry
from duaxel_control.parameters import (CONTROLLER, controller_parameters, FOLLOWER,
                                       node_parameters, ParameterError)
from duaxel_control.ros_parameters import declare
from duaxel_control.settings import described_fields
from duaxel_control.sim.sim_settings import SIM

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = {'duaxel_controller': CONTROLLER, 'duaxel_path_follower': FOLLOWER, 'duaxel_sim': SIM}
DOCS = {'duaxel_controller': 'controller.md', 'duaxel_path_follower': 'odometry.md',
        'duaxel_sim': 'plant.md'}


def yaml_values(node):
    return node_parameters(ROOT / 'config' / f'{node}.yaml', node)


@pytest.mark.parametrize('node', SCHEMAS)
def test_every_parameter_has_a_description_and_a_default_that_passes(node):
    schema = SCHEMAS[node]
    for spec in schema.specs:
        assert len(spec.description) > 30, spec.name
        assert spec.check(spec.default) is None, spec.name
    assert schema.check(schema.defaults()) == []


@pytest.mark.parametrize('node', SCHEMAS)
def test_the_shipped_yaml_sets_exactly_the_schema_at_its_defaults(node):
    # One source of truth: a node started without its file behaves as with it, and a change
    # of a default in the code that the file does not follow fails here.
    values, schema = yaml_values(node), SCHEMAS[node]
    assert set(values) == set(schema.by_name)
    for name, value in values.items():   # same ROS type as the schema (50.0, not 50)
        assert type(value) is type(schema.by_name[name].default), name
    assert values == schema.defaults()


@pytest.mark.parametrize('node', SCHEMAS)
def test_the_docs_table_is_generated_from_the_schema(node):
    docs = (ROOT / 'docs' / DOCS[node]).read_text()
    assert SCHEMAS[node].markdown_table() in docs


@pytest.mark.parametrize('node', SCHEMAS)
def test_help_lists_every_parameter_with_its_default(node):
    text = '\n'.join(SCHEMAS[node].help_lines())
    for spec in SCHEMAS[node].specs:
        assert f'  {spec.name} ({spec.type_name}, default {spec.default!r}' in text


def test_a_setting_shared_by_two_nodes_has_one_range_and_default():
    # The follower's geometry, gain and steer limit are the controller's fields' settings.
    for name in ('wheelbase', 'wheel_separation', 'max_steer_angle'):
        ours, theirs = CONTROLLER.by_name[name], FOLLOWER.by_name[name]
        assert (ours.range, ours.default, ours.unit) == (theirs.range, theirs.default,
                                                         theirs.unit), name
    assert FOLLOWER.by_name['kp'].range == CONTROLLER.by_name['kp'].range


def test_the_library_configs_refuse_what_the_parameters_refuse():
    # The checks are the fields' own: a library object cannot hold a value the node refuses.
    with pytest.raises(ValueError, match='wheelbase must be in'):
        Geometry(wheelbase=50.0)
    with pytest.raises(ValueError, match=r'kp must be in \[0, 10\]'):
        ControllerConfig(Geometry(), kp=11.0)
    assert [f.name for f, _ in described_fields(Geometry)] == [
        'wheelbase', 'wheel_separation', 'wheel_radius', 'axle_drop']


@pytest.mark.parametrize('changes, words', [
    ({'wheelbase': 0.0}, 'wheelbase must be in [0.2, 5] m for a rover of this class'),
    ({'wheel_radius': -0.25}, 'wheel_radius must be in [0.05, 1] m'),
    ({'axle_drop': math.nan}, 'axle_drop must be in [0, 1] m'),
    ({'wheel_separation': math.inf}, 'wheel_separation must be in [0.2, 5] m'),
    ({'wheel_radius': 0.02}, 'wheel_radius must be in [0.05, 1] m for a rover of this class'),
    ({'wheel_separation': 1e-300}, 'wheel_separation must be in [0.2, 5] m'),
    ({'wheelbase': 50.0}, 'wheelbase must be in [0.2, 5] m'),
    ({'cmd_vel_timeout': -1.0}, 'cmd_vel_timeout must be in (0, 10] s'),
    ({'cmd_vel_timeout': 1.8e308}, 'cmd_vel_timeout must be in (0, 10] s'),
    ({'sensor_timeout': 0.0}, 'sensor_timeout must be in (0, 10] s'),
    ({'sensor_timeout': 0.01}, 'must exceed one control period'),
    ({'max_steer_angle': math.pi / 2}, 'max_steer_angle must be in (0, 1.571) rad'),
    ({'kp': -0.1}, 'kp must be in [0, 10]'),
    ({'kp': 100.0001}, 'kp must be in [0, 10]'),
    ({'kp': 1.0, 'control_rate': 1.0}, 'kp 1 (m/s)/rad must be at most wheel_separation'),
    ({'newton_max_iterations': 0}, 'newton_max_iterations must be in [1, 50]'),
    ({'newton_max_iterations': 1000}, 'newton_max_iterations must be in [1, 50]'),
    ({'newton_tolerance': 5e-324}, 'newton_tolerance must be in [1e-14, 0.01] rad'),
    ({'linear.x.max_deceleration': 1e-9}, 'linear.x: braking from max_velocity takes'),
    ({'angular.z.max_jerk': 1e-9}, 'angular.z: braking from max_velocity takes'),
    ({'linear.x.max_acceleration': 0.0}, 'linear.x.max_acceleration must be in (0, 100]'),
    ({'angular.z.max_jerk': -1.0}, 'angular.z.max_jerk must be in [0, 1000]'),
    ({'max_tilt': 2.0}, 'max_tilt must be in (0, 1.571] rad'),
    ({'fault_hold_time': 11.0}, 'fault_hold_time must be in [0.1, 10] s'),
    ({'fault_hold_time': 0.0}, 'fault_hold_time must be in [0.1, 10] s'),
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
    ({'wheel_velocity_limit': 5.0}, 'wheel_velocity_limit 5 rad/s must be above max_wheel_speed'),
    ({'gyro_range': 0.0}, 'gyro_range must be in (0, 1000] rad/s'),
])
def test_invalid_values_are_refused_with_a_reason_and_the_old_values_kept(changes, words):
    current = CONTROLLER.defaults()
    candidate, reason = CONTROLLER.validate_change(current, changes)
    assert candidate is None and words in reason
    assert current == CONTROLLER.defaults()


def test_sensor_timeout_rule_does_not_apply_when_steps_follow_joint_states():
    assert CONTROLLER.validate_change(CONTROLLER.defaults(), {
        'sensor_timeout': 0.01, 'control_trigger': 'joint_states'})[1] is None


def test_the_odometry_slope_fit_takes_the_controllers_alg2_settings():
    settings = CONTROLLER.build({**CONTROLLER.defaults(), 'slope_window': 0.3,
                                 'slope_min_travel': 0.01, 'max_terrain_slope': 0.5})
    odometry = settings.odometry_config
    assert (odometry.slope_window, odometry.slope_min_travel, odometry.max_terrain_slope) == (
        0.3, 0.01, 0.5)
    assert settings.control.slope_window == 0.3


def test_node_gets_descriptors_with_ranges(context):
    node = Node('schema_probe', context=context)
    try:
        declare(node, CONTROLLER)
        steer, kp = node.describe_parameters(['max_steer_angle', 'kp'])
        assert steer.floating_point_range[0].to_value == pytest.approx(math.pi / 2)
        assert 'passive steer' in steer.description
        assert kp.floating_point_range[0].to_value == CONTROLLER.by_name['kp'].range[1]
    finally:
        node.destroy_node()


@pytest.mark.parametrize('schema', SCHEMAS.values(), ids=SCHEMAS)
def test_read_only_parameters_are_read_only_in_their_descriptors(context, schema):
    # What `ros2 param describe` shows ("Read only: true") and rqt_reconfigure honours.
    node = Node('schema_probe', context=context)
    try:
        declare(node, schema)
        names = [spec.name for spec in schema.specs]
        described = dict(zip(names, node.describe_parameters(names)))
        assert {n for n, d in described.items() if d.read_only} == {
            spec.name for spec in schema.specs if spec.read_only}
        assert any(d.read_only for d in described.values())
        for spec in schema.specs:
            if spec.setting.choices:
                assert described[spec.name].additional_constraints.startswith('one of ')
    finally:
        node.destroy_node()


def test_the_read_only_refusal_words_a_change_not_the_unchanged_value():
    # The text the node logs when rclpy refuses a read-only parameter (the caller gets
    # rclpy's "Trying to set a read-only parameter: NAME.").
    values = CONTROLLER.defaults()
    assert CONTROLLER.fixed_after_start(values, {'use_stamped_vel': False,
                                                 'control_rate': 50.0}) is None
    assert 'use_stamped_vel is fixed after start-up' in CONTROLLER.fixed_after_start(
        values, {'use_stamped_vel': True})
    assert CONTROLLER.fixed_after_start(values, {'kp': 3.0}) is None


@pytest.mark.parametrize('spec', [s for schema in SCHEMAS.values() for s in schema.specs
                                  if s.range is not None and math.isfinite(s.range[1])],
                         ids=lambda s: s.name)
def test_declared_range_and_check_agree(spec):
    low, high = spec.range
    step = 1 if isinstance(spec.default, int) else max(abs(high), 1.0) * 1e-9
    assert (spec.check(high) is None) != spec.setting.high_open
    assert (spec.check(low) is None) != spec.setting.low_open
    assert spec.check(high + step) is not None     # also what rclpy's tolerance lets through
    assert spec.check(low - step) is not None
    middle = (low + high) // 2 if isinstance(spec.default, int) else (low + high) / 2
    assert spec.check(middle) is None and spec.check(spec.default) is None


def test_every_numeric_controller_parameter_declares_a_range():
    for spec in CONTROLLER.specs + FOLLOWER.specs:
        if isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool):
            assert spec.range is not None and all(map(math.isfinite, spec.range)), spec.name


def test_integer_for_a_double_is_coerced_and_nothing_else():
    coerce = CONTROLLER.coerce
    assert coerce('kp', 1) == 1.0 and isinstance(coerce('kp', 1), float)
    assert coerce('newton_max_iterations', 3) == 3
    assert coerce('roll_compensation', 1) == 1 and coerce('kp', True) is True
    assert coerce('use_sim_time', 1) == 1
    # ros2 param load of a dump sends 1.0e-10 as the string '1e-10' (YAML 1.1)
    assert coerce('newton_tolerance', '1e-10') == 1e-10 and coerce('kp', 'fast') == 'fast'
    assert coerce('rear_steer_joint', '1.0') == '1.0'


@pytest.mark.parametrize('schema', SCHEMAS.values(), ids=SCHEMAS)
def test_an_integer_override_for_a_double_is_taken_as_that_double(context, schema):
    # `-p kp:=1` and `kp: 1` in a file: as `ros2 param set ... kp 1` already was.
    values = schema.defaults()
    doubles = [s for s in schema.specs if isinstance(s.default, float) and s.check(1.0) is None
               and not schema.check({**values, s.name: 1.0})]
    spec = doubles[0]
    node = Node('schema_probe', context=context,
                parameter_overrides=[Parameter(spec.name, value=1)])
    try:
        values = declare(node, schema)
        assert values[spec.name] == 1.0 and isinstance(values[spec.name], float)
        assert node.get_parameter(spec.name).type_ == Parameter.Type.DOUBLE
    finally:
        node.destroy_node()


def test_wrong_type_override_names_the_parameter(context):
    node = Node('schema_probe', context=context,
                parameter_overrides=[Parameter('control_rate', value='fast')])
    try:
        with pytest.raises(ParameterError, match=r'control_rate must be a double'):
            declare(node, CONTROLLER)
    finally:
        node.destroy_node()


def test_all_problems_are_reported_at_once(context):
    node = Node('schema_probe', context=context, parameter_overrides=[
        Parameter('wheelbase', value=-1.0), Parameter('wheel_joints', value=['x'])])
    try:
        with pytest.raises(ParameterError) as error:
            declare(node, CONTROLLER)
        assert 'wheelbase must be in [0.2, 5] m' in str(error.value)
        assert 'wheel_joints must list 4 joints' in str(error.value)
        assert str(error.value).count('wheelbase') == 1          # once, no repeated range
    finally:
        node.destroy_node()


def test_out_of_range_override_is_reported_once_in_the_schema_words(context):
    node = Node('schema_probe', context=context,
                parameter_overrides=[Parameter('wheel_radius', value=0.02)])
    try:
        with pytest.raises(ParameterError) as error:
            declare(node, CONTROLLER)
        text = str(error.value)
        assert 'wheel_radius must be in [0.05, 1] m for a rover of this class, got 0.02' in text
        assert text.count('0.05') == 1 and 'Min' not in text
    finally:
        node.destroy_node()


def test_the_shipped_controller_file_is_what_off_rover_tools_start_from():
    assert controller_parameters() == yaml_values('duaxel_controller')
