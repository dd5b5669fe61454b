"""Experiment scenarios: the file, its loading, and the start pose, path and drive it sets.

A scenario is a YAML file (``config/scenarios/*.yaml``; the format is documented in
``docs/plant.md``). :func:`load_scenario` parses it into frozen dataclasses and rejects anything it
does not understand with a :class:`ScenarioError` that names the offending field, e.g.
``obstacles[0].height: must be a positive number, got -0.1``.

Frames and units: world frame REP-103 (x forward, y left, z up), metres, radians, seconds. The
ground is the plane z = 0. The sections that have a module of their own: ``obstacles:``
(``obstacles.py``: ramps, boxes, bumps, rough ground), ``sensors:`` (``sensor_profiles.py``:
the profile and its overrides) and ``faults:`` (``faults.py``: pushes, sensor dropouts, gyro
faults at simulated times; none without it). A ``waypoints`` path is a polyline for a
follower.
"""
from dataclasses import dataclass, field
import math
from pathlib import Path

import yaml

from duaxel_control.resources import share_path
from duaxel_control.sim.faults import parse_faults
from duaxel_control.sim.obstacles import Heightfield, parse_obstacle
from duaxel_control.sim.scenario_fields import (check_keys, choice, dotted, number,
                                                ScenarioError, shown)
from duaxel_control.sim.sensor_profiles import parse_sensors, Sensors


@dataclass(frozen=True)
class Ground:
    """The ground plane z = 0: Coulomb friction coefficient and restitution (both >= 0)."""

    friction: float = 1.0
    restitution: float = 0.0


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the world frame: position (m) and yaw (rad, CCW about z)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class PathSpec:
    """The desired path of the experiment, stored for the experiment runner.

    ``type`` is ``'straight'`` (along ``heading``, rad, world frame, from the start pose),
    ``'arc'`` (signed ``radius``, m, + = CCW, tangent to the start heading) or ``'waypoints'``
    (``points``, a tuple of ``(x, y)`` in m, world frame - the frame of ``start`` and of the
    obstacles; ``drive.linear`` is the cruise speed).
    """

    type: str = 'straight'
    heading: float = 0.0
    radius: float | None = None
    points: tuple = ()


@dataclass(frozen=True)
class Drive:
    """The commanded body twist: ``linear`` (m/s), ``angular`` (rad/s) for ``duration`` (s)."""

    linear: float = 0.1
    angular: float = 0.0
    duration: float = 60.0



#: Keys of a scenario's ``controller:`` section that are the experiment's mode switches: the
#: experiment sets them per mode, so a scenario may not.
CONTROLLER_SWITCHES = ('roll_compensation', 'steer_compensation', 'velocity_scaling')


@dataclass(frozen=True)
class Scenario:
    """A whole experiment scenario (see the module docstring and ``docs/plant.md``).

    ``sensors`` is the sensor model (:class:`Sensors`); ``heightfield`` the rough ground among
    the ``obstacles`` (or ``None``); ``waypoints`` the path's points for a ``waypoints`` path;
    ``faults`` the events of the ``faults:`` section (:mod:`~duaxel_control.sim.faults`), in
    the file's order; ``follower`` the path follower's parameter overrides in the follow modes.
    """

    name: str = 'unnamed'
    description: str = ''
    ground: Ground = field(default_factory=Ground)
    start: Pose2D = field(default_factory=Pose2D)
    path: PathSpec = field(default_factory=PathSpec)
    drive: Drive = field(default_factory=Drive)
    controller: dict = field(default_factory=dict)
    obstacles: tuple = ()
    source: str | None = None
    sensors: Sensors = field(default_factory=Sensors)
    faults: tuple = ()
    follower: dict = field(default_factory=dict)

    @property
    def heightfield(self):
        """The scenario's :class:`Heightfield` obstacle, or ``None``."""
        return next((o for o in self.obstacles if isinstance(o, Heightfield)), None)

    @property
    def waypoints(self):
        """The path's ``(x, y)`` points (m, world frame) of a ``waypoints`` path, else ``()``."""
        return self.path.points

    def waypoints_in_odom(self):
        """The waypoints in the rover's ``odom`` frame (origin and x axis = the start pose).

        >>> s = parse_scenario({'start': {'x': 1.0, 'y': 2.0, 'yaw': math.pi / 2},
        ...                     'path': {'type': 'waypoints', 'points': [[1, 2], [1, 5]]}})
        >>> [tuple(round(v, 9) for v in p) for p in s.waypoints_in_odom()]
        [(0.0, 0.0), (3.0, 0.0)]
        """
        c, s = math.cos(self.start.yaw), math.sin(self.start.yaw)
        result = []
        for x, y in self.path.points:
            dx, dy = x - self.start.x, y - self.start.y
            result.append((c * dx + s * dy, -s * dx + c * dy))
        return tuple(result)



