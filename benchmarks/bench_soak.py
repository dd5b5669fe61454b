"""Soak run: the closed loop on a long obstacle course for 30 simulated minutes at 50 Hz.

``scripts/run.sh bench soak [--minutes 30] [--rtf 4] [--scenario PATH]``

The two nodes run as separate processes, the way they run on a rover and in a simulation, so
each one's memory is its own process's (``/proc/<pid>/status``: ``VmRSS`` now, ``VmHWM`` peak):

- ``python -m duaxel_control.sim.sim_node`` free-running at ``--rtf`` x real time (it publishes
  ``/clock``, ``joint_states``, ``imu``, ``odom``);
- ``python -m duaxel_control.controller_node`` with ``config/duaxel_controller.yaml``,
  ``use_sim_time`` and its 50 Hz control timer;
- this script: teleop (the scenario's twist on ``cmd_vel`` at 10 Hz of simulated time) and the
  recorder (``/diagnostics``, ``odom``), and the memory sampler (every 10 simulated seconds).

Reported: peak and final memory of both nodes, their growth after warm-up (the first 10 % of the
run, at least one simulated minute) as the difference between the means of the first and the
last fifth of the post-warm-up samples and as a least-squares slope, the number of
``/diagnostics`` messages above OK (by level and by wording), and the control-step time
percentiles. The controller's ``step_duration`` diagnostic is the wall time of the step just
before each ``/diagnostics`` message (2 Hz of simulated time), a uniform sample of all steps;
``step_duration_max`` is the largest step since the previous message, so the reported maximum
covers every step. Progress goes to stderr; the last line on stdout is one JSON object.
Environment: run it through ``scripts/run.sh python`` (loopback-only DDS, a private domain id);
the child processes inherit it.
"""

import argparse
from collections import Counter
import json
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from duaxel_control.sim.scenario import load_scenario  # noqa: E402

STATUS_NAME = 'duaxel_controller: control'
LEVELS = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN',
          DiagnosticStatus.ERROR: 'ERROR', DiagnosticStatus.STALE: 'STALE'}
_NUMBER = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?')


def memory_kb(pid):
    """``(VmRSS, VmHWM)`` of a process in kB, from ``/proc/<pid>/status``."""
    fields = {}
    with open(f'/proc/{pid}/status', encoding='ascii') as status:
        for line in status:
            key, _, value = line.partition(':')
            if key in ('VmRSS', 'VmHWM'):
                fields[key] = int(value.split()[0])
    return fields['VmRSS'], fields['VmHWM']


