"""Pure pursuit with the passive-steering limits, on a simulated rover with a lagging steer.

The rover model: a unicycle whose curvature follows the commanded one through a first-order lag
of the steer's time constant tau = d / (2 Kp) (the follower's own assumption), integrated with
small steps. The pose fed back is the true one (odometry error is not the follower's business).
All of the turn rate lags here; on the rover the wheel differential's feedforward acts at once,
so the rover is better damped than this model (docs/odometry.md has the closed-loop figures).
"""

import dataclasses
import math
import re

import pytest

from duaxel_control.path_follower import FollowerConfig, PathFollower
from duaxel_control.path_plan import check_path

CONFIG = FollowerConfig(kp=0.5)           # tau = 1 s: a rover that settles in a metre or so
DT = 0.02


def simulate(follower, pose, steps, tau=None, odom_age=0.0, outliers=None):
    """Run the follower on a lagging unicycle; returns the commands and the poses.

    ``outliers``: ``{step: (x, y)}``, positions the odometry reports instead of the truth.
    """
    tau = follower.config.steer_time_constant if tau is None else tau
    x, y, yaw = pose
    curvature = 0.0
    commands, poses = [], []
    for k in range(steps):
        seen = (x, y) if outliers is None or k not in outliers else outliers[k]
        command = follower.step((*seen, yaw), odom_age, 0.0, DT)
        commands.append(command)
        if command.linear:
            curvature += (command.angular / command.linear - curvature) * DT / tau
        x += command.linear * math.cos(yaw) * DT
        y += command.linear * math.sin(yaw) * DT
        yaw += command.linear * curvature * DT
        poses.append((x, y, yaw))
        if command.status != 'following':
            break
    return commands, poses


def distance_to_polyline(point, path):
    best = math.inf
    for (ax, ay), (bx, by) in zip(path, path[1:]):
        ux, uy = bx - ax, by - ay
        t = max(0.0, min(1.0, ((point[0] - ax) * ux + (point[1] - ay) * uy) / (ux * ux + uy * uy)))
        best = min(best, math.hypot(point[0] - ax - t * ux, point[1] - ay - t * uy))
    return best


def circle(radius, spacing=0.05, turns=1.0, centre=(0.0, None)):
    """Waypoints of a CCW circle starting at the origin heading +x, centre (0, radius)."""
    count = round(2 * math.pi * radius * turns / spacing)
    return [(radius * math.sin(k * spacing / radius),
             radius - radius * math.cos(k * spacing / radius)) for k in range(count + 1)]


# --- geometry of the limits ---------------------------------------------------------------
def test_the_passive_limit_and_settling_time_come_from_the_controller_parameters():
    config = FollowerConfig()        # config/duaxel_controller.yaml: L 1.2, max steer 0.785
    assert config.min_turn_radius == pytest.approx(1.2 / (2 * math.tan(0.785)))
    assert config.steer_time_constant == pytest.approx(1.0 / (2 * 1.0))    # d / (2 Kp) = 0.5 s
    assert config.lookahead_distance(0.3) == pytest.approx(0.4 + 0.5 * 0.3 * 0.5)


# --- tracking -----------------------------------------------------------------------------
def test_a_straight_line_is_joined_from_an_offset_and_the_rover_stops_at_its_end():
    follower = PathFollower(CONFIG)
    assert follower.set_path([(0.0, 0.0), (12.0, 0.0)]) is None
    commands, poses = simulate(follower, (0.0, 0.5, 0.0), 3000)
    errors = [c.cross_track_error for c in commands]
    assert errors[0] == pytest.approx(0.5)
    assert min(errors) > -0.1                         # overshoot < 20 % despite the steer lag
    assert all(abs(c.cross_track_error) < 0.005      # on the line within 2/3 of it
               for c, pose in zip(commands, poses) if pose[0] > 8.0)
    last = commands[-1]
    assert last.status == 'goal_reached' and (last.linear, last.angular) == (0.0, 0.0)
    assert 'goal reached' in last.message and last.progress == 1.0
    assert math.hypot(poses[-1][0] - 12.0, poses[-1][1]) <= CONFIG.goal_tolerance + 0.01
    # Braking into the goal: the last driving commands are slower than cruise.
    assert commands[-2].linear < CONFIG.cruise_speed
    again = follower.step(poses[-1])
    assert again.status == 'goal_reached' and again.linear == 0.0


