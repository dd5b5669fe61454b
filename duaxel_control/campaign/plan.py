"""A campaign's runs: every case sampled into terrains, each terrain into plain scenario files.

:func:`plan_runs` expands a :class:`~.spec.CampaignSpec` into :class:`Run` s, one per
terrain x controller/follower grid combination x mode x plant seed. Terrain ``k`` of case
``i`` is drawn from ``numpy.random.default_rng([spec.seed, split, i, k])`` (``split`` 0 for
``cases``, 1 for ``held_out``), in a fixed order of fields, so the same spec always gives the
same runs, and adding terrains to a case (``count``) keeps the ones before.

A family's terrain goes *along the base scenario's path* (:mod:`.course`), between
:data:`START_CLEARANCE` m from the start and :data:`END_CLEARANCE` m before the end of the drive,
so the rover starts on flat ground and ends with every wheel back on it (where its final figures
are taken). An obstacle's ``x`` is its distance along the path (where a ramp's up-slope starts,
a box's or bump's centre), ``side``/``y`` its place across it, ``yaw`` its direction relative to
the path's tangent; the heightfield covers the band ``half_width`` m either side. A terrain that
does not fit (an ``x`` range beyond the clearances, a rough patch reaching under the wheels at
the start or the end, a drive too short for any terrain, a turn tighter than passive steering
allows) is refused with a :class:`~.values.SpecError` naming the field, as is every scenario the
scenario parser refuses, before any run starts.

:func:`write_scenarios` writes each run's scenario as ``<dir>/<run_id>.yaml``:
``scripts/run.sh experiment --scenario <that file> --modes <mode> --seed <seed>`` re-runs it.
"""

import copy
from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np
import yaml

from duaxel_control.campaign.course import nominal_course, outside
from duaxel_control.campaign.schema import parameter_problems, run_controller_values
from duaxel_control.campaign.values import Fixed, SpecError
from duaxel_control.odometry import OdometryConfig
from duaxel_control.sim.scenario import parse_scenario, ScenarioError

#: Distance along the path (m) before which no terrain starts: the front wheels touch the ground
#: L/2 = 0.6 m ahead of the body, and a wheel is r = 0.25 m long each way.
START_CLEARANCE = 1.0
#: Distance (m) before the end of the drive after which no terrain reaches: the rear wheels are
#: L/2 behind the body, plus a wheel radius and 0.3 m of flat ground to settle on.
END_CLEARANCE = 1.15
#: Least along-path length (m) a terrain needs.
MIN_TERRAIN = 1.0
#: Clearance (m) beyond a wheel radius of the wheels' contacts from a rough patch at the start
#: and the end.
WHEEL_MARGIN = 0.1
#: ``split`` of the sampling streams.
SPLITS = {'cases': 0, 'held_out': 1}


@dataclass(frozen=True)
class Run:
    """One closed-loop run: a terrain's scenario in one ``mode`` with one plant ``seed``.

    ``terrain`` names the sampled terrain and grid combination (the runs of every mode and seed
    of one terrain share it: ON and OFF pair on it); ``params`` are the sampled parameters
    ``{column: value}``; ``scenario`` is the scenario mapping written to the run's file.
    """

    run_id: str
    case: int
    label: str
    family: str
    member: int
    terrain: str
    combo: int
    mode: str
    seed: int
    split: str
    params: dict
    scenario: dict


def _geometry(controller):
    values = run_controller_values(controller)
    return (float(values['wheelbase']), float(values['wheel_separation']),
            float(values['wheel_radius']), float(values['max_steer_angle']))


def startup_hold(controller):
    """Seconds the controller holds the wheels at start for its gyro calibration (0 if off).

    A run's drive starts at once, so a scenario's ``drive.duration`` includes this hold; a
    case's ``duration`` is driving time, and the run adds it.
    """
    values = run_controller_values(controller)
    return OdometryConfig().gyro_bias_time if values['odom_startup_calibration'] else 0.0


def _fixed_values(parameters):
    """The overrides of ``parameters`` that are one value for every run (no draw, no grid)."""
    fixed = {name: sampler.value for name, sampler in parameters.sampled.items()
             if isinstance(sampler, Fixed)}
    fixed.update({name: values[0] for name, values in parameters.grid.items()
                  if len(values) == 1})
    return fixed


