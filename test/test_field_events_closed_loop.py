"""Field events in the closed loop through the nodes: plant, controller, follower on ROS topics.

The start-up hold for the gyro calibration, an outlier on ``odom`` under the follower, sustained
turns on loose ground (``loose_loops``) and the open-loop drift on flat ground, with the
realistic ``mems_vn100`` sensors at the worst measured seed. The figures of every seed were
measured once (``duaxel_experiment``, 5 seeds); the thresholds are the goals.
"""

import math

import numpy as np
import pytest

from duaxel_control.resources import scenario_path
from duaxel_control.sim.closed_loop import ClosedLoop
from duaxel_control.sim.library_loop import LibraryLoop
from duaxel_control.sim.modes import controller_values, follower_values
from duaxel_control.sim.run import run_scenario, waypoints_of
from duaxel_control.sim.metrics import summarise
from duaxel_control.sim.scenario import load_scenario

pytestmark = [pytest.mark.sim, pytest.mark.usefixtures('closed_loop_on_shared_context')]

#: loose_loops, follow-on: the worst of seeds 0-4 (largest cross-track figures). Measured:
#: seed: RMS / max / final [cm]; 3D / planar drift [%]; final yaw error [deg]
LOOSE_LOOPS_WORST_SEED = 0
#: flat, on: the seed with the 3D odometry's largest drift relative to the planar one's.
#: Measured, seeds 0-9, 3D / planar drift [% of 6 m]: 0.017 / 0.031, 0.014 / 0.028, 0.032 /
#: 0.045, 0.026 / 0.046, 0.019 / 0.022, 0.022 / 0.058, 0.020 / 0.014, 0.014 / 0.023, 0.023 /
#: 0.043, 0.016 / 0.018 (mean 0.020 / 0.033).
FLAT_WORST_SEED = 6


def test_the_controller_holds_the_wheels_until_its_gyro_is_calibrated(context):
    # teleop sends 0.1 m/s from the first period; the controller holds the wheels (WARN, a
    # countdown) for the 10 s still window the odometry's gyro calibration needs, then drives.
    path = scenario_path('flat')
    values = controller_values(load_scenario(path), 'on')
    with ClosedLoop(path, values, context=context) as loop:
        start = loop.sim.plant.base_pose().position[0]
        moved, statuses = [], []
        for _ in range(round(12.0 * loop.control_rate)):
            loop.run_period(0.1, 0.0)
            moved.append(loop.sim.plant.base_pose().position[0] - start)
            statuses.append(loop.controller.status[1])
        loop.executor.shutdown()
    held = round(9.9 * loop.control_rate)
    assert max(abs(x) for x in moved[:held]) < 2e-3
    assert statuses[round(4.0 * loop.control_rate)].startswith('calibrating gyro: keep still')
    assert statuses[-1] == 'running'
    assert moved[-1] > 0.1                                 # it drove once calibrated


def test_an_outlier_on_odom_stops_the_follower_with_a_warning(context):
    # One odom message 3 m off (a glitch on the wire) while following rough_course: the
    # follower stops the rover with 'jumped' instead of skipping legs.
    from nav_msgs.msg import Odometry
    path = scenario_path('rough_course')
    spec = load_scenario(path)
    values = controller_values(spec, 'follow-on')
    follower = dict(follower_values(values), cruise_speed=float(spec.drive.linear))
    with ClosedLoop(path, values, follower=follower, context=context) as loop:
        glitch = loop.teleop.create_publisher(Odometry, 'odom', 10)
        loop._spin_until(lambda: glitch.get_subscription_count() >= 2, 'the glitch publisher')
        for k in range(round(15.0 * loop.control_rate)):
            loop.run_period(0.0, 0.0) if k < round(10.0 * loop.control_rate) else \
                loop.run_period(follow=True)
        assert loop.follower.last_command.status == 'following'
        x = loop.sim.plant.base_pose().position[0]
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.header.stamp = loop.sim.get_clock().now().to_msg()
        msg.pose.pose.position.x, msg.pose.pose.position.y = x + 0.5, 3.0
        msg.pose.pose.orientation.w = 1.0
        before = loop.follower.odom_received
        glitch.publish(msg)
        loop._spin_until(lambda: loop.follower.odom_received > before, 'the glitch')
        for _ in range(round(3.0 * loop.control_rate)):
            loop.run_period(follow=True)
        last = loop.follower.last_command
        speed = loop.sim.plant.base_pose().linear_velocity
        status = loop.follower.diagnostic_status()
        loop.executor.shutdown()
    assert last.status == 'jumped' and last.message.startswith('odometry jumped 3.')
    assert status.level == b'\x01'                          # WARN
    assert math.hypot(speed[0], speed[1]) < 0.01            # stopped


def loose_loops_figures(mode='follow-on', seed=LOOSE_LOOPS_WORST_SEED):
    path = scenario_path('loose_loops')
    record = run_scenario(path, mode, seed=seed, loop=LibraryLoop)
    return record, summarise(record, waypoints_of(load_scenario(path)))


def test_sustained_turns_on_loose_ground_stay_within_the_rough_course_goals():
    # Two R = 2.5 m loops, 38 m at 0.2 m/s on ground of friction 0.45: the wheels skid in
    # every turn, and the z bias tracking must not follow them.
    record, summary = loose_loops_figures()
    assert record['goal_reached']
    assert summary['cross_track_rms_cm'] <= 5.0
    assert summary['cross_track_max_cm'] <= 15.0
    assert summary['final_position_error_cm'] <= 10.0
    assert summary['odom_drift_pct'] <= 1.0
    assert summary['planar_odom_drift_pct'] >= 3 * summary['odom_drift_pct']


@pytest.mark.xfail(strict=True, reason='at seed 6 the 3D odometry ends 1.2 mm off after 6 m '
                   "(0.020 %), the planar one 0.8 mm (0.014 %): the steer encoders' "
                   'quantisation (14 bit) gives the lateral rows a steady side velocity (0.95 '
                   'mm of y; 0.12 with the true steer angles), and the fused pitch 0.5 mm of '
                   'height; the planar model assumes no side velocity and no height at all')
def test_open_loop_on_flat_ground_the_3d_odometry_drifts_no_more_than_the_planar_one():
    # Before, with no standstill at the start, the uncalibrated gyro bias turned into heading
    # error: 3D drift 0.286 % against 0.036 % for the planar odometry. The start-up hold now
    # calibrates the gyro before the rover moves, and on level ground the body rates are the
    # wheels' (step 2c), so neither the gyro's bias nor its white noise reaches the track:
    # 3D ahead at nine seeds of ten, the mean 0.020 against 0.033 %.
    record = run_scenario(scenario_path('flat'), 'on', seed=FLAT_WORST_SEED, loop=LibraryLoop)
    summary = summarise(record)
    assert np.ptp(np.asarray(record['x'])[:round(9.9 * 50)]) < 2e-3     # the hold
    assert summary['odom_yaw_error_deg'] < 0.05
    assert summary['odom_drift_pct'] <= summary['planar_odom_drift_pct']
