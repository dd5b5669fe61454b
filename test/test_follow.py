"""Path following on the controller's own odometry: ``rough_course`` in the follow modes.

``duaxel_path_follower`` drives the scenario's waypoints on the controller's ``odom`` (3D
kinematic odometry, realistic ``mems_vn100`` sensors), through the plant in lockstep; the ground
truth only judges. The figures of seeds 0-4 were measured once (``duaxel_experiment --scenario
rough_course --modes follow-on,follow-off --seeds 5``) and the worst seed is run here; the
thresholds are the goals of the issue, not the measured values.
"""

import numpy as np
import pytest

from duaxel_control.sim.closed_loop import (ClosedLoop, controller_values, follower_values,
                                            SHARED_WITH_CONTROLLER)
from duaxel_control.sim.experiment import (FOLLOW_STANDSTILL, run_scenario, waypoints_of)
from duaxel_control.sim.metrics import summarise
from duaxel_control.resources import scenario_path
from duaxel_control.sim.scenario import load_scenario

pytestmark = pytest.mark.usefixtures('closed_loop_on_shared_context')

#: The worst of seeds 0-4 in follow-on (largest cross-track RMS, max and final position error).
#: Measured (realistic sensors, tilt from gyro + accelerometer; follow-on, then follow-off),
#: seed: cross-track RMS / max / final position error [cm]; 3D odometry drift / x-y only /
#: planar baseline [% of distance]:
#:   0: 1.05 / 2.43 / 3.70; 0.08 / 0.07 / 2.63      off: 1.57 / 3.52 / 3.88
#:   1: 1.18 / 3.58 / 4.14; 0.05 / 0.02 / 2.65      off: 1.55 / 4.22 / 5.08
#:   2: 1.56 / 3.79 / 4.39; 0.14 / 0.13 / 2.61      off: 4.17 / 8.72 / 9.10
#:   3: 2.71 / 5.99 / 6.13; 0.22 / 0.22 / 2.61      off: 5.33 / 11.64 / 11.75
#:   4: 1.89 / 4.23 / 5.81; 0.16 / 0.15 / 2.76      off: 3.50 / 8.34 / 9.09
#: Means: ON 1.68 / 4.00 / 4.83 cm, OFF 3.22 / 7.29 / 7.78 cm.
WORST_SEED = 3
_RUNS = {}


def course():
    return scenario_path('rough_course')


def run(mode, seed=WORST_SEED, duration=None):
    """One rough_course run, cached for the module (a whole course is ~30 s of wall time)."""
    key = (mode, seed, duration)
    if key not in _RUNS:
        _RUNS[key] = run_scenario(course(), mode, seed=seed, duration=duration)
    return _RUNS[key]


def figures(mode, seed=WORST_SEED):
    record = run(mode, seed)
    return summarise(record, waypoints_of(load_scenario(course())))


def test_the_follower_completes_rough_course_within_the_goals_at_the_worst_seed():
    record = run('follow-on')
    summary = figures('follow-on')
    assert record['goal_reached'], 'the follower did not report the goal reached'
    assert summary['settled_on_flat_ground']
    # It stopped before the scenario's duration ran out, at the end of the course.
    assert record['t'][-1] < load_scenario(course()).drive.duration - 1.0
    assert record['x'][-1] > 25.5
    assert summary['cross_track_rms_cm'] <= 5.0
    assert summary['cross_track_max_cm'] <= 15.0
    assert summary['final_position_error_cm'] <= 10.0


def test_the_odometry_drift_goals_hold_on_rough_course():
    summary = figures('follow-on')
    # x-y (the planar baseline's terms): <= 1 % and >= 3x better than the planar baseline.
    assert summary['odom_horizontal_drift_pct'] <= 1.0
    assert summary['planar_odom_drift_pct'] >= 3 * summary['odom_horizontal_drift_pct']
    assert summary['odom_yaw_error_deg'] <= 1.0
    # In 3D the height adds the pitch error times the distance: with the tilt from the
    # accelerometer (not the AHRS's 0.5-deg-biased orientation) it stays within the goal.
    assert summary['odom_drift_pct'] <= 1.0
    assert summary['planar_odom_drift_pct'] >= 3 * summary['odom_drift_pct']


def test_following_with_compensation_on_beats_following_with_it_off():
    on, off = figures('follow-on'), figures('follow-off')
    assert run('follow-off')['goal_reached']
    for name in ('cross_track_rms_cm', 'cross_track_max_cm', 'final_position_error_cm'):
        assert on[name] < off[name], name


def test_the_top_down_track_starts_standing_and_the_follower_drives_only_after():
    record = run('follow-on')
    t, x = np.array(record['t']), np.array(record['x'])
    standing = t <= FOLLOW_STANDSTILL
    assert np.ptp(x[standing]) < 0.005          # zero cmd_vel while the gyro bias is learnt
    assert x[t > FOLLOW_STANDSTILL + 5.0][0] > 0.5


def test_follow_runs_are_deterministic():
    first = run_scenario(course(), 'follow-on', seed=3, duration=6.0)
    second = run_scenario(course(), 'follow-on', seed=3, duration=6.0)
    for column in ('x', 'y', 'yaw', 'odom_x', 'odom_y', 'planar_odom_x', 'cmd_rear_left'):
        assert first[column] == second[column], column
    assert first['x'][-1] > 0.5                 # it did drive after the standstill


def test_the_follower_shares_the_controller_values_and_never_reads_ground_truth(context):
    spec = load_scenario(course())
    values = controller_values(spec, 'follow-on')
    shared = follower_values(values)
    for name in SHARED_WITH_CONTROLLER:
        assert shared[name] == pytest.approx(values[name]), name
    with ClosedLoop(course(), values, record=False, follower=shared, context=context) as loop:
        topics = {sub.topic_name for sub in loop.follower.subscriptions}
        assert '/odom' in topics and '/plan' in topics
        assert not any('ground_truth' in topic for topic in topics)
        for name in SHARED_WITH_CONTROLLER:
            assert loop.follower.get_parameter(name).value == \
                loop.controller.get_parameter(name).value, name
        loop.executor.shutdown()
