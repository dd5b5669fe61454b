"""Campaign specs: parse and validate a ``config/campaigns/*.yaml`` file before anything runs.

A spec describes a *distribution* of runs (format: ``docs/campaigns.md``)::

    name: rough_terrain
    seed: 2026                 # sampling seed: the same spec always gives the same runs
    seeds: 3                   # plant noise seeds 0..N-1 of every case (a case may override)
    modes: [on, off]
    run_time_limit: 300        # s of wall time per run; past it the run is killed (timeout)
    metrics: [final_lateral_offset_cm, final_heading_error_deg]
    controller: {kp: [0.5, 1.0]}          # a grid (every combination), or {uniform: [lo, hi]}
    cases:
      - {scenario: ramp_right}            # a shipped scenario (or a file) as a fixed member
      - {family: heightfield, count: 20, base: rough_straight, rms_height: [0.01, 0.05], ...}
      - {family: obstacles, count: 20, base: flat, obstacles: [{type: ramp, ...}]}

:func:`load_spec` refuses unknown keys, empty ranges, parameters the nodes' schemas refuse
(:mod:`.schema`) and every other malformed field with a :class:`~.values.SpecError` that names
it (``cases[1].rms_height: empty range [0.05, 0.01] (low > high)``). Whether each sampled
terrain fits its scenario is checked when the runs are planned (:mod:`.plan`), which is also
before any run starts. Sampled fields use the grammar of :mod:`.values`.
"""

from dataclasses import dataclass, field
import hashlib
import itertools
import json
import math
from pathlib import Path
import re

import yaml

from duaxel_control.campaign.schema import (CONTROLLER_NAMES, FOLLOWER_NAMES,
                                            parameter_problems)
from duaxel_control.campaign.values import (Fixed, IntRange, non_negative, one_of, parse_value,
                                            positive, show, SpecError)
from duaxel_control.resources import share_path
from duaxel_control.sim.modes import FOLLOW_MODES, MODES
from duaxel_control.sim.scenario import load_scenario, resolve_scenario, ScenarioError
from duaxel_control.sim.scenario_fields import check_keys, dotted
from duaxel_control.sim.sensor_profiles import SENSOR_KEYS, SENSOR_PROFILES

#: Scalar figures of a run's ``summary.json`` a spec may name in ``metrics`` (all errors:
#: smaller is better).
METRICS = (
    'final_heading_error_deg', 'final_lateral_offset_cm', 'max_lateral_offset_cm',
    'final_steer_misalignment_deg', 'cross_track_rms_cm', 'cross_track_max_cm',
    'final_position_error_cm', 'odom_drift_pct', 'odom_horizontal_drift_pct',
    'odom_yaw_error_deg', 'planar_odom_drift_pct')
#: The metrics of a spec without ``metrics``.
DEFAULT_METRICS = ('final_heading_error_deg', 'final_lateral_offset_cm', 'max_lateral_offset_cm')
#: Terrain families (``family:`` of a case); a case with ``scenario:`` is the family
#: ``scenario``.
FAMILIES = ('heightfield', 'obstacles')
#: Statistics a tuning objective may take over the training runs.
STATISTICS = ('mean', 'median', 'p90', 'p95', 'max')
#: Fault kinds and their keys (the scenario ``faults:`` section).
FAULT_KEYS = {
    'push': ('at', 'for', 'force', 'torque'),
    'sensor_dropout': ('at', 'for', 'topic'),
    'gyro_stuck': ('at', 'for', 'axis', 'value'),
    'gyro_bias_step': ('at', 'axis', 'value'),
}
_OBSTACLE_FIELDS = {
    'ramp': ('up_length', 'top_length', 'down_length', 'height', 'width'),
    'box': ('length', 'width', 'height'),
    'bump': ('length', 'width', 'height'),
}
_OBSTACLE_DEFAULTS = {'width': 0.5, 'top_length': 0.0, 'yaw': 0.0}
_COMMON_KEYS = {'name', 'seeds', 'speed', 'duration', 'friction', 'sensors', 'faults',
                'controller', 'follower'}
