r"""Which compensation term wins or loses where: the ablation table of docs/results_notes.md.

Each case (a scenario, optionally shortened) is driven closed loop through the nodes, as
``duaxel_experiment`` drives it, in these variants:

- ``on``, ``off``, ``steer-only``, ``scaling-only``: the experiment's modes;
- ``no-ground-tilt``: ``on`` with the controller taking the IMU tilt as level ground's instead
  of learning the ground plane's (``DuAxelController(learn_ground_tilt=False)``);
- ``paper-reference``: ``on`` with the paper's ground reference (the two lowest contacts and
  the learned ground tilt) instead of the terrain model (``ground_reference: contacts``);
- ``ideal-on``, ``ideal-off``: ``on`` and ``off`` with the ``ideal`` sensor profile (noiseless:
  one seed, every seed is the same run).

Usage (from the repository root)::

    scripts/run.sh python scripts/compensation_ablation.py --seeds 3 --jobs 2 \\
        --output results/ablation [--cases rough_arc,obstacle_course@610] [--variants on,off]

A case is a shipped scenario's name or a scenario file, with ``@SECONDS`` to drive it for that
long instead of its ``drive.duration`` (the run must still end with every wheel on flat
ground). Writes ``ablation.md`` (final heading error and final lateral offset, mean and worst
seed), ``ablation.json`` (every run's figures) and each run's CSV under ``runs/``.
"""

import argparse
import functools
import json
import math
import multiprocessing
import os
from pathlib import Path
import sys

import yaml

VARIANTS = {
    # name: (experiment mode, controller parameter overrides, library keywords, sensors)
    'on': ('on', {}, {}, None),
    'off': ('off', {}, {}, None),
    'steer-only': ('steer-only', {}, {}, None),
    'scaling-only': ('scaling-only', {}, {}, None),
    'no-ground-tilt': ('on', {}, {'learn_ground_tilt': False}, None),
    'paper-reference': ('on', {'ground_reference': 'contacts'}, {}, None),
    'ideal-on': ('on', {}, {}, 'ideal'),
    'ideal-off': ('off', {}, {}, 'ideal'),
}
DEFAULT_CASES = ('rough_arc', 'arc_over_obstacle', 'obstacle_course@610', 'oblique_ramp',
                 'arc_over_ramp', 'rock_field', 'full_width_ramp', 'ramp_right', 'flat')


def _scenario_file(name, output, sensors):
    """The case's scenario file; with ``sensors`` a copy under ``output`` with that profile."""
    from duaxel_control.sim.experiment import _scenario_argument

    path = Path(_scenario_argument(name))
    if sensors is None:
        return path
    document = yaml.safe_load(path.read_text(encoding='utf-8'))
    document['sensors'] = {'profile': sensors}
    document['name'] = f"{document.get('name', path.stem)}_{sensors}"
    copy = Path(output) / 'scenarios' / f"{document['name']}.yaml"
    copy.parent.mkdir(parents=True, exist_ok=True)
    copy.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    return copy


def _run(job):
    """One run in this (worker) process: the variant's switches, the closed loop, its figures."""
    from duaxel_control import controller, controller_runtime
    from duaxel_control.sim import experiment
    from duaxel_control.sim.metrics import summarise

    mode, overrides, keywords, _ = VARIANTS[job['variant']]
    # The runtime builds its library controller through this name: the variant's keywords
    # reach it (and a variant without any gets the plain class back).
    controller_runtime.DuAxelController = functools.partial(controller.DuAxelController,
                                                            **keywords)
    values = None
    if overrides:
        from duaxel_control.sim.closed_loop import controller_values
        from duaxel_control.sim.scenario import load_scenario

        values = dict(controller_values(load_scenario(job['scenario'])), **overrides)
    record = experiment.run_scenario(job['scenario'], mode, seed=job['seed'],
                                     duration=job['duration'], controller=values)
    name = f"{job['case_stem']}_{job['variant']}_seed{job['seed']}.csv"
    csv = Path(job['output']) / 'runs' / name
    csv.parent.mkdir(parents=True, exist_ok=True)
    experiment.write_csv(record, csv)
    summary = summarise(record)
    return {key: summary[key] for key in ('final_heading_error_deg', 'final_lateral_offset_cm',
                                          'max_lateral_offset_cm', 'settled_on_flat_ground')}


