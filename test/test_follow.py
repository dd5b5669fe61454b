"""Path following on the controller's own odometry: ``rough_course`` in the follow modes.

``duaxel_path_follower`` drives the scenario's waypoints on the controller's ``odom`` (3D
kinematic odometry, realistic ``mems_vn100`` sensors), through the plant in lockstep; the ground
truth only judges. The figures come from the library loop (the nodes' runtimes without a
middleware: the same figures to the bit, ``test_library_loop.py``); determinism is checked over
ROS. The figures of seeds 0-4 were measured once (``duaxel_experiment --scenario
rough_course --modes follow-on,follow-off --seeds 5``) and the worst seed is run here; the
thresholds are the goals of the issue, not the measured values.
"""

import math

import numpy as np
import pytest

from duaxel_control.geometry import Geometry
from duaxel_control.odometry import Odometry3D, OdometryConfig
from duaxel_control.parameters import SHARED_WITH_CONTROLLER
from duaxel_control.sim.closed_loop import ClosedLoop
from duaxel_control.sim.library_loop import LibraryLoop
from duaxel_control.sim.modes import controller_values, follower_values
from duaxel_control.sim.run import FOLLOW_STANDSTILL, run_scenario, waypoints_of
from duaxel_control.sim.metrics import summarise
from duaxel_control.resources import scenario_path
from duaxel_control.sim.scenario import load_scenario

pytestmark = [pytest.mark.sim, pytest.mark.usefixtures('closed_loop_on_shared_context')]

#: The worst of seeds 0-4 in follow-on (largest cross-track RMS and max; its final position
#: error is 0.13 cm under seed 1's). Measured (realistic sensors, roll and pitch from the gyro and
#: accelerometer, the controller holding the wheels for its 10 s start-up gyro calibration, the z
#: gyro bias tracked from the wheels where their disagreement could be a bias, the follower
#: aiming along the heading the controller steers, braking to stop at the goal, the follower at
#: its own 20 Hz), seed: cross-track RMS / max / final position error [cm]; 3D odometry drift /
#: x-y only / planar baseline [% of distance]; follow-off's RMS / max / final:
#:   0: 0.96 / 3.15 / 1.19; 0.06 / 0.05 / 2.23      off: 1.17 / 3.22 / 1.60
#:   1: 1.32 / 3.45 / 3.37; 0.13 / 0.13 / 2.29      off: 1.31 / 3.52 / 3.52
#:   2: 1.69 / 3.97 / 3.24; 0.12 / 0.12 / 2.28      off: 1.93 / 4.07 / 3.37
#:   3: 0.93 / 2.97 / 0.77; 0.05 / 0.03 / 2.20      off: 1.19 / 3.02 / 1.59
#:   4: 0.99 / 2.92 / 1.68; 0.07 / 0.07 / 2.22      off: 1.20 / 2.97 / 1.75
#: Means ON 1.18 / 3.29 / 2.05 cm, OFF 1.36 / 3.36 / 2.37 cm (RMS over the drive): ON is
#: better on the max and the final error at every seed and on the RMS at four of five (seed 1,
#: by 0.01 cm, where both modes' odometry loses 0.28 deg of heading: the wheels' wander on rough
#: ground, followed by the z gyro bias tracking; docs/odometry.md).
WORST_SEED = 2
_RUNS = {}


def course():
    return scenario_path('rough_course')


def run(mode, seed=WORST_SEED, duration=None):
    """One rough_course run on the library loop, cached for the module."""
    key = (mode, seed, duration)
    if key not in _RUNS:
        _RUNS[key] = run_scenario(course(), mode, seed=seed, duration=duration, loop=LibraryLoop)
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
    # It braked to stop at the goal on its odometry (stopping on entering the 5 cm tolerance
    # left it 3.6-3.8 cm short on every seed; now 0.2 cm).
    goal = waypoints_of(load_scenario(course()))[-1]
    assert math.dist((record['odom_x'][-1], record['odom_y'][-1]), goal) < 0.01
    assert summary['cross_track_rms_cm'] <= 5.0
    assert summary['cross_track_max_cm'] <= 15.0
    assert summary['final_position_error_cm'] <= 10.0