def growth(times, rss, warmup):
    """RSS growth after warm-up: (last fifth mean - first fifth mean) kB and slope kB/min."""
    t = np.asarray(times, dtype=float)
    m = np.asarray(rss, dtype=float)
    keep = t >= warmup
    t, m = t[keep], m[keep]
    if len(t) < 5:
        return None, None
    fifth = max(1, len(t) // 5)
    delta = float(m[-fifth:].mean() - m[:fifth].mean())
    slope = float(np.polyfit(t / 60.0, m, 1)[0])
    return delta, slope


class Recorder:
    """Teleop + recorder node of the soak, on simulated time."""

    def __init__(self, context, twist):
        self.node = rclpy.create_node('duaxel_soak', context=context, parameter_overrides=[
            Parameter('use_sim_time', value=True)])
        self.twist = twist
        self.driving = True
        self.cmd_pub = self.node.create_publisher(Twist, 'cmd_vel', 10)
        self.node.create_timer(0.1, self._teleop)
        self.x = math.nan
        self.levels = Counter()
        self.messages = Counter()
        self.step_samples = []
        self.step_max = 0.0
        self.commands_published = 0
        self.diagnostics = 0
        # No standing odom or /clock subscription of our own: at 8x they would cost this
        # process half a core, taken from the nodes under test. Odometry is read on demand.
        self._odom_sub = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)

    @property
    def sim_time(self):
        """Simulated time, s (the node clock follows /clock)."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def request_odom(self):
        """Read the next ground-truth odometry into :attr:`x` (one-shot subscription)."""
        if self._odom_sub is None:
            self._odom_sub = self.node.create_subscription(Odometry, 'ground_truth/odom',
                                                           self._on_odom, 1)

    def _teleop(self):
        msg = Twist()
        if self.driving:
            msg.linear.x, msg.angular.z = self.twist
        self.cmd_pub.publish(msg)

    def _on_odom(self, msg):
        self.x = msg.pose.pose.position.x
        if self._odom_sub is not None:
            self.node.destroy_subscription(self._odom_sub)
            self._odom_sub = None

    def _on_diag(self, msg):
        for status in msg.status:
            if status.name != STATUS_NAME:
                continue
            self.diagnostics += 1
            level = status.level if isinstance(status.level, int) else ord(status.level)
            self.levels[LEVELS.get(bytes([level]), str(level))] += 1
            if level > 0:
                self.messages[_NUMBER.sub('#', status.message)] += 1
            values = {kv.key: kv.value for kv in status.values}
            try:
                self.step_samples.append(float(values['step_duration']))
                self.step_max = max(self.step_max, float(values['step_duration_max']))
                self.commands_published = int(values['commands_published'])
            except (KeyError, ValueError):
                pass


def stop_processes(processes):
    """SIGINT every process still running, wait up to 20 s for each, kill what is left."""
    processes = [p for p in processes if p is not None]
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    for process in processes:
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()


def start(module, *ros_args):
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *ros_args],
                            env=dict(os.environ), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, default=30.0, help='simulated minutes (30)')
    parser.add_argument('--rtf', type=float, default=4.0,
                        help='plant real-time factor (4; 0 = as fast as possible; above ~5 '
                        'the controller misses steps on 2 cores)')
    parser.add_argument('--scenario', default=str(ROOT / 'config' / 'scenarios'
                                                  / 'obstacle_course.yaml'))
    args = parser.parse_args(argv)
    duration = args.minutes * 60.0
    scenario = load_scenario(args.scenario)
    if 'ROS_DOMAIN_ID' not in os.environ or \
            os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST':
        parser.error('run through scripts/run.sh python (loopback DDS, private domain id)')

    # The plant crawls (x0.1) until the controller is up, then runs at --rtf.
    sim = start('duaxel_control.sim.sim_node', '-p', f'scenario:={args.scenario}',
                '-p', 'real_time_factor:=0.1')
    controller = start('duaxel_control.controller_node', '--params-file',
                       str(ROOT / 'config' / 'duaxel_controller.yaml'),
                       '-p', 'use_sim_time:=true',
                       *[arg for name, value in scenario.controller.items()
                         for arg in ('-p', f'{name}:={value!r}')])
    children = {'duaxel_sim': sim, 'duaxel_controller': controller}
    context = rclpy.Context()
    rclpy.init(context=context)
    recorder = Recorder(context, (scenario.drive.linear, scenario.drive.angular))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder.node)
    samples = {name: [] for name in children}     # (sim time s, VmRSS kB)
    peaks = {name: 0 for name in children}
    try:
        node = recorder.node
        deadline = time.monotonic() + 60.0
        while not (node.count_subscribers('/clock') >= 2 and node.count_subscribers('cmd_vel')
                   and node.count_subscribers('joint_states') and node.count_subscribers('imu')
                   and node.count_publishers('wheel_velocity_controller/commands')
                   and node.count_subscribers('wheel_velocity_controller/commands')
                   and node.count_publishers('/diagnostics')):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline or any(p.poll() is not None
                                                  for p in children.values()):
                raise RuntimeError('the nodes did not come up')
        client = AsyncParameterClient(node, 'duaxel_sim')
        if not client.wait_for_services(timeout_sec=30.0):
            raise RuntimeError('duaxel_sim parameter services missing')
        future = client.set_parameters([Parameter('real_time_factor', value=float(args.rtf))])
        executor.spin_until_future_complete(future, timeout_sec=30.0)
        if not (future.done() and future.result().results[0].successful):
            raise RuntimeError('could not set real_time_factor of duaxel_sim')
        t_start = recorder.sim_time
        steps_start = recorder.commands_published
        duration += t_start
        wall_start = time.monotonic()
        next_sample, next_report = t_start, t_start
        print(f'[soak] nodes up at t={t_start:.2f} s sim; running {args.minutes:g} simulated '
              f'minutes at x{args.rtf:g}', file=sys.stderr, flush=True)
        while recorder.sim_time < duration:
            executor.spin_once(timeout_sec=0.05)
            for name, process in children.items():
                if process.poll() is not None:
                    raise RuntimeError(f'{name} exited with {process.returncode}: '
                                       f'{process.stderr.read()[-2000:]}')
            if recorder.sim_time >= next_sample:
                for name, process in children.items():
                    rss, hwm = memory_kb(process.pid)
                    samples[name].append((recorder.sim_time, rss))
                    peaks[name] = max(peaks[name], hwm)
                next_sample += 10.0
            if recorder.sim_time >= next_report:
                wall = time.monotonic() - wall_start
                print(f'[soak] t={recorder.sim_time:7.1f} s sim ({wall:6.1f} s wall), '
                      f'x={recorder.x:7.2f} m, RSS sim {samples["duaxel_sim"][-1][1]} kB, '
                      f'controller {samples["duaxel_controller"][-1][1]} kB, steps '
                      f'{recorder.commands_published}, diagnostics above OK '
                      f'{sum(recorder.messages.values())}', file=sys.stderr, flush=True)
                next_report += 60.0
                recorder.request_odom()
        final = {name: memory_kb(process.pid) for name, process in children.items()}
        wall = time.monotonic() - wall_start
        recorder.driving = False
        recorder.request_odom()
        deadline = time.monotonic() + 5.0
        while recorder._odom_sub is not None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        stop_processes(children.values())
        executor.shutdown()
        recorder.node.destroy_node()
        rclpy.try_shutdown(context=context)

    duration -= t_start
    warmup = t_start + max(60.0, 0.1 * duration)
    memory = {}
    for name in children:
        times, rss = zip(*samples[name])
        delta, slope = growth(times, rss, warmup)
        at_warmup = next(m for t, m in samples[name] if t >= warmup) if times[-1] >= warmup \
            else None
        memory[name] = {'peak_kb': max(peaks[name], final[name][1]),
                        'final_kb': final[name][0], 'after_warmup_kb': at_warmup,
                        'growth_after_warmup_kb': delta, 'slope_kb_per_min': slope}
    steps = np.array(recorder.step_samples) * 1e3
    expected_steps = round(duration * 50.0)
    result = {
        'simulated_minutes': args.minutes, 'real_time_factor': args.rtf,
        'scenario': scenario.name, 'wall_s': round(wall, 1),
        'distance_m': round(recorder.x, 3),
        'control_steps': recorder.commands_published - steps_start,
        'expected_steps': expected_steps,
        'memory': memory,
        'memory_stable': all(m['growth_after_warmup_kb'] is not None
                             and m['growth_after_warmup_kb'] < 2048 for m in memory.values()),
        'diagnostics': recorder.diagnostics,
        'diagnostics_above_ok': sum(recorder.messages.values()),
        'diagnostics_by_level': dict(recorder.levels),
        'diagnostics_above_ok_by_message': dict(recorder.messages.most_common(8)),
        'step_time_ms': ({f'p{q}': round(float(np.percentile(steps, q)), 4)
                          for q in (50, 90, 99, 99.9)} | {
                             'max': round(recorder.step_max * 1e3, 4),
                             'samples': int(len(steps))}) if len(steps) else None,
    }
    print(json.dumps(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