def _init_worker(domains):
    os.environ['ROS_DOMAIN_ID'] = str(domains.get())


def _case(text):
    name, _, seconds = text.partition('@')
    return name, (float(seconds) if seconds else None)


def _cell(runs, key, fmt):
    values = [run[key] for run in runs]
    if not all(run['settled_on_flat_ground'] for run in runs):
        return 'not settled'
    if len(values) == 1:
        return fmt.format(values[0])
    return f'{fmt.format(sum(values) / len(values))} ({fmt.format(max(values))})'


def table(results, cases, variants):
    """Markdown: per case and variant, the final heading error and lateral offset."""
    header = ['case', 'figure'] + list(variants)
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for case in cases:
        for key, label, fmt in (('final_heading_error_deg', 'heading [deg]', '{:.3f}'),
                                ('final_lateral_offset_cm', 'lateral [cm]', '{:.2f}')):
            cells = [f'`{case}`', label]
            for variant in variants:
                runs = results.get(case, {}).get(variant)
                cells.append(_cell(runs, key, fmt) if runs else '')
            lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def main(argv=None):
    """Run the cases in the variants, print the table; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--cases', default=','.join(DEFAULT_CASES))
    parser.add_argument('--variants', default=','.join(VARIANTS))
    parser.add_argument('--seeds', type=int, default=3)
    parser.add_argument('--jobs', type=int, default=1)
    parser.add_argument('--output', default='results/ablation')
    args = parser.parse_args(argv)
    cases = [c.strip() for c in args.cases.split(',') if c.strip()]
    variants = [v.strip() for v in args.variants.split(',') if v.strip()]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f'unknown variants {unknown}: expected some of {list(VARIANTS)}')
    output = Path(args.output)
    jobs = []
    for case in cases:
        name, seconds = _case(case)
        for variant in variants:
            sensors = VARIANTS[variant][3]
            path = _scenario_file(name, output, sensors)
            for seed in range(1 if sensors == 'ideal' else args.seeds):
                jobs.append(dict(case=case, case_stem=case.replace('@', '_'),
                                 variant=variant, seed=seed, scenario=str(path),
                                 duration=seconds, output=str(output)))
    from duaxel_control.sim.experiment import worker_domains

    context = multiprocessing.get_context('spawn')
    queue = context.Queue()
    for domain in worker_domains(args.jobs):
        queue.put(domain)
    results = {}
    with context.Pool(args.jobs, initializer=_init_worker, initargs=(queue,)) as pool:
        pending = [(job, pool.apply_async(_run, (job,))) for job in jobs]
        for done, (job, result) in enumerate(pending, 1):
            figures = dict(result.get(), seed=job['seed'])
            results.setdefault(job['case'], {}).setdefault(job['variant'], []).append(figures)
            print(f"[{done}/{len(jobs)}] {job['case']} {job['variant']} seed {job['seed']}: "
                  f"heading {figures['final_heading_error_deg']:.3f} deg, lateral "
                  f"{figures['final_lateral_offset_cm']:.2f} cm", file=sys.stderr, flush=True)
    output.mkdir(parents=True, exist_ok=True)
    (output / 'ablation.json').write_text(json.dumps(results, indent=2, default=_plain) + '\n',
                                          encoding='utf-8')
    text = table(results, cases, variants)
    (output / 'ablation.md').write_text(
        f'Final heading error and final lateral offset, mean over seeds 0-{args.seeds - 1} '
        f'(worst seed); ideal sensors: one run.\n\n{text}\n', encoding='utf-8')
    print(text)
    return 0


def _plain(value):
    return None if isinstance(value, float) and math.isnan(value) else str(value)


if __name__ == '__main__':
    sys.exit(main())
