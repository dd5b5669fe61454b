"""The experiment's runs as jobs: one per (scenario, mode, seed), serial or in a process pool.

A job is a plain dict (picklable, for a spawned worker): the scenario file, the output folder,
the mode, the seed, the duration, whether to record a bag, and the control periods it will
take (the progress bar's unit). :func:`run_job` runs one and writes its CSV (and bag);
:func:`run_jobs` runs a list of them, each worker process in a ROS domain of its own
(:func:`worker_domains`), since every closed loop uses the same topic names.
:func:`run_experiment` and :func:`run_suite` are one scenario's and every shipped scenario's
jobs, run and reported (:mod:`duaxel_control.sim.report`).
"""

import multiprocessing
import os
from pathlib import Path
import sys

from tqdm import tqdm

from duaxel_control.resources import share_path
from duaxel_control.sim.domains import worker_domains
from duaxel_control.sim.closed_loop import LoopStalled
from duaxel_control.sim.metrics import ODOMETRY_COLUMNS, summarise
from duaxel_control.sim.modes import control_rate_of, controller_values, FOLLOW_MODES
from duaxel_control.sim.record import write_csv
from duaxel_control.sim.record_row import COLUMNS
from duaxel_control.sim.report import report_scenario, suite_markdown, suite_rows, write_suite_csv
from duaxel_control.sim.run import run_scenario, waypoints_of
from duaxel_control.sim.scenario import load_scenario

#: Attempts at one run before a stalled closed loop fails the experiment.
RUN_ATTEMPTS = 2


def run_name(scenario_name, mode, seed, seeded):
    """File stem of one run: ``ramp_right_on``, or ``ramp_right_on_seed3`` over several seeds.

    >>> run_name('ramp_right', 'on', 3, True), run_name('flat', 'off', 0, False)
    ('ramp_right_on_seed3', 'flat_off')
    """
    return f'{scenario_name}_{mode}' + (f'_seed{seed}' if seeded else '')


def run_job(job):
    """Run one (scenario, mode, seed), write its CSV and bag; return figures and time series.

    Returns ``{'summary', 'series', 'bag', 'periods'}``: the run's
    :func:`~duaxel_control.sim.metrics.summarise` (with ``goal_reached`` in the follow modes),
    its columns, the bag's path (or ``None``) and the control periods it ran.
    """
    scenario = load_scenario(job['scenario'])
    output = Path(job['output'])
    output.mkdir(parents=True, exist_ok=True)
    name = run_name(scenario.name, job['mode'], job['seed'], job['seeded'])
    library = job.get('loop', 'ros') == 'library'
    bag = output / 'bags' / name if job['bag'] and not library else None
    loop = None
    if library:
        from duaxel_control.sim.library_loop import LibraryLoop   # the nodes' runtimes, no ROS
        loop = LibraryLoop
    for attempt in range(1, RUN_ATTEMPTS + 1):
        try:
            record = run_scenario(job['scenario'], job['mode'], seed=job['seed'],
                                  duration=job['duration'], progress=job.get('progress'),
                                  bag=bag, loop=loop)
            break
        except LoopStalled as error:
            # A lockstep run is deterministic, so a run repeated after a stall (a starved or
            # disturbed middleware, not a result) gives the same figures.
            if attempt == RUN_ATTEMPTS:
                raise LoopStalled(f'{name}: {error} ({attempt} attempts)') from error
            print(f'duaxel_experiment: {name}: {error}; running it again', file=sys.stderr)
    write_csv(record, output / f'{name}.csv', COLUMNS)
    series = {column: record[column] for column in COLUMNS + ODOMETRY_COLUMNS
              if column in record}
    summary = summarise(record, waypoints_of(scenario) if job['mode'] in FOLLOW_MODES else None)
    if 'goal_reached' in record:
        summary['goal_reached'] = bool(record['goal_reached'])
    return {'summary': summary, 'series': series,
            'bag': None if bag is None else str(bag), 'periods': len(record['t'])}


def _init_worker(domains):
    """Give this worker process a ROS domain of its own (before its first rclpy context)."""
    os.environ['ROS_DOMAIN_ID'] = str(domains.get())