def test_the_odometry_drift_goals_hold_on_rough_course():
    summary = figures('follow-on')
    # x-y (the planar baseline's terms): <= 1 % and >= 3x better than the planar baseline.
    assert summary['odom_horizontal_drift_pct'] <= 1.0
    assert summary['planar_odom_drift_pct'] >= 3 * summary['odom_horizontal_drift_pct']
    assert summary['odom_yaw_error_deg'] <= 1.0
    # In 3D the height adds the pitch error times the distance: with the tilt from the gyro and
    # accelerometer (not the AHRS's 0.5-deg-biased orientation) it stays within the goal.
    assert summary['odom_drift_pct'] <= 1.0
    assert summary['planar_odom_drift_pct'] >= 3 * summary['odom_drift_pct']


def test_following_with_compensation_on_ends_nearer_the_path_than_with_it_off():
    on, off = figures('follow-on'), figures('follow-off')
    assert run('follow-off')['goal_reached']
    assert off['cross_track_rms_cm'] <= 5.0 and off['cross_track_max_cm'] <= 15.0
    # At the worst seed ON is ahead on all three (1.69 / 3.97 / 3.24 cm against 1.93 / 4.07 /
    # 3.37; see WORST_SEED).
    assert on['cross_track_rms_cm'] < off['cross_track_rms_cm']
    assert on['cross_track_max_cm'] < off['cross_track_max_cm']
    assert on['final_position_error_cm'] < off['final_position_error_cm']


def test_the_top_down_track_starts_standing_and_the_follower_drives_only_after():
    record = run('follow-on')
    t, x = np.array(record['t']), np.array(record['x'])
    standing = t <= FOLLOW_STANDSTILL
    assert np.ptp(x[standing]) < 0.005          # zero cmd_vel while the gyro bias is learnt
    assert x[t > FOLLOW_STANDSTILL + 5.0][0] > 0.5


def test_the_start_up_standstill_is_one_full_gyro_bias_window():
    # The follow modes stand still for one window of the odometry's start-up calibration (the
    # controller holds the wheels until it completes): the bias is then the plain mean of the
    # window's samples, N / sqrt(2 T) = 1.4e-5 rad/s of a VN-100's white noise at 10 s.
    assert FOLLOW_STANDSTILL == OdometryConfig().gyro_bias_time
    rng = np.random.default_rng(7)
    samples = 4.8e-5 + 3.1e-4 * rng.standard_normal((round(FOLLOW_STANDSTILL * 50) + 1, 3))
    odometry = Odometry3D(Geometry(1.2, 1.0, 0.25, 0.15))
    for gyro in samples:
        state = odometry.update(0.02, (0.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0, tuple(gyro))
    assert state.standing and odometry.calibration.calibrated
    # The first sample has no joint history to tell a standstill: the mean of the others.
    assert state.gyro_bias == pytest.approx(tuple(samples[1:].mean(axis=0)), rel=1e-9)


def test_follow_runs_are_deterministic():
    duration = FOLLOW_STANDSTILL + 4.0
    first = run_scenario(course(), 'follow-on', seed=3, duration=duration)
    second = run_scenario(course(), 'follow-on', seed=3, duration=duration)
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
        assert '/odom' in topics and '/plan' in topics and '/heading_offset' in topics
        assert not any('ground_truth' in topic for topic in topics)
        for name in SHARED_WITH_CONTROLLER:
            assert loop.follower.get_parameter(name).value == \
                loop.controller.get_parameter(name).value, name
        loop.executor.shutdown()


def test_the_loop_steps_the_follower_at_its_own_rate(context):
    # rcl's timer fires one period after it starts (simulated time 0), then each time the clock
    # reaches the next multiple of the period; the loop must do the same, not step the follower
    # every control period, and the controller holds the last cmd_vel in between.
    spec = load_scenario(course())
    values = controller_values(spec, 'follow-on')
    shared = dict(follower_values(values), rate=20.0)
    with ClosedLoop(course(), values, record=False, follower=shared, context=context) as loop:
        follower, controller = loop.follower, loop.controller
        fired, clock_ms = [], []
        for _ in range(50):                                  # 1 s of 50 Hz control periods
            before = follower.commands_published
            clock_ms.append(follower.get_clock().now().nanoseconds / 1e6)
            loop.run_period(follow=True)
            fired.append(follower.commands_published > before)
        loop.executor.shutdown()
    expected = [now >= 50.0 * (1 + sum(fired[:k])) - 1e-6 for k, now in enumerate(clock_ms)]
    assert fired == expected
    assert sum(fired) == 19                                  # 50, 100, ..., 950 ms
    assert controller.input_counts()['cmd_vel'] == 19
    assert controller.steps == 50
