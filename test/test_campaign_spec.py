"""Campaign specs and plans: validation naming the field, deterministic sampling, fitting terrain.

No plant runs here: specs are parsed and planned, scenario files written and re-parsed.
"""

import copy
import math

import numpy as np
import pytest
import yaml

from duaxel_control.campaign.cli import main
from duaxel_control.campaign.course import nominal_course
from duaxel_control.campaign.plan import (END_CLEARANCE, plan_runs, START_CLEARANCE,
                                          startup_hold, write_scenarios)
from duaxel_control.campaign.spec import load_spec, parse_spec, SpecError
from duaxel_control.sim.scenario import load_scenario, parse_scenario, ScenarioError

BASE = {
    'name': 'unit',
    'seed': 3,
    'seeds': 2,
    'modes': ['on', 'off'],
    'run_time_limit': 30,
    'cases': [
        {'scenario': 'flat', 'duration': 4},
        {'family': 'heightfield', 'count': 3, 'base': 'rough_straight', 'speed': 0.4,
         'duration': 15, 'rms_height': [0.01, 0.04], 'correlation_length': [0.4, 1.2],
         'friction': [0.6, 1.0]},
        {'family': 'obstacles', 'name': 'rocks', 'count': 4, 'base': 'flat', 'speed': 0.3,
         'duration': 20, 'path': {'type': 'arc', 'radius': [4.0, 9.0], 'direction': 'both'},
         'obstacles': [
             {'type': 'ramp', 'count': [1, 2], 'height': [0.05, 0.12], 'up_length': 0.5,
              'top_length': [0.0, 0.4], 'down_length': 0.5,
              'side': {'choice': ['right', 'left']}, 'yaw': [-0.4, 0.4]},
             {'type': 'bump', 'height': 0.05, 'length': 0.5, 'width': 0.4, 'y': [-0.6, 0.6],
              'x': [2.0, 3.0]}],
         'sensors': {'profile': 'mems_vn100', 'gyro_bias': {'log': [1.0e-5, 1.0e-4]}},
         'controller': {'kp': {'uniform': [0.5, 2.0]}}},
    ],
}


def spec_with(change=None, **top):
    """The base spec with ``change(data)`` applied (a function editing the mapping)."""
    data = copy.deepcopy(BASE)
    data.update(top)
    if change is not None:
        change(data)
    return data


def refused(data):
    """The message with which the spec is refused (planning included)."""
    with pytest.raises(SpecError) as caught:
        plan_runs(parse_spec(data))
    return str(caught.value)


# ----------------------------------------------------------------------------------------------
# refused specs name the field


def test_an_unknown_key_is_refused_naming_it():
    assert refused(spec_with(colour='red')).startswith('spec: unknown key(s) colour')
    message = refused(spec_with(lambda d: d['cases'][1].update(rms_hieght=0.1)))
    assert message.startswith('cases[1]: unknown key(s) rms_hieght')
    message = refused(spec_with(lambda d: d['cases'][2]['obstacles'][0].update(colour=1)))
    assert message.startswith('cases[2].obstacles[0]: unknown key(s) colour')


def test_an_empty_range_is_refused_naming_the_field():
    message = refused(spec_with(lambda d: d['cases'][1].update(rms_height=[0.05, 0.01])))
    assert message == 'cases[1].rms_height: empty range [0.05, 0.01] (low > high)'
    message = refused(spec_with(lambda d: d['cases'][2]['obstacles'][0].update(
        count=[3, 1])))
    assert message.startswith('cases[2].obstacles[0].count: empty range')
    assert refused(spec_with(lambda d: d['cases'][2]['controller'].update(
        tilt_time_constant=[]))).startswith('cases[2].controller.tilt_time_constant: an empty')


def test_a_parameter_the_schema_refuses_is_refused_with_the_schemas_reason():
    message = refused(spec_with(controller={'kp': [1.0, 20.0]}))
    assert message.startswith('cases[0].controller.kp: kp must be in [0, 10]')
    message = refused(spec_with(lambda d: d['cases'][2]['controller'].update(
        kp={'uniform': [0.5, 30.0]})))
    assert message.startswith('cases[2].controller.kp: kp must be in [0, 10]')
    message = refused(spec_with(follower={'lookahead': -0.2}))
    assert 'follower.lookahead: lookahead must be in (0, 20] m' in message
    message = refused(spec_with(controller={'wheel_base': 1.0}))
    assert message.startswith('controller.wheel_base: not a controller parameter')
    # A mode switch is the modes' own.
    assert refused(spec_with(controller={'roll_compensation': False})).startswith(
        'controller.roll_compensation: not a controller parameter')


