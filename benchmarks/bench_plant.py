"""Real-time factor of the pybullet plant alone, and of plant + controller in closed loop.

    scripts/run.sh bench plant [--seconds 60] [--rate 240] [--scenario ramp_right]
                               [--follow-scenario rough_course]

1. Plant alone: drives the scenario's wheel speed (drive.linear / r on all four wheels, open
   loop) for ``--seconds`` of simulated time at ``--rate`` Hz; baseline in the same run: an
   empty pybullet world (a ground plane and gravity) stepped the same number of steps.
2. Closed loop: ``duaxel_sim`` and ``duaxel_controller`` exchanging real ROS topics in lockstep
   (``closed_loop.ClosedLoop``, 50 Hz control), over the same simulated time; its cost is also
   given as a ratio to the plant alone.
3. The experiment's closed loop: the same, recording every topic into a ROS 2 bag (MCAP), as
   each experiment run does; given as a ratio to the closed loop without recording.
4. The floor of any controller over rclpy (:func:`run_message_floor`): the same lockstep
   loop with nodes that compute nothing: the plant steps and reads its joints and base
   state from pybullet (no sensor model), publishes ``joint_states``, ``imu`` and ``/clock``
   as messages, a teleop node ``cmd_vel``, and a node on the simulated clock answers each
   period with a fixed wheel command, an ``odom`` and a ``heading_offset``: the messages of
   a period of the real loop, taken by the same executor. Its cost over the plant alone's is
   the least a controller node of this interface can reach on this machine; the goal's
   budget less that floor is what the sensor model and the controller may spend.
5. Path following on ``--follow-scenario`` (a waypoint course): plant alone, plant + controller
   (teleop twist) and plant + controller + ``duaxel_path_follower`` (the ``follow-on`` mode's
   loop: the 10 s standstill, then the follower's cmd_vel at its own rate), no recording, the
   same simulated time each; the follower loop's cost as ratios to the other two, and where its
   period goes: the physics steps, the follower's step, and the rest (sensor model, controller
   and every message through rclpy). To show why
   the rest is more than the libraries' own benchmarks add up to, the controller's odometry
   updates in that loop are timed, and the same inputs are replayed on a fresh
   ``Odometry3D`` afterwards, alone (the median of each).

The goals (``bench_goals``), ratios of one run: the closed loop at most 3x the plant alone's
cost, on ``--scenario`` and, with the follower, on ``--follow-scenario``. (The follower loop's
older goal, twice the real-time factor it had on a given machine, cannot be measured in one
run; its plant alone costs about twice the ramp's, over a heightfield, so the same bound is
easier there.)

The last line printed is one JSON object with the figures.
"""

import argparse
import json
import math
import os
import time

from bench_goals import Goal, judge, print_verdicts
import pybullet as p

from duaxel_control.sim.plant import DuAxelPlant
from duaxel_control.resources import scenario_path
from duaxel_control.sim.scenario import load_scenario


GOALS = [
    Goal('closed_loop_vs_plant_alone', '<=', 3.0, 'closed loop (plant + controller over ROS) '
         'vs the plant alone', 'x'),
    Goal('follow_vs_plant_alone', '<=', 3.0, 'closed loop with the follower vs the plant alone',
         'x'),
]


def run_empty_world(steps, physics_rate=240.0):
    """Step an empty world (ground plane, gravity) ``steps`` times; return wall seconds."""
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        p.setPhysicsEngineParameter(fixedTimeStep=1.0 / physics_rate, physicsClientId=client)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
        p.createMultiBody(0, plane, physicsClientId=client)
        start = time.perf_counter()
        for _ in range(steps):
            p.stepSimulation(physicsClientId=client)
        return time.perf_counter() - start
    finally:
        p.disconnect(physicsClientId=client)