def test_a_circle_is_tracked_with_its_own_curvature_once_settled():
    radius = 3.0
    follower = PathFollower(CONFIG)
    assert follower.set_path(circle(radius, turns=0.9)) is None
    commands, poses = simulate(follower, (0.0, 0.0, 0.0), 20000)
    assert commands[-1].status == 'goal_reached'
    settled = [c for c in commands if 0.3 < c.progress < 0.7]
    assert max(abs(c.cross_track_error) for c in settled) < 0.01
    mean_curvature = sum(c.curvature for c in settled) / len(settled)
    assert mean_curvature == pytest.approx(1 / radius, rel=0.01)
    # Slower than cruise where the lateral acceleration limit binds: V^2 / R <= a_lat.
    assert settled[0].linear == pytest.approx(
        min(CONFIG.cruise_speed, math.sqrt(CONFIG.max_lateral_acceleration * radius)),
        rel=0.02)


def test_no_command_is_tighter_than_the_passive_limit():
    follower = PathFollower(dataclasses.replace(CONFIG, max_cross_track=5.0))
    follower.set_path([(0.0, 0.0), (10.0, 0.0)])
    # Turned to face away from the path while following it, 2 m beside it (a plan that starts
    # behind the rover is refused), the pursuit wants to turn on the spot: it is held at
    # R_min.
    assert follower.step((1.0, 2.0, 0.0)).status == 'following'
    commands, _ = simulate(follower, (1.0, 2.0, math.pi / 2), 600)
    limit = 1 / CONFIG.min_turn_radius
    curvatures = [c.angular / c.linear for c in commands if c.linear]
    assert max(abs(k) for k in curvatures) == pytest.approx(limit)
    assert all(abs(k) <= limit * (1 + 1e-12) for k in curvatures)
    assert all(c.linear >= CONFIG.min_speed for c in commands if c.status == 'following')


def test_the_lookahead_grows_with_the_steer_settling_time():
    sluggish = FollowerConfig(kp=0.1)
    brisk = FollowerConfig(kp=1.0)
    assert sluggish.lookahead_distance(0.3) > brisk.lookahead_distance(0.3)
    for config, expected in ((sluggish, 0.4 + 0.5 * 0.3 * 5.0), (brisk, 0.4 + 0.5 * 0.3 * 0.5)):
        follower = PathFollower(config)
        follower.set_path([(0.0, 0.0), (20.0, 0.0)])
        command = follower.step((0.0, 0.0, 0.0))
        assert command.goal_point == pytest.approx((expected, 0.0))


def test_passing_the_end_beside_the_goal_stops_and_says_so():
    follower = PathFollower(CONFIG)
    follower.set_path([(0.0, 0.0), (3.0, 0.0)])
    command = follower.step((3.5, 0.5, 0.0))
    assert command.status == 'ended' and (command.linear, command.angular) == (0.0, 0.0)
    assert 'passed the end of the path 0.707 m from the last waypoint' in command.message
    assert follower.step((2.0, 0.0, 0.0)).status == 'ended'     # until a new plan arrives
    follower.set_path([(0.0, 0.0), (3.0, 0.0)])
    assert follower.step((2.0, 0.0, 0.0)).status == 'following'