def run_jobs(jobs, *, run=run_job, workers=1, domains=None, show_progress=True,
             desc='experiment'):
    """Run the jobs (dicts, see :func:`run_job`) and return their results in the same order.

    One progress bar over all of them (in control periods); with ``workers`` > 1 they run in
    that many processes (spawned, each in its own ROS domain from ``domains`` or
    :func:`worker_domains`) and the bar advances as each run ends. ``run`` is what runs one
    job (a module-level function, for the spawned workers): called with the job and, when
    serial, ``progress`` (the bar's ``update``) in it; it returns a dict with the ``periods``
    it ran. Every job has ``scenario``, ``mode``, ``seed`` and ``periods``.
    """
    total = sum(job['periods'] for job in jobs)
    with tqdm(total=total, unit='step', desc=desc, file=sys.stderr, disable=not show_progress,
              mininterval=1.0) as bar:
        if workers <= 1 or len(jobs) <= 1:
            results = []
            for job in jobs:
                bar.set_postfix_str(f"{Path(job['scenario']).stem} {job['mode']} "
                                    f"seed {job['seed']}")
                results.append(run(dict(job, progress=bar.update)))
            return results
        workers = min(workers, len(jobs))
        context = multiprocessing.get_context('spawn')
        queue = context.Queue()
        for domain in (domains or worker_domains(workers))[:workers]:
            queue.put(domain)
        results = [None] * len(jobs)
        with context.Pool(workers, initializer=_init_worker, initargs=(queue,)) as pool:
            # Longest runs first, so the last one to finish is a short one.
            order = sorted(range(len(jobs)), key=lambda i: -jobs[i]['periods'])
            pending = {i: pool.apply_async(run, (jobs[i],)) for i in order}
            for i in order:
                results[i] = pending[i].get()
                bar.update(results[i]['periods'])
        return results


# ----------------------------------------------------------------------------------------------
# one scenario, several modes and seeds


def scenario_jobs(scenario_path, output_dir, modes, seeds, seeded, duration, bags, loop='ros'):
    """The scenario and its jobs: one per mode and seed, in that order (modes outermost).

    ``loop``: 'ros' (the nodes over ROS topics) or 'library' (their runtimes in one process,
    :class:`~duaxel_control.sim.library_loop.LibraryLoop`: the same figures, no bags).
    """
    scenario = load_scenario(scenario_path)
    jobs = []
    for mode in modes:
        rate = control_rate_of(controller_values(scenario, mode))
        seconds = scenario.drive.duration if duration is None else duration
        for seed in seeds:
            jobs.append(dict(scenario=str(scenario_path), output=str(output_dir), mode=mode,
                             seed=seed, seeded=seeded, duration=duration, bag=bags,
                             periods=round(seconds * rate), loop=loop))
    return scenario, jobs


def run_experiment(scenario_path, output_dir, *, modes=('on', 'off'), seeds=(0,), seeded=None,
                   plots=True, show_progress=True, duration=None, bags=True, workers=1,
                   domains=None, loop='ros'):
    """Run the scenario in each mode and seed; write CSVs, bags, figures and the summary.

    ``seeded`` (default: more than one seed) selects the multi-seed summary format (mean,
    ``<metric>_worst``, ``per_seed``) and the ``_seed<k>`` file names.
    Returns ``(summaries, table, bag paths)``.
    """
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    seeds = tuple(seeds)
    seeded = len(seeds) > 1 if seeded is None else seeded
    scenario, jobs = scenario_jobs(scenario_path, output_dir, modes, seeds, seeded, duration,
                                   bags, loop)
    results = run_jobs(jobs, workers=workers, domains=domains, show_progress=show_progress,
                       desc=scenario.name)
    return report_scenario(scenario, jobs, results, output_dir, modes, seeded, plots)


# ----------------------------------------------------------------------------------------------
# every shipped scenario


def shipped_scenario_paths():
    """Paths of every shipped scenario (``config/scenarios/*.yaml``), sorted by name."""
    return sorted(share_path('config', 'scenarios').glob('*.yaml'))


def run_suite(output_dir, *, scenarios=None, modes=('on', 'off'), seeds=(0,), plots=True,
              show_progress=True, duration=None, bags=True, workers=1, domains=None,
              loop='ros'):
    """Every scenario in every mode and seed, one progress bar; returns the suite's rows.

    Each scenario's outputs go to ``<output_dir>/<scenario>/`` as with :func:`run_experiment`
    (multi-seed format), and the table of all of them to ``suite.csv`` and ``suite.md``
    (:func:`~duaxel_control.sim.report.suite_rows`,
    :func:`~duaxel_control.sim.report.suite_markdown`).
    """
    output_dir = Path(output_dir)
    scenarios = shipped_scenario_paths() if scenarios is None else list(scenarios)
    plan, jobs = [], []
    for path in scenarios:
        name = load_scenario(path).name
        scenario, mine = scenario_jobs(path, output_dir / name, modes, tuple(seeds), True,
                                       duration, bags, loop)
        plan.append((scenario, len(jobs), len(mine)))
        jobs += mine
    results = run_jobs(jobs, workers=workers, domains=domains, show_progress=show_progress,
                       desc='suite')
    summaries = {}
    for scenario, first, count in plan:
        summaries[scenario.name] = report_scenario(
            scenario, jobs[first:first + count], results[first:first + count],
            output_dir / scenario.name, modes, True, plots)[0]
    rows = suite_rows(summaries)
    write_suite_csv(rows, output_dir / 'suite.csv')
    (output_dir / 'suite.md').write_text(suite_markdown(rows, seeds) + '\n', encoding='utf-8')
    return rows