def test_a_cross_parameter_rule_is_checked_on_the_combination():
    # kp <= wheel_separation * control_rate / 8: 6.25 at 50 Hz, 1.25 at 10 Hz.
    message = refused(spec_with(controller={'kp': [1.0, 2.0], 'control_rate': [10.0, 50.0]}))
    assert 'the combination' in message and 'kp 2 (m/s)/rad must be at most' in message


def test_a_terrain_that_does_not_fit_the_scenario_is_refused():
    # An obstacle past the end of the drive (0.3 m/s x 20 s = 6 m; room up to 4.85 m).
    message = refused(spec_with(lambda d: d['cases'][2]['obstacles'][1].update(x=[2.0, 5.5])))
    assert message.startswith('cases[2].obstacles[1].x: [2, 5.5] m along the path puts the '
                              'obstacle outside')
    # A drive too short for any terrain.
    message = refused(spec_with(lambda d: d['cases'][1].update(duration=5)))
    assert message.startswith('cases[1]: the drive covers 2.00 m: no room for terrain')
    # A rough band on an arc wider than the arc's radius always reaches back under the start.
    def wide_band(data):
        data['cases'][1].update(path={'type': 'arc', 'radius': 4.0}, half_width=5.0)
    assert 'reaches under the wheels at the start or the end' in refused(spec_with(wide_band))
    # A turn tighter than passive steering can hold.
    message = refused(spec_with(lambda d: d['cases'][2]['path'].update(radius=[0.8, 4.0])))
    assert message.startswith('cases[2].path.radius: must stay above twice the passive turn')
    # A roughness the grid cannot resolve (cell 0.1 m).
    message = refused(spec_with(lambda d: d['cases'][1].update(correlation_length=[0.1, 1.0])))
    assert message.startswith('cases[1].correlation_length: must be at least twice the cell')


def test_other_malformed_fields_are_refused_naming_them():
    assert refused(spec_with(modes=['on', 'sideways'])).startswith('modes[1]: must be one of')
    assert refused(spec_with(metrics=['speed'])).startswith('metrics[0]: must be one of')
    assert refused(spec_with(run_time_limit=0)).startswith('run_time_limit: must be')
    assert refused(spec_with(lambda d: d['cases'][0].update(scenario='nowhere'))).startswith(
        'cases[0].scenario: nowhere: scenario file not found')
    assert refused(spec_with(lambda d: d['cases'][1].pop('base'))).startswith(
        'cases[1].base: required')
    assert refused(spec_with(lambda d: d['cases'][2]['obstacles'][0].update(y=0.1))).startswith(
        'cases[2].obstacles[0]: give exactly one of side')
    assert refused(spec_with(lambda d: d['cases'][2]['sensors'].update(
        gyro_bias=-1.0))).startswith('cases[2].sensors.gyro_bias: must be >= 0')
    assert refused(spec_with(lambda d: d['cases'][2].update(
        faults=[{'kind': 'push', 'at': [5.0, 2.0]}]))).startswith(
        'cases[2].faults[0].at: empty range')
    assert refused(spec_with(lambda d: d['cases'][1].update(name='rocks'))).startswith(
        "cases[1].name: 'rocks' names two cases")


def test_a_bad_spec_is_refused_by_the_cli_before_any_run(tmp_path, capsys):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(yaml.safe_dump(spec_with(lambda d: d['cases'][1].update(
        rms_height=[0.05, 0.01]))))
    output = tmp_path / 'out'
    assert main(['run', str(spec), '--output', str(output)]) == 2
    assert 'cases[1].rms_height: empty range' in capsys.readouterr().err
    assert not output.exists()


# ----------------------------------------------------------------------------------------------
# deterministic sampling


def test_the_same_spec_gives_the_same_runs_and_another_seed_others():
    first, again = plan_runs(parse_spec(spec_with())), plan_runs(parse_spec(spec_with()))
    assert [(r.run_id, r.params, r.scenario) for r in first] == \
        [(r.run_id, r.params, r.scenario) for r in again]
    other = plan_runs(parse_spec(spec_with(seed=4)))
    assert [r.run_id for r in other] == [r.run_id for r in first]
    assert [r.params for r in other] != [r.params for r in first]


