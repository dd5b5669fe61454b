"""The paper's experiment: closed-loop runs, and the command line that runs and tables them.

The runs marked ``sim`` go through ``duaxel_sim`` (pybullet) and ``duaxel_controller`` on one
executor; the runs of a scenario differ only in the controller's switches of their mode. The
thresholds were set from what the physics gives, with margin. The command line's and the
tables' tests (unmarked) replace the closed loop with prepared runs (:func:`fake_runs`), except
one that runs it end to end.
"""

import json
import math
from pathlib import Path
import tempfile

import numpy as np
import pytest
import yaml

from duaxel_control.controller import GroundTilt
from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import contact_heights
from duaxel_control.parameters import controller_parameters
from duaxel_control.resources import share_path
from duaxel_control.ros_conversions import quaternion_to_rpy
from duaxel_control.sim.experiment import main
from duaxel_control.sim.jobs import run_suite
from duaxel_control.sim.report import README_BEGIN, README_END, suite_markdown, update_readme
from duaxel_control.sim.run import run_scenario
from duaxel_control.sim.metrics import summarise
from duaxel_control.sim.scenario import ScenarioError
from duaxel_control.steer_compensation import compensated_steer
from duaxel_control.velocity_scaling import VelocityScaler

# Every loop on the session's rclpy context: nodes come and go, the DDS participant stays.
pytestmark = pytest.mark.usefixtures('closed_loop_on_shared_context')
sim = pytest.mark.sim

_RUNS = {}
_IDEAL = Path(tempfile.mkdtemp(prefix='duaxel_ideal_scenarios_'))


def scenario(name):
    """The shipped scenario with ``sensors: {profile: ideal}``.

    The thresholds below hold for noiseless sensors; ``test_goals_compensation.py`` holds the
    realistic default sensors to the goals.
    """
    path = _IDEAL / f'{name}.yaml'
    if not path.exists():
        data = yaml.safe_load(share_path('config', 'scenarios', f'{name}.yaml').read_text())
        data['sensors'] = {'profile': 'ideal'}
        path.write_text(yaml.safe_dump(data))
    return path


def run(name, compensation, duration=None):
    """One closed-loop run, cached for the test session (each costs 5-20 s of wall time)."""
    key = (name, compensation, duration)
    if key not in _RUNS:
        _RUNS[key] = run_scenario(scenario(name), 'on' if compensation else 'off',
                                  duration=duration)
    return _RUNS[key]


@sim
def test_paper_ramp_compensation_on_beats_off_on_heading_and_drift():
    on, off = summarise(run('ramp_right', True)), summarise(run('ramp_right', False))
    assert on['settled_on_flat_ground'] and off['settled_on_flat_ground']
    # Seed 0: final |yaw - heading| 0.008 deg ON vs 0.609 deg OFF; final lateral offset
    # 0.02 cm ON vs 6.43 cm OFF (and still growing OFF, the rover drives a skewed line).
    assert on['final_heading_error_deg'] < 0.1
    assert off['final_heading_error_deg'] > 0.3
    assert off['final_heading_error_deg'] > 10 * on['final_heading_error_deg']
    assert off['final_lateral_offset_cm'] > 5 * on['final_lateral_offset_cm']
    assert on['final_lateral_offset_cm'] < 1.0
    # The steer angles realign with the heading ON; OFF both Axels point off the path.
    assert on['final_steer_misalignment_deg'] < 0.1
    assert off['final_steer_misalignment_deg'] > 0.3


@sim
def test_paper_ramp_really_rolls_the_front_axel_both_ways():
    record = run('ramp_right', True)
    front_roll = np.array(record['front_roll'])
    # Front-right wheel up first (right side up: negative), then the rear climbs and the front
    # Axel rolls the other way relative to the body: about asin(0.12 / 1.0) = 0.12 rad each.
    assert front_roll.min() < -0.1 and front_roll.max() > 0.1
    assert np.argmin(front_roll) < np.argmax(front_roll)
    # (NaN while the controller holds the wheels for its start-up gyro calibration)
    assert np.nanmax(record['s_comp_front_right']) > 1.01


