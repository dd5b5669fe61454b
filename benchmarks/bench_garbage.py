"""Garbage soak: bursts of garbage at a driving controller, through separate processes.

``scripts/run.sh bench garbage [--duration 600] [--interval 15] [--burst 1.5] [--seed 0]``;
``--garbage SECONDS`` makes the script the garbage publisher (the soak starts it so).

Four processes, the way they run on a rover: the package is built with colcon into a scratch
install space and its executables found through the ament index, as ``ros2 run`` finds them;

- ``duaxel_sim`` free-running in real time on ``obstacle_course`` (``/clock``, ``joint_states``,
  ``imu``), ``duaxel_controller`` on ``/clock`` with the shipped parameters and the scenario's;
- the garbage publisher (this script with ``--garbage``): every ``--interval`` wall seconds a
  burst of ``--burst`` seconds on ``joint_states`` and ``imu`` (one or both, beside the plant's
  good data) and sometimes ``cmd_vel``, at 200 Hz each: values drawn from NaN, +-inf, 1e308,
  1.7e308, subnormals, finite values beyond the sensors' ranges, readings within them, empty
  and duplicate names, wrong array lengths; and invalid parameter sets through the parameter
  services. It prints each burst's wall window (``CLOCK_MONOTONIC``, the same in every
  process);
- this script: teleop (the scenario's 0.1 m/s on ``cmd_vel`` at 10 Hz) and the recorder of
  the wheel commands and of the controller's ``/rosout``.

Printed: the controller alive at the end, the bursts survived, per burst the time from its
start to the first zero command (the stop) and from its end to the first driving command
(driving again on good data), the largest gap between two commands, the non-finite values on
the wire, the refusals logged, the controller's RSS after the first burst and at the end; the
last line on stdout is one JSON object. Run it through ``scripts/run.sh`` (a private DDS domain).
"""

import argparse
import json
import math
import os
from pathlib import Path
import queue
import random
import subprocess
import sys
import tempfile
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'duaxel_control'
SCENARIO = ROOT / 'config' / 'scenarios' / 'obstacle_course.yaml'
JOINTS = ('rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint')
GARBAGE = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7e308, -1.7e308, 5e-324, 1e-300,
           1e160, 1e6, -1e3, 40.0, 2.0)
RATE_HZ = 200.0
#: Invalid parameter sets of a burst (every one must be refused, the values kept).
BAD_PARAMETERS = (('kp', 1.7e308), ('kp', math.nan), ('max_tilt', -1.0), ('kp', 'fast'),
                  ('fault_hold_time', 0.0), ('linear.x.max_deceleration', 1e-9),
                  ('wheel_joints', ['a', 'b']))


# --- the garbage publisher --------------------------------------------------------------------
def _value(rng):
    return rng.choice(GARBAGE) if rng.random() < 0.8 else rng.uniform(-1e3, 1e3)


def garbage_joint_state(rng, stamp):
    from sensor_msgs.msg import JointState
    names = list(JOINTS)
    if rng.random() < 0.1:
        names = names + [rng.choice(JOINTS)]            # a duplicate
    elif rng.random() < 0.05:
        names = []
    positions = [0.0] * len(names)
    velocities = [0.0] * len(names)
    for _ in range(rng.randint(1, 3)):
        if names:
            k = rng.randrange(len(names))
            (positions if rng.random() < 0.5 else velocities)[k] = _value(rng)
    if rng.random() < 0.1:
        velocities = velocities[:3]                      # wrong length
    msg = JointState(name=names, position=positions, velocity=velocities)
    msg.header.stamp = stamp
    return msg


def garbage_imu(rng, stamp):
    from sensor_msgs.msg import Imu
    msg = Imu()
    msg.header.stamp = stamp
    msg.orientation.w = 1.0
    msg.orientation_covariance[0::4] = [1e-6] * 3
    msg.linear_acceleration.z = 9.80665
    fields = [(msg.orientation, 'x'), (msg.orientation, 'w'), (msg.angular_velocity, 'x'),
              (msg.angular_velocity, 'y'), (msg.angular_velocity, 'z'),
              (msg.linear_acceleration, 'x'), (msg.linear_acceleration, 'z')]
    for _ in range(rng.randint(1, 3)):
        owner, name = rng.choice(fields)
        setattr(owner, name, _value(rng))
    return msg


def garbage_twist(rng):
    from geometry_msgs.msg import Twist
    msg = Twist()
    msg.linear.x, msg.angular.z = _value(rng), _value(rng)
    return msg