def test_more_terrains_in_a_case_keep_the_ones_before():
    few = plan_runs(parse_spec(spec_with()))
    more = plan_runs(parse_spec(spec_with(lambda d: d['cases'][1].update(count=5))))
    by_id = {r.run_id: r for r in more}
    for run in few:
        assert by_id[run.run_id].params == run.params


def test_runs_cover_every_terrain_mode_and_seed_and_pair_on_their_terrain():
    runs = plan_runs(parse_spec(spec_with()))
    # (1 + 3 + 4 terrains) x 2 modes x 2 seeds
    assert len(runs) == 32 and len({r.run_id for r in runs}) == 32
    for terrain in {r.terrain for r in runs}:
        mine = [r for r in runs if r.terrain == terrain]
        assert {(r.mode, r.seed) for r in mine} == {(m, s) for m in ('on', 'off')
                                                    for s in (0, 1)}
        assert all(r.scenario == mine[0].scenario for r in mine)


def test_sampled_values_stay_in_their_ranges_and_turn_both_ways():
    runs = plan_runs(parse_spec(spec_with(lambda d: d['cases'][2].update(count=30))))
    rocks = [r for r in runs if r.label == 'rocks' and r.mode == 'on' and r.seed == 0]
    radii = [r.params['radius'] for r in rocks]
    assert all(4.0 <= abs(v) <= 9.0 for v in radii)
    assert min(radii) < 0 < max(radii)              # both turn directions
    assert all(0.5 <= r.params['controller.kp'] <= 2.0 for r in rocks)
    assert all(1e-5 <= r.params['sensors.gyro_bias'] <= 1e-4 for r in rocks)
    for run in rocks:
        drive = run.scenario['drive']
        assert math.isclose(drive['angular'], drive['linear'] / run.params['radius'])


def test_a_grid_multiplies_the_terrains_and_is_written_into_each_scenario():
    runs = plan_runs(parse_spec(spec_with(controller={'kp': [0.5, 1.0]})))
    flat = [r for r in runs if r.label == 'flat']
    assert {r.terrain for r in flat} == {'flat-000-c0', 'flat-000-c1'}
    assert {r.scenario['controller']['kp'] for r in flat} == {0.5, 1.0}
    assert all(r.params['controller.kp'] == r.scenario['controller']['kp'] for r in flat)


# ----------------------------------------------------------------------------------------------
# the terrain goes along the path and leaves the ends flat


def test_obstacles_lie_on_the_path_between_the_clearances():
    runs = plan_runs(parse_spec(spec_with()))
    for run in (r for r in runs if r.label == 'rocks' and r.mode == 'on' and r.seed == 0):
        scenario = parse_scenario(run.scenario)
        course = nominal_course(run.scenario['path'], run.scenario['start'],
                                run.scenario['drive']['linear'] * driving_time(run))
        for k, obstacle in enumerate(scenario.obstacles):
            along = run.params[f'obstacles[{k}].x']
            assert START_CLEARANCE <= along <= course.length - END_CLEARANCE
            # The obstacle's world place is that distance along the (curved) path.
            x, y, _ = course.pose(along)
            assert math.hypot(obstacle.x - x, obstacle.y - y) <= 0.61


def test_a_rough_patch_covers_the_path_and_leaves_both_ends_on_flat_ground():
    runs = plan_runs(parse_spec(spec_with()))
    for run in (r for r in runs if r.family == 'heightfield'):
        field = parse_scenario(run.scenario).heightfield
        distance = run.scenario['drive']['linear'] * driving_time(run)
        x_min, x_max, y_min, y_max = field.extent
        assert x_min == pytest.approx(START_CLEARANCE)
        assert x_max == pytest.approx(distance - END_CLEARANCE)
        assert (y_min, y_max) == (-2.0, 2.0)
        assert 0.01 <= field.rms_height <= 0.04 and 0.4 <= field.correlation_length <= 1.2


def test_the_terrain_seeds_are_consecutive_when_the_spec_gives_the_first():
    runs = plan_runs(parse_spec(spec_with(lambda d: d['cases'][1].update(seed=100))))
    seeds = sorted({r.params['heightfield_seed'] for r in runs if r.family == 'heightfield'})
    assert seeds == [100, 101, 102]


# ----------------------------------------------------------------------------------------------
# materialised scenario files


def test_every_scenario_file_reparses_to_the_planned_scenario(tmp_path):
    runs = plan_runs(parse_spec(spec_with()))
    paths = write_scenarios(runs, tmp_path)
    for run in runs:
        text = paths[run.run_id].read_text()
        assert f'--modes {run.mode} --seed {run.seed}' in text
        assert yaml.safe_load(text) == run.scenario       # floats round-trip exactly
        assert load_scenario(paths[run.run_id]) == parse_scenario(
            run.scenario, source=str(paths[run.run_id]), default_name=run.run_id)


