r"""Which compensation term wins or loses where: the ablation table of docs/results.md.

Each case (a scenario, optionally shortened) is driven closed loop through the nodes, as
``duaxel_experiment`` drives it, in these variants:

- ``on``, ``off``, ``steer-only``, ``scaling-only``: the experiment's modes, as shipped (the
  terrain model's ground reference);
- ``ideal-on``, ``ideal-off``: ``on`` and ``off`` with the ``ideal`` sensor profile (noiseless:
  one seed, every seed is the same run);
- ``paper-on``, ``paper-steer-only``, ``paper-scaling-only``, ``paper-ideal-on``: the same with
  the paper's ground reference (``ground_reference: contacts``: the two lowest contacts and the
  ground tilt learnt while all four contacts are coplanar);
- ``paper-no-ground-tilt``: ``paper-on`` with the IMU tilt taken as level ground's instead of
  the learnt one (``DuAxelController(learn_ground_tilt=False)``);
- ``right-first-on``, ``right-first-off``: ``on`` and ``off`` on a plant whose URDF lists each
  Axel's right wheel before its left (:func:`right_wheels_first`). pybullet's solver takes the
  wheels' contacts in that order and is the closed loop's only left/right asymmetry: on a
  ``+mirror`` copy of a case these runs are the mirror images of the shipped plant's runs on
  the case.

Usage (from the repository root)::

    scripts/run.sh python scripts/compensation_ablation.py --seeds 3 --jobs 2 \\
        --output results/ablation [--cases rough_arc,obstacle_course@610] [--variants on,off]

A case is a shipped scenario's name or a scenario file, with ``@SECONDS`` to drive it for that
long instead of its ``drive.duration`` (the run must still end with every wheel on flat
ground), ``+mirror`` for a copy of it with every obstacle mirrored across the path's start
line (``side`` swapped, ``y`` and ``yaw`` negated; a straight path along x only), and
``+flat`` for a copy of it with its obstacles removed (on an arc the final
heading error includes the start's: the Axels swing to the arc's steer while the rover drives
on, in every mode, so the flat copy's figures are what no terrain adds). On flat ground every
mode drives the same commands, so a ``+flat`` copy runs only in ``off`` and ``ideal-off`` (of
the variants asked for), seed 0 (OFF uses no IMU: every seed is the same run), and every
variant's run is compared with those.

Writes ``ablation.md`` (final heading error and final lateral offset, mean and worst seed;
then, for every case run beside its ``+flat`` copy, the terrain's share of them: see
:func:`terrain_share`), ``ablation.json`` (every run's figures) and each run's CSV under
``runs/``.
"""

import argparse
import functools
import json
import math
import os
from pathlib import Path
import sys

import yaml

PAPER = {'ground_reference': 'contacts'}
VARIANTS = {
    # name: (experiment mode, controller parameter overrides, library keywords, sensors)
    'on': ('on', {}, {}, None),
    'off': ('off', {}, {}, None),
    'steer-only': ('steer-only', {}, {}, None),
    'scaling-only': ('scaling-only', {}, {}, None),
    'ideal-on': ('on', {}, {}, 'ideal'),
    'ideal-off': ('off', {}, {}, 'ideal'),
    'paper-on': ('on', PAPER, {}, None),
    'paper-steer-only': ('steer-only', PAPER, {}, None),
    'paper-scaling-only': ('scaling-only', PAPER, {}, None),
    'paper-no-ground-tilt': ('on', PAPER, {'learn_ground_tilt': False}, None),
    'paper-ideal-on': ('on', PAPER, {}, 'ideal'),
    'right-first-on': ('on', {}, {}, None),
    'right-first-off': ('off', {}, {}, None),
}
#: The variants run on the plant with each Axel's right wheel listed first in the URDF.
RIGHT_FIRST = ('right-first-on', 'right-first-off')
#: The variants a ``+flat`` copy runs in: on flat ground every mode drives the same commands.
FLAT_VARIANTS = ('off', 'ideal-off')
DEFAULT_CASES = ('rough_arc', 'rough_arc+flat', 'arc_over_obstacle', 'arc_over_obstacle+flat',
                 'arc_over_ramp', 'arc_over_ramp+flat', 'obstacle_course@610', 'oblique_ramp',
                 'rock_field', 'full_width_ramp', 'ramp_right', 'flat')