@sim
def test_flat_ground_compensation_is_inert():
    on, off = run('flat', True, duration=20.0), run('flat', False, duration=20.0)
    for key in ('x', 'y', 'yaw', 'steer_rear', 'steer_front'):
        np.testing.assert_allclose(on[key], off[key], atol=1e-6, err_msg=key)
    scales = np.array(on['s_comp_front_right'])
    assert np.isfinite(scales).sum() >= len(scales) / 2   # NaN only during the start-up hold
    np.testing.assert_allclose(scales[np.isfinite(scales)], 1.0, atol=1e-9)
    assert on['x'][-1] > 0.9  # it did drive: 10 s at 0.1 m/s after the 10 s start-up hold


@sim
def test_left_ramp_is_the_mirror_image_of_the_right_ramp():
    for compensation in (True, False):
        right, left = run('ramp_right', compensation), run('ramp_left', compensation)
        for key, scale in (('heading_error', math.radians(0.05)), ('lateral_offset', 0.005),
                           ('front_roll', 0.005), ('steer_front', math.radians(0.05))):
            mirrored = -np.array(left[key])
            np.testing.assert_allclose(mirrored, right[key], atol=scale, err_msg=key)


@sim
def test_same_seed_gives_the_same_run():
    first = run_scenario(scenario('ramp_right'), 'on', duration=30.0)
    second = run('ramp_right', True)
    n = len(first['t'])
    for key in ('x', 'y', 'yaw', 'front_roll', 'cmd_front_right'):
        assert first[key] == second[key][:n], key


@sim
def test_diagnostics_report_the_library_values_for_the_recorded_states():
    # The replay reads the body tilt from the recorded orientation, so the controller does too
    # here (tilt_source orientation); the fused tilt's wiring is test_controller_node's. It
    # replays the paper's ground reference (the terrain model's is test_terrain_model's), from
    # the first state on (no start-up hold).
    path = _IDEAL / 'ramp_right_orientation_tilt.yaml'
    data = yaml.safe_load(scenario('ramp_right').read_text())
    data['controller'] = {**data.get('controller', {}), 'tilt_source': 'orientation',
                          'ground_reference': 'contacts', 'odom_startup_calibration': False}
    path.write_text(yaml.safe_dump(data))
    record = run_scenario(path, 'on')
    values = controller_parameters()
    geometry = Geometry(values['wheelbase'], values['wheel_separation'],
                        values['wheel_radius'], values['axle_drop'])
    scaler = VelocityScaler(geometry.wheel_radius, max_slope=values['max_terrain_slope'],
                            min_travel=values['slope_min_travel'])
    # Replay Alg. 2 over the states the controller saw, step by step.
    # and the ground-tilt reference the controller subtracts from the IMU tilt.
    expected_scales, previous, ground = {}, None, GroundTilt(
        max_tilt=values['max_terrain_slope'])
    for stamp in sorted(record['joint_states']):
        joints = record['joint_states'][stamp]
        positions = dict(zip(joints.name, joints.position))
        velocities = dict(zip(joints.name, joints.velocity))
        quaternion = record['imu'][stamp].orientation
        tilt, _ = quaternion_to_rpy(quaternion.x, quaternion.y, quaternion.z, quaternion.w)
        wheels = [velocities[name] for name in values['wheel_joints']]
        dt = 1.0 / values['control_rate'] if previous is None else (stamp - previous) / 1e9
        ground_roll, ground_pitch = ground.update(tilt.roll, tilt.pitch,
                                                  positions['front_roll_joint'], dt)
        roll, pitch = tilt.roll - ground_roll, tilt.pitch - ground_pitch
        heights = contact_heights(geometry, roll, pitch, positions['rear_steer_joint'],
                                  positions['front_steer_joint'], positions['front_roll_joint'])
        expected_scales[stamp] = (scaler.update(heights, wheels, dt), roll, pitch, positions)
        previous = stamp

    checked = 0
    for message in record['diagnostics']:
        status = {kv.key: kv.value for kv in message.status[0].values}
        stamp = int(status['step_time_ns']) if 'step_time_ns' in status else None
        if stamp not in expected_scales or status.get('steer_target_front', 'n/a') == 'n/a':
            continue
        scales, roll, pitch, positions = expected_scales[stamp]
        for i, wheel in enumerate(('rear_left', 'rear_right', 'front_left', 'front_right')):
            assert float(status[f's_comp_{wheel}']) == pytest.approx(scales[i], abs=1e-5)
        nominal = (float(status['steer_nominal_rear']), float(status['steer_nominal_front']))
        reference = compensated_steer(geometry, roll, pitch, positions['front_roll_joint'],
                                      nominal)
        assert float(status['steer_target_rear']) == pytest.approx(reference.steer[0], abs=1e-6)
        assert float(status['steer_target_front']) == pytest.approx(reference.steer[1], abs=1e-6)
        assert float(status['heading_offset']) == pytest.approx(reference.heading_offset,
                                                                abs=1e-6)
        checked += 1
    # 2 Hz diagnostics over 80 s; every one of them carries a step we can check.
    assert checked >= 150


