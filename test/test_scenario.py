"""Scenario files: the shipped ones load, malformed ones are rejected naming the field."""

import math

import numpy as np
import pytest

from duaxel_control.odometry import OdometryConfig
from duaxel_control.path_plan import check_path
from duaxel_control.resources import SOURCE_ROOT, scenario_path
from duaxel_control.sim.obstacles import Box, Bump, Heightfield, Ramp
from duaxel_control.sim.scenario import (load_scenario, parse_scenario, resolve_scenario,
                                         ScenarioError)
from duaxel_control.sim.sensor_profiles import SENSOR_KEYS, SENSOR_PROFILES, Sensors

SHIPPED = sorted(p.stem for p in (SOURCE_ROOT / 'config' / 'scenarios').glob('*.yaml'))


def test_the_required_scenarios_are_shipped():
    assert {'ramp_right', 'ramp_left', 'flat', 'ramps_both_sides', 'arc_over_obstacle',
            'fast_ramp_right', 'rough_straight', 'rough_arc', 'rough_course'} <= set(SHIPPED)


@pytest.mark.parametrize('name', SHIPPED)
def test_shipped_scenario_loads(name):
    scenario = load_scenario(scenario_path(name))
    assert scenario.name == name
    assert scenario.drive.duration > 0
    # Wheels must not slip on the ramps; loose_loops is loose ground on purpose (slip).
    assert scenario.ground.friction >= (0.4 if name == 'loose_loops' else 0.8)


def test_default_scenario_is_the_papers_ramp_test():
    """Straight path at heading 0, 0.1 m/s, Kp = 0.1, a ~0.12 m ramp under the right wheels."""
    s = load_scenario(scenario_path('ramp_right'))
    assert (s.path.type, s.path.heading) == ('straight', 0.0)
    assert (s.drive.linear, s.drive.angular) == (0.1, 0.0)
    assert s.controller == {'kp': 0.1}
    (ramp,) = s.obstacles
    assert isinstance(ramp, Ramp) and ramp.side == 'right'
    assert ramp.lateral_position(1.0) == -0.5
    assert ramp.height == pytest.approx(0.12, abs=0.03)
    front_wheels_x = 0.6  # L/2 ahead of the start pose
    assert ramp.x - front_wheels_x == pytest.approx(1.5, abs=0.3)
    # end of the drive: rear wheels (L/2 behind the body) ~3 m past the ramp's end; the
    # controller holds the wheels for its start-up gyro calibration first
    end_x = s.start.x + s.drive.linear * (s.drive.duration - OdometryConfig().gyro_bias_time)
    assert end_x - 0.6 - (ramp.x + ramp.length) == pytest.approx(3.0, abs=0.5)


def test_arc_scenario_stores_its_path_and_bump():
    s = load_scenario(scenario_path('arc_over_obstacle'))
    assert (s.path.type, s.path.radius) == ('arc', 5.0)
    assert s.drive.linear / s.drive.angular == pytest.approx(s.path.radius)
    (bump,) = s.obstacles
    assert isinstance(bump, Bump) and bump.yaw == 0.5
    # on the right wheel track: R + d/2 = 5.5 m from the turn centre (0, 5)
    assert math.hypot(bump.x, bump.y - 5.0) == pytest.approx(5.5, abs=0.01)


def test_defaults_fill_what_a_minimal_file_leaves_out(tmp_path):
    path = tmp_path / 'minimal.yaml'
    path.write_text('{}\n')
    s = load_scenario(path)
    assert s.name == 'minimal'
    assert (s.ground.friction, s.start.yaw, s.path.type, s.obstacles) == (1.0, 0.0, 'straight',
                                                                          ())


