"""The ROS-free loop gives the ROS loop's figures: the same numbers, to the bit, on every path.

Each case drives one scenario with :class:`~duaxel_control.sim.closed_loop.ClosedLoop` (the
nodes over real topics) and with :class:`~duaxel_control.sim.library_loop.LibraryLoop` (their
runtimes without a middleware), the default realistic sensors and the same seed, and compares
every figure of the summary and every column of the record. The cases cover the open-loop
drive with compensation ON and OFF, the path follower on the odometry, and a scenario whose
faults drop the joint states (the controller stops, then drives on) and push the rover.
"""

import math

import pytest
import yaml

from duaxel_control.resources import scenario_path
from duaxel_control.sim.library_loop import LibraryLoop
from duaxel_control.sim.metrics import summarise
from duaxel_control.sim.run import run_scenario, waypoints_of
from duaxel_control.sim.scenario import load_scenario

pytestmark = [pytest.mark.sim, pytest.mark.usefixtures('closed_loop_on_shared_context')]

COMPARED = ('t', 'x', 'y', 'yaw', 'lateral_offset', 'steer_rear', 'steer_front',
            'steer_target_rear', 'steer_target_front', 'cmd_rear_left', 'cmd_front_right',
            'odom_x', 'odom_y', 'odom_yaw', 'planar_odom_x')


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                      and math.isnan(b))


def both_loops(path, mode, duration=None, seed=1):
    results = []
    for loop in (None, LibraryLoop):
        record = run_scenario(path, mode, seed=seed, duration=duration, loop=loop)
        waypoints = waypoints_of(load_scenario(path)) if mode.startswith('follow') else None
        results.append((record, summarise(record, waypoints)))
    return results


def assert_equal_runs(runs):
    (ros, ros_summary), (library, library_summary) = runs
    assert ros_summary.keys() == library_summary.keys()
    for key in ros_summary:
        assert _same(ros_summary[key], library_summary[key]), key
    for column in COMPARED:
        assert len(ros[column]) == len(library[column]) > 0, column
        assert all(_same(a, b) for a, b in zip(ros[column], library[column])), column
    assert ros.get('goal_reached') == library.get('goal_reached')


@pytest.mark.parametrize('name, mode, duration', [
    ('ramp_right', 'on', None),            # the paper's ramp, every compensation term
    ('flat', 'off', 30.0),                 # the 2D law
    ('rough_course', 'follow-on', None),   # the follower on the odometry, to the goal
])
def test_the_library_loop_gives_the_ros_loops_figures_to_the_bit(name, mode, duration):
    assert_equal_runs(both_loops(scenario_path(name), mode, duration))


def test_faults_act_the_same_in_both_loops(tmp_path):
    scenario = yaml.safe_load(scenario_path('flat').read_text())
    scenario['name'] = 'flat_with_faults'
    scenario['drive']['duration'] = 20.0
    scenario['faults'] = [
        {'kind': 'sensor_dropout', 'at': 5.0, 'for': 1.0, 'topic': 'joint_states'},
        {'kind': 'push', 'at': 10.0, 'for': 0.5, 'force': [0.0, 150.0, 0.0]},
        {'kind': 'gyro_bias_step', 'at': 12.0, 'axis': 'z', 'value': 0.001}]
    path = tmp_path / 'flat_with_faults.yaml'
    path.write_text(yaml.safe_dump(scenario))
    runs = both_loops(path, 'on')
    assert_equal_runs(runs)
    record = runs[1][0]
    stopped = [t for t, command in zip(record['t'], record['cmd_rear_left']) if command == 0.0]
    assert any(5.5 <= t <= 6.5 for t in stopped)          # the sensor timeout stopped it
    assert record['cmd_rear_left'][-1] > 0.0              # and it drove on