@sim
def test_experiment_command_writes_table_figures_and_csv(tmp_path, capsys):
    # End to end through the closed loop, the shortest run: one second, with a bag.
    code = main(['--scenario', 'flat', '--output', str(tmp_path), '--quiet', '--modes', 'on',
                 '--duration', '1'])
    assert code == 0
    for name in ('flat_on.csv', 'summary.md', 'summary.json', 'fig8.png', 'paths.png',
                 'bags/flat_on/metadata.yaml'):
        assert (tmp_path / name).stat().st_size > 0, name
    assert len((tmp_path / 'flat_on.csv').read_text().splitlines()) == 1 + 50
    assert 'final abs(yaw - heading)' in capsys.readouterr().out


def test_experiment_command_names_a_bad_scenario(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: bad\nobstacles: [{type: ramp, height: -1}]\n')
    assert main(['--scenario', str(bad), '--output', str(tmp_path)]) == 2
    assert 'obstacles[0]' in capsys.readouterr().err


def test_suite_skip_names_an_unknown_scenario(tmp_path, capsys):
    assert main(['--suite', '--skip', 'obstacle_course,moon_base', '--output',
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'moon_base' in err and 'obstacle_course' not in err


def test_experiment_command_refuses_an_unknown_mode(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['--modes', 'on,sideways'])
    assert exit_info.value.code == 2
    assert 'steer-only' in capsys.readouterr().err


@pytest.fixture
def fake_runs(monkeypatch):
    """Replace the closed loop of every job with a prepared run; returns the calls made.

    A run of ``periods`` samples (the job's duration at 50 Hz) on a straight line whose final
    heading error is ``0.01 (seed + 1)`` rad (``off``: twice that) and lateral offset ``seed``
    cm, so that means and worst seeds differ. The command line, the jobs, the CSVs, the
    summaries and the tables are the real ones.
    """
    from duaxel_control.sim import jobs
    from duaxel_control.sim.record_row import COLUMNS

    calls = []

    def prepared(path, mode, *, seed, duration, progress=None, bag=None, loop=None):
        calls.append((Path(path).stem, mode, seed, duration, bag))
        periods = round(50 * (duration or 2.0))
        record = {column: [0.0] * periods for column in COLUMNS}
        record['t'] = [k / 50 for k in range(periods)]
        record['x'] = [0.1 * t for t in record['t']]
        record['all_on_ground'] = [1.0] * periods
        record['heading_error'] = [0.01 * (seed + 1) * (2 if mode == 'off' else 1)] * periods
        record['lateral_offset'] = [0.01 * seed] * periods
        if progress is not None:
            progress(periods)
        return record

    monkeypatch.setattr(jobs, 'run_scenario', prepared)
    return calls


def test_single_term_modes_switch_exactly_one_compensation_term(tmp_path, fake_runs):
    assert main(['--scenario', 'flat', '--output', str(tmp_path), '--quiet', '--no-plots',
                 '--modes', 'steer-only,scaling-only', '--duration', '2']) == 0
    assert [call[1] for call in fake_runs] == ['steer-only', 'scaling-only']
    assert (tmp_path / 'flat_steer-only.csv').exists()
    assert (tmp_path / 'flat_scaling-only.csv').exists()


def test_seeds_write_mean_worst_and_per_seed(tmp_path, fake_runs):
    assert main(['--scenario', 'flat', '--output', str(tmp_path), '--quiet', '--no-plots',
                 '--no-bags', '--modes', 'on,off', '--seeds', '2', '--duration', '2']) == 0
    assert sorted((mode, seed) for _, mode, seed, _, _ in fake_runs) == [
        ('off', 0), ('off', 1), ('on', 0), ('on', 1)]
    assert all(bag is None for *_, bag in fake_runs)
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert set(summary) == {'on', 'off'}
    for mode, figures in summary.items():
        assert len(figures['per_seed']) == 2
        for key in ('final_heading_error_deg', 'final_lateral_offset_cm'):
            values = [run[key] for run in figures['per_seed']]
            assert values[0] != values[1]
            assert figures[key] == pytest.approx(sum(values) / 2)
            assert figures[f'{key}_worst'] == max(values)
        for seed in (0, 1):
            csv_lines = (tmp_path / f'flat_{mode}_seed{seed}.csv').read_text().splitlines()
            assert len(csv_lines) == 1 + 100
    assert summary['off']['final_heading_error_deg_worst'] == pytest.approx(math.degrees(0.04))
    assert not (tmp_path / 'bags').exists()
    assert 'mean (worst seed)' in (tmp_path / 'summary.md').read_text()


def test_a_single_seed_keeps_the_plain_summary(tmp_path, fake_runs):
    assert main(['--scenario', 'flat', '--output', str(tmp_path), '--quiet', '--no-plots',
                 '--no-bags', '--modes', 'off', '--seed', '4', '--duration', '1']) == 0
    assert fake_runs == [('flat', 'off', 4, 1.0, None)]
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert 'per_seed' not in summary['off']
    assert summary['off']['settled_on_flat_ground'] is True
    assert summary['off']['final_lateral_offset_cm'] == pytest.approx(4.0)


def test_suite_writes_one_table_and_the_readme_fragment(tmp_path, fake_runs):
    scenarios = [scenario('flat'), scenario('ramp_right')]
    rows = run_suite(tmp_path, scenarios=scenarios, modes=('on', 'off'), seeds=(0,),
                     plots=False, show_progress=False, duration=1.0, bags=False)
    assert [(r['scenario'], r['mode']) for r in rows] == [
        ('flat', 'on'), ('flat', 'off'), ('ramp_right', 'on'), ('ramp_right', 'off')]
    csv_lines = (tmp_path / 'suite.csv').read_text().splitlines()
    assert csv_lines[0].startswith('scenario,mode,seeds,settled,final_heading_error_deg,')
    assert len(csv_lines) == 5
    markdown = (tmp_path / 'suite.md').read_text()
    assert markdown.startswith('| scenario | mode | final heading error [deg], mean / worst')
    for name in ('flat', 'ramp_right'):
        figures = json.loads((tmp_path / name / 'summary.json').read_text())
        assert figures['on']['per_seed'][0]['final_lateral_offset_cm'] == pytest.approx(
            rows[0 if name == 'flat' else 2]['final_lateral_offset_cm'])

    readme = tmp_path / 'README.md'
    readme.write_text(f'# title\n\n{README_BEGIN}\nold table\n{README_END}\n\nmore\n')
    update_readme(readme, suite_markdown(rows))
    text = readme.read_text()
    assert 'old table' not in text and '| ramp_right | compensation OFF |' in text
    assert text.startswith('# title') and text.endswith('more\n')
    readme.write_text('no markers\n')
    with pytest.raises(ValueError, match='add the lines'):
        update_readme(readme, 'table')


def test_seed_and_seeds_are_exclusive_and_checked(capsys):
    for argv in (['--seed', '1', '--seeds', '2'], ['--seeds', '0'], ['--readme', 'README.md']):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2, argv


def test_waypoint_runs_get_the_top_down_figure_and_path_figures(tmp_path):
    from types import SimpleNamespace

    from duaxel_control.sim.record_row import COLUMNS
    from duaxel_control.sim.report import report_scenario
    from duaxel_control.sim.run import waypoints_of

    path = SimpleNamespace(type='waypoints', points=[[0.0, 0.0], [2.0, 0.0]])
    fake = SimpleNamespace(name='fake', description='a waypoint path', path=path, obstacles=[],
                           controller={})
    n = 3
    series = {column: [0.0] * n for column in COLUMNS}
    series.update(x=[0.0, 1.0, 2.0], y=[0.0, 0.01, 0.0], all_on_ground=[1.0] * n,
                  odom_x=[0.0, 1.0, 2.01], odom_y=[0.0, 0.0, 0.0])
    summary = summarise(series, waypoints_of(fake))
    assert summary['cross_track_max_cm'] == pytest.approx(1.0)
    jobs = [dict(mode='follow-on', seed=0), dict(mode='on', seed=0)]
    results = [dict(summary=summary, series=series, bag=None, periods=n)] * 2
    summaries, _, _ = report_scenario(fake, jobs, results, tmp_path, ('follow-on', 'on'),
                                      False, True)
    assert summaries['follow-on']['final_position_error_cm'] == pytest.approx(0.0)
    assert (tmp_path / 'top_down_follow-on.png').stat().st_size > 0
    assert not (tmp_path / 'top_down_on.png').exists()        # no path followed there


def test_a_stalled_run_is_run_again_once_then_fails_naming_it(tmp_path, monkeypatch, capsys):
    from duaxel_control.sim import jobs
    from duaxel_control.sim.closed_loop import LoopStalled
    from duaxel_control.sim.record_row import COLUMNS

    calls = []

    def flaky(*args, **kwargs):
        calls.append(kwargs['seed'])
        if len(calls) == 1 or kwargs['seed'] == 9:
            raise LoopStalled('closed loop stalled waiting for something')
        record = {column: [0.0] for column in COLUMNS}
        record['all_on_ground'] = [1.0]
        return record

    monkeypatch.setattr(jobs, 'run_scenario', flaky)
    job = dict(scenario=str(scenario('flat')), output=str(tmp_path), mode='on', seed=1,
               seeded=False, duration=None, bag=False, periods=1)
    result = jobs.run_job(job)
    assert calls == [1, 1] and result['summary']['settled_on_flat_ground'] is True
    assert 'flat_on: closed loop stalled' in capsys.readouterr().err
    with pytest.raises(LoopStalled, match=r'flat_on_seed9: .* \(2 attempts\)'):
        jobs.run_job(dict(job, seed=9, seeded=True))


def test_the_follow_modes_need_a_waypoints_path(capsys):
    assert main(['--scenario', str(scenario('flat')), '--modes', 'follow-on', '--no-bags',
                 '--no-plots', '--quiet']) == 2
    assert 'need a waypoints path' in capsys.readouterr().err
    with pytest.raises(ScenarioError, match='waypoints'):
        run_scenario(scenario('flat'), 'follow-off')