def test_the_rover_brakes_to_stop_at_the_goal_not_on_entering_the_tolerance():
    follower = PathFollower(CONFIG)
    follower.set_path([(0.0, 0.0), (4.0, 0.0)])
    # Within goal_tolerance but short of the end: it goes on, on the braking profile.
    short = 0.8 * CONFIG.goal_tolerance
    inside = follower.step((4.0 - short, 0.0, 0.0))
    assert inside.status == 'following'
    assert inside.linear == pytest.approx(
        max(CONFIG.min_speed, math.sqrt(2 * CONFIG.approach_deceleration * short)))
    follower.set_path([(0.0, 0.0), (4.0, 0.0)])
    commands, poses = simulate(follower, (0.0, 0.0, 0.0), 5000)
    assert commands[-1].status == 'goal_reached'
    # At rest at the goal: its last step is at most min_speed DT past it.
    assert 0.0 <= poses[-1][0] - 4.0 <= CONFIG.min_speed * DT + 1e-9
    assert commands[-2].linear == pytest.approx(CONFIG.min_speed)
    # Close to the goal the goal point stays a lookahead ahead, on the last segment's line
    # extended: 1 cm off the line, 2 cm short of the end, the turn is gentle (pursuing the
    # waypoint itself would be 2 y / |g|^2 = 40 1/m, the passive limit).
    follower.set_path([(0.0, 0.0), (4.0, 0.0)])
    close = follower.step((3.98, -0.01, 0.0))
    lookahead = CONFIG.lookahead_distance(CONFIG.cruise_speed)
    assert close.goal_point == pytest.approx((3.98 + lookahead, 0.0))
    assert 0.0 < close.curvature < 2 * 0.01 / lookahead ** 2 * 1.01
    # Beside the goal within the tolerance, at the end of the path: reached, not ended.
    follower.set_path([(0.0, 0.0), (4.0, 0.0)])
    beside = follower.step((4.0, 0.6 * CONFIG.goal_tolerance, 0.0))
    assert beside.status == 'goal_reached' and beside.linear == 0.0


def test_a_single_waypoint_is_a_goal_to_drive_to():
    follower = PathFollower(CONFIG)
    follower.set_path([(4.0, 0.0)])
    commands, poses = simulate(follower, (0.0, 0.0, 0.0), 2000)
    assert commands[-1].status == 'goal_reached'
    assert math.hypot(poses[-1][0] - 4.0, poses[-1][1]) <= CONFIG.goal_tolerance + 0.01


# --- field events ---------------------------------------------------------------------------
THREE_LEGS = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)]


def test_one_odometry_outlier_stops_the_rover_with_a_warning_instead_of_skipping_legs():
    # One pose 3 m off, beside the last leg, while on the first: the projection used to
    # latch the last leg, so the rover never reached the first corner, ran across (1.5 m off
    # the path here) and reported the goal reached.
    follower = PathFollower(FollowerConfig())
    assert follower.set_path(THREE_LEGS) is None
    commands, poses = simulate(follower, (0.0, 0.0, 0.0), 20000, outliers={100: (1.0, 3.0)})
    last = commands[-1]
    assert last.status == 'jumped' and (last.linear, last.angular) == (0.0, 0.0)
    assert last.message.startswith('odometry jumped 3.03 m between two steps')
    assert 'send a new plan' in last.message
    assert len(commands) == 101 and poses[-1][0] < 1.0     # stopped where the outlier came
    # Until a new plan arrives.
    assert follower.step((poses[-1][0], 0.0, 0.0), 0.0, 0.0, DT).status == 'jumped'
    assert follower.set_path(THREE_LEGS) is None
    assert follower.step((poses[-1][0], 0.0, 0.0), 0.0, 0.0, DT).status == 'following'