_CASE_KEYS = {
    'scenario': _COMMON_KEYS | {'scenario'},
    'heightfield': _COMMON_KEYS | {'family', 'count', 'base', 'path', 'seed', 'rms_height',
                                   'correlation_length', 'cell', 'blend', 'half_width',
                                   'obstacles'},
    'obstacles': _COMMON_KEYS | {'family', 'count', 'base', 'path', 'obstacles'},
}
_TOP_KEYS = {'name', 'description', 'seed', 'seeds', 'modes', 'run_time_limit', 'metrics',
             'controller', 'follower', 'cases', 'held_out', 'tune'}
_LABEL = re.compile(r'^[A-Za-z0-9_]+$')


@dataclass(frozen=True)
class Parameters:
    """Controller or follower overrides.

    ``grid`` ``{name: values}`` (every combination) and ``sampled`` ``{name: sampler}`` (one
    draw per terrain; fixed values are samplers too).
    """

    grid: dict = field(default_factory=dict)
    sampled: dict = field(default_factory=dict)

    def combinations(self):
        """Every grid combination as ``{name: value}`` (one empty dict without a grid).

        >>> Parameters(grid={'kp': (0.5, 1.0), 'tilt_time_constant': (5.0,)}).combinations()
        [{'kp': 0.5, 'tilt_time_constant': 5.0}, {'kp': 1.0, 'tilt_time_constant': 5.0}]
        """
        names = list(self.grid)
        return [dict(zip(names, values))
                for values in itertools.product(*(self.grid[n] for n in names))]

    def merged(self, other):
        """These overrides with ``other``'s on top (a case's over the spec's)."""
        grid = {k: v for k, v in self.grid.items() if k not in other.sampled}
        sampled = {k: v for k, v in self.sampled.items() if k not in other.grid}
        return Parameters({**grid, **other.grid}, {**sampled, **other.sampled})


@dataclass(frozen=True)
class PathSpec:
    """A sampled path.

    ``straight`` (``heading``), ``arc`` (``radius`` magnitude and ``direction``
    ``both|left|right``) or ``waypoints`` (``points``).
    """

    type: str
    heading: object = None
    radius: object = None
    direction: str = 'left'
    points: tuple = ()


@dataclass(frozen=True)
class HeightfieldSpec:
    """A sampled rough patch along the path.

    ``seed`` (a sampler, or ``first_seed`` + the terrain's index), ``rms_height``,
    ``correlation_length``, ``half_width`` (m either side of the path), ``blend`` (sampler or
    None) and the grid ``cell`` (m).
    """

    seed: object
    first_seed: int | None
    rms_height: object
    correlation_length: object
    half_width: object
    blend: object
    cell: float


@dataclass(frozen=True)
class ObstacleSpec:
    """``count`` obstacles of ``type``, each with its fields sampled.

    ``fields``: name -> sampler, with ``x`` the distance along the path and ``yaw`` relative
    to its tangent; the lateral place ``lateral`` = ``('side', sampler)`` or
    ``('y', sampler)``.
    """

    type: str
    count: object
    fields: dict
    lateral: tuple
    where: str


@dataclass(frozen=True)
class SensorSpec:
    """``profile`` (sampler of names) and ``overrides`` ``{key: sampler}``."""

    profile: object
    overrides: dict


@dataclass(frozen=True)
class FaultSpec:
    """One fault event: ``kind`` and ``fields`` ``{key: sampler or tuple of 3 samplers}``."""

    kind: str
    fields: dict


@dataclass(frozen=True)
class Case:
    """One entry of ``cases`` (or ``held_out``): a family of ``count`` terrains."""

    index: int
    label: str
    family: str
    count: int
    base: str
    base_data: dict
    seeds: tuple
    where: str
    path: PathSpec | None = None
    speed: object = None
    duration: object = None
    friction: object = None
    heightfield: HeightfieldSpec | None = None
    obstacles: tuple = ()
    sensors: SensorSpec | None = None
    faults: tuple = ()
    controller: Parameters = field(default_factory=Parameters)
    follower: Parameters = field(default_factory=Parameters)


