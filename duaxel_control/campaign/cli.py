"""``scripts/run.sh campaign ...``: run, report and tune campaigns from the command line.

::

    campaign run SPEC --output DIR [--jobs N | --ray local|auto|ADDRESS] [--resume]
    campaign report DIR
    campaign tune SPEC --output DIR --trials N [--jobs N | --ray ...] [--resume]
    campaign plan SPEC              validate the spec and list its runs, run nothing

``SPEC`` is a file or the name of a shipped spec (``config/campaigns/<name>.yaml``). Exit codes:
0 done (failed or timed-out runs are results, not errors), 2 a refused spec or folder, 130
interrupted (``--resume`` continues).
"""

import argparse
import signal
import sys

from duaxel_control.campaign.executors import LocalExecutor
from duaxel_control.campaign.worker import DEFAULT_FUNCTION
from duaxel_control.campaign.store import StoreError
from duaxel_control.campaign.values import SpecError

PROG = 'scripts/run.sh campaign'


def _domains(text):
    """``LO-HI`` or ``a,b,c``: ROS domain ids for the workers."""
    try:
        if '-' in text:
            low, high = (int(v) for v in text.split('-', 1))
            ids = list(range(low, high + 1))
        else:
            ids = [int(v) for v in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected LO-HI or a,b,c, got {text!r}') from None
    if not ids or not all(0 <= d <= 232 for d in ids):
        raise argparse.ArgumentTypeError(f'domain ids must be in 0..232, got {text!r}')
    return ids


def _executor_arguments(parser):
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--ray', default=None, metavar='local|auto|ADDRESS',
                       help='run on Ray: local starts a Ray instance for this campaign and '
                            'stops it after (with --jobs N CPUs); auto or ADDRESS joins a '
                            'running cluster, as ray.init means them')
    parser.add_argument('--jobs', type=int, default=None,
                        help='runs in parallel on this machine, each in a worker process of '
                             'its own ROS domain (default 1); with --ray local: its CPUs')
    parser.add_argument('--domains', type=_domains, default=None,
                        help='ROS domain ids the workers lease from, LO-HI or a,b,c (default: '
                             'ROS_DOMAIN_ID + 1, + 2, ...)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    # The run function (module:function), for tests of the executors and the store.
    parser.add_argument('--run-function', default=DEFAULT_FUNCTION, help=argparse.SUPPRESS)


def _parser():
    parser = argparse.ArgumentParser(
        prog=PROG, description='Judge the controller over distributions of terrain, sensors '
                               'and gains (docs/campaigns.md).')
    commands = parser.add_subparsers(dest='command', required=True)
    run = commands.add_parser('run', help='run a campaign into a folder')
    run.add_argument('spec', help='campaign spec file or shipped name')
    run.add_argument('--output', required=True, help='the campaign folder')
    run.add_argument('--resume', action='store_true',
                     help='continue the campaign in --output: run only what is not done')
    run.add_argument('--no-report', action='store_true', help='skip report.md')
    _executor_arguments(run)
    report = commands.add_parser('report', help='write DIR/report.md from DIR/runs.parquet')
    report.add_argument('directory')
    tune = commands.add_parser('tune', help='tune controller/follower parameters (Optuna)')
    tune.add_argument('spec')
    tune.add_argument('--output', required=True)
    tune.add_argument('--trials', type=int, required=True)
    tune.add_argument('--resume', action='store_true')
    _executor_arguments(tune)
    plan = commands.add_parser('plan', help='validate a spec and list its runs')
    plan.add_argument('spec')
    return parser


def make_executor(args, parser):
    """The executor the arguments ask for."""
    if args.jobs is not None and args.jobs < 1:
        parser.error(f'--jobs: must be >= 1, got {args.jobs}')
    if args.ray is None:
        jobs = args.jobs or 1
        return LocalExecutor(jobs, domains=args.domains, function=args.run_function)
    if args.jobs is not None and args.ray != 'local':
        parser.error('--jobs goes with --ray local only (a running cluster has its own CPUs)')
    from duaxel_control.campaign.ray_executor import RayExecutor  # Ray only when asked for

    return RayExecutor(args.ray, cpus=args.jobs, domains=args.domains,
                       function=args.run_function)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    """Entry point; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        if args.command == 'report':
            from duaxel_control.campaign.report import write_report

            path = write_report(args.directory)
            print(f'wrote {path}')
            return 0
        from duaxel_control.campaign.spec import load_spec

        spec = load_spec(args.spec)
        if args.command == 'plan':
            return _plan(spec)
        executor = make_executor(args, parser)
        if args.command == 'run':
            return _run(spec, args, executor)
        return _tune(spec, args, executor)
    except (SpecError, StoreError) as error:
        print(f'campaign: error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        output = getattr(args, 'output', None)
        print(f'\ncampaign: interrupted; `{PROG} {args.command} {getattr(args, "spec", "")} '
              f'--output {output} --resume` continues it', file=sys.stderr)
        return 130


def _plan(spec):
    from duaxel_control.campaign.plan import plan_runs

    runs = plan_runs(spec)
    held = plan_runs(spec, 'held_out') if spec.held_out else []
    for run in runs + held:
        print(run.run_id)
    print(f'{spec.name}: {len(runs)} runs' + (f' (+ {len(held)} held out)' if held else '')
          + f', spec hash {spec.spec_hash}', file=sys.stderr)
    return 0


def _run(spec, args, executor):
    from duaxel_control.campaign.campaign import run_campaign

    with executor:
        counts = run_campaign(spec, args.output, executor, resume=args.resume,
                              show_progress=not args.quiet, report=not args.no_report)
    done = counts['ok'] + counts['failed'] + counts['timeout']
    print(f'{spec.name}: {done} runs now ({counts["ok"]} ok, {counts["failed"]} failed, '
          f'{counts["timeout"]} timed out), {counts["skipped"]} done before; '
          f'{args.output}/runs.parquet' + ('' if args.no_report else
                                           f', {args.output}/report.md'))
    return 0


def _tune(spec, args, executor):
    from duaxel_control.campaign.tune import tune

    if spec.tune is None:
        raise SpecError(f'{spec.source}: tune: required for campaign tune')
    if args.trials < 1:
        raise SpecError(f'--trials: must be >= 1, got {args.trials}')
    with executor:
        path = tune(spec, args.output, executor, trials=args.trials, resume=args.resume,
                    show_progress=not args.quiet)
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