def run_plant_alone(scenario='ramp_right', sim_seconds=60.0, physics_rate=240.0):
    """Drive the plant open loop for ``sim_seconds``; return the figures as a dict.

    Keys: ``plant_rtf`` (simulated s per wall s), ``plant_wall_s``, ``plant_setup_s``
    (connect, build, settle), ``empty_world_rtf``, ``empty_world_wall_s``, ``rtf_ratio``
    (empty / plant: how much slower the rover makes a step), ``steps``, ``physics_rate``,
    ``sim_seconds``, ``scenario``, ``final_x`` / ``final_y`` / ``final_yaw_deg`` (where the
    open-loop drive ended).
    """
    spec = load_scenario(scenario_path(scenario))
    steps = round(sim_seconds * physics_rate)
    start = time.perf_counter()
    plant = DuAxelPlant(spec, physics_rate=physics_rate)
    setup = time.perf_counter() - start
    try:
        plant.set_wheel_commands([spec.drive.linear / plant.geometry.wheel_radius] * 4)
        start = time.perf_counter()
        plant.step(steps)
        wall = time.perf_counter() - start
        pose = plant.base_pose()
        yaw = plant.roll_pitch_yaw()[2]
    finally:
        plant.close()
    empty_wall = run_empty_world(steps, physics_rate)
    sim = steps / physics_rate
    return {
        'plant_rtf': sim / wall,
        'plant_wall_s': wall,
        'plant_setup_s': setup,
        'empty_world_rtf': sim / empty_wall,
        'empty_world_wall_s': empty_wall,
        'rtf_ratio': (sim / empty_wall) / (sim / wall),
        'steps': steps,
        'physics_rate': physics_rate,
        'sim_seconds': sim,
        'scenario': scenario,
        'final_x': float(pose.position[0]),
        'final_y': float(pose.position[1]),
        'final_yaw_deg': math.degrees(yaw),
    }


def run_recorded(scenario='ramp_right', sim_seconds=60.0, physics_rate=240.0):
    """The experiment's run (every topic into a bag, in a temporary folder); figures as a dict.

    Keys: ``recorded_rtf``, ``recorded_wall_s`` (setup included, as the experiment pays it),
    ``bag_mb``, ``bag_messages``.
    """
    import tempfile
    from pathlib import Path

    from duaxel_control.sim.run import run_scenario

    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / 'bag'
        start = time.perf_counter()
        record = run_scenario(scenario_path(scenario), 'on', physics_rate=physics_rate,
                              duration=sim_seconds, bag=bag)
        wall = time.perf_counter() - start
        size = sum(f.stat().st_size for f in bag.iterdir())
    return {
        'recorded_rtf': sim_seconds / wall,
        'recorded_wall_s': wall,
        'bag_mb': size / 1e6,
        'bag_messages': sum(record['message_counts'].values()),
    }