def test_all_obstacle_types_parse():
    s = parse_scenario({'obstacles': [
        {'type': 'ramp', 'x': 1, 'y': 0.3, 'up_length': 0.5, 'down_length': 0.5, 'height': 0.1},
        {'type': 'box', 'x': 2, 'side': 'left', 'length': 1, 'width': 0.5, 'height': 0.2,
         'yaw': 0.3},
        {'type': 'bump', 'x': 3, 'side': 'right', 'length': 0.6, 'width': 0.4, 'height': 0.1},
    ]})
    ramp, box, bump = s.obstacles
    assert isinstance(ramp, Ramp) and ramp.top_length == 0.0 and ramp.lateral_position(1) == 0.3
    assert isinstance(box, Box) and box.lateral_position(1.0) == 0.5 and box.yaw == 0.3
    assert isinstance(bump, Bump) and bump.lateral_position(1.0) == -0.5


@pytest.mark.parametrize('data, message', [
    ({'obstacles': [{'type': 'box', 'x': 1, 'y': 0, 'length': 1, 'width': 1, 'height': -0.1}]},
     'obstacles[0].height: must be a positive number, got -0.1'),
    ({'obstacles': [{'type': 'ramp', 'x': 1, 'side': 'right', 'up_length': 0.5,
                     'down_length': 0.5}]},
     'obstacles[0].height: required'),
    ({'obstacles': [{'type': 'ramp', 'x': 1, 'side': 'middle', 'up_length': 0.5,
                     'down_length': 0.5, 'height': 0.1}]},
     "obstacles[0].side: must be one of right, left, got 'middle'"),
    ({'obstacles': [{'type': 'ramp', 'x': 1, 'side': 'left', 'y': 0.5, 'up_length': 0.5,
                     'down_length': 0.5, 'height': 0.1}]},
     'obstacles[0]: give either y or side, not both'),
    ({'obstacles': [{'type': 'bump', 'x': 1, 'length': 0.5, 'width': 0.5, 'height': 0.1}]},
     'obstacles[0]: required: y or side'),
    ({'obstacles': [{}, {'type': 'wall', 'x': 1}]}, 'obstacles[0].type: required'),
    ({'obstacles': [{'type': 'wall', 'x': 1}]},
     "obstacles[0].type: must be one of ramp, box, bump, heightfield, got 'wall'"),
    ({'obstacles': [{'type': 'bump', 'x': 1, 'y': 0, 'length': 0.2, 'width': 0.5,
                     'height': 0.3}]}, 'obstacles[0].height: a bump is at most a half-cylinder'),
    ({'obstacles': {'type': 'ramp'}}, 'obstacles: must be a list'),
    ({'ground': {'friction': -1}}, 'ground.friction: must be a non-negative number, got -1'),
    ({'ground': {'friction': 'high'}},
     "ground.friction: must be a non-negative number, got 'high'"),
    ({'start': {'x': True}}, 'start.x: must be a finite number, got True'),
    ({'start': {'yaw': math.nan}}, 'start.yaw: must be a finite number, got nan'),
    ({'drive': {'duration': 0}}, 'drive.duration: must be a positive number, got 0'),
    ({'path': {'type': 'spiral'}},
     "path.type: must be one of straight, arc, waypoints, got 'spiral'"),
    ({'path': {'type': 'arc'}}, 'path.radius: required'),
    ({'path': {'type': 'arc', 'radius': 0.0}}, 'path.radius: must be non-zero'),
    ({'path': {'type': 'straight', 'radius': 3.0}}, 'path: unknown key(s) radius'),
    ({'controller': {'kp': [1, 2]}}, 'controller.kp: must be a bool, number or string'),
    ({'controller': 0.1}, 'controller: must be a mapping'),
    ({'name': ''}, 'name: must be a non-empty string'),
    ({'drive': 5}, 'drive: must be a mapping, got 5'),
    # sensors
    ({'sensors': {'profile': 'perfect'}},
     "sensors.profile: must be one of ideal, mems_vn100, got 'perfect'"),
    ({'sensors': {'gyro_bias': -1e-4}}, 'sensors.gyro_bias: must be a non-negative number'),
    ({'sensors': {'imu_orientation_noise': 'low'}},
     "sensors.imu_orientation_noise: must be a non-negative number, got 'low'"),
    ({'sensors': {'bias_correlation_time': 0}},
     'sensors.bias_correlation_time: must be a positive number, got 0'),
    ({'sensors': {'joint_position_resolution': math.inf}},
     'sensors.joint_position_resolution: must be a non-negative number, got inf'),
    ({'sensors': 'ideal'}, "sensors: must be a mapping, got 'ideal'"),
    # heightfield
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, -2, 2]}]},
     'obstacles[0].cell: required'),
    ({'obstacles': [{'type': 'heightfield', 'seed': -1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, -2, 2], 'cell': 0.1}]},
     'obstacles[0].seed: must be an integer >= 0, got -1'),
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.0,
                     'correlation_length': 0.8, 'extent': [0, 10, -2, 2], 'cell': 0.1}]},
     'obstacles[0].rms_height: must be a positive number, got 0.0'),
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, 2, -2], 'cell': 0.1}]},
     'obstacles[0].extent: needs x_min < x_max and y_min < y_max'),
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, -2], 'cell': 0.1}]},
     'obstacles[0].extent: must be [x_min, x_max, y_min, y_max]'),
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, -2, 'two'], 'cell': 0.1}]},
     "obstacles[0].extent.y_max: must be a finite number, got 'two'"),
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, -2, 2], 'cell': 0.5}]},
     'obstacles[0].cell: must be at most half the correlation_length'),
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, -2, 2], 'cell': 0.1,
                     'blend': 2.5}]}, 'obstacles[0].blend: the edge band on both sides'),
    ({'obstacles': [{'type': 'heightfield', 'seed': 1, 'rms_height': 0.03,
                     'correlation_length': 0.8, 'extent': [0, 10, -2, 2], 'cell': 0.1}] * 2},
     'obstacles[1]: only one heightfield per scenario'),
    # waypoints
    ({'path': {'type': 'waypoints'}}, 'path.points: required'),
    ({'path': {'type': 'waypoints', 'points': [[0, 0]]}},
     'path.points: must be a list of at least 2 [x, y] points'),
    ({'path': {'type': 'waypoints', 'points': [[0, 0], [1, 0, 0]]}},
     'path.points[1]: must be an [x, y] pair'),
    ({'path': {'type': 'waypoints', 'points': [[0, 0], [1, math.nan]]}},
     'path.points[1].y: must be a finite number, got nan'),
    ({'path': {'type': 'waypoints', 'points': [[0, 0], [2, 1], [2, 1]]}},
     'path.points[2]: repeats the point before it (2, 1)'),
    ({'path': {'type': 'waypoints', 'points': [[0, 0], [2, 1]], 'radius': 3}},
     'path: unknown key(s) radius'),
    ({'path': {'type': 'waypoints', 'points': [[0, 0], [2, 1]]}, 'drive': {'linear': 0.0}},
     'drive.linear: is the cruise speed of the waypoints path and must be > 0'),
    # the experiment's mode switches are not the scenario's
    ({'controller': {'roll_compensation': False}}, 'controller.roll_compensation: is a mode '
     'switch the experiment sets per mode'),
    ({'controller': {'kp': 1.0, 'steer_compensation': True}}, 'controller.steer_compensation'),
    ({'controller': {'velocity_scaling': True}}, 'controller.velocity_scaling'),
])
def test_malformed_scenario_names_the_field(data, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert message in str(info.value)


@pytest.mark.parametrize('data, where, key', [
    ({'speed': 1.0}, 'scenario', 'speed'),
    ({'drive': {'linear': 0.1, 'velocity': 2}}, 'drive', 'velocity'),
    ({'ground': {'friction': 1.0, 'mu': 1.0}}, 'ground', 'mu'),
    ({'obstacles': [{'type': 'box', 'x': 1, 'y': 0, 'length': 1, 'width': 1, 'height': 1,
                     'colour': 'red'}]}, 'obstacles[0]', 'colour'),
    ({'obstacles': [{'type': 'box', 'x': 1, 'y': 0, 'length': 1, 'width': 1, 'height': 1,
                     'up_length': 0.3}]}, 'obstacles[0]', 'up_length'),
])
def test_unknown_keys_are_rejected(data, where, key):
    with pytest.raises(ScenarioError, match=r'unknown key\(s\) ' + key) as info:
        parse_scenario(data)
    assert str(info.value).startswith(f'{where}: ')


def test_sensors_default_to_the_realistic_profile_and_overrides_apply():
    assert parse_scenario({}).sensors == Sensors.from_profile('mems_vn100')
    assert parse_scenario({'sensors': {}}).sensors.profile == 'mems_vn100'
    ideal = parse_scenario({'sensors': {'profile': 'ideal'}}).sensors
    assert ideal.is_ideal and all(ideal.figures()[k] == 0.0 for k in SENSOR_KEYS
                                  if k != 'bias_correlation_time')
    tuned = parse_scenario({'sensors': {'imu_orientation_noise': 0.005, 'gyro_bias': 0}})
    assert tuned.sensors.imu_orientation_noise == 0.005 and tuned.sensors.gyro_bias == 0.0
    assert tuned.sensors.imu_orientation_bias == SENSOR_PROFILES['mems_vn100'][
        'imu_orientation_bias']
    assert tuned.sensors.profile == 'mems_vn100'


def test_realistic_profile_figures_are_the_documented_datasheet_class():
    """VN-100 class (docs/plant.md): the figures, in SI units."""
    s = Sensors.from_profile('mems_vn100')
    assert s.imu_orientation_bias == pytest.approx(math.radians(0.5))
    assert s.imu_orientation_noise == pytest.approx(8.73e-4, rel=1e-3)
    assert s.imu_angular_velocity_noise == pytest.approx(3.05e-4, rel=1e-2)
    assert s.gyro_bias == pytest.approx(4.85e-5, rel=1e-2)
    assert s.joint_position_resolution == pytest.approx(2 * math.pi / 16384)
    # smaller than the 0.005 rad the controller must still survive (issue goal)
    assert s.imu_orientation_noise < 0.005


def test_unknown_sensor_key_is_rejected():
    with pytest.raises(ScenarioError, match=r'sensors: unknown key\(s\) imu_noise'):
        parse_scenario({'sensors': {'imu_noise': 0.1}})


def test_heightfield_parses_with_its_blend_default():
    s = parse_scenario({'obstacles': [{'type': 'heightfield', 'seed': 4, 'rms_height': 0.03,
                                       'correlation_length': 0.8, 'extent': [1, 9, -2, 2],
                                       'cell': 0.1}]})
    (field,) = s.obstacles
    assert isinstance(field, Heightfield) and s.heightfield is field
    assert field.extent == (1.0, 9.0, -2.0, 2.0) and field.blend_width == 0.8
    assert parse_scenario({}).heightfield is None


def test_waypoints_are_exposed_in_world_and_odom_frames():
    s = parse_scenario({'start': {'x': 2.0, 'y': 1.0, 'yaw': math.pi},
                        'path': {'type': 'waypoints', 'points': [[2, 1], [0, 1], [0, 3]]},
                        'drive': {'linear': 0.3}})
    assert s.path.type == 'waypoints'
    assert s.waypoints == s.path.points == ((2.0, 1.0), (0.0, 1.0), (0.0, 3.0))
    odom = s.waypoints_in_odom()
    assert odom[0] == pytest.approx((0.0, 0.0)) and odom[1] == pytest.approx((2.0, 0.0))
    assert odom[2] == pytest.approx((2.0, -2.0))
    assert parse_scenario({}).waypoints == ()


def test_rough_scenarios_are_as_the_issue_asks():
    straight = load_scenario(scenario_path('rough_straight'))
    field = straight.heightfield
    assert (field.rms_height, field.correlation_length) == (0.03, 0.8)
    travel = straight.drive.linear * straight.drive.duration
    assert travel >= 20.0 and straight.path.type == 'straight'
    # ends with the rear wheels (0.6 m behind the body) past the field
    assert travel - 0.6 > field.extent[1] + 1.0
    arc = load_scenario(scenario_path('rough_arc'))
    assert arc.path.radius == 6.0
    assert arc.drive.linear / arc.drive.angular == pytest.approx(6.0, rel=1e-6)
    assert arc.heightfield.rms_height == 0.03 and arc.heightfield.correlation_length == 0.8
    assert arc.heightfield.seed == field.seed


def test_rough_course_has_turns_the_passive_steer_can_round_and_obstacles_on_both_sides():
    s = load_scenario(scenario_path('rough_course'))
    points = np.array(s.waypoints)
    legs = np.diff(points, axis=0)
    assert np.linalg.norm(legs, axis=1).sum() >= 20.0
    headings = np.arctan2(legs[:, 1], legs[:, 0])
    turns = np.diff(headings)
    # Turns: runs of same-signed vertex turns (a corner rounded by an arc is several vertices).
    runs, total = [], 0.0
    for turn in turns:
        if total and np.sign(turn) != np.sign(total):
            runs.append(total)
            total = 0.0
        total += turn
    runs.append(total)
    assert np.count_nonzero(np.abs(runs) > 0.1) >= 2
    # Every corner (sharp, or rounded by an arc of R = 2 m: the follower's vertex check, within
    # half of each segment, gives 1.9 m there) needs >= 1.5 m, well above the passive 0.6 m.
    points_ok, reason = check_path(points.tolist(), min_turn_radius=1.5)
    assert points_ok is not None, reason
    assert s.heightfield is not None
    sides = set()
    for obstacle in s.obstacles:
        if isinstance(obstacle, (Ramp, Bump)):
            # on a leg along +x: left or right of it
            y = obstacle.lateral_position(1.0)
            (leg_y,) = [a[1] for a, b in zip(points[:-1], points[1:])
                        if a[1] == b[1] and a[0] <= obstacle.x <= b[0]]
            assert abs(y - leg_y) == pytest.approx(0.5)  # under a wheel track
            sides.add('left' if y > leg_y else 'right')
    assert sides == {'left', 'right'}
    assert s.drive.linear > 0


def test_shipped_names_and_share_paths_resolve(tmp_path, monkeypatch):
    assert resolve_scenario('ramp_left') == scenario_path('ramp_left')
    assert resolve_scenario('ramp_left.yaml') == scenario_path('ramp_left')
    monkeypatch.chdir(tmp_path)  # not in the source tree: found in the package share
    assert resolve_scenario('config/scenarios/flat.yaml') == scenario_path('flat')
    mine = tmp_path / 'mine.yaml'
    mine.write_text('{}\n')
    assert resolve_scenario('mine.yaml').resolve() == mine.resolve()
    with pytest.raises(ScenarioError) as info:
        resolve_scenario('ramp_middle')
    message = str(info.value)
    assert 'ramp_middle: scenario file not found' in message
    assert 'config/scenarios/ramp_middle.yaml' in message
    assert 'ramp_left' in message  # lists what is shipped


def test_missing_file_is_a_clear_error(tmp_path):
    missing = tmp_path / 'nope.yaml'
    with pytest.raises(ScenarioError, match='scenario file not found') as info:
        load_scenario(missing)
    assert str(missing) in str(info.value)


def test_file_errors_carry_the_file_name_and_the_field(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('obstacles:\n  - {type: ramp, x: 1, side: right, up_length: 0.5,\n'
                    '     down_length: 0.5, height: -0.2}\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f'{path}: obstacles[0].height: must be a positive number, got -0.2'


def test_invalid_yaml_is_a_clear_error(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('drive: {linear: 0.1\n')
    with pytest.raises(ScenarioError, match='not valid YAML'):
        load_scenario(path)


def test_a_top_level_list_is_rejected(tmp_path):
    path = tmp_path / 'list.yaml'
    path.write_text('- 1\n- 2\n')
    with pytest.raises(ScenarioError, match='must be a mapping'):
        load_scenario(path)
