"""Stress of node-set teardown the way the tests do it: one shared context vs a context per set.

``scripts/run.sh bench teardown [--cycles 1000] [--modes shared,contexts] [--set rig|loop]``

One cycle builds a node set, waits until its topics match (as the test rigs do), then tears it
down, timing the teardown (executor shutdown, every ``destroy_node`` and, in ``contexts`` mode,
the context shutdown). The sets:

- ``rig``: ``duaxel_controller`` (``use_sim_time``) and a probe node publishing ``/clock``,
  ``cmd_vel``, ``joint_states``, ``imu`` and subscribing to the commands, ``/diagnostics`` and
  ``/rosout`` (``test/controller_rig.py``);
- ``loop``: a whole :class:`~duaxel_control.sim.closed_loop.ClosedLoop` (plant, controller,
  teleop; pybullet included), one control period run.

Modes:

- ``shared`` (what the suite does now): one context for all cycles, kept alive by a node; the
  set's nodes come and go, the DDS participant does not.
- ``contexts`` (the old way): each set in a context of its own (``rclpy.init`` ... ``shutdown``),
  beside a long-lived context as a test module's was, so every cycle creates a participant,
  discovers the other one and destroys itself: the Fast DDS teardown that could livelock.

Hangs: the cycles run in a worker process whose every cycle is guarded by
``faulthandler.dump_traceback_later(HANG_S, exit=True)`` (a C thread: it fires even when the GIL
is held). A cycle longer than ``HANG_S`` = 10 s counts as a hang; the worker dies with its
stacks on stderr and a new worker runs the remaining cycles. The parent is guarded the same way
(``--deadline``). Progress goes to stderr; the last line on stdout is one JSON object.
"""

import argparse
import faulthandler
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

HANG_S = 10.0
MATCH_TIMEOUT_S = 8.0


# ------------------------------------------------------------------------------------------
# worker: the cycles themselves
# ------------------------------------------------------------------------------------------
def spin_until(executor, condition, what):
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out waiting for {what}')
        executor.spin_once(timeout_sec=0.01)


class RigSet:
    """The controller test rig's nodes (test/controller_rig.py), matched on one executor."""

    def __init__(self, context):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist
        from rcl_interfaces.msg import Log
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64MultiArray

        from duaxel_control.controller_node import DuAxelControllerNode

        self.executor = SingleThreadedExecutor(context=context)
        quiet = dict(context=context, start_parameter_services=False)
        no_type_service = Parameter('start_type_description_service', value=False)
        self.node = Node('rig', **quiet, enable_rosout=False,
                         parameter_overrides=[no_type_service])
        self.controller = DuAxelControllerNode(**quiet, parameter_overrides=[
            Parameter('use_sim_time', value=True), no_type_service])
        pubs = [self.node.create_publisher(kind, topic, 10) for kind, topic in (
            (Clock, '/clock'), (Twist, 'cmd_vel'), (JointState, 'joint_states'), (Imu, 'imu'))]
        for kind, topic in ((Float64MultiArray, 'wheel_velocity_controller/commands'),
                            (DiagnosticArray, '/diagnostics'), (Log, '/rosout')):
            self.node.create_subscription(kind, topic, lambda m: None, 10)
        for node in (self.node, self.controller):
            self.executor.add_node(node)
        spin_until(self.executor, lambda: all(p.get_subscription_count() > 0 for p in pubs)
                   and self.node.count_publishers('wheel_velocity_controller/commands') > 0,
                   'matching')

    def close(self):
        self.executor.shutdown()
        self.controller.destroy_node()
        self.node.destroy_node()


class LoopSet:
    """A ClosedLoop on the given context, one control period run."""

    def __init__(self, context):
        from duaxel_control.resources import scenario_path
        from duaxel_control.parameters import controller_parameters
        from duaxel_control.sim.closed_loop import ClosedLoop

        self.loop = ClosedLoop(scenario_path('flat'), controller_parameters(), record=False,
                               context=context)
        drive = self.loop.scenario.drive
        self.loop.run_period(drive.linear, drive.angular)

    def close(self):
        self.loop.close()


SETS = {'rig': RigSet, 'loop': LoopSet}


def worker(mode, set_name, cycles):
    """Run ``cycles`` cycles; print ``cycle <teardown_ms> <total_ms>`` per cycle on stdout."""
    import rclpy

    make = SETS[set_name]

    def new_context():
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        return ctx

    # The long-lived context: the shared one, or (contexts mode) the test module's beside.
    base = new_context()
    keeper = rclpy.create_node('bench_teardown_keeper', context=base,
                               start_parameter_services=False)
    for _ in range(cycles):
        faulthandler.dump_traceback_later(HANG_S, exit=True, file=sys.stderr)
        start = time.perf_counter()
        ctx = base if mode == 'shared' else new_context()
        node_set = make(ctx)
        down = time.perf_counter()
        node_set.close()
        if ctx is not base:
            rclpy.try_shutdown(context=ctx)
        end = time.perf_counter()
        faulthandler.cancel_dump_traceback_later()
        print(f'cycle {(end - down) * 1e3:.3f} {(end - start) * 1e3:.3f}', flush=True)
    # The worker's own last participant: also guarded; the figures are already out.
    faulthandler.dump_traceback_later(HANG_S, exit=True, file=sys.stderr)
    keeper.destroy_node()
    rclpy.try_shutdown(context=base)
    faulthandler.cancel_dump_traceback_later()