def _sample_path(case, rng, data, params, geometry, hold):
    drive = dict(data.get('drive') or {})
    path = dict(data.get('path') or {'type': 'straight'})
    if case.speed is not None:
        drive['linear'] = params['speed'] = case.speed.sample(rng)
    if case.duration is not None:
        params['duration'] = case.duration.sample(rng)
        drive['duration'] = params['duration'] + hold
    linear = float(drive.get('linear', 0.1))
    spec = case.path
    if spec is not None and spec.type == 'straight':
        path = {'type': 'straight', 'heading': spec.heading.sample(rng)}
        drive['angular'] = 0.0
    elif spec is not None and spec.type == 'arc':
        radius = spec.radius.sample(rng)
        sign = {'left': 1.0, 'right': -1.0}.get(spec.direction)
        if sign is None:
            sign = 1.0 if rng.integers(2) == 0 else -1.0
        wheelbase, _, _, max_steer = geometry
        tightest = wheelbase / (2 * math.tan(max_steer))
        if min(spec.radius.extremes()) <= 2 * tightest:
            raise SpecError(f'{case.where}.path.radius: must stay above twice the passive turn '
                            f'limit L / (2 tan max_steer_angle) = {tightest:.3f} m, '
                            f'got {min(spec.radius.extremes())}')
        path = {'type': 'arc', 'radius': sign * radius}
        drive['angular'] = linear / (sign * radius)
        params['radius'] = sign * radius
    elif spec is not None:
        path = {'type': 'waypoints', 'points': [list(map(float, p)) for p in spec.points]}
    data['path'], data['drive'] = path, drive
    distance = abs(linear) * max(0.0, float(drive.get('duration', 60.0)) - hold)
    return nominal_course(path, data.get('start') or {}, distance)


def _fitted_window(course, window, half_width, geometry):
    """The part of ``window`` whose rough band keeps clear of the wheels at both ends.

    On a curved path the band's axis-aligned box reaches back towards the start (and on
    towards the end): the window is shortened in 0.05 m steps until the wheels at the start
    and at the end of the run stand outside it. Returns ``(s0, s1, box)`` or None.
    """
    wheelbase, separation, radius, _ = geometry
    ends = [course.wheel_points(at, wheelbase, separation) for at in (0.0, course.length)]
    s0, s1 = window
    while s1 - s0 >= MIN_TERRAIN:
        box = course.box(s0, s1, half_width)
        start_clear = outside(ends[0], box, radius + WHEEL_MARGIN)
        end_clear = outside(ends[1], box, radius + WHEEL_MARGIN)
        if start_clear and end_clear:
            return s0, s1, box
        s0 += 0.0 if start_clear else 0.05
        s1 -= 0.0 if end_clear else 0.05
    return None


def _heightfield(case, rng, course, params, window, geometry):
    spec = case.heightfield
    seed = spec.first_seed + params['_member'] if spec.seed is None else spec.seed.sample(rng)
    rms = spec.rms_height.sample(rng)
    correlation = spec.correlation_length.sample(rng)
    half_width = spec.half_width.sample(rng)
    fitted = _fitted_window(course, window, half_width, geometry)
    if fitted is None:
        raise SpecError(f'{case.where}: terrain {params["_member"]}: a rough band '
                        f'{half_width:.2f} m either side of this path reaches under the wheels '
                        'at the start or the end of the run (the path turns back over it): '
                        'narrow half_width or shorten the drive')
    s0, s1, extent = fitted
    obstacle = {'type': 'heightfield', 'seed': int(seed), 'rms_height': rms,
                'correlation_length': correlation, 'extent': list(extent), 'cell': spec.cell}
    if spec.blend is not None:
        obstacle['blend'] = params['blend'] = spec.blend.sample(rng)
    params.update(heightfield_seed=int(seed), rms_height=rms, correlation_length=correlation,
                  half_width=half_width)
    return obstacle


def _obstacle_span(kind, fields):
    """``(before, after)``: how far the obstacle reaches back and ahead of its ``x`` (m)."""
    if kind == 'ramp':
        return 0.0, fields['up_length'] + fields['top_length'] + fields['down_length']
    return fields['length'] / 2, fields['length'] / 2


def _longest(kind, spec):
    highs = {name: max(sampler.extremes()) for name, sampler in spec.fields.items()
             if name != 'x' and name != 'yaw'}
    return _obstacle_span(kind, highs)