def test_a_rover_pushed_off_the_path_stops_with_an_error_until_a_new_plan():
    # The reported pose slides sideways 2 cm per step (within max_pose_jump: a push, or the
    # odometry drifting away): the rover is stopped at the first step beyond max_cross_track
    # (1 m), and stays stopped until a new plan.
    follower = PathFollower(FollowerConfig())
    assert follower.set_path(THREE_LEGS) is None
    commands = []
    for k in range(200):
        commands.append(follower.step((0.5 + 0.001 * k, -0.02 * k, 0.0), 0.0, 0.0, DT))
        if commands[-1].status != 'following':
            break
    last = commands[-1]
    assert last.status == 'off_path' and (last.linear, last.angular) == (0.0, 0.0)
    assert 1.0 < abs(last.cross_track_error) <= 1.0 + 0.02
    assert max(abs(c.cross_track_error) for c in commands[:-1]) <= 1.0
    assert last.message.startswith('1.02 m off the path (max_cross_track 1 m)')
    assert follower.step((0.6, -0.5, 0.0), 0.0, 0.0, DT).status == 'off_path'
    assert follower.set_path(THREE_LEGS) is None
    assert follower.step((0.6, -0.5, 0.0), 0.0, 0.0, DT).status == 'following'


def test_a_rover_joining_the_path_from_beside_it_is_not_off_it():
    # 0.9 m beside a straight plan (within max_cross_track): joined, and the goal reached.
    follower = PathFollower(FollowerConfig())
    assert follower.set_path([(0.0, 0.0), (12.0, 0.0)]) is None
    commands, _ = simulate(follower, (0.0, 0.9, 0.0), 3000)
    assert commands[-1].status == 'goal_reached'


def test_a_plan_longer_than_max_path_poses_is_refused_with_the_reason():
    follower = PathFollower(FollowerConfig(max_path_poses=100))
    assert follower.set_path([(0.1 * k, 0.0) for k in range(100)]) is None
    reason = follower.set_path([(0.1 * k, 0.0) for k in range(101)])
    assert reason == '101 waypoints, more than max_path_poses 100: split the plan'
    assert follower.path is None


def test_progress_never_runs_ahead_of_what_the_rover_can_have_rolled():
    # The jump and cross-track tests switched off: the same outlier moves the projection by
    # no more than the rover can roll in one step plus the lookahead, and the rover drives
    # every leg.
    follower = PathFollower(FollowerConfig(max_pose_jump=100.0, max_cross_track=100.0))
    assert follower.set_path(THREE_LEGS) is None
    commands, poses = simulate(follower, (0.0, 0.0, 0.0), 20000, outliers={100: (1.0, 3.0)})
    assert commands[-1].status == 'goal_reached'
    assert max(distance_to_polyline(p, follower.path) for p in poses) < 0.03
    assert max(c.progress for c in commands[:150]) < 0.1


def test_a_corner_at_the_passive_limit_is_rounded_and_the_goal_reached():
    # A 90 deg corner whose legs leave exactly the arc of R_min: pursued as a corner, it was cut
    # by 32 cm and the rover passed the end 9 cm beside the goal ('ended'). Rounded when the
    # plan arrives, at the radius that fits (stated), it is driven within 5 cm of the arc and
    # the rover stops at the goal.
    config = FollowerConfig()
    limit = config.min_turn_radius
    follower = PathFollower(config)
    plan = [(0.0, 0.0), (4.0, 0.0), (4.0, 2 * limit)]
    assert follower.set_path(plan) is None
    assert follower.rounded_corners == (pytest.approx((1, limit)),)
    commands, poses = simulate(follower, (0.0, 0.0, 0.0), 20000)
    assert commands[-1].status == 'goal_reached'
    assert math.dist(poses[-1][:2], plan[-1]) <= 0.05
    assert max(distance_to_polyline(p, follower.path) for p in poses) < 0.05
    # The arc is no tighter than the limit anywhere (check_path reads a sampled arc's radius
    # from its chords, R cos(4.7 deg / 2), 0.1 % under the arc's).
    assert check_path(follower.path, min_turn_radius=limit * 0.998)[1] is None


