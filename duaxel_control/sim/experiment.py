"""``duaxel_experiment``: a scenario driven with roll compensation ON and OFF, compared.

``duaxel_experiment`` (or ``scripts/run.sh experiment``) runs the default scenario, the right-side
ramp of the paper's Sec. 5.1, in each mode on the embedded pybullet plant through real ROS topics
(see :mod:`duaxel_control.sim.closed_loop`), then writes for each run a CSV of the time series
and a ROS 2 bag (MCAP) of every topic, a figure in the layout of the paper's Fig. 8, a top-down
path plot, and the figures (``summary.md``, ``summary.json``, also printed).

The plant knows nothing about the compensation: the modes differ only in the controller's
switches (:data:`~duaxel_control.sim.modes.MODES`), applied after the file defaults and
the scenario's overrides by :func:`~duaxel_control.sim.modes.controller_values`.

Output layout (``--output``, default ``results/<scenario>``)::

    <scenario>_<mode>.csv            time series (``<scenario>_<mode>_seed<k>.csv`` with --seeds)
    bags/<scenario>_<mode>/          rosbag2, MCAP storage (``..._seed<k>/`` with --seeds)
    summary.json, summary.md         {mode: {metric: value}}; with --seeds N the mean over the
                                     seeds, <metric>_worst and per_seed
    fig8.png, paths.png              the first seed's runs
    terrain_<mode>.png               the terrain model's contact points, top-down, coloured
                                     by height (the first seed's bag; with bags only)
    top_down_<mode>.png              planned path, ground truth and both odometries, top-down
                                     (the follow modes)

``--suite`` runs every shipped scenario (``config/scenarios/*.yaml``) into
``<output>/<scenario>/`` (default output ``results/suite``) and writes one table of them all,
``suite.csv`` and ``suite.md``; ``--readme FILE`` puts that table between the markers
:data:`~duaxel_control.sim.report.README_BEGIN` and :data:`~duaxel_control.sim.report.README_END`
of FILE.

The work is in :mod:`~duaxel_control.sim.run` (one run), :mod:`~duaxel_control.sim.record`
(bags, CSV), :mod:`~duaxel_control.sim.jobs` (runs as jobs, the process pool) and
:mod:`~duaxel_control.sim.report` (summaries, tables, figures); this module is the command line.
"""

import argparse
from pathlib import Path
import sys

from duaxel_control.resources import share_path
from duaxel_control.sim.closed_loop import LoopStalled
from duaxel_control.sim.jobs import run_experiment, run_name, run_suite, shipped_scenario_paths
from duaxel_control.sim.modes import FOLLOW_MODES, MODES
from duaxel_control.sim.report import README_BEGIN, README_END, suite_markdown, update_readme
from duaxel_control.sim.run import waypoints_of
from duaxel_control.sim.scenario import load_scenario, ScenarioError


def _scenario_argument(value):
    """A scenario file path, or the name of a shipped one (``ramp_left``)."""
    path = Path(value)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        return path
    return share_path('config', 'scenarios', f'{value}.yaml')


def _parser():
    parser = argparse.ArgumentParser(
        prog='duaxel_experiment',
        description='Run a scenario with roll compensation ON and OFF and compare them.')
    parser.add_argument('--scenario', default='ramp_right',
                        help='scenario YAML file or shipped name (default: ramp_right, the '
                             "paper's ramp under the right wheels)")
    parser.add_argument('--suite', action='store_true',
                        help='run every shipped scenario and write one table (suite.csv, '
                             'suite.md); --scenario is ignored')
    parser.add_argument('--skip', default='',
                        help='with --suite: comma-separated shipped scenario names to leave '
                             'out (e.g. obstacle_course, a 30-minute drive)')
    parser.add_argument('--output', default=None,
                        help='output folder (default: results/<scenario name>, or '
                             'results/suite with --suite)')
    parser.add_argument('--modes', default='on,off',
                        help='comma-separated subset of ' + ','.join(MODES) + ' (default: '
                             'on,off; steer-only and scaling-only apply one compensation term; '
                             'follow-on and follow-off drive a waypoints path with '
                             "duaxel_path_follower on the controller's odom)")
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument('--seed', type=int, default=None,
                       help='the plant noise seed of a single run per mode (default 0)')
    seeds.add_argument('--seeds', type=int, default=None,
                       help='run seeds 0..N-1 per mode; the summary gives the mean, the worst '
                            'seed and every seed (default with --suite: 1)')
    parser.add_argument('--duration', type=float, default=None,
                        help="simulated seconds to drive (default: the scenario's duration)")
    parser.add_argument('--jobs', type=int, default=1,
                        help='runs in parallel, each in a process of its own ROS domain '
                             '(ROS_DOMAIN_ID + 1, + 2, ...; default 1)')
    parser.add_argument('--worker-domains', default=None,
                        help='with --jobs: comma-separated ROS domain ids of the workers '
                             '(default: ROS_DOMAIN_ID + 1, + 2, ...)')
    parser.add_argument('--readme', default=None,
                        help=f'with --suite: write the table into this file between the lines '
                             f'{README_BEGIN!r} and {README_END!r}')
    parser.add_argument('--loop', choices=('ros', 'library'), default='ros',
                        help="'ros' (default): the nodes over real ROS topics, recorded as "
                             "bags; 'library': the nodes' runtimes in one process without ROS "
                             '(the same figures bit for bit, several times faster, no bags)')
    parser.add_argument('--no-bags', action='store_true', help='do not record ROS 2 bags')
    parser.add_argument('--no-plots', action='store_true', help='skip the figures')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    return parser