def _obstacles(spec, rng, course, params, window, wheel_separation, counter):
    s0, s1 = window
    before, after = _longest(spec.type, spec)
    if 'x' in spec.fields:
        low, high = min(spec.fields['x'].extremes()), max(spec.fields['x'].extremes())
        if low - before < s0 or high + after > s1:
            raise SpecError(f'{spec.where}.x: [{low:g}, {high:g}] m along the path puts the '
                            f'obstacle outside [{s0:g}, {s1:g}] m, where terrain fits on this '
                            f'path (it reaches {before:g} m back and {after:g} m ahead of x)')
    count = spec.count.sample(rng)
    result = []
    for _ in range(count):
        fields = {name: sampler.sample(rng) for name, sampler in spec.fields.items()
                  if name != 'x'}
        back, ahead = _obstacle_span(spec.type, fields)
        if 'x' in spec.fields:
            along = spec.fields['x'].sample(rng)
        else:
            if s1 - ahead <= s0 + back:
                raise SpecError(f'{spec.where}: an obstacle {back + ahead:g} m long does not '
                                f'fit between {s0:g} and {s1:g} m along this path')
            along = float(rng.uniform(s0 + back, s1 - ahead))
        kind, value = spec.lateral
        lateral = value.sample(rng)
        offset = (-0.5 if lateral == 'right' else 0.5) * wheel_separation if kind == 'side' \
            else lateral
        x, y, tangent = course.offset(along, offset)
        n = counter[0]
        counter[0] += 1
        params[f'obstacles[{n}].type'] = spec.type
        params[f'obstacles[{n}].x'] = along
        params[f'obstacles[{n}].{kind}'] = lateral
        for name, v in fields.items():
            params[f'obstacles[{n}].{name}'] = v
        result.append({'type': spec.type, 'x': x, 'y': y,
                       **{k: v for k, v in fields.items() if k != 'yaw'},
                       'yaw': tangent + fields['yaw']})
    return result


def _sensors(spec, rng, params):
    profile = spec.profile.sample(rng)
    section = {'profile': profile}
    params['sensors.profile'] = profile
    for key, sampler in spec.overrides.items():
        section[key] = params[f'sensors.{key}'] = sampler.sample(rng)
    return section


def _faults(specs, rng, params):
    faults = []
    for i, spec in enumerate(specs):
        event = {'kind': spec.kind}
        params[f'faults[{i}].kind'] = spec.kind
        for key, sampler in spec.fields.items():
            if isinstance(sampler, tuple):
                value = [s.sample(rng) for s in sampler]
                for axis, v in zip('xyz', value):
                    params[f'faults[{i}].{key}.{axis}'] = v
            else:
                value = params[f'faults[{i}].{key}'] = sampler.sample(rng)
            event[key] = value
        faults.append(event)
    return faults


def sample_terrain(spec, case, member, split='cases'):
    """Terrain ``member`` of ``case``: ``(params, scenario mapping)`` before the grid.

    ``params`` holds every sampled value under its column name (``rms_height``,
    ``obstacles[0].height``, ``sensors.gyro_bias``, ``controller.kp``, ...).
    """
    rng = np.random.default_rng([spec.seed, SPLITS[split], case.index, member])
    data = copy.deepcopy(case.base_data)
    params = {'_member': member}
    base_controller = dict(data.get('controller') or {})
    geometry = _geometry(base_controller)
    course = _sample_path(case, rng, data, params, geometry,
                          startup_hold({**base_controller, **_fixed_values(case.controller)}))
    if case.friction is not None:
        data['ground'] = dict(data.get('ground') or {})
        data['ground']['friction'] = params['friction'] = case.friction.sample(rng)
    if case.family != 'scenario':
        window = (START_CLEARANCE, course.length - END_CLEARANCE)
        if window[1] - window[0] < MIN_TERRAIN:
            raise SpecError(f'{case.where}: the drive covers {course.length:.2f} m: no room for '
                            f'terrain between {START_CLEARANCE} m and {END_CLEARANCE} m before '
                            'its end; lengthen duration or raise speed')
        obstacles = []
        if case.heightfield is not None:
            obstacles.append(_heightfield(case, rng, course, params, window, geometry))
        counter = [0]
        for obstacle in case.obstacles:
            obstacles += _obstacles(obstacle, rng, course, params, window, geometry[1],
                                    counter)
        data['obstacles'] = obstacles
    if case.sensors is not None:
        data['sensors'] = _sensors(case.sensors, rng, params)
    if case.faults:
        data['faults'] = _faults(case.faults, rng, params)
    for section, parameters in (('controller', case.controller),
                                ('follower', case.follower)):
        if parameters.sampled:
            data[section] = dict(data.get(section) or {})
            for name, sampler in parameters.sampled.items():
                data[section][name] = params[f'{section}.{name}'] = sampler.sample(rng)
    del params['_member']
    return params, data