def publish_garbage(seconds, interval, burst, seed):
    """The garbage process: bursts every ``interval`` s for ``seconds``; one JSON line each."""
    from geometry_msgs.msg import Twist
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import Imu, JointState
    rng = random.Random(seed)
    rclpy.init()
    node = rclpy.create_node('garbage', parameter_overrides=[
        Parameter('use_sim_time', value=True)])         # stamps near the plant's
    publishers = {'joint_states': node.create_publisher(JointState, 'joint_states', 10),
                  'imu': node.create_publisher(Imu, 'imu', 10),
                  'cmd_vel': node.create_publisher(Twist, 'cmd_vel', 10)}
    client = AsyncParameterClient(node, 'duaxel_controller')
    while not client.services_are_ready():
        rclpy.spin_once(node, timeout_sec=0.05)
    print('ready', flush=True)
    end = time.monotonic() + seconds
    next_burst = time.monotonic() + interval
    try:
        while time.monotonic() + burst < end:
            while time.monotonic() < next_burst:
                rclpy.spin_once(node, timeout_sec=0.05)
            topics = rng.choice([['joint_states'], ['imu'], ['joint_states', 'imu']])
            if rng.random() < 0.5:
                topics.append('cmd_vel')
            start = time.monotonic()
            sent = 0
            for name, value in rng.sample(BAD_PARAMETERS, 3):
                client.set_parameters([Parameter(name, value=value)])
            while time.monotonic() - start < burst:
                stamp = node.get_clock().now().to_msg()
                for topic in topics:
                    msg = (garbage_joint_state(rng, stamp) if topic == 'joint_states' else
                           garbage_imu(rng, stamp) if topic == 'imu' else garbage_twist(rng))
                    publishers[topic].publish(msg)
                    sent += 1
                rclpy.spin_once(node, timeout_sec=1.0 / RATE_HZ)
            print(json.dumps({'start': start, 'end': time.monotonic(), 'topics': topics,
                              'messages': sent}), flush=True)
            next_burst = start + interval
    except (KeyboardInterrupt, ExternalShutdownException):
        pass                      # SIGINT: the soak is over


# --- the soak ---------------------------------------------------------------------------------
def install_space(base):
    """colcon-build the package into ``base``; the environment of its install space.

    As ``source install/setup.bash`` gives it: the install space first on the ament and
    Python paths.
    """
    command = [sys.executable, '-m', 'colcon', '--log-base', str(base / 'log'), 'build',
               '--base-paths', str(ROOT), '--build-base', str(base / 'build'),
               '--install-base', str(base / 'install')]
    done = subprocess.run(command, capture_output=True, text=True, cwd=base, check=False)
    if done.returncode != 0:
        raise RuntimeError(f'colcon build failed:\n{done.stdout}{done.stderr}')
    prefix = base / 'install' / PACKAGE
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix)] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    env['PYTHONPATH'] = str(next((prefix / 'lib').glob('python3*/site-packages')))
    return env


def executable(env, name):
    """The file ``ros2 run duaxel_control <name>`` starts, found through the ament index."""
    from ament_index_python.packages import get_package_prefix
    saved = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = env['AMENT_PREFIX_PATH']
    try:
        return str(Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / name)
    finally:
        os.environ['AMENT_PREFIX_PATH'] = saved or ''


def rss_kb(pid):
    with open(f'/proc/{pid}/status', encoding='ascii') as status:
        return next(int(line.split()[1]) for line in status if line.startswith('VmRSS:'))


class Recorder:
    """Teleop (on wall time) and the recorder of commands and the controller's log."""

    def __init__(self, context, twist):
        from geometry_msgs.msg import Twist
        from rcl_interfaces.msg import Log
        from std_msgs.msg import Float64MultiArray
        self.node = rclpy.create_node('garbage_soak', context=context)
        self.commands = []                           # (wall s, driving, finite)
        self.refusals = 0
        self._twist = Twist()
        self._twist.linear.x, self._twist.angular.z = twist
        self.cmd_pub = self.node.create_publisher(Twist, 'cmd_vel', 10)
        self.node.create_timer(0.1, lambda: self.cmd_pub.publish(self._twist))
        self.node.create_subscription(Float64MultiArray, 'wheel_velocity_controller/commands',
                                      self._on_command, 100)
        self.node.create_subscription(Log, '/rosout', self._on_log, 100)

    def _on_command(self, msg):
        data = list(msg.data)
        self.commands.append((time.monotonic(), any(data),
                              all(math.isfinite(v) for v in data)))

    def _on_log(self, msg):
        if msg.name == 'duaxel_controller' and msg.level >= 30 and (
                'unusable' in msg.msg or 'refused' in msg.msg or 'dropped' in msg.msg):
            self.refusals += 1


