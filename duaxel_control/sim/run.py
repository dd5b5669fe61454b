"""One closed-loop run of a scenario: teleop's twist or the path follower, recorded per period.

:func:`run_scenario` builds a :class:`~duaxel_control.sim.closed_loop.ClosedLoop` for one mode
and seed, drives it for the scenario's duration (the twist of ``drive:``) or, in the follow
modes, stands for :data:`FOLLOW_STANDSTILL` s and then lets ``duaxel_path_follower`` drive the
scenario's waypoints, and returns the record: one row of
:data:`~duaxel_control.sim.record_row.COLUMNS` per control period, the messages received, and
the odometries' tracks in the world frame (:func:`odometry_columns`). A bag of every topic is
written on the way when asked (:class:`~duaxel_control.sim.record.BagWriter`).
"""

from dataclasses import replace
import math
from pathlib import Path

from duaxel_control.odometry import OdometryConfig, PlanarOdometry
from duaxel_control.parameters import CONTROLLER
from duaxel_control.ros_conversions import imu_rates, imu_tilt, quaternion_to_rpy, select_joints
from duaxel_control.sim.closed_loop import ClosedLoop
from duaxel_control.sim.modes import (control_rate_of, controller_values, FOLLOW_MODES,
                                      follower_values)
from duaxel_control.sim.record import BagWriter
from duaxel_control.sim.record_row import COLUMNS
from duaxel_control.sim.scenario import load_scenario, ScenarioError

#: Follow modes: seconds of standstill (zero cmd_vel) before the follower drives, so that the
#: controller's odometry learns the gyro bias (it does only at standstill, docs/odometry.md):
#: one full averaging window, a start-up gyro calibration as a rover does it.
FOLLOW_STANDSTILL = OdometryConfig().gyro_bias_time
#: Follow modes: seconds the follower goes on commanding (zero) after the goal, so the run ends
#: with the rover at rest where it stopped.
FOLLOW_SETTLE = 1.0


def run_scenario(scenario_path, mode='on', *, controller=None, physics_rate=240.0, seed=0,
                 duration=None, progress=None, bag=None, loop=None):
    """Drive one scenario closed-loop in one mode; returns the record, a dict ``column -> list``.

    Args:
        scenario_path: a scenario YAML file.
        mode: a key of :data:`~duaxel_control.sim.modes.MODES` (``'on'``, ``'off'``, ...).
        controller: controller parameter values in place of ``config/duaxel_controller.yaml``
            (the scenario's overrides and the mode's switches still apply on top).
        seed: the plant's noise seed.
        duration: simulated seconds to drive (default: the scenario's ``drive.duration``).
        progress: optional callable ``progress(n_periods)`` called as the run advances.
        bag: optional path of a ROS 2 bag (MCAP) to record every topic of the run into.
        loop: the loop class: :class:`~duaxel_control.sim.closed_loop.ClosedLoop` (the default:
            the nodes over real ROS topics) or
            :class:`~duaxel_control.sim.library_loop.LibraryLoop` (the same logic without a
            middleware, the same figures; it records no bag).

    In the follow modes (:data:`~duaxel_control.sim.modes.FOLLOW_MODES`) the rover stands
    for :data:`FOLLOW_STANDSTILL` s, then ``duaxel_path_follower`` drives the scenario's
    waypoints on the controller's ``odom`` until it reports the goal reached (then
    :data:`FOLLOW_SETTLE` s more) or the duration runs out.

    Besides ``COLUMNS`` the record has ``diagnostics`` (messages), ``joint_states``, ``imu`` and
    ``odom`` (``{stamp_ns: message}``), ``message_counts`` (``{topic: messages received}``),
    ``bag`` (the bag's path or ``None``), the odometries' columns
    (:data:`~duaxel_control.sim.metrics.ODOMETRY_COLUMNS`: the controller's 3D odometry and
    the planar baseline on the same recorded inputs, in the world frame) and, in the follow
    modes, ``goal_reached`` (bool) and ``follow_start`` (the index of the first sample the
    follower drove, after the standstill; the path-following figures start there).
    """
    scenario = load_scenario(scenario_path)
    values = controller_values(scenario, mode, controller)
    follower = None
    if mode in FOLLOW_MODES:
        if waypoints_of(scenario) is None:
            raise ScenarioError(f'{scenario.name}: mode {mode} follows a path of type '
                                f'waypoints; this scenario has a {scenario.path.type} path')
        # drive.linear is the cruise speed of a waypoints path (docs/conventions.md).
        follower = dict(follower_values(values), cruise_speed=float(scenario.drive.linear),
                        **scenario.follower)
    record = {name: [] for name in COLUMNS}
    stamps = []
    loop_class = ClosedLoop if loop is None else loop
    if bag is not None and loop_class is not ClosedLoop:
        raise ValueError('only the ROS loop (ClosedLoop) records a bag')
    with loop_class(scenario_path, values, physics_rate=physics_rate, seed=seed,
                    follower=follower) as loop:
        writer = BagWriter(bag, loop.recorded_topics) if bag is not None else None
        start_z = float(loop.sim.plant.base_pose().position[2])
        try:
            loop.on_message = writer.write if writer is not None else None
            drive = scenario.drive if duration is None else _with_duration(scenario.drive,
                                                                          duration)
            if follower is None:
                _drive(loop, drive, record, progress, stamps)
            else:
                record['goal_reached'] = _follow(loop, drive, record, progress, stamps)
            loop.flush()
        finally:
            loop.on_message = None
            if writer is not None:
                writer.close()
        record['diagnostics'] = loop.diagnostics
        record['joint_states'] = loop.joint_states
        record['imu'] = loop.imu
        record['odom'] = loop.odom
        record['message_counts'] = dict(loop.message_counts)
        record.update(odometry_columns(scenario, values, stamps, loop.odom, loop.joint_states,
                                       loop.imu, start_z))
    record['bag'] = None if bag is None else Path(bag)
    return record