class _Stopwatch:
    """Total wall time spent in ``owner.name(...)`` while installed (an instance attribute).

    ``keep=True`` also keeps each call's positional arguments and duration (``calls``).
    """

    def __init__(self, owner, name, keep=False):
        self.seconds = 0.0
        self.calls = []
        method = getattr(owner, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                self.seconds += elapsed
                if keep:
                    self.calls.append((args, elapsed))
        setattr(owner, name, timed)


def _odometry_in_and_out_of_loop(odometry, calls):
    """Median update (us) of ``calls`` as timed in the loop, and replayed on a fresh copy."""
    import numpy as np

    from duaxel_control.odometry import Odometry3D

    fresh = Odometry3D(odometry.geometry, odometry.config)
    replayed = []
    for args, _ in calls:
        start = time.perf_counter()
        fresh.update(*args)
        replayed.append(time.perf_counter() - start)
    return (float(np.median([elapsed for _, elapsed in calls])) * 1e6,
            float(np.median(replayed)) * 1e6)


def run_closed_loop(scenario='ramp_right', sim_seconds=60.0, physics_rate=240.0, follow=False):
    """Plant + controller nodes over real topics, lockstep, no recording; figures as a dict.

    ``follow``: with ``duaxel_path_follower`` on the scenario's waypoints (mode ``follow-on``,
    the experiment's standstill first). Keys: ``closed_loop_rtf``, ``closed_loop_wall_s``,
    ``closed_loop_setup_s``, ``control_periods``, ``control_rate``,
    ``period_wall_ms_median``/``_p99``, ``period_cpu_ms_mean`` (the process's CPU time per
    period: on a shared machine the wall figures also count the time others had the CPU), and
    with ``follow`` ``follower_status`` (its last), ``odometry_update_in_loop_us`` and
    ``odometry_update_replayed_us`` (medians; see the module docstring);
    ``physics_ms_per_period`` (the plant's physics steps), ``follower_step_ms_per_period`` and
    ``other_ms_per_period`` (everything else: sensor model, controller, rclpy), means over the
    periods.
    """
    import numpy as np
    import rclpy  # noqa: F401  (the ROS part only when asked for)

    from duaxel_control.sim.closed_loop import ClosedLoop
    from duaxel_control.sim.modes import controller_values, follower_values
    from duaxel_control.sim.run import FOLLOW_STANDSTILL

    path = scenario_path(scenario)
    spec = load_scenario(path)
    values = controller_values(spec, 'follow-on' if follow else 'on')
    follower = (dict(follower_values(values), cruise_speed=float(spec.drive.linear))
                if follow else None)
    start = time.perf_counter()
    loop = ClosedLoop(path, values, physics_rate=physics_rate, record=False, follower=follower)
    setup = time.perf_counter() - start
    try:
        drive = loop.scenario.drive
        periods = round(sim_seconds * loop.control_rate)
        standing = round(FOLLOW_STANDSTILL * loop.control_rate) if follow else 0
        samples = np.empty(periods)
        physics = _Stopwatch(loop.sim.plant, 'step')
        follower_step = _Stopwatch(loop.follower, 'step') if follow else None
        odometry = loop.controller.runtime.odometry     # the controller's Odometry3D
        odometry_updates = _Stopwatch(odometry, 'update', keep=True) if follow else None
        cpu_start = time.process_time()
        start = time.perf_counter()
        for k in range(periods):
            tick = time.perf_counter()
            if k < standing or not follow:
                loop.run_period(drive.linear if not follow else 0.0,
                                drive.angular if not follow else 0.0)
            else:
                loop.run_period(follow=True)
            samples[k] = time.perf_counter() - tick
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu_start
    finally:
        loop.executor.shutdown()
        loop.close()
    extra = {}
    if follow:
        in_loop, alone = _odometry_in_and_out_of_loop(odometry, odometry_updates.calls)
        extra = {'follower_status': loop.follower.last_command.status,
                 'odometry_update_in_loop_us': in_loop, 'odometry_update_replayed_us': alone}
    physics_ms = physics.seconds / periods * 1e3
    follower_ms = follower_step.seconds / periods * 1e3 if follow else 0.0
    return {
        'physics_ms_per_period': physics_ms,
        'follower_step_ms_per_period': follower_ms,
        'other_ms_per_period': wall / periods * 1e3 - physics_ms - follower_ms,
        **extra,
        'closed_loop_rtf': periods / loop.control_rate / wall,
        'closed_loop_wall_s': wall,
        'closed_loop_setup_s': setup,
        'control_periods': periods,
        'control_rate': loop.control_rate,
        'period_wall_ms_median': float(np.median(samples) * 1e3),
        'period_wall_ms_p99': float(np.percentile(samples, 99) * 1e3),
        'period_cpu_ms_mean': cpu / periods * 1e3,
    }


def run_message_floor(scenario='ramp_right', sim_seconds=60.0, physics_rate=240.0,
                      control_rate=50.0):
    """The closed loop's messages and physics with nodes that compute nothing; a dict.

    Keys: ``floor_rtf``, ``floor_wall_s``, ``floor_ms_per_period``, ``floor_physics_ms_per_period``
    (the plant's physics steps and its pybullet reads) and ``floor_messages_ms_per_period``
    (the rest: building, publishing, taking and dispatching the period's seven messages).
    """
    import rclpy
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64, Float64MultiArray

    from duaxel_control.interface import COMMAND_TOPIC, HEADING_OFFSET_TOPIC
    from duaxel_control.sim.closed_loop import events_executor
    from duaxel_control.sim.lockstep import period_steps

    spec = load_scenario(scenario_path(scenario))
    plant = DuAxelPlant(spec, physics_rate=physics_rate)
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = []

    def node(name, sim_time=False):
        nodes.append(rclpy.create_node(
            name, context=context, start_parameter_services=False, parameter_overrides=[
                Parameter('start_type_description_service', value=False),
                Parameter('use_sim_time', value=sim_time)]))
        return nodes[-1]

    executor = None
    try:
        sim, controller, teleop = node('floor_sim'), node('floor_controller', True), node(
            'floor_teleop')
        received = {'joint_states': 0, 'imu': 0, 'cmd_vel': 0, 'command': 0}

        def count(key):
            def on_message(_msg):
                received[key] += 1
            return on_message

        wheel_speed = spec.drive.linear / plant.geometry.wheel_radius
        joints_pub = sim.create_publisher(JointState, 'joint_states', 10)
        imu_pub = sim.create_publisher(Imu, 'imu', 10)
        clock_pub = sim.create_publisher(Clock, '/clock', 10)

        def on_command(msg):
            received['command'] += 1
            plant.set_wheel_commands(msg.data)
        sim.create_subscription(Float64MultiArray, COMMAND_TOPIC, on_command, 10)
        twist_pub = teleop.create_publisher(Twist, 'cmd_vel', 10)
        for msg_type, topic in ((JointState, 'joint_states'), (Imu, 'imu'), (Twist, 'cmd_vel')):
            controller.create_subscription(msg_type, topic, count(topic), 10)
        command_pub = controller.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10)
        odom_pub = controller.create_publisher(Odometry, 'odom', 10)
        offset_pub = controller.create_publisher(Float64, HEADING_OFFSET_TOPIC, 10)
        command, odom, offset = Float64MultiArray(data=[wheel_speed] * 4), Odometry(), Float64()

        def control():
            command_pub.publish(command)
            odom_pub.publish(odom)
            offset_pub.publish(offset)
        controller.create_timer(1.0 / control_rate, control, clock=controller.get_clock())
        executor = events_executor(context)
        for each in nodes:
            executor.add_node(each)

        def spin_until(done, what):
            deadline = time.monotonic() + 10.0
            while not done():
                if time.monotonic() > deadline:
                    raise RuntimeError(f'message floor stalled waiting for {what}')
                executor.spin_once(timeout_sec=0.05)

        spin_until(lambda: min(joints_pub.get_subscription_count(),
                               imu_pub.get_subscription_count(),
                               twist_pub.get_subscription_count(),
                               command_pub.get_subscription_count(),
                               clock_pub.get_subscription_count()) >= 1, 'discovery')
        joints, imu, twist, clock = JointState(), Imu(), Twist(), Clock()
        twist.linear.x, twist.angular.z = float(spec.drive.linear), float(spec.drive.angular)
        periods = round(sim_seconds * control_rate)
        physics = 0.0
        start = time.perf_counter()
        for k in range(periods):
            tick = time.perf_counter()
            plant.step(period_steps(k, physics_rate, control_rate))
            names, positions, velocities = plant.joint_state()
            pose = plant.base_pose()
            physics += time.perf_counter() - tick
            stamp_ns = round(plant.time * 1e9)
            clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
            joints.header.stamp = imu.header.stamp = clock.clock
            joints.name, joints.position, joints.velocity = names, positions.tolist(), \
                velocities.tolist()
            o = imu.orientation
            o.x, o.y, o.z, o.w = map(float, pose.orientation_xyzw)
            a = imu.angular_velocity
            a.x, a.y, a.z = map(float, pose.angular_velocity)
            before = dict(received)
            twist_pub.publish(twist)
            joints_pub.publish(joints)
            imu_pub.publish(imu)
            spin_until(lambda: all(received[key] > before[key]
                                   for key in ('joint_states', 'imu', 'cmd_vel')), 'the inputs')
            clock_pub.publish(clock)
            spin_until(lambda: received['command'] > before['command'], 'the command')
        wall = time.perf_counter() - start
    finally:
        if executor is not None:
            executor.shutdown()
        for each in reversed(nodes):
            each.destroy_node()
        rclpy.try_shutdown(context=context)
        plant.close()
    return {
        'floor_rtf': periods / control_rate / wall,
        'floor_wall_s': wall,
        'floor_ms_per_period': wall / periods * 1e3,
        'floor_physics_ms_per_period': physics / periods * 1e3,
        'floor_messages_ms_per_period': (wall - physics) / periods * 1e3,
    }