def test_corners_are_rounded_at_the_corner_radius_where_they_leave_room_for_it():
    follower = PathFollower(FollowerConfig(corner_radius=1.0))
    assert follower.set_path(THREE_LEGS) is None
    assert follower.rounded_corners == ((1, 1.0), (2, 1.0))
    path = follower.path
    assert path[0] == THREE_LEGS[0] and path[-1] == THREE_LEGS[-1]
    # The arcs' points lie at R from their centres, (3, 1) and (3, 2).
    arc = [p for p in path if p[0] > 3.0 and 0.0 < p[1] < 1.0]
    assert arc and all(math.dist(p, (3.0, 1.0)) == pytest.approx(1.0) for p in arc)
    # A dense curve's gentle steps are left to the lookahead.
    assert PathFollower(CONFIG).set_path(circle(3.0)) is None


def test_a_plan_that_starts_behind_the_rover_is_refused_with_the_reason():
    # Before: a U-turn at R_min to reach it, 1.24 m off the path. The follower drives forwards
    # only; reversing a passively steered rover along a path is not offered.
    follower = PathFollower(CONFIG)
    assert follower.set_path([(-1.0, 0.0), (-6.0, 0.0)]) is None
    command = follower.step((0.0, 0.0, 0.0))
    assert (command.status, command.linear, command.angular) == ('error', 0.0, 0.0)
    assert command.message.startswith('path refused: the path starts behind the rover')
    assert 'drives forwards only' in command.message
    assert follower.step((0.0, 0.0, 0.0)).status == 'error'          # until a new plan
    assert follower.set_path([(-1.0, 0.0), (-6.0, 0.0)]) is None
    assert follower.step((0.0, 0.0, math.pi)).status == 'following'   # facing it: fine


# --- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize('points, frame, message', [
    ([], 'odom', 'path is empty'),
    ([(0.0, 0.0), (float('nan'), 1.0)], 'odom', r'path waypoint 1 is not finite'),
    ([(0.0, 0.0), (1.0, 0.0)], 'map', "path is in frame 'map', expected 'odom'"),
    ([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 0.0)], 'odom',
     'path waypoints 1 and 2 repeat the same point'),
    ([(0.0, 0.0), (2.0, 0.0), (4.0, 0.0), (4.0, 0.3)], 'odom',
     'corner at waypoint 2 turns 90 deg .* tighter than the passive steering limit R_min = '
     '0.6 m'),
    ([(0.0, 0.0), (2.0, 0.0), (0.0, 0.0)], 'odom', 'corner at waypoint 1 turns 180 deg'),
])
def test_a_bad_path_is_refused_with_its_reason_and_the_rover_stops(points, frame, message):
    follower = PathFollower(CONFIG)
    follower.set_path([(0.0, 0.0), (5.0, 0.0)])
    assert follower.step((0.0, 0.0, 0.0)).linear > 0
    reason = follower.set_path(points, frame)
    assert reason is not None
    command = follower.step((0.0, 0.0, 0.0))
    assert (command.linear, command.angular, command.status) == (0.0, 0.0, 'error')
    assert command.message == f'path refused: {reason}'
    assert re.search(message, reason), reason


def test_a_dense_circle_at_the_passive_limit_is_accepted_and_a_tighter_one_refused():
    limit = CONFIG.min_turn_radius
    assert check_path(circle(limit * 1.01, spacing=0.05), min_turn_radius=limit)[1] is None
    _, reason = check_path(circle(limit * 0.9, spacing=0.05), min_turn_radius=limit)
    assert reason.startswith('corner at waypoint 1 ')