@dataclass(frozen=True)
class TuneSpec:
    """The ``tune:`` section: what ``campaign tune`` searches and minimises.

    ``parameters`` ``{(section, name): sampler}`` (section ``controller`` or ``follower``), the
    objective (``statistic`` of ``metric`` over the training runs in ``mode``) and the
    sampler's ``seed``.
    """

    parameters: dict
    metric: str
    statistic: str
    mode: str
    seed: int


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed, validated campaign spec (see the module docstring)."""

    name: str
    description: str
    seed: int
    modes: tuple
    run_time_limit: float
    metrics: tuple
    cases: tuple
    held_out: tuple = ()
    tune: TuneSpec | None = None
    source: str | None = None
    spec_hash: str = ''


def _check_keys(data, where, allowed):
    check_keys(data, where, allowed, error=SpecError, root='spec')


_join = dotted


def _integer(data, key, where, *, default, low=0):
    value = data.get(key, default)
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= low):
        raise SpecError(f'{_join(where, key)}: must be an integer >= {low}, got {show(value)}')
    return value


def _seeds(data, where, default):
    """``seeds``: N (seeds 0..N-1) or an explicit list of seeds."""
    value = data.get('seeds', default)
    name = _join(where, 'seeds')
    if isinstance(value, list):
        if not value or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0
                                for v in value) or len(set(value)) != len(value):
            raise SpecError(f'{name}: must be N >= 1 or a list of distinct integers >= 0, '
                            f'got {show(value)}')
        return tuple(value)
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
        raise SpecError(f'{name}: must be N >= 1 (seeds 0..N-1) or a list of seeds, '
                        f'got {show(value)}')
    return tuple(range(value))


def _parameters(data, where, names, kind):
    """``{name: value | [grid values] | {uniform|log|choice: ...}}`` of one schema."""
    if data is None:
        return Parameters()
    if not isinstance(data, dict):
        raise SpecError(f'{where}: must be a mapping of {kind} parameters, got {show(data)}')
    grid, sampled = {}, {}
    for name, value in data.items():
        at = f'{where}.{name}'
        if name not in names:
            raise SpecError(f'{at}: not a {kind} parameter a campaign may set (known: '
                            f"{', '.join(names)})")
        if isinstance(value, list):
            if not value:
                raise SpecError(f'{at}: an empty grid')
            grid[name] = tuple(parse_value(v, f'{at}[{i}]', kind='any').value
                               for i, v in enumerate(value))
        elif isinstance(value, dict):
            number = 'any' if 'choice' in value else 'number'
            sampled[name] = parse_value(value, at, kind=number)
        else:
            sampled[name] = parse_value(value, at, kind='any')
    return Parameters(grid, sampled)


def _extreme_sets(controller, follower, cap=256):
    """Value sets to check: every combination of every parameter's extremes (or each alone)."""
    options = [(section, name, values) for section, params in (('controller', controller),
                                                               ('follower', follower))
               for name, values in list(params.grid.items())
               + [(n, s.extremes()) for n, s in params.sampled.items()]]
    if math.prod(len(values) for _, _, values in options) <= cap:
        choices = itertools.product(*(values for _, _, values in options))
        for combo in choices:
            yield list(zip(((s, n) for s, n, _ in options), combo))
    else:
        for section, name, values in options:
            for value in values:
                yield [((section, name), value)]


def check_parameters(base_controller, controller, follower, where):
    """Refuse controller/follower values (grids, range ends) the nodes' schemas refuse."""
    for assignment in _extreme_sets(controller, follower):
        values = {'controller': {}, 'follower': {}}
        for (section, name), value in assignment:
            values[section][name] = value
        for section, params in (('controller', controller), ('follower', follower)):
            for name, value in values[section].items():
                problems = parameter_problems(base_controller, {name: value} if section ==
                                              'controller' else {}, {name: value} if section ==
                                              'follower' else {})
                if problems:
                    raise SpecError(f"{_join(where, section)}.{name}: {'; '.join(problems)}")
        problems = parameter_problems(base_controller, values['controller'], values['follower'])
        if problems:
            shown = ', '.join(f'{s}.{n} = {show(v)}' for (s, n), v in assignment)
            raise SpecError(f"{where or 'spec'}: the combination {shown}: "
                            f"{'; '.join(problems)}")


def _load_base(value, where):
    """A base scenario (name or file): its resolved path and raw YAML mapping."""
    try:
        path = resolve_scenario(value)
        scenario = load_scenario(path)
    except ScenarioError as error:
        raise SpecError(f'{where}: {error}') from None
    data = yaml.safe_load(Path(path).read_text(encoding='utf-8')) or {}
    return str(path), data, scenario