def run_follow(scenario='rough_course', sim_seconds=60.0, physics_rate=240.0):
    """Plant alone, plant + controller, plant + controller + follower on one waypoint course.

    Keys: ``follow_scenario``, ``follow_plant_rtf``, ``follow_controller_rtf``, ``follow_rtf``,
    ``follow_wall_s``, ``follow_period_wall_ms_median``/``_p99``, ``follow_period_cpu_ms_mean``,
    ``follow_status``, ``follow_odometry_update_in_loop_us``/``_replayed_us``,
    ``follow_vs_plant_alone`` (plant RTF / follower-loop RTF) and ``follow_vs_controller_loop``.
    """
    plant = run_plant_alone(scenario, sim_seconds, physics_rate)
    controller = run_closed_loop(scenario, sim_seconds, physics_rate)
    follow = run_closed_loop(scenario, sim_seconds, physics_rate, follow=True)
    return {
        'follow_scenario': scenario,
        'follow_plant_rtf': plant['plant_rtf'],
        'follow_controller_rtf': controller['closed_loop_rtf'],
        'follow_rtf': follow['closed_loop_rtf'],
        'follow_wall_s': follow['closed_loop_wall_s'],
        'follow_period_wall_ms_median': follow['period_wall_ms_median'],
        'follow_period_wall_ms_p99': follow['period_wall_ms_p99'],
        'follow_period_cpu_ms_mean': follow['period_cpu_ms_mean'],
        'follow_status': follow['follower_status'],
        'follow_physics_ms_per_period': follow['physics_ms_per_period'],
        'follow_follower_step_ms_per_period': follow['follower_step_ms_per_period'],
        'follow_other_ms_per_period': follow['other_ms_per_period'],
        'follow_controller_other_ms_per_period': controller['other_ms_per_period'],
        'follow_odometry_update_in_loop_us': follow['odometry_update_in_loop_us'],
        'follow_odometry_update_replayed_us': follow['odometry_update_replayed_us'],
        'follow_vs_plant_alone': plant['plant_rtf'] / follow['closed_loop_rtf'],
        'follow_vs_controller_loop': controller['closed_loop_rtf'] / follow['closed_loop_rtf'],
    }


