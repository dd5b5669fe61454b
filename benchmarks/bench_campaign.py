"""Campaign throughput: runs/hour with the local executor and with Ray, at the same worker count.

The same closed-loop runs (the first ``--runs`` of a shipped campaign, default the reference
``rough_terrain``: 25-30 s drives over rough ground, as a campaign's runs are) go through
:class:`LocalExecutor` (``--jobs`` worker processes) and then through a Ray instance started for
the purpose with as many CPUs (``--ray local``). Each side's wall time is that of the campaign's
execution, from the first run submitted to the last result recorded; each side's start-up (the
local worker processes; Ray and its warmed workers) is timed apart. Ray's
overhead is its wall time over the local one, minus 1 (goal: <= 10 %). Both sides must give
the same figures for every run, to the bit.

    scripts/run.sh bench campaign [--runs 12] [--jobs 2] [--spec rough_terrain]

Ends with one JSON line of the figures.
"""

import argparse
import json
import math
import os
from pathlib import Path
import tempfile
import time

from duaxel_control.campaign.campaign import execute
from duaxel_control.campaign.executors import LocalExecutor
from duaxel_control.campaign.plan import plan_runs
from duaxel_control.campaign.spec import load_spec
from duaxel_control.campaign.store import ResultStore

#: Columns that say where and when a run ran, not what it gave.
CIRCUMSTANCES = ('wall_s', 'cpu_s', 'node', 'domain', 'session', 'finished')
#: Ray's overhead goal, as a share of the local executor's wall time.
OVERHEAD_GOAL = 0.10


def _runs(name, count):
    spec = load_spec(name)
    return spec, plan_runs(spec)[:count]


def _timed(spec, runs, executor, folder):
    store = ResultStore(folder)
    store.open(spec, [r.run_id for r in runs])
    start = time.perf_counter()
    counts = execute(spec, runs, executor, store, limit=spec.run_time_limit, show_progress=False)
    wall = time.perf_counter() - start
    store.close()
    return wall, counts, {r['run_id']: r for r in store.ordered_rows()}


def _same(a, b):
    for column in set(a) | set(b):
        if column in CIRCUMSTANCES:
            continue
        x, y = a.get(column), b.get(column)
        if not (x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x)
                           and math.isnan(y))):
            return False
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=12)
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--spec', default='rough_terrain')
    args = parser.parse_args()
    spec, runs = _runs(args.spec, args.runs)
    with tempfile.TemporaryDirectory(prefix='bench_campaign_') as folder:
        start = time.perf_counter()
        with LocalExecutor(args.jobs) as executor:
            local_start = time.perf_counter() - start
            local_wall, local_counts, local_rows = _timed(spec, runs, executor,
                                                          Path(folder) / 'local')
        from duaxel_control.campaign.ray_executor import RayExecutor

        start = time.perf_counter()
        with RayExecutor('local', cpus=args.jobs) as executor:
            ray_start = time.perf_counter() - start
            ray_wall, ray_counts, ray_rows = _timed(spec, runs, executor,
                                                    Path(folder) / 'ray')
    identical = set(local_rows) == set(ray_rows) and all(
        _same(local_rows[k], ray_rows[k]) for k in local_rows)
    overhead = ray_wall / local_wall - 1.0
    figures = {
        'runs': len(runs), 'jobs': args.jobs,
        'local_wall_s': local_wall, 'ray_wall_s': ray_wall, 'local_start_s': local_start,
        'ray_start_s': ray_start,
        'local_runs_per_hour': 3600 * len(runs) / local_wall,
        'ray_runs_per_hour': 3600 * len(runs) / ray_wall,
        'ray_overhead': overhead, 'overhead_goal': OVERHEAD_GOAL,
        'goal_met': overhead <= OVERHEAD_GOAL, 'identical_results': identical,
        'local_ok': local_counts['ok'], 'ray_ok': ray_counts['ok'],
        'mean_run_wall_s': sum(r['wall_s'] for r in local_rows.values()) / len(local_rows),
        'load_average_1min': os.getloadavg()[0],
    }
    print(f'{len(runs)} closed-loop runs ({spec.name}), {args.jobs} workers each side')
    print(f"local executor : {local_wall:.1f} s wall -> {figures['local_runs_per_hour']:.0f} "
          f"runs/hour (mean run {figures['mean_run_wall_s']:.1f} s), + {local_start:.1f} s to "
          'start its workers')
    print(f"Ray (--ray local): {ray_wall:.1f} s wall -> {figures['ray_runs_per_hour']:.0f} "
          f"runs/hour, + {ray_start:.1f} s to start Ray")
    print(f"Ray overhead {100 * overhead:+.1f} % (goal <= {100 * OVERHEAD_GOAL:.0f} %: "
          f"{'met' if figures['goal_met'] else 'NOT met'}); per-run results "
          f"{'identical' if identical else 'DIFFER'} (load average "
          f"{figures['load_average_1min']:.2f})")
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