def _with_duration(drive, duration):
    return replace(drive, duration=float(duration))


def _drive(loop, drive, record, progress, stamps):
    periods = round(drive.duration * loop.control_rate)
    for _ in range(periods):
        _keep(loop, loop.run_period(drive.linear, drive.angular), record, progress, stamps)


def _follow(loop, drive, record, progress, stamps):
    """Standstill, then the follower's periods until its goal (+ settling); True if reached."""
    periods = round(drive.duration * loop.control_rate)
    standing = round(FOLLOW_STANDSTILL * loop.control_rate)
    settle = round(FOLLOW_SETTLE * loop.control_rate)
    reached_at = None
    record['follow_start'] = min(standing, periods)
    for k in range(periods):
        stamp = loop.run_period(0.0, 0.0) if k < standing else loop.run_period(follow=True)
        _keep(loop, stamp, record, progress, stamps)
        command = loop.follower.last_command
        if reached_at is None and command is not None and command.status == 'goal_reached':
            reached_at = k
        if reached_at is not None and k >= reached_at + settle:
            break
    if progress is not None:
        progress(periods - len(stamps))     # the periods not needed
    return reached_at is not None


def _keep(loop, stamp, record, progress, stamps):
    row = loop.sample(stamp)
    distance = record['distance'][-1] if record['distance'] else 0.0
    if record['x']:
        distance += math.hypot(row['x'] - record['x'][-1], row['y'] - record['y'][-1])
    row['distance'] = distance
    for name in COLUMNS:
        record[name].append(row[name])
    stamps.append(stamp)
    if progress is not None:
        progress(1)


def odometry_columns(scenario, values, stamps, odom, joint_states, imu, start_z):
    """The 3D odometry's and the planar baseline's track at ``stamps``, in the world frame.

    ``odom``, ``joint_states`` and ``imu`` are the recorded messages (``{stamp_ns: msg}``):
    the controller's ``odom`` of each period (its pose held where a step published none), and
    the planar baseline (:class:`~duaxel_control.odometry.PlanarOdometry`, ros2_controllers'
    diff-drive formulas) integrated here over the same joint_states/imu with the controller's
    dt (the stamp difference; one control period at the first step). The ``odom`` frame is the
    start pose (``scenario.start``, the base's height ``start_z`` m): both tracks are mapped to
    the world with it. Returns the columns of
    :data:`~duaxel_control.sim.metrics.ODOMETRY_COLUMNS` (empty if nothing was recorded).
    """
    if not stamps or not odom or not joint_states:
        return {}
    settings = CONTROLLER.build(values)
    layout = settings.joints
    planar = PlanarOdometry(settings.geometry)
    start = scenario.start
    cos_yaw, sin_yaw = math.cos(start.yaw), math.sin(start.yaw)

    def world(x, y):
        return start.x + cos_yaw * x - sin_yaw * y, start.y + sin_yaw * x + cos_yaw * y

    columns = {name: [] for name in ('odom_x', 'odom_y', 'odom_z', 'odom_yaw', 'planar_odom_x',
                                     'planar_odom_y', 'planar_odom_yaw')}
    estimate = (0.0, 0.0, 0.0, 0.0)
    planar_pose = (0.0, 0.0, 0.0)
    previous = None
    period = 1.0 / control_rate_of(values)
    for stamp in stamps:
        msg = odom.get(stamp)
        if msg is not None:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            tilt, _ = quaternion_to_rpy(q.x, q.y, q.z, q.w)
            estimate = (p.x, p.y, p.z, estimate[3] if tilt is None else tilt.yaw)
        x, y = world(estimate[0], estimate[1])
        columns['odom_x'].append(x)
        columns['odom_y'].append(y)
        columns['odom_z'].append(start_z + estimate[2])
        columns['odom_yaw'].append(estimate[3] + start.yaw)
        dt = period if previous is None else (stamp - previous) / 1e9
        previous = stamp
        joints, reading = joint_states.get(stamp), imu.get(stamp)
        picked, _ = (select_joints(joints.name, joints.position, joints.velocity, layout.names)
                     if joints is not None else (None, None))
        tilt, _ = imu_tilt(reading) if reading is not None else (None, None)
        gyro = imu_rates(reading) if reading is not None else None
        if picked is not None and picked.velocities is not None and tilt is not None \
                and gyro is not None and dt > 0:
            steer_rear, steer_front = layout.steer(picked.positions)
            state = planar.update(dt, layout.wheel_speeds(picked.velocities), steer_rear,
                                  steer_front, layout.front_roll(picked.positions), tilt.roll,
                                  tilt.pitch, gyro)
            planar_pose = (state.x, state.y, state.yaw)
        x, y = world(planar_pose[0], planar_pose[1])
        columns['planar_odom_x'].append(x)
        columns['planar_odom_y'].append(y)
        columns['planar_odom_yaw'].append(planar_pose[2] + start.yaw)
    return columns


def waypoints_of(scenario):
    """The planned path's ``(M, 2)`` vertices when the scenario has a waypoint path, else None."""
    path = scenario.path
    if getattr(path, 'type', None) != 'waypoints':
        return None
    return [list(map(float, point)) for point in path.points]