def main():
    """Parse the arguments, run the benchmark, print a summary and the JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0, help='simulated seconds')
    parser.add_argument('--rate', type=float, default=240.0, help='physics rate [Hz]')
    parser.add_argument('--scenario', default='ramp_right', help='shipped scenario name')
    parser.add_argument('--follow-scenario', default='rough_course',
                        help='shipped waypoint scenario of the path-following loop')
    args = parser.parse_args()
    figures = run_plant_alone(args.scenario, args.seconds, args.rate)
    figures.update(run_closed_loop(args.scenario, args.seconds, args.rate))
    figures['closed_loop_vs_plant_alone'] = figures['plant_rtf'] / figures['closed_loop_rtf']
    figures.update(run_message_floor(args.scenario, args.seconds, args.rate,
                                     figures['control_rate']))
    figures['floor_vs_plant_alone'] = figures['plant_rtf'] / figures['floor_rtf']
    figures.update(run_recorded(args.scenario, args.seconds, args.rate))
    figures['recorded_vs_closed_loop'] = figures['closed_loop_rtf'] / figures['recorded_rtf']
    figures.update(run_follow(args.follow_scenario, args.seconds, args.rate))
    figures['goals'], figures['goals_met'] = judge(figures, GOALS)
    # The machine's load over the last minute (runnable processes): wall figures need it.
    figures['load_average_1min'] = os.getloadavg()[0]
    print(f"plant alone   : {figures['sim_seconds']:.0f} s simulated ({figures['steps']} steps at "
          f"{figures['physics_rate']:g} Hz) in {figures['plant_wall_s']:.2f} s wall -> "
          f"real-time factor {figures['plant_rtf']:.1f} (setup {figures['plant_setup_s']:.2f} s)")
    print(f"empty world   : same steps in {figures['empty_world_wall_s']:.2f} s wall -> "
          f"real-time factor {figures['empty_world_rtf']:.1f}")
    print(f"ratio         : the rover makes a step {figures['rtf_ratio']:.1f}x slower than an "
          'empty world')
    print(f"open-loop end : x = {figures['final_x']:.3f} m, y = {figures['final_y']:+.3f} m, "
          f"yaw = {figures['final_yaw_deg']:+.2f} deg")
    print(f"closed loop   : {figures['control_periods']} control periods at "
          f"{figures['control_rate']:g} Hz over ROS topics in {figures['closed_loop_wall_s']:.2f} s"
          f" wall -> real-time factor {figures['closed_loop_rtf']:.1f} (median period "
          f"{figures['period_wall_ms_median']:.2f} ms, p99 {figures['period_wall_ms_p99']:.2f} ms;"
          f" {figures['closed_loop_vs_plant_alone']:.1f}x the plant-alone cost)")
    plant_ms = 1e3 / figures['control_rate'] / figures['plant_rtf']
    print(f"message floor : nodes that compute nothing, the same messages and physics: "
          f"{figures['floor_ms_per_period']:.2f} ms a period (physics and pybullet reads "
          f"{figures['floor_physics_ms_per_period']:.2f}, messages "
          f"{figures['floor_messages_ms_per_period']:.2f}) -> "
          f"{figures['floor_vs_plant_alone']:.1f}x the plant-alone cost; 3x leaves "
          f"{3 * plant_ms - figures['floor_ms_per_period']:.2f} ms a period for the sensor "
          f"model and the controller (the loop spends "
          f"{figures['period_wall_ms_median'] - figures['floor_ms_per_period']:.2f} ms)")
    print(f"experiment run: recording every topic into a bag ({figures['bag_messages']} messages, "
          f"{figures['bag_mb']:.1f} MB) -> real-time factor {figures['recorded_rtf']:.1f}, setup "
          f"included ({figures['recorded_vs_closed_loop']:.2f}x the closed-loop cost)")
    name = figures['follow_scenario']
    print(f"{name}: plant alone real-time factor {figures['follow_plant_rtf']:.1f}, "
          f"plant + controller {figures['follow_controller_rtf']:.1f}, plant + controller + "
          f"follower {figures['follow_rtf']:.1f} (median period "
          f"{figures['follow_period_wall_ms_median']:.2f} ms, CPU "
          f"{figures['follow_period_cpu_ms_mean']:.2f} ms per period; "
          f"{figures['follow_vs_plant_alone']:.1f}x the plant-alone cost, "
          f"{figures['follow_vs_controller_loop']:.2f}x the plant + controller cost; "
          f"follower {figures['follow_status']})")
    period_ms = 1e3 / figures['control_rate']
    print(f"{name} follower loop, mean period {period_ms / figures['follow_rtf']:.2f} ms: "
          f"physics {figures['follow_physics_ms_per_period']:.2f}, follower step "
          f"{figures['follow_follower_step_ms_per_period']:.2f}, the rest (sensor model, "
          f"controller, rclpy messages) {figures['follow_other_ms_per_period']:.2f} ms "
          f"({figures['follow_controller_other_ms_per_period']:.2f} without the follower); "
          f"3x the plant alone needs "
          f"{3 * period_ms / figures['follow_plant_rtf']:.2f} ms")
    in_loop, alone = (figures['follow_odometry_update_in_loop_us'],
                      figures['follow_odometry_update_replayed_us'])
    print(f'{name} odometry update: {in_loop:.1f} us median in that loop, {alone:.1f} us for '
          f'the same inputs replayed alone ({in_loop / alone:.1f}x: code that runs once per '
          'period, between the physics and rclpy, runs with cold caches)')
    print_verdicts(figures['goals'], GOALS)
    print(f"goals {'met' if figures['goals_met'] else 'NOT met'} (load average "
          f"{figures['load_average_1min']:.2f})")
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