@pytest.mark.parametrize('pose, age, message', [
    ((0.0, 0.0, 0.0), 0.8, 'odometry is stale: 0.80 s old (odom_timeout 0.5 s): stopped'),
    ((0.0, 0.0, 0.0), None, 'no odometry received yet'),
    ((float('nan'), 0.0, 0.0), 0.0, 'odometry pose is not finite'),
    ((0.0, 0.0, float('inf')), 0.0, 'odometry pose is not finite'),
])
def test_stale_or_bad_odometry_stops_the_rover(pose, age, message):
    follower = PathFollower(CONFIG)
    follower.set_path([(0.0, 0.0), (5.0, 0.0)])
    command = follower.step(pose, age)
    assert (command.linear, command.angular, command.status) == (0.0, 0.0, 'error')
    assert message in command.message
    assert follower.step((0.0, 0.0, 0.0), 0.0).status == 'following'    # recovers


def test_a_non_finite_heading_offset_stops_the_rover():
    follower = PathFollower(CONFIG)
    follower.set_path([(0.0, 0.0), (5.0, 0.0)])
    command = follower.step((0.0, 0.0, 0.0), 0.0, float('nan'))
    assert (command.linear, command.angular, command.status) == (0.0, 0.0, 'error')
    assert 'heading offset is not finite' in command.message


# --- the heading the compensated law steers --------------------------------------------------
def crabbing_rover(follower, offset_of, steps, pass_offset):
    """A lagging unicycle that travels along alpha while its body yaw is ``alpha - delta``.

    What steer compensation does when an Axel rolls (path_follower module docstring): the
    Axels keep the ground heading ``alpha``, the body yaw swings by ``-delta(s)`` with the
    distance ``s``. The follower gets the body yaw and, with ``pass_offset``, ``delta``.
    Returns the lateral offsets (m) of the rover from the path, the x axis.
    """
    assert follower.set_path([(0.0, 0.0), (20.0, 0.0)]) is None
    tau = follower.config.steer_time_constant
    x = y = alpha = curvature = s = 0.0
    lateral = []
    for _ in range(steps):
        delta = offset_of(s)
        command = follower.step((x, y, alpha - delta), 0.0, delta if pass_offset else 0.0)
        if command.status != 'following':
            break
        curvature += (command.angular / command.linear - curvature) * DT / tau
        x += command.linear * math.cos(alpha) * DT
        y += command.linear * math.sin(alpha) * DT
        alpha += command.linear * curvature * DT
        s += command.linear * DT
        lateral.append(y)
    return lateral


def test_pursuit_is_on_the_heading_the_controller_steers_not_the_body_yaw():
    # A front roll of +-3.4 deg over 1.6 m of rough ground: delta = (b + r) Phi_f / L, up to
    # 0.02 rad. The rover itself goes straight (its Axels keep the ground heading); only its
    # body yaw swings. Given the offset the follower sees no error and commands none; on the
    # body yaw alone it steers against the swing and leaves the line by centimetres.
    def offset_of(s):
        return 0.02 * math.sin(2 * math.pi * s / 1.6)

    with_offset = crabbing_rover(PathFollower(CONFIG), offset_of, 1500, pass_offset=True)
    without = crabbing_rover(PathFollower(CONFIG), offset_of, 1500, pass_offset=False)
    assert len(with_offset) == len(without) == 1500
    assert max(map(abs, with_offset)) < 1e-9
    assert max(map(abs, without)) > 0.005


def test_the_heading_offset_turns_the_goal_point_as_a_yaw_would():
    follower = PathFollower(CONFIG)
    follower.set_path([(0.0, 0.0), (5.0, 0.0)])
    turned = follower.step((0.1, 0.05, 0.03), 0.0, -0.05)
    follower.set_path([(0.0, 0.0), (5.0, 0.0)])
    yawed = follower.step((0.1, 0.05, -0.02), 0.0)
    assert turned.curvature == pytest.approx(yawed.curvature, rel=1e-12)
    assert turned.curvature != 0.0