def _path(data, where):
    if data is None:
        return None
    if not isinstance(data, dict):
        raise SpecError(f'{where}: must be a mapping, got {show(data)}')
    kind = data.get('type', 'straight')
    if kind == 'arc':
        _check_keys(data, where, {'type', 'radius', 'direction'})
        if 'radius' not in data:
            raise SpecError(f'{where}.radius: required (a radius or a range [lo, hi], m)')
        radius = parse_value(data['radius'], f'{where}.radius', check=positive)
        direction = data.get('direction', 'left')
        reason = one_of('left', 'right', 'both')(direction)
        if reason:
            raise SpecError(f'{where}.direction: {reason}')
        return PathSpec('arc', radius=radius, direction=direction)
    if kind == 'waypoints':
        _check_keys(data, where, {'type', 'points'})
        points = data.get('points')
        if not (isinstance(points, list) and len(points) >= 2):
            raise SpecError(f'{where}.points: must be a list of at least 2 [x, y] points')
        return PathSpec('waypoints', points=tuple(tuple(p) for p in points))
    if kind != 'straight':
        raise SpecError(f'{where}.type: must be one of straight, arc, waypoints, '
                        f'got {show(kind)}')
    _check_keys(data, where, {'type', 'heading'})
    return PathSpec('straight', heading=parse_value(data.get('heading', 0.0),
                                                    f'{where}.heading'))


def _heightfield(data, where):
    for key in ('rms_height', 'correlation_length'):
        if key not in data:
            raise SpecError(f'{_join(where, key)}: required (a value or a range [lo, hi], m)')
    cell = data.get('cell', 0.1)
    if not (isinstance(cell, (int, float)) and not isinstance(cell, bool) and cell > 0):
        raise SpecError(f'{_join(where, "cell")}: must be a number > 0 (m), got {show(cell)}')
    correlation = parse_value(data['correlation_length'], _join(where, 'correlation_length'),
                              check=positive)
    if min(correlation.extremes()) < 2 * cell:
        raise SpecError(f'{_join(where, "correlation_length")}: must be at least twice the '
                        f'cell ({2 * cell:g} m) to resolve the roughness, got '
                        f'{show(min(correlation.extremes()))}')
    seed = data.get('seed')
    first = None
    if isinstance(seed, int) and not isinstance(seed, bool):
        if seed < 0:
            raise SpecError(f'{_join(where, "seed")}: must be >= 0, got {seed}')
        first, seed = seed, None
    else:
        seed = IntRange(0, 2 ** 31 - 1) if seed is None else parse_value(
            seed, _join(where, 'seed'), kind='integer', check=non_negative)
    blend = data.get('blend')
    return HeightfieldSpec(
        seed=seed, first_seed=first,
        rms_height=parse_value(data['rms_height'], _join(where, 'rms_height'), check=positive),
        correlation_length=correlation,
        half_width=parse_value(data.get('half_width', 2.0), _join(where, 'half_width'),
                               check=positive),
        blend=None if blend is None else parse_value(blend, _join(where, 'blend'),
                                                     check=non_negative),
        cell=float(cell))


def _obstacle(data, where):
    if not isinstance(data, dict):
        raise SpecError(f'{where}: must be a mapping, got {show(data)}')
    kind = data.get('type')
    if kind not in _OBSTACLE_FIELDS:
        raise SpecError(f"{where}.type: must be one of {', '.join(_OBSTACLE_FIELDS)}, "
                        f'got {show(kind)}')
    names = _OBSTACLE_FIELDS[kind]
    _check_keys(data, where, {'type', 'count', 'x', 'yaw', 'side', 'y', *names})
    fields = {}
    for name in names:
        if name not in data and name not in _OBSTACLE_DEFAULTS:
            raise SpecError(f'{where}.{name}: required (a value or a range [lo, hi], m)')
        check = non_negative if name == 'top_length' else positive
        fields[name] = parse_value(data.get(name, _OBSTACLE_DEFAULTS.get(name)),
                                   f'{where}.{name}', check=check)
    fields['yaw'] = parse_value(data.get('yaw', 0.0), f'{where}.yaw')
    if 'x' in data:
        fields['x'] = parse_value(data['x'], f'{where}.x', check=non_negative)
    if kind == 'bump' and max(fields['height'].extremes()) > min(fields['length'].extremes()) / 2:
        raise SpecError(f'{where}.height: a bump is at most a half-cylinder (height <= '
                        f'length / 2); the ranges allow height {max(fields["height"].extremes())}'
                        f' over length {min(fields["length"].extremes())}')
    if ('side' in data) == ('y' in data):
        raise SpecError(f'{where}: give exactly one of side (right, left or {{choice: [right, '
                        'left]}}) and y (m left of the path)')
    if 'side' in data:
        lateral = ('side', parse_value(data['side'], f'{where}.side', kind='any',
                                       check=one_of('right', 'left')))
    else:
        lateral = ('y', parse_value(data['y'], f'{where}.y'))
    count = parse_value(data.get('count', 1), f'{where}.count', kind='integer',
                        check=non_negative)
    return ObstacleSpec(kind, count, fields, lateral, where)


