"""Profile of the control step: where :meth:`ControllerRuntime.step` spends its time.

The step as the ROS-free loop drives it (:class:`~duaxel_control.sim.library_loop.LibraryLoop`:
the plant, the controller's runtime and, in the follow mode, the path follower in one process,
the same calls the nodes make), under ``cProfile`` switched on for the step alone (the physics,
the sensor model and the follower left out), ``--repeat`` times. Printed: the ``--top``
functions by time of their own (the least over the runs: a preemption of the process inflates
one run's figure of whatever function it hits), each as a share of the step's profiled time,
and the calls per step.

    scripts/run.sh bench profile [--scenario ramp_right] [--mode on] [--seconds 30] [--top 16]
                                 [--repeat 3]
    scripts/run.sh bench profile --scenario rough_course --mode follow-on --seconds 40

Where the time goes, not how much: the profiler's overhead per call and the shared machine make
the absolute times unfit for figures (``bench core`` gives those, as ratios).
"""

import argparse
import cProfile
import os
import pstats

from duaxel_control.resources import scenario_path
from duaxel_control.sim.modes import controller_values, follower_values
from duaxel_control.sim.library_loop import LibraryLoop
from duaxel_control.sim.run import FOLLOW_STANDSTILL
from duaxel_control.sim.scenario import load_scenario


def profiled_steps(scenario, mode, seconds, seed=0):
    """Run ``seconds`` of ``scenario`` in ``mode``; the ``pstats.Stats`` of its steps, steps."""
    path = scenario_path(scenario)
    spec = load_scenario(path)
    values = controller_values(spec, mode)
    follow = mode.startswith('follow')
    follower = (dict(follower_values(values), cruise_speed=float(spec.drive.linear),
                     **spec.follower) if follow else None)
    profile = cProfile.Profile()
    with LibraryLoop(path, values, seed=seed, record=False, follower=follower) as loop:
        runtime = loop.controller
        step = runtime.step

        def profiled(now_ns):
            profile.enable()
            try:
                return step(now_ns)
            finally:
                profile.disable()
        runtime.step = profiled
        standing = round(FOLLOW_STANDSTILL * loop.control_rate) if follow else 0
        drive = loop.scenario.drive
        periods = round(seconds * loop.control_rate)
        for k in range(periods):
            if not follow:
                loop.run_period(drive.linear, drive.angular)
            elif k < standing:
                loop.run_period(0.0, 0.0)
            else:
                loop.run_period(follow=True)
    return pstats.Stats(profile), periods


def own_times(stats):
    """``{function (file:line): (own s, calls)}`` of a ``pstats.Stats``."""
    times = {}
    for (path, line, function), (_, calls, own, _, _) in stats.stats.items():
        where = f'{os.path.basename(path)}:{line}' if line else path
        times[f'{function} ({where})'] = (own, calls)
    return times


def least_times(runs):
    """Per function, the least own time over repeated runs (a preemption inflates one run)."""
    least = {}
    for times in runs:
        for name, (own, calls) in times.items():
            best = least.get(name)
            least[name] = (own, calls) if best is None or own < best[0] else best
    return least


def report(times, steps, top):
    """The ``top`` functions by own time, as text lines (shares of the total)."""
    total = sum(own for own, _ in times.values())
    lines = [f'{"share":>6} {"calls/step":>10}  function (file:line)']
    for name, (own, calls) in sorted(times.items(), key=lambda kv: -kv[1][0])[:top]:
        lines.append(f'{own / total:6.1%} {calls / steps:10.2f}  {name}')
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='ramp_right')
    parser.add_argument('--mode', default='on', help="'on', 'off', 'follow-on', ...")
    parser.add_argument('--seconds', type=float, default=30.0, help='simulated seconds')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--top', type=int, default=16)
    parser.add_argument('--repeat', type=int, default=3,
                        help='runs; each function counts with its least own time')
    args = parser.parse_args()
    runs = []
    for _ in range(args.repeat):
        stats, steps = profiled_steps(args.scenario, args.mode, args.seconds, args.seed)
        runs.append(own_times(stats))
    print(f'ControllerRuntime.step on {args.scenario} ({args.mode}, seed {args.seed}): '
          f'{steps} steps, own time per function as a share of the step (least of '
          f'{args.repeat} runs)')
    print('\n'.join(report(least_times(runs), steps, args.top)))


if __name__ == '__main__':
    main()