# ----------------------------------------------------------------------------------------------
# The sections of the file; each check names the field as a dotted path.

def _ground(data, where):
    check_keys(data, where, {'friction', 'restitution'})
    return Ground(friction=number(data, 'friction', where, default=1.0, non_negative=True),
                  restitution=number(data, 'restitution', where, default=0.0, non_negative=True))


def _start(data, where):
    check_keys(data, where, {'x', 'y', 'yaw'})
    return Pose2D(x=number(data, 'x', where, default=0.0),
                  y=number(data, 'y', where, default=0.0),
                  yaw=number(data, 'yaw', where, default=0.0))


def _path(data, where):
    kind = choice(data, 'type', where, ('straight', 'arc', 'waypoints'), default='straight') \
        if isinstance(data, dict) else None
    if kind == 'arc':
        check_keys(data, where, {'type', 'radius'}, required=('radius',))
        radius = number(data, 'radius', where)
        if radius == 0.0:
            raise ScenarioError(f'{dotted(where, "radius")}: must be non-zero (signed, + = CCW)')
        return PathSpec(type='arc', heading=0.0, radius=radius)
    if kind == 'waypoints':
        check_keys(data, where, {'type', 'points'}, required=('points',))
        return PathSpec(type='waypoints', points=_points(data['points'], dotted(where, 'points')))
    check_keys(data, where, {'type', 'heading'})
    return PathSpec(type='straight', heading=number(data, 'heading', where, default=0.0))


def _points(data, where):
    """``[[x, y], ...]``: at least two finite points, no point repeating the one before it."""
    if not isinstance(data, (list, tuple)) or len(data) < 2:
        raise ScenarioError(f'{where}: must be a list of at least 2 [x, y] points (m), '
                            f'got {shown(data)}')
    points = []
    for i, point in enumerate(data):
        name = f'{where}[{i}]'
        if not isinstance(point, (list, tuple)) or len(point) != 2:
            raise ScenarioError(f'{name}: must be an [x, y] pair (m), got {shown(point)}')
        xy = number({'x': point[0]}, 'x', name), number({'y': point[1]}, 'y', name)
        if points and math.hypot(xy[0] - points[-1][0], xy[1] - points[-1][1]) < 1e-6:
            raise ScenarioError(f'{name}: repeats the point before it ({xy[0]:g}, {xy[1]:g}); '
                                'consecutive points must differ')
        points.append(xy)
    return tuple(points)


def _drive(data, where):
    check_keys(data, where, {'linear', 'angular', 'duration'})
    return Drive(linear=number(data, 'linear', where, default=0.1),
                 angular=number(data, 'angular', where, default=0.0),
                 duration=number(data, 'duration', where, default=60.0, positive=True))