def _sensors(data, where):
    if data is None:
        return None
    _check_keys(data, where, {'profile', *SENSOR_KEYS})
    profile = parse_value(data.get('profile', 'mems_vn100'), f'{where}.profile', kind='any',
                          check=one_of(*SENSOR_PROFILES))
    overrides = {}
    for key in SENSOR_KEYS:
        if key in data:
            check = positive if key == 'bias_correlation_time' else non_negative
            overrides[key] = parse_value(data[key], f'{where}.{key}', check=check)
    return SensorSpec(profile, overrides)


def _fault(data, where):
    if not isinstance(data, dict) or data.get('kind') not in FAULT_KEYS:
        kind = data.get('kind') if isinstance(data, dict) else data
        raise SpecError(f"{where}.kind: must be one of {', '.join(FAULT_KEYS)}, got {show(kind)}")
    keys = FAULT_KEYS[data['kind']]
    _check_keys(data, where, {'kind', *keys})
    if 'at' not in data:
        raise SpecError(f'{where}.at: required (s after settling; a value or a range)')
    fields = {}
    for key in keys:
        if key not in data:
            continue
        at = f'{where}.{key}'
        if key in ('force', 'torque'):
            if not (isinstance(data[key], list) and len(data[key]) == 3):
                raise SpecError(f'{at}: must be [x, y, z], each a value or a range')
            fields[key] = tuple(parse_value(v, f'{at}[{i}]') for i, v in enumerate(data[key]))
        elif key == 'topic':
            fields[key] = parse_value(data[key], at, kind='any',
                                      check=one_of('imu', 'joint_states'))
        elif key == 'axis':
            fields[key] = parse_value(data[key], at, kind='any', check=one_of('x', 'y', 'z'))
        else:
            check = {'at': non_negative, 'for': positive}.get(key)
            fields[key] = parse_value(data[key], at, check=check)
    for key in {'sensor_dropout': ('topic',), 'gyro_stuck': ('axis', 'value'),
                'gyro_bias_step': ('axis', 'value')}.get(data['kind'], ()):
        if key not in fields:
            raise SpecError(f'{where}.{key}: required for a {data["kind"]} fault')
    return FaultSpec(data['kind'], fields)