def _scenario_file(name, output, sensors, flat=False, mirror=False):
    """The case's scenario file, or its copy under ``output`` (sensors, obstacles changed)."""
    from duaxel_control.sim.experiment import _scenario_argument

    path = Path(_scenario_argument(name))
    if sensors is None and not flat and not mirror:
        return path
    document = yaml.safe_load(path.read_text(encoding='utf-8'))
    name = document.get('name', path.stem)
    if flat:
        document['obstacles'] = []
        name += '_flat'
    if mirror:
        document['obstacles'] = mirrored_obstacles(document)
        name += '_mirror'
    if sensors is not None:
        document['sensors'] = {'profile': sensors}
        name += f'_{sensors}'
    document['name'] = name
    copy = Path(output) / 'scenarios' / f"{document['name']}.yaml"
    copy.parent.mkdir(parents=True, exist_ok=True)
    copy.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    return copy


def mirrored_obstacles(document):
    """A scenario document's obstacles mirrored across its path's start line (y -> -y).

    A one-sided obstacle changes sides; a placed one has its ``y`` and ``yaw`` negated. Only a
    straight path along x from a start on it, without rough ground, has such a mirror image.

    >>> mirrored_obstacles({'path': {'type': 'straight', 'heading': 0.0}, 'obstacles': [
    ...     {'type': 'ramp', 'x': 2.1, 'side': 'right'}, {'type': 'box', 'x': 5, 'y': -0.5,
    ...     'yaw': 0.2}]})
    [{'type': 'ramp', 'x': 2.1, 'side': 'left'}, {'type': 'box', 'x': 5, 'y': 0.5, 'yaw': -0.2}]
    """
    path, start = document.get('path', {}), document.get('start', {})
    if (path.get('type') != 'straight' or path.get('heading', 0.0) != 0.0
            or start.get('y', 0.0) != 0.0 or start.get('yaw', 0.0) != 0.0):
        raise ValueError('+mirror needs a straight path along x from y = 0, yaw = 0')
    obstacles = []
    for obstacle in document.get('obstacles') or []:
        if obstacle.get('type') == 'heightfield':
            raise ValueError('+mirror: rough ground (a heightfield) has no mirrored copy')
        obstacle = dict(obstacle)
        if 'side' in obstacle:
            obstacle['side'] = {'left': 'right', 'right': 'left'}[obstacle['side']]
        for key in ('y', 'yaw'):
            if key in obstacle:
                obstacle[key] = -obstacle[key]
        obstacles.append(obstacle)
    return obstacles


def right_wheels_first(path):
    """Write the rover's URDF with each Axel's right wheel listed first to ``path``.

    pybullet numbers the links in the file's order and its sequential-impulse solver takes the
    wheels' contacts in that order; nothing else changes. Returns ``path``.
    """
    import xml.etree.ElementTree as ET

    from duaxel_control.resources import urdf_path

    tree = ET.parse(str(urdf_path()))
    root = tree.getroot()
    children = list(root)
    for axel in ('rear', 'front'):
        blocks = {side: [element for element in children
                         if element.tag in ('joint', 'link') and element.get('name') in (
                             f'{axel}_{side}_wheel_joint', f'{axel}_{side}_wheel')]
                  for side in ('left', 'right')}
        first = children.index(blocks['left'][0])
        for element in blocks['left'] + blocks['right']:
            children.remove(element)
        children[first:first] = blocks['right'] + blocks['left']
    root[:] = children
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Written aside and renamed: workers running at once write the same file.
    partial = path.with_name(f'{path.name}.{os.getpid()}')
    tree.write(str(partial))
    os.replace(partial, path)
    return path