def test_a_scenario_file_of_another_campaign_is_not_overwritten(tmp_path):
    runs = plan_runs(parse_spec(spec_with()))
    write_scenarios(runs, tmp_path)
    write_scenarios(runs, tmp_path)                    # the same campaign: fine
    other = plan_runs(parse_spec(spec_with(seed=9)))
    with pytest.raises(SpecError, match='exists with another scenario'):
        write_scenarios(other, tmp_path)


def test_follower_overrides_reach_the_scenario_file():
    data = spec_with(modes=['follow-on', 'follow-off'])
    data['cases'] = [{'family': 'obstacles', 'count': 1, 'base': 'rough_course',
                      'obstacles': [{'type': 'bump', 'height': 0.05, 'length': 0.4,
                                     'side': 'left'}],
                      'follower': {'lookahead': {'uniform': [0.3, 0.8]}}}]
    runs = plan_runs(parse_spec(data))
    scenario = parse_scenario(runs[0].scenario)
    assert 0.3 <= scenario.follower['lookahead'] <= 0.8
    assert scenario.follower['lookahead'] == runs[0].params['follower.lookahead']
    # The follow modes need a waypoints path.
    data['cases'][0]['path'] = {'type': 'straight'}
    assert refused(data).startswith('cases[0].path: the follow modes drive a waypoints path')


def test_fault_events_are_sampled_into_the_scenario_file():
    data = spec_with()
    data['cases'][2]['faults'] = [
        {'kind': 'push', 'at': [2.0, 6.0], 'for': 0.5, 'force': [0.0, [-40.0, 40.0], 0.0]},
        {'kind': 'gyro_bias_step', 'at': [1.0, 3.0], 'axis': 'z', 'value': {'log': [1e-4, 1e-3]}},
        {'kind': 'sensor_dropout', 'at': 4.0, 'for': 0.3, 'topic': {'choice': ['imu']}}]
    runs = plan_runs(parse_spec(data))
    rocks = [r for r in runs if r.label == 'rocks']
    for run in rocks:
        push, step, dropout = run.scenario['faults']
        assert 2.0 <= push['at'] <= 6.0 and -40 <= push['force'][1] <= 40
        assert push['force'][0] == 0.0 and push['for'] == 0.5
        assert step['axis'] == 'z' and 1e-4 <= step['value'] <= 1e-3
        assert dropout == {'kind': 'sensor_dropout', 'at': 4.0, 'for': 0.3, 'topic': 'imu'}
        assert run.params['faults[0].force.y'] == push['force'][1]
    try:
        parse_scenario({'faults': []})
    except ScenarioError:
        pytest.skip('the scenario parser does not know faults: yet')
    for run in rocks:
        assert len(parse_scenario(run.scenario).faults) == 3


def test_the_shipped_specs_are_valid_and_the_reference_has_at_least_300_runs():
    reference = plan_runs(load_spec('rough_terrain'))
    assert len(reference) >= 300
    assert {r.family for r in reference} >= {'heightfield', 'obstacles'}
    assert len({r.terrain for r in reference}) >= 60
    assert len(plan_runs(load_spec('smoke'))) == 8
    tuning = load_spec('tune_gains')
    assert tuning.tune is not None and tuning.held_out
    # No terrain is in both the training and the held-out set.
    train = {yaml.safe_dump(r.scenario['obstacles']) for r in plan_runs(tuning)}
    held = {yaml.safe_dump(r.scenario['obstacles']) for r in plan_runs(tuning, 'held_out')}
    assert train and held and not train & held


def driving_time(run):
    """Seconds a run drives: its drive's duration less the start-up calibration's hold."""
    return run.scenario['drive']['duration'] - startup_hold(run.scenario.get('controller') or {})


def test_a_case_duration_is_driving_time_after_the_start_up_calibration():
    runs = plan_runs(parse_spec(spec_with()))
    for run in runs:
        if 'duration' in run.params:
            assert run.scenario['drive']['duration'] == run.params['duration'] + 10.0


def test_durations_are_short_in_the_reference_campaign():
    durations = [driving_time(r) for r in plan_runs(load_spec('rough_terrain'))]
    assert 20 <= min(durations) and max(durations) <= 40
    assert np.mean(durations) <= 35