def _overrides(data, where, what, refused):
    """A mapping of parameter overrides; ``refused(key)`` is the reason a key may not be set."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: must be a mapping of {what} parameter overrides, '
                            f'got {shown(data)}')
    for key, value in data.items():
        if not isinstance(key, str):
            raise ScenarioError(f'{where}: parameter names must be strings, got {shown(key)}')
        reason = refused(key)
        if reason:
            raise ScenarioError(f'{dotted(where, key)}: {reason}')
        if not isinstance(value, (bool, int, float, str)):
            raise ScenarioError(f'{dotted(where, key)}: must be a bool, number or string, '
                                f'got {shown(value)}')
    return dict(data)


def _controller(data, where):
    def refused(key):
        if key in CONTROLLER_SWITCHES:
            return (f"is a mode switch the experiment sets per mode "
                    f"({', '.join(CONTROLLER_SWITCHES)}); remove it from the scenario")
        return None
    return _overrides(data, where, 'controller', refused)


#: Path follower parameters a scenario's ``follower:`` section may not set: ``drive.linear`` is
#: the cruise speed, and the rest are the controller's (``controller:`` sets them for both).
FOLLOWER_FIXED = ('cruise_speed', 'wheelbase', 'wheel_separation', 'kp', 'max_steer_angle')


def _follower(data, where):
    def refused(key):
        if key in FOLLOWER_FIXED:
            source = 'drive.linear' if key == 'cruise_speed' else f'controller.{key}'
            return f'is set by {source}; remove it from {where}'
        return None
    return _overrides(data, where, 'path follower', refused)



_TOP_KEYS = {'name', 'description', 'ground', 'start', 'path', 'drive', 'controller', 'obstacles',
             'sensors', 'faults', 'follower'}


def parse_scenario(data, *, source=None, default_name='unnamed'):
    """Build a :class:`Scenario` from an already-parsed mapping (the YAML file's contents).

    >>> s = parse_scenario({'drive': {'linear': 0.2}, 'obstacles': [
    ...     {'type': 'ramp', 'x': 2.0, 'side': 'right', 'up_length': 0.6, 'down_length': 0.6,
    ...      'height': 0.1}]})
    >>> s.drive.linear, s.obstacles[0].side, s.obstacles[0].length
    (0.2, 'right', 1.2)
    >>> try:
    ...     parse_scenario({'obstacles': [{'type': 'box', 'x': 1, 'y': 0, 'length': 1,
    ...                                    'width': 1, 'height': -0.1}]})
    ... except ScenarioError as error:
    ...     print(error)
    obstacles[0].height: must be a positive number, got -0.1
    """
    if data is None:
        data = {}
    check_keys(data, '', _TOP_KEYS)
    name = data.get('name', default_name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f'name: must be a non-empty string, got {shown(name)}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ScenarioError(f'description: must be a string, got {shown(description)}')
    obstacles_data = data.get('obstacles') or []
    if not isinstance(obstacles_data, list):
        raise ScenarioError(f'obstacles: must be a list, got {shown(obstacles_data)}')
    obstacles = tuple(parse_obstacle(o, f'obstacles[{i}]') for i, o in enumerate(obstacles_data))
    fields = [i for i, o in enumerate(obstacles) if isinstance(o, Heightfield)]
    if len(fields) > 1:
        raise ScenarioError(f'obstacles[{fields[1]}]: only one heightfield per scenario '
                            f'(obstacles[{fields[0]}] is one already)')
    path = _path(data.get('path') or {}, 'path')
    drive = _drive(data.get('drive') or {}, 'drive')
    if path.type == 'waypoints' and drive.linear <= 0:
        raise ScenarioError(f'drive.linear: is the cruise speed of the waypoints path and must '
                            f'be > 0, got {drive.linear:g}')
    return Scenario(
        name=name,
        description=description.strip(),
        ground=_ground(data.get('ground') or {}, 'ground'),
        start=_start(data.get('start') or {}, 'start'),
        path=path,
        drive=drive,
        controller=_controller(data.get('controller') or {}, 'controller'),
        obstacles=obstacles,
        source=source,
        sensors=parse_sensors(data.get('sensors'), 'sensors'),
        faults=parse_faults(data.get('faults'), 'faults', drive.duration),
        follower=_follower(data.get('follower') or {}, 'follower'),
    )


def load_scenario(path):
    """Load and validate a scenario YAML file; raise :class:`ScenarioError` naming the field.

    The scenario's ``name`` defaults to the file's stem.

    >>> from duaxel_control.resources import scenario_path
    >>> load_scenario(scenario_path('ramp_right')).controller
    {'kp': 0.1}
    >>> load_scenario('no/such/file.yaml')
    Traceback (most recent call last):
    ...
    duaxel_control.sim.scenario_fields.ScenarioError: no/such/file.yaml: scenario file not found
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise ScenarioError(f'{path}: scenario file not found') from None
    except OSError as exc:
        raise ScenarioError(f'{path}: cannot read scenario file: {exc.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path}: not valid YAML: {exc}') from None
    try:
        return parse_scenario(data, source=str(path), default_name=path.stem)
    except ScenarioError as exc:
        raise ScenarioError(f'{path}: {exc}') from None


def resolve_scenario(value):
    """The file of a scenario given as a path or as a shipped scenario's name.

    ``value`` is tried as a path (relative to the working directory), then as a path inside the
    package share (``config/scenarios/ramp_left.yaml`` from anywhere), then as the name of a
    shipped scenario (``ramp_left`` or ``ramp_left.yaml``). Raises :class:`ScenarioError`
    naming everything looked for.

    >>> resolve_scenario('ramp_left').name
    'ramp_left.yaml'
    >>> try:
    ...     resolve_scenario('no_such_scenario')
    ... except ScenarioError as error:
    ...     print(str(error)[:42])
    no_such_scenario: scenario file not found,
    """
    text = str(value)
    if not text:
        raise ScenarioError('scenario: empty (give a scenario file or a shipped name such as '
                            'ramp_right)')
    path = Path(text).expanduser()
    if path.is_file():
        return path
    looked = [text]
    if not path.is_absolute():
        try:
            return share_path(*path.parts)
        except FileNotFoundError:
            looked.append(f'share {text}')
    name = text if text.endswith('.yaml') else f'{text}.yaml'
    if '/' not in text and '\\' not in text:
        try:
            return share_path('config', 'scenarios', name)
        except FileNotFoundError:
            looked.append(f'shipped config/scenarios/{name}')
    shipped = ', '.join(shipped_scenarios())
    raise ScenarioError(f'{text}: scenario file not found, nor a shipped scenario of that name '
                        f"(looked for: {', '.join(looked)}; shipped: {shipped})")


def shipped_scenarios():
    """Names of the shipped scenarios (``config/scenarios/*.yaml``), sorted."""
    try:
        folder = share_path('config', 'scenarios')
    except FileNotFoundError:
        return []
    return sorted(p.stem for p in Path(folder).glob('*.yaml'))