def _case(data, where, index, defaults):
    if not isinstance(data, dict):
        raise SpecError(f'{where}: must be a mapping, got {show(data)}')
    if 'scenario' in data and 'family' in data:
        raise SpecError(f'{where}: give either scenario (a fixed member) or family, not both')
    family = 'scenario' if 'scenario' in data else data.get('family')
    if family not in _CASE_KEYS:
        raise SpecError(f"{where}.family: must be one of {', '.join(FAMILIES)} (or give "
                        f'scenario: NAME|FILE), got {show(family)}')
    _check_keys(data, where, _CASE_KEYS[family])
    label = data.get('name', f'{family}{index}')
    if not (isinstance(label, str) and _LABEL.match(label)):
        raise SpecError(f'{where}.name: must be letters, digits and _, got {show(label)}')
    if family == 'scenario':
        base_name, count = data['scenario'], 1
        base, base_data, scenario = _load_base(base_name, f'{where}.scenario')
        if 'name' not in data:
            label = re.sub(r'[^A-Za-z0-9_]', '_', scenario.name)
    else:
        count = _integer(data, 'count', where, default=1, low=1)
        if 'base' not in data:
            raise SpecError(f'{where}.base: required (the scenario whose start, path, drive, '
                            'controller and sensors the terrains go into)')
        base, base_data, scenario = _load_base(data['base'], f'{where}.base')
    obstacles = data.get('obstacles') or []
    if family == 'obstacles' and not obstacles:
        raise SpecError(f'{where}.obstacles: required, a non-empty list of obstacle kinds')
    if not isinstance(obstacles, list):
        raise SpecError(f'{where}.obstacles: must be a list, got {show(obstacles)}')
    controller = defaults['controller'].merged(_parameters(
        data.get('controller'), f'{where}.controller', CONTROLLER_NAMES, 'controller'))
    follower = defaults['follower'].merged(_parameters(
        data.get('follower'), f'{where}.follower', FOLLOWER_NAMES, 'path follower'))
    check_parameters(scenario.controller, controller, follower, where)
    faults = data.get('faults') or []
    if not isinstance(faults, list):
        raise SpecError(f'{where}.faults: must be a list, got {show(faults)}')
    optional = {key: parse_value(data[key], f'{where}.{key}', check=check)
                for key, check in (('speed', positive), ('duration', positive),
                                   ('friction', non_negative)) if key in data}
    return Case(
        index=index, label=label, family=family, count=count, base=base, base_data=base_data,
        seeds=_seeds(data, where, defaults['seeds']), where=where,
        path=_path(data.get('path'), f'{where}.path'),
        heightfield=_heightfield(data, where) if family == 'heightfield' else None,
        obstacles=tuple(_obstacle(o, f'{where}.obstacles[{i}]')
                        for i, o in enumerate(obstacles)),
        sensors=_sensors(data.get('sensors'), f'{where}.sensors'),
        faults=tuple(_fault(f, f'{where}.faults[{i}]') for i, f in enumerate(faults)),
        controller=controller, follower=follower, **optional)


def _cases(data, key, defaults, offset=0):
    items = data.get(key)
    if not isinstance(items, list) or not items:
        raise SpecError(f'{key}: required, a non-empty list of cases')
    cases = tuple(_case(c, f'{key}[{i}]', offset + i, defaults) for i, c in enumerate(items))
    return cases


def _mode(value):
    """A mode as written in YAML: a bare ``on``/``off`` arrives as True/False."""
    return {True: 'on', False: 'off'}.get(value, value) if isinstance(value, bool) else value


def _tune(data, defaults_mode):
    if data is None:
        return None
    _check_keys(data, 'tune', {'parameters', 'objective', 'mode', 'seed'})
    params = data.get('parameters')
    if not isinstance(params, dict) or not params:
        raise SpecError('tune.parameters: required, {controller.NAME | follower.NAME: '
                        '{uniform|log: [lo, hi]} | {choice: [...]}}')
    parsed = {}
    for key, value in params.items():
        at = f'tune.parameters.{key}'
        section, _, name = str(key).partition('.')
        names = {'controller': CONTROLLER_NAMES, 'follower': FOLLOWER_NAMES}.get(section)
        if names is None or name not in names:
            raise SpecError(f'{at}: must be controller.NAME or follower.NAME of a parameter a '
                            'campaign may set')
        sampler = parse_value(value, at, kind='any' if isinstance(value, dict) and 'choice'
                              in value else 'number')
        if isinstance(sampler, Fixed):
            raise SpecError(f'{at}: a tuned parameter needs a range or a choice, '
                            f'got {show(value)}')
        parsed[(section, name)] = sampler
    objective = data.get('objective')
    _check_keys(objective, 'tune.objective', {'metric', 'statistic'})
    metric = objective.get('metric')
    if metric not in METRICS:
        raise SpecError(f"tune.objective.metric: must be one of {', '.join(METRICS)}, "
                        f'got {show(metric)}')
    statistic = objective.get('statistic', 'p95')
    if statistic not in STATISTICS:
        raise SpecError(f"tune.objective.statistic: must be one of {', '.join(STATISTICS)}, "
                        f'got {show(statistic)}')
    mode = _mode(data.get('mode', defaults_mode))
    if mode not in MODES:
        raise SpecError(f"tune.mode: must be one of {', '.join(MODES)}, got {show(mode)}")
    return TuneSpec(parsed, metric, statistic, mode, _integer(data, 'seed', 'tune', default=0))