# ------------------------------------------------------------------------------------------
# parent: workers, hang counting, report
# ------------------------------------------------------------------------------------------
def run_mode(mode, set_name, cycles):
    """All ``cycles`` of one mode, restarting the worker after a hang; the figures."""
    teardown, total, hangs, failures = [], [], 0, 0
    wall = time.monotonic()
    while len(teardown) + hangs + failures < cycles:
        remaining = cycles - len(teardown) - hangs - failures
        # stderr to a file, not a pipe: the nodes log there and nobody drains it meanwhile.
        log = tempfile.TemporaryFile('w+')
        process = subprocess.Popen(
            [sys.executable, __file__, '--worker', mode, '--set', set_name,
             '--cycles', str(remaining)], stdout=subprocess.PIPE, stderr=log, text=True)
        done_here = 0
        for line in process.stdout:
            if line.startswith('cycle '):
                down, whole = (float(v) for v in line.split()[1:])
                teardown.append(down)
                total.append(whole)
                done_here += 1
                if len(teardown) % 100 == 0:
                    print(f'[{mode}] {len(teardown)}/{cycles} cycles, {hangs} hangs',
                          file=sys.stderr)
        process.wait()
        log.seek(0)
        err = log.read()
        log.close()
        if process.returncode != 0 and done_here < remaining:
            if 'Timeout (' in err:
                hangs += 1
                print(f'[{mode}] HANG after cycle {len(teardown)}:\n{err[-3000:]}',
                      file=sys.stderr)
            else:
                failures += 1
                print(f'[{mode}] worker failed ({process.returncode}):\n{err[-3000:]}',
                      file=sys.stderr)
    wall = time.monotonic() - wall

    def ms(values, q):
        if len(values) < 2:
            return None
        return round(statistics.quantiles(values, n=100, method='inclusive')[q - 1], 2)
    return {
        'mode': mode, 'set': set_name, 'cycles': cycles, 'completed': len(teardown),
        'hangs': hangs, 'failures': failures, 'wall_s': round(wall, 1),
        'teardown_ms_median': round(statistics.median(teardown), 2) if teardown else None,
        'teardown_ms_p99': ms(teardown, 99),
        'teardown_ms_max': round(max(teardown), 2) if teardown else None,
        'cycle_ms_median': round(statistics.median(total), 2) if total else None,
        'cycle_ms_max': round(max(total), 2) if total else None,
        # Growth over the run (leaks would show): medians of the first and the last tenth.
        'cycle_ms_median_first_tenth': _tenth_median(total, first=True),
        'cycle_ms_median_last_tenth': _tenth_median(total, first=False),
    }


def _tenth_median(values, first):
    tenth = max(1, len(values) // 10)
    part = values[:tenth] if first else values[-tenth:]
    return round(statistics.median(part), 2) if part else None


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--cycles', type=int, default=1000, help='cycles per mode (1000)')
    parser.add_argument('--modes', default='shared,contexts',
                        help='comma-separated: shared, contexts (both)')
    parser.add_argument('--set', default='rig', choices=sorted(SETS),
                        help='the node set of a cycle (rig)')
    parser.add_argument('--deadline', type=float, default=4 * 3600.0,
                        help='wall seconds before the whole run is ended with its stacks')
    parser.add_argument('--worker', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker, args.set, args.cycles)
        return 0
    modes = [m for m in args.modes.split(',') if m]
    unknown = set(modes) - {'shared', 'contexts'}
    if unknown or args.cycles < 1:
        parser.error(f'unknown modes {sorted(unknown)}' if unknown else '--cycles must be >= 1')
    faulthandler.dump_traceback_later(args.deadline, exit=True)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    results = [run_mode(mode, args.set, args.cycles) for mode in modes]
    faulthandler.cancel_dump_traceback_later()
    print(f"{'mode':10} {'set':5} {'cycles':>6} {'hangs':>5} {'fail':>4} "
          f"{'teardown median/p99/max [ms]':>30} {'cycle median/max [ms]':>22} {'wall [s]':>8}")
    for r in results:
        print(f"{r['mode']}: cycle median first / last tenth "
              f"{r['cycle_ms_median_first_tenth']} / {r['cycle_ms_median_last_tenth']} ms")
    for r in results:
        print(f"{r['mode']:10} {r['set']:5} {r['completed']:>6} {r['hangs']:>5} "
              f"{r['failures']:>4} "
              f"{r['teardown_ms_median']!s:>10}/{r['teardown_ms_p99']!s:>9}/"
              f"{r['teardown_ms_max']!s:>9} {r['cycle_ms_median']!s:>11}/"
              f"{r['cycle_ms_max']!s:>10} {r['wall_s']:>8}")
    by_mode = {r['mode']: r for r in results}
    if {'shared', 'contexts'} <= set(by_mode) and by_mode['shared']['teardown_ms_median']:
        ratio = by_mode['contexts']['teardown_ms_median'] / by_mode['shared']['teardown_ms_median']
        print(f'teardown median, contexts / shared: {ratio:.1f}x')
    print(json.dumps(results))
    return 1 if any(r['hangs'] or r['failures'] for r in results) else 0


if __name__ == '__main__':
    sys.exit(main())