def main(argv=None):
    """Entry point of ``duaxel_experiment``; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    modes = tuple(m.strip().lower() for m in args.modes.split(',') if m.strip())
    unknown = [m for m in modes if m not in MODES]
    if unknown or not modes:
        parser.error(f"--modes: expected a subset of {','.join(MODES)}, got {args.modes!r}")
    if args.duration is not None and not args.duration > 0:
        parser.error(f'--duration: must be > 0 s, got {args.duration}')
    if args.seeds is not None and args.seeds < 1:
        parser.error(f'--seeds: must be >= 1, got {args.seeds}')
    if args.seed is not None and args.seed < 0:
        parser.error(f'--seed: must be >= 0, got {args.seed}')
    if args.jobs < 1:
        parser.error(f'--jobs: must be >= 1, got {args.jobs}')
    if args.readme is not None and not args.suite:
        parser.error('--readme needs --suite')
    domains = None
    if args.worker_domains is not None:
        try:
            domains = [int(d) for d in args.worker_domains.split(',')]
        except ValueError:
            domains = []
        if len(domains) < args.jobs or not all(0 <= d <= 232 for d in domains):
            parser.error(f'--worker-domains: expected {args.jobs} ids in 0..232, got '
                         f'{args.worker_domains!r}')
    seeds = (range(args.seeds) if args.seeds is not None
             else (args.seed if args.seed is not None else 0,))
    common = dict(modes=modes, seeds=tuple(seeds), plots=not args.no_plots,
                  show_progress=not args.quiet, duration=args.duration, bags=not args.no_bags,
                  workers=args.jobs, domains=domains, loop=args.loop)
    if args.suite:
        return _main_suite(args, common)
    try:
        scenario_path = _scenario_argument(args.scenario)
        scenario = load_scenario(scenario_path)
    except (FileNotFoundError, ScenarioError) as error:
        print(f'duaxel_experiment: error: {error}', file=sys.stderr)
        return 2
    if waypoints_of(scenario) is None and any(mode in FOLLOW_MODES for mode in modes):
        print(f'duaxel_experiment: error: the follow modes need a waypoints path; '
              f'{scenario.name} has a {scenario.path.type} path', file=sys.stderr)
        return 2
    output = Path(args.output) if args.output else Path('results') / scenario.name
    summaries, table, bags = run_experiment(scenario_path, output,
                                            seeded=args.seeds is not None, **common)
    print(f'\n{scenario.name}: {scenario.description.strip()}\n')
    print(table)
    stems = [run_name(scenario.name, m, s, args.seeds is not None) for m in modes for s in seeds]
    print(f'\nwrote {output}/: {", ".join(f"{stem}.csv" for stem in stems)}, '
          f'summary.md, summary.json' + ('' if args.no_plots else ', fig8.png, paths.png')
          + ''.join(f', top_down_{m}.png' for m in modes
                    if m in FOLLOW_MODES and not args.no_plots))
    for bag in bags:
        print(f'bag: {bag} (ros2 bag info {bag})')
    if not all(s['settled_on_flat_ground'] for s in summaries.values()):
        print('warning: a run ended with a wheel still on an obstacle; final values are NaN. '
              'Lengthen drive.duration in the scenario.', file=sys.stderr)
    return 0


def _main_suite(args, common):
    output = Path(args.output) if args.output else Path('results') / 'suite'
    skip = {name.strip() for name in args.skip.split(',') if name.strip()}
    shipped = shipped_scenario_paths()
    unknown = sorted(skip - {Path(path).stem for path in shipped})
    if unknown:
        print(f'duaxel_experiment: error: --skip: no shipped scenario {", ".join(unknown)}',
              file=sys.stderr)
        return 2
    try:
        rows = run_suite(output, scenarios=[p for p in shipped if Path(p).stem not in skip],
                         **common)
    except (FileNotFoundError, ScenarioError, LoopStalled) as error:
        print(f'duaxel_experiment: error: {error}', file=sys.stderr)
        return 2
    table = suite_markdown(rows, common['seeds'])
    print(f'\n{table}\n\nwrote {output}/suite.csv, {output}/suite.md and one folder per '
          f'scenario (summary.json, CSVs' + (', bags' if common['bags'] and args.loop == 'ros'
                                              else '') + ')')
    if args.readme is not None:
        try:
            update_readme(args.readme, table)
        except (OSError, ValueError) as error:
            print(f'duaxel_experiment: error: {error}', file=sys.stderr)
            return 2
        print(f'updated the suite table in {args.readme}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