def _scenario_knows_faults():
    try:
        parse_scenario({'faults': []})
    except ScenarioError:
        return False
    return True


def _check_scenario(data, where):
    checked = dict(data)
    if 'faults' in checked and not _scenario_knows_faults():
        checked.pop('faults')   # the runs will say so: the scenario parser refuses faults:
    try:
        parse_scenario(checked)
    except ScenarioError as error:
        raise SpecError(f'{where}: {error}') from None


def terrains(spec, split='cases'):
    """Every sampled terrain and grid combination of ``split``, before the modes and seeds.

    Yields ``(case, member, combo, terrain id, params, scenario mapping)``.
    """
    for case in getattr(spec, split):
        combos = [(c, f) for c in case.controller.combinations()
                  for f in case.follower.combinations()]
        for member in range(case.count):
            params, data = sample_terrain(spec, case, member, split)
            for k, (controller, follower) in enumerate(combos):
                terrain = f'{case.label}-{member:03d}' + (f'-c{k}' if len(combos) > 1 else '')
                scenario = copy.deepcopy(data)
                mine = dict(params)
                for section, grid in (('controller', controller), ('follower', follower)):
                    if grid:
                        scenario[section] = {**(scenario.get(section) or {}), **grid}
                        mine.update({f'{section}.{n}': v for n, v in grid.items()})
                scenario['name'] = f'{spec.name}-{terrain}'
                scenario['description'] = (
                    f'Campaign {spec.name}, case {case.label} ({case.family}), terrain '
                    f'{member}' + (f', grid combination {k}' if len(combos) > 1 else '')
                    + f'; base scenario {Path(case.base).stem}.')
                where = f'{case.where} (terrain {member})'
                _check_scenario(scenario, where)
                problems = parameter_problems(
                    {}, scenario.get('controller') or {}, scenario.get('follower') or {},
                    cruise_speed=(scenario.get('drive') or {}).get('linear'))
                if problems:
                    raise SpecError(f"{where}.controller: {'; '.join(problems)}")
                yield case, member, k, terrain, mine, scenario


def plan_runs(spec, split='cases', modes=None):
    """Every :class:`Run` of ``split`` (``'cases'`` or ``'held_out'``), in a fixed order.

    ``modes`` defaults to the spec's. Raises :class:`~.values.SpecError` if any terrain does not
    fit or any scenario or parameter is refused.
    """
    runs = []
    for case, member, combo, terrain, params, scenario in terrains(spec, split):
        for mode in modes or spec.modes:
            for seed in case.seeds:
                runs.append(Run(
                    run_id=f'{terrain}-{mode}-s{seed}', case=case.index, label=case.label,
                    family=case.family, member=member, terrain=terrain, combo=combo, mode=mode,
                    seed=seed, split=split, params=params, scenario=scenario))
    ids = [run.run_id for run in runs]
    if len(set(ids)) != len(ids):
        raise SpecError('cases: two runs have the same id; give the cases distinct names')
    return runs


def scenario_text(run):
    """The YAML text of a run's scenario file."""
    header = (f'# Run {run.run_id} of a campaign: re-run it with\n'
              f'#   scripts/run.sh experiment --scenario <this file> --modes {run.mode} '
              f'--seed {run.seed} --no-bags\n')
    return header + yaml.safe_dump(run.scenario, sort_keys=False, default_flow_style=None,
                                   width=99)


def write_scenarios(runs, directory):
    """Write every run's scenario to ``<directory>/<run_id>.yaml``; returns ``{run_id: path}``.

    A file that exists with the same text is left alone (a resumed campaign); one with other
    text is refused: it belongs to another campaign.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = {}
    for run in runs:
        path = directory / f'{run.run_id}.yaml'
        text = scenario_text(run)
        if path.exists():
            if path.read_text(encoding='utf-8') != text:
                raise SpecError(f'{path}: exists with another scenario (another campaign in '
                                'this folder?)')
        else:
            temporary = path.with_suffix('.yaml.tmp')
            temporary.write_text(text, encoding='utf-8')
            temporary.replace(path)
        paths[run.run_id] = path
    return paths