def test_no_path_is_idle_and_bad_tuning_is_refused_with_the_reason():
    assert PathFollower(CONFIG).step((0.0, 0.0, 0.0)).status == 'idle'
    with pytest.raises(ValueError, match=r'kp must be in \(0, 10\]'):
        FollowerConfig(kp=0.0)
    with pytest.raises(ValueError, match=r'min_speed must be in \(0, cruise_speed\]'):
        FollowerConfig(cruise_speed=0.1, min_speed=0.2)
    with pytest.raises(ValueError, match='max_steer_angle must be in'):
        FollowerConfig(max_steer_angle=math.pi / 2)


# --- closed loop on the simulator ---------------------------------------------------------
def closed_loop_cross_track(kp, path, goal_tolerance=0.05):
    """Follower on the 3D odometry -> library controller -> pybullet plant (flat scenario).

    Returns the ground-truth cross-track errors to the polyline (m), the last command and the
    final ground-truth position.
    """
    from library_rig import LibraryLoop

    from duaxel_control.odometry import Odometry3D
    from duaxel_control.resources import scenario_path
    from duaxel_control.sim.plant import DuAxelPlant
    from duaxel_control.sim.scenario import load_scenario

    def distance_to_path(point):
        best = math.inf
        for (ax, ay), (bx, by) in zip(path, path[1:]):
            ux, uy = bx - ax, by - ay
            t = max(0.0, min(1.0, ((point[0] - ax) * ux + (point[1] - ay) * uy)
                             / (ux * ux + uy * uy)))
            best = min(best, math.hypot(point[0] - ax - t * ux, point[1] - ay - t * uy))
        return best

    with DuAxelPlant(load_scenario(scenario_path('flat'))) as plant:
        loop = LibraryLoop(plant, kp)
        odometry = Odometry3D(plant.geometry,
                              pose=(*plant.base_pose().position, *plant.roll_pitch_yaw()))
        follower = PathFollower(FollowerConfig(kp=kp, cruise_speed=0.2,
                                               goal_tolerance=goal_tolerance))
        assert follower.set_path(path) is None
        errors = []
        for _ in range(round(200 / loop.dt)):
            reading = loop.read()
            state = odometry.update(*reading.odometry_args())
            command = follower.step((state.x, state.y, state.yaw))
            loop.drive(command.linear, command.angular, reading)
            truth = plant.base_pose().position
            errors.append(distance_to_path(truth))
            if command.status != 'following':
                break
    return errors, command, truth


POLYLINE = [(0.0, 0.0), (3.0, 0.0), (6.0, 1.5), (9.0, 1.5), (12.0, 0.0)]


@pytest.fixture(scope='module')
def polyline_runs():
    """:func:`closed_loop_cross_track` on :data:`POLYLINE` at the shipped Kp 1 and at 0.1, once."""
    return {kp: closed_loop_cross_track(kp, POLYLINE) for kp in (1.0, 0.1)}


def rms(errors):
    return math.sqrt(sum(e * e for e in errors) / len(errors))


@pytest.mark.sim
def test_the_simulated_rover_follows_a_polyline_on_its_own_odometry(polyline_runs):
    # Four 27 deg corners, 13.4 m, realistic sensors, the shipped Kp 1 (tau 0.5 s).
    errors, command, truth = polyline_runs[1.0]
    assert command.status == 'goal_reached'
    assert rms(errors) < 0.015 and max(errors) < 0.05
    assert math.dist(truth[:2], POLYLINE[-1]) < 0.03


@pytest.mark.sim
def test_the_papers_sluggish_gain_tracks_worse_and_says_so_at_the_end(polyline_runs):
    # Kp 0.1 (tau 5 s), the paper's gain: the steer lags every corner; the rover may pass the
    # end beside the goal: 'ended', not 'goal_reached'. The follower says so instead of
    # circling back (no turn tighter than the passive limit).
    errors, command, truth = polyline_runs[0.1]
    fast, _, _ = polyline_runs[1.0]
    assert command.status in ('goal_reached', 'ended') and command.linear == 0.0
    assert rms(errors) > 3 * rms(fast)
    assert rms(errors) < 0.15 and max(errors) < 0.30