def first_after(commands, t, driving):
    """Seconds from ``t`` to the first command at or after it that drives (or stops)."""
    return next((round(at - t, 3) for at, moving, _ in commands
                 if at >= t and moving == driving), None)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=600.0, help='wall seconds (600)')
    parser.add_argument('--interval', type=float, default=15.0,
                        help='wall seconds from one burst to the next (15)')
    parser.add_argument('--burst', type=float, default=1.5, help='wall seconds of a burst')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--garbage', type=float, metavar='SECONDS',
                        help='be the garbage publisher for SECONDS instead')
    args = parser.parse_args()
    if args.garbage is not None:
        publish_garbage(args.garbage, args.interval, args.burst, args.seed)
        return 0
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST':
        parser.error('run through scripts/run.sh (loopback DDS, private domain id)')
    sys.path.insert(0, str(ROOT))
    from bench_soak import stop_processes
    from duaxel_control.sim.scenario import load_scenario
    scenario = load_scenario(str(SCENARIO))
    scratch = tempfile.TemporaryDirectory(prefix='duaxel_garbage_')
    env = install_space(Path(scratch.name))
    print('[garbage] built the install space; starting the nodes', file=sys.stderr, flush=True)
    quiet = dict(env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sim = subprocess.Popen([executable(env, 'duaxel_sim'), '--ros-args', '-p',
                            f'scenario:={SCENARIO}', '-p', 'real_time_factor:=1.0'], **quiet)
    controller = subprocess.Popen(
        [executable(env, 'duaxel_controller'), '--ros-args', '--params-file',
         str(ROOT / 'config' / 'duaxel_controller.yaml'), '-p', 'use_sim_time:=true',
         *[arg for name, value in scenario.controller.items()
           for arg in ('-p', f'{name}:={value!r}')]], **quiet)
    context = rclpy.Context()
    rclpy.init(context=context)
    recorder = Recorder(context, (scenario.drive.linear, scenario.drive.angular))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder.node)
    garbage, bursts, rss = None, [], []
    try:
        deadline = time.monotonic() + 60.0
        while not any(driving for _, driving, _ in recorder.commands[-5:]):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline or controller.poll() is not None:
                raise RuntimeError('the controller did not start driving')
        garbage = subprocess.Popen([sys.executable, __file__, '--garbage', str(args.duration),
                                    '--interval', str(args.interval), '--burst',
                                    str(args.burst), '--seed', str(args.seed)], env=env,
                                   stdout=subprocess.PIPE, text=True)
        lines = queue.Queue()
        threading.Thread(target=lambda: [lines.put(line) for line in garbage.stdout],
                         daemon=True).start()
        start = time.monotonic()
        while time.monotonic() - start < args.duration and controller.poll() is None:
            executor.spin_once(timeout_sec=0.05)
            while not lines.empty():
                line = lines.get()
                if line.startswith('{'):
                    bursts.append(json.loads(line))
                    rss.append(rss_kb(controller.pid))
                    print(f"[garbage] burst {len(bursts)} on {','.join(bursts[-1]['topics'])}"
                          f", controller RSS {rss[-1]} kB", file=sys.stderr, flush=True)
        for _ in range(round(3.0 / 0.05)):          # the last burst's recovery
            executor.spin_once(timeout_sec=0.05)
        alive = controller.poll() is None
        final_rss = rss_kb(controller.pid) if alive else None
    finally:
        stop_processes((garbage, controller, sim))
        executor.shutdown()
        recorder.node.destroy_node()
        rclpy.try_shutdown(context=context)
        scratch.cleanup()
    commands = recorder.commands
    stops = [first_after(commands, b['start'], False) for b in bursts]
    drives = [first_after(commands, b['end'], True) for b in bursts]
    gaps = [b[0] - a[0] for a, b in zip(commands, commands[1:])]
    worst = max(range(len(gaps)), key=gaps.__getitem__, default=None)
    worst_at = None if worst is None else commands[worst][0]
    in_burst = worst_at is not None and any(b['start'] - 0.1 <= worst_at <= b['end'] + 1.0
                                            for b in bursts)
    result = {
        'duration_s': args.duration, 'controller_alive': alive,
        'bursts': len(bursts), 'bursts_survived': len(bursts) if alive else None,
        'stop_s': {'max': max((s for s in stops if s is not None), default=None),
                   'never_stopped': sum(s is None for s in stops)},
        'drive_again_s': {'max': max((d for d in drives if d is not None), default=None),
                          'never_again': sum(d is None for d in drives)},
        'per_burst': [{'topics': b['topics'], 'stop_s': s, 'drive_again_s': d}
                      for b, s, d in zip(bursts, stops, drives)],
        'commands': len(commands), 'max_gap_s': round(max(gaps, default=math.inf), 3),
        'max_gap_at_s': None if worst_at is None else round(worst_at - start, 1),
        'max_gap_in_burst': in_burst,
        'non_finite_commands': sum(not finite for _, _, finite in commands),
        'refusals_logged': recorder.refusals,
        'controller_rss_kb': {'first_burst': rss[0] if rss else None, 'final': final_rss},
    }
    print(f"[garbage] {result['bursts']} bursts, controller alive: {alive}; stop within "
          f"{result['stop_s']['max']} s, driving again within {result['drive_again_s']['max']} s"
          f" of good data; largest gap {result['max_gap_s']} s; "
          f"{result['non_finite_commands']} non-finite commands", file=sys.stderr)
    print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