def parse_spec(data, *, source=None):
    """A :class:`CampaignSpec` from the YAML mapping ``data``; raises :class:`SpecError`."""
    _check_keys(data, '', _TOP_KEYS)
    name = data.get('name')
    if not (isinstance(name, str) and _LABEL.match(name)):
        raise SpecError(f'name: required, letters, digits and _, got {show(name)}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise SpecError(f'description: must be a string, got {show(description)}')
    # YAML 1.1 reads a bare on / off as a bool.
    modes = [_mode(m) for m in data.get('modes', ['on', 'off'])] \
        if isinstance(data.get('modes', []), list) else data.get('modes')
    if not (isinstance(modes, list) and modes) or len(set(map(str, modes))) != len(modes):
        raise SpecError(f'modes: must be a non-empty list of distinct modes, got {show(modes)}')
    for i, mode in enumerate(modes):
        if mode not in MODES:
            raise SpecError(f"modes[{i}]: must be one of {', '.join(MODES)}, got {show(mode)}")
    limit = data.get('run_time_limit', 600)
    if not (isinstance(limit, (int, float)) and not isinstance(limit, bool) and limit > 0):
        raise SpecError(f'run_time_limit: must be a number of seconds > 0, got {show(limit)}')
    metrics = data.get('metrics', list(DEFAULT_METRICS))
    if not (isinstance(metrics, list) and metrics):
        raise SpecError(f'metrics: must be a non-empty list, got {show(metrics)}')
    for i, metric in enumerate(metrics):
        if metric not in METRICS:
            raise SpecError(f"metrics[{i}]: must be one of {', '.join(METRICS)}, "
                            f'got {show(metric)}')
    defaults = {
        'seeds': data.get('seeds', 1),
        'controller': _parameters(data.get('controller'), 'controller', CONTROLLER_NAMES,
                                  'controller'),
        'follower': _parameters(data.get('follower'), 'follower', FOLLOWER_NAMES,
                                'path follower'),
    }
    _seeds(data, '', 1)
    cases = _cases(data, 'cases', defaults)
    held_out = _cases(data, 'held_out', defaults, offset=len(cases)) if 'held_out' in data \
        else ()
    labels = [c.label for c in cases + held_out]
    for case in cases + held_out:
        if labels.count(case.label) > 1:
            raise SpecError(f'{case.where}.name: {case.label!r} names two cases; give each a '
                            'name of its own')
        if any(m in FOLLOW_MODES for m in modes) and case.path is not None and \
                case.path.type != 'waypoints':
            raise SpecError(f'{case.where}.path: the follow modes drive a waypoints path, '
                            f'got a {case.path.type} path')
    tune = _tune(data.get('tune'), modes[0])
    if tune is not None and not held_out:
        raise SpecError('held_out: required with tune (the cases the tuned values are judged '
                        'on, never tuned on)')
    # The hash covers the spec and the text of every scenario file it names: a changed base
    # scenario is a different campaign.
    texts = sorted({Path(c.base).read_text(encoding='utf-8') for c in cases + held_out})
    canonical = json.dumps(data, sort_keys=True, default=str) + ''.join(texts)
    return CampaignSpec(
        name=name, description=description.strip(), seed=_integer(data, 'seed', '', default=0),
        modes=tuple(modes), run_time_limit=float(limit), metrics=tuple(metrics), cases=cases,
        held_out=held_out, tune=tune, source=source,
        spec_hash=hashlib.sha256(canonical.encode()).hexdigest()[:16])


def resolve_spec(value):
    """A spec file given as a path or as a shipped campaign's name (``rough_terrain``)."""
    path = Path(value)
    if path.is_file():
        return path
    name = value if str(value).endswith('.yaml') else f'{value}.yaml'
    try:
        return share_path('config', 'campaigns', name)
    except FileNotFoundError:
        raise SpecError(f'{value}: campaign spec not found (a file, or a shipped name in '
                        'config/campaigns/)') from None


def load_spec(value):
    """Load and validate a campaign spec file (or shipped name); raise :class:`SpecError`."""
    path = resolve_spec(value)
    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
    except yaml.YAMLError as error:
        raise SpecError(f'{path}: not valid YAML: {error}') from None
    try:
        return parse_spec(data, source=str(path))
    except SpecError as error:
        raise SpecError(f'{path}: {error}') from None