def _run(job):
    """One run in this process: the variant's switches, the closed loop, its figures.

    Returns ``{'figures', 'periods'}`` (:func:`~duaxel_control.sim.jobs.run_jobs` runs it).
    """
    from duaxel_control import controller, controller_runtime
    from duaxel_control.sim.library_loop import LibraryLoop
    from duaxel_control.sim.metrics import summarise
    from duaxel_control.sim.record import write_csv
    from duaxel_control.sim.record_row import COLUMNS
    from duaxel_control.sim.run import run_scenario

    mode, overrides, keywords, _ = VARIANTS[job['variant']]
    # The runtime builds its library controller through this name: the variant's keywords
    # reach it (and a variant without any gets the plain class back).
    controller_runtime.DuAxelController = functools.partial(controller.DuAxelController,
                                                            **keywords)
    # The plant loads the rover through this name (world.spawn_rover); set on every run, as
    # one process may run several.
    from duaxel_control import resources
    from duaxel_control.sim import world

    world.urdf_path = resources.urdf_path
    if job['variant'] in RIGHT_FIRST:
        swapped = right_wheels_first(Path(job['output']) / 'urdf' / 'duaxel_right_first.urdf')
        world.urdf_path = lambda: swapped
    values = None
    if overrides:
        from duaxel_control.sim.modes import controller_values
        from duaxel_control.sim.scenario import load_scenario

        values = dict(controller_values(load_scenario(job['scenario'])), **overrides)
    # The library loop: the nodes' runtimes on the plant without ROS (bit-identical to the
    # ROS loop, test/test_library_loop.py), several times faster.
    record = run_scenario(job['scenario'], mode, seed=job['seed'], duration=job['duration'],
                          controller=values, progress=job.get('progress'), loop=LibraryLoop)
    name = f"{job['case_stem']}_{job['variant']}_seed{job['seed']}.csv"
    csv = Path(job['output']) / 'runs' / name
    csv.parent.mkdir(parents=True, exist_ok=True)
    write_csv(record, csv, COLUMNS)
    summary = summarise(record)
    figures = {key: summary[key] for key in ('final_heading_error_deg', 'final_lateral_offset_cm',
                                             'max_lateral_offset_cm', 'settled_on_flat_ground')}
    # Signed, for the terrain's share (the absolute values cannot be differenced).
    figures['final_heading_signed_deg'] = math.degrees(float(record['heading_error'][-1]))
    figures['final_lateral_signed_cm'] = 100 * float(record['lateral_offset'][-1])
    return {'figures': figures, 'periods': len(record['t'])}


def _periods(scenario, mode, seconds):
    """The control periods of one run (the progress bar's unit)."""
    from duaxel_control.sim.modes import control_rate_of, controller_values
    from duaxel_control.sim.scenario import load_scenario

    scenario = load_scenario(scenario)
    rate = control_rate_of(controller_values(scenario, mode))
    return round((scenario.drive.duration if seconds is None else seconds) * rate)


def _case(text):
    """``(scenario, seconds or None, flat, mirror)`` of ``NAME[+flat|+mirror][@SECONDS]``."""
    name, _, seconds = text.partition('@')
    name, flat = (name[:-len('+flat')], True) if name.endswith('+flat') else (name, False)
    name, mirror = (name[:-len('+mirror')], True) if name.endswith('+mirror') else (name, False)
    return name, (float(seconds) if seconds else None), flat, mirror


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


def terrain_share(run, flat, radius=None):
    """What the terrain adds to a run's end: its signed final figures less its flat copy's.

    On flat ground every mode drives the same commands, so a flat copy's final heading error
    and lateral offset are what the drive itself leaves (on an arc, mostly the start: the Axels
    swing to the arc's steer while the rover drives on), and a compensation that cancelled the
    terrain's effect completely would end at them, not at zero. On an arc of radius ``R`` the
    rover ends on a circle of that radius; what a disturbance changes is where its centre lies.
    A centre moved by ``c`` leaves a heading error of ``c_t / R`` (``c_t`` along the path's
    tangent at the end) and a lateral offset ``c_n`` (across it), and where the run ends on the
    arc decides how ``c`` splits between the two. So the terrain's share is compared as the
    centre's shift ``hypot(R dpsi, dy)``, which does not depend on where the run ends.

    Args:
        run, flat: figures with ``final_heading_signed_deg`` and ``final_lateral_signed_cm``.
        radius: the arc's radius (m), or None for a straight path (no shift then).

    Returns:
        ``(heading deg, lateral cm, centre shift cm or None)``.

    >>> share = terrain_share({'final_heading_signed_deg': 0.2, 'final_lateral_signed_cm': -1.0},
    ...                       {'final_heading_signed_deg': 0.1, 'final_lateral_signed_cm': 2.0},
    ...                       6.0)
    >>> [round(value, 3) for value in share]
    [0.1, -3.0, 3.178]
    """
    heading = run['final_heading_signed_deg'] - flat['final_heading_signed_deg']
    lateral = run['final_lateral_signed_cm'] - flat['final_lateral_signed_cm']
    shift = None
    if radius is not None:
        shift = math.hypot(100 * abs(radius) * math.radians(heading), lateral)
    return heading, lateral, shift


def share_table(results, cases, variants, radii):
    """Markdown: the terrain's share (:func:`terrain_share`) per case with a ``+flat`` copy.

    Each run is paired with its flat copy's run in the same sensors (``off``, or ``ideal-off``
    for the ideal variants); mean over the seeds, the largest magnitude in brackets.
    """
    header = ['case', 'figure'] + list(variants)
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for case in cases:
        name, seconds, flat, _ = _case(case)
        flat_case = name + '+flat' + (f'@{seconds:g}' if seconds is not None else '')
        if flat or flat_case not in results:
            continue
        shares = {}
        for variant in variants:
            sensors = VARIANTS[variant][3]
            runs = results[case].get(variant)
            copies = results[flat_case].get('ideal-off' if sensors == 'ideal' else 'off')
            if not runs or not copies:
                continue
            if not all(r['settled_on_flat_ground'] for r in runs + copies):
                continue
            shares[variant] = [terrain_share(r, copies[0], radii[case]) for r in runs]
        rows = (('heading [deg]', 0, '{:+.3f}'), ('lateral [cm]', 1, '{:+.2f}'))
        if radii[case] is not None:
            rows += (('centre shift [cm]', 2, '{:.2f}'),)
        for label, index, fmt in rows:
            cells = [f'`{case}` terrain share', label]
            for variant in variants:
                values = [share[index] for share in shares.get(variant, ())]
                if not values:
                    cells.append('')
                    continue
                mean = fmt.format(sum(values) / len(values))
                cells.append(mean if len(values) == 1
                             else f'{mean} ({fmt.format(max(values, key=abs))})')
            lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) if len(lines) > 2 else ''


def _radius(scenario):
    """The path's radius (m) of an arc scenario, None for any other path."""
    from duaxel_control.sim.scenario import load_scenario

    path = load_scenario(scenario).path
    return path.radius if path.type == 'arc' else None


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
    jobs, radii = [], {}
    for case in cases:
        name, seconds, flat, mirror = _case(case)
        radii[case] = _radius(_scenario_file(name, output, None))
        for variant in variants:
            if flat and variant not in FLAT_VARIANTS:
                continue
            mode, _, _, sensors = VARIANTS[variant]
            path = _scenario_file(name, output, sensors, flat, mirror)
            periods = _periods(path, mode, seconds)
            for seed in range(1 if sensors == 'ideal' or flat else args.seeds):
                jobs.append(dict(case=case, case_stem=case.replace('@', '_').replace('+', '_'),
                                 variant=variant, mode=mode, seed=seed, scenario=str(path),
                                 duration=seconds, output=str(output), periods=periods))
    from duaxel_control.sim.jobs import run_jobs

    results = {}
    for job, result in zip(jobs, run_jobs(jobs, run=_run, workers=args.jobs, desc='ablation')):
        figures = dict(result['figures'], seed=job['seed'])
        results.setdefault(job['case'], {}).setdefault(job['variant'], []).append(figures)
        print(f"{job['case']} {job['variant']} seed {job['seed']}: "
              f"heading {figures['final_heading_error_deg']:.3f} deg, lateral "
              f"{figures['final_lateral_offset_cm']:.2f} cm", file=sys.stderr, flush=True)
    output.mkdir(parents=True, exist_ok=True)
    (output / 'ablation.json').write_text(json.dumps(results, indent=2, default=_plain) + '\n',
                                          encoding='utf-8')
    text = table(results, cases, variants)
    shares = share_table(results, cases, variants, radii)
    if shares:
        text += ("\n\nThe terrain's share: final figures less the flat copy's (signed), and "
                 "on an arc the shift of the final circle's centre.\n\n" + shares)
    (output / 'ablation.md').write_text(
        f'Final heading error and final lateral offset, mean over seeds 0-{args.seeds - 1} '
        f'(worst seed); ideal sensors: one run.\n\n{text}\n', encoding='utf-8')
    print(text)
    return 0


def _plain(value):
    return None if isinstance(value, float) and math.isnan(value) else str(value)


if __name__ == '__main__':
    sys.exit(main())
