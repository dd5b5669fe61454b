"""Experiment scenarios: terrain, start pose, desired path, commanded drive and sensor model.

A scenario is a YAML file (``config/scenarios/*.yaml``; the format is documented in
``docs/plant.md``). :func:`load_scenario` parses it into frozen dataclasses and rejects anything it
does not understand with a :class:`ScenarioError` that names the offending field, e.g.
``obstacles[0].height: must be a positive number, got -0.1``.

Frames and units: world frame REP-103 (x forward, y left, z up), metres, radians, seconds. The
ground is the plane z = 0. An obstacle's ``side`` (``right``/``left``) centres it under that side's
wheel track, y = -d/2 / +d/2; the wheel separation d comes from the URDF, so the lateral position
is resolved by :meth:`Obstacle.lateral_position` when the plant builds the world.

The ``sensors:`` section picks a sensor profile (:data:`SENSOR_PROFILES`; missing = the
realistic default :data:`DEFAULT_SENSOR_PROFILE`, ``ideal`` = noiseless) plus per-figure
overrides; the sensor model (``sensor_model.py``) implements it. A ``heightfield`` obstacle is
rough ground (``terrain.py`` generates it); a ``waypoints`` path is a polyline for a follower.
The ``faults:`` section lists events at simulated times (``faults.py``: pushes, sensor
dropouts, gyro faults); none without it.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from duaxel_control.resources import share_path
from duaxel_control.sim.faults import (AXES, DROPOUT_TOPICS, FAULT_KINDS, GyroBiasStep,
                                       GyroStuck, Push, SensorDropout)


class ScenarioError(ValueError):
    """A scenario file is missing, unreadable or malformed; the message names the field."""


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


@dataclass(frozen=True)
class Obstacle:
    """Common part of the obstacles: lateral placement by explicit ``y`` or by wheel ``side``."""

    y: float | None = None
    side: str | None = None

    def lateral_position(self, wheel_separation):
        """Return the obstacle's y (m): the explicit ``y``, or -d/2 (right) / +d/2 (left).

        >>> Ramp(x=1.0, side='right').lateral_position(1.0)
        -0.5
        >>> Ramp(x=1.0, y=0.2).lateral_position(1.0)
        0.2
        """
        if self.y is not None:
            return self.y
        return -0.5 * wheel_separation if self.side == 'right' else 0.5 * wheel_separation


@dataclass(frozen=True)
class Ramp(Obstacle):
    """A trapezoidal ramp: up-slope, flat top, down-slope, all ``width`` wide.

    ``x`` is where the up-slope starts (m, along the ramp's own direction ``yaw``, rad, about the
    point (x, y)); lengths along that direction, ``height`` of the top above the ground.
    """

    x: float = 0.0
    up_length: float = 0.6
    top_length: float = 0.8
    down_length: float = 0.6
    height: float = 0.12
    width: float = 0.5
    yaw: float = 0.0

    @property
    def length(self):
        """Total length of the ramp along its direction (m)."""
        return self.up_length + self.top_length + self.down_length


@dataclass(frozen=True)
class Box(Obstacle):
    """A box standing on the ground, centred at (x, y), rotated by ``yaw`` about z."""

    x: float = 0.0
    length: float = 0.5
    width: float = 0.5
    height: float = 0.1
    yaw: float = 0.0


@dataclass(frozen=True)
class Bump(Obstacle):
    """A rounded bump: a circular segment (chord ``length``, rise ``height``) extruded ``width``.

    Centred at (x, y); its ridge runs across its direction ``yaw`` (rad), so at yaw 0 a rover
    driving along +x meets it head on.
    """

    x: float = 0.0
    length: float = 0.6
    width: float = 0.5
    height: float = 0.08
    yaw: float = 0.0


@dataclass(frozen=True)
class Heightfield:
    """Rough ground: a seeded Gaussian random field over a rectangle of the ground plane.

    Heights (m) about z = 0 with RMS ``rms_height`` and a Gaussian autocorrelation
    ``exp(-r^2 / correlation_length^2)`` (so ``correlation_length`` is the lag at which the
    correlation has fallen to 1/e), sampled every ``cell`` m over ``extent`` =
    ``(x_min, x_max, y_min, y_max)`` (m, world frame). Within ``blend`` (m, default the
    correlation length) of the extent's border the heights fade smoothly to 0, so the rough
    patch meets the flat ground without a step. ``seed`` makes it repeatable
    (``terrain.gaussian_heightfield``).
    """

    seed: int = 0
    rms_height: float = 0.03
    correlation_length: float = 0.8
    extent: tuple = (0.0, 10.0, -2.0, 2.0)
    cell: float = 0.1
    blend: float | None = None

    @property
    def blend_width(self):
        """The edge band (m) over which the heights fade to 0."""
        return self.correlation_length if self.blend is None else self.blend


#: Sensor figures of each profile (see :class:`Sensors` for the fields and ``docs/plant.md``
#: for where the numbers come from). ``mems_vn100``: a VectorNav VN-100-class MEMS AHRS
#: (roll/pitch 0.5 deg RMS static, gyro 0.0035 deg/s/sqrt(Hz) and 10 deg/h in-run bias,
#: accelerometer 0.14 mg/sqrt(Hz), 0.04 mg bias), sampled at 50 Hz, 14-bit absolute encoders
#: on the steer and roll joints, incremental wheel encoders (4096 counts/rev, 50:1 gear).
SENSOR_PROFILES = {
    'ideal': dict(
        imu_orientation_noise=0.0, imu_orientation_bias=0.0, imu_angular_velocity_noise=0.0,
        gyro_bias=0.0, imu_linear_acceleration_noise=0.0, accelerometer_bias=0.0,
        bias_correlation_time=300.0, joint_position_resolution=0.0, wheel_speed_noise=0.0,
        wheel_position_resolution=0.0),
    'mems_vn100': dict(
        imu_orientation_noise=math.radians(0.05),        # 8.7e-4 rad, output noise
        imu_orientation_bias=math.radians(0.5),          # 8.7e-3 rad, static accuracy
        imu_angular_velocity_noise=math.radians(0.0035) * math.sqrt(25.0),  # 3.1e-4 rad/s
        gyro_bias=math.radians(10.0) / 3600.0,           # 4.8e-5 rad/s, in-run stability
        imu_linear_acceleration_noise=0.14e-3 * 9.81 * math.sqrt(25.0),  # 6.9e-3 m/s^2
        accelerometer_bias=0.04e-3 * 9.81,               # 3.9e-4 m/s^2
        bias_correlation_time=300.0,                     # s
        joint_position_resolution=2.0 * math.pi / 2 ** 14,   # 3.8e-4 rad, 14-bit
        wheel_speed_noise=1.0e-3,                        # rad/s
        wheel_position_resolution=2.0 * math.pi / (4096 * 50)),  # 3.1e-5 rad
}
#: The profile of a scenario without a ``sensors:`` section.
DEFAULT_SENSOR_PROFILE = 'mems_vn100'
#: The override keys of ``sensors:`` (every field of :class:`Sensors` but ``profile``).
SENSOR_KEYS = tuple(SENSOR_PROFILES['ideal'])


@dataclass(frozen=True)
class Sensors:
    """The plant's sensor model: a profile's figures with the scenario's overrides applied.

    All standard deviations are 1 sigma, per axis; 0 switches that error off.

    - ``imu_orientation_noise`` (rad): white noise of the IMU orientation (a small rotation in
      the body frame, per sample); ``imu_orientation_bias`` (rad): a slowly varying bias of it.
    - ``imu_angular_velocity_noise`` (rad/s, per sample) and ``gyro_bias`` (rad/s).
    - ``imu_linear_acceleration_noise`` (m/s^2, per sample) and ``accelerometer_bias`` (m/s^2).
    - ``bias_correlation_time`` (s): every bias is a first-order Gauss-Markov process
      ``db = -b / tau dt + sigma sqrt(2 / tau) dW`` with this time constant, stationary (it
      starts drawn from N(0, sigma^2)).
    - ``joint_position_resolution`` (rad): quantisation of the steer and roll encoders.
    - ``wheel_speed_noise`` (rad/s, white) and ``wheel_position_resolution`` (rad): the wheel
      encoders; the wheel positions are the quantised true positions, so the integral of the
      reported speeds and the reported positions agree up to zero-mean noise.
    """

    profile: str = DEFAULT_SENSOR_PROFILE
    imu_orientation_noise: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE][
        'imu_orientation_noise']
    imu_orientation_bias: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE][
        'imu_orientation_bias']
    imu_angular_velocity_noise: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE][
        'imu_angular_velocity_noise']
    gyro_bias: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE]['gyro_bias']
    imu_linear_acceleration_noise: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE][
        'imu_linear_acceleration_noise']
    accelerometer_bias: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE]['accelerometer_bias']
    bias_correlation_time: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE][
        'bias_correlation_time']
    joint_position_resolution: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE][
        'joint_position_resolution']
    wheel_speed_noise: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE]['wheel_speed_noise']
    wheel_position_resolution: float = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE][
        'wheel_position_resolution']

    def __post_init__(self):
        """Reject an unknown profile and negative or non-finite figures, naming the field."""
        if self.profile not in SENSOR_PROFILES:
            raise ScenarioError(f"sensors.profile: must be one of "
                                f"{', '.join(SENSOR_PROFILES)}, got {_show(self.profile)}")
        for key in SENSOR_KEYS:
            value = getattr(self, key)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) \
                and math.isfinite(value) and value >= 0
            if key == 'bias_correlation_time':
                ok = ok and value > 0
            if not ok:
                need = 'a positive number' if key == 'bias_correlation_time' else \
                    'a non-negative number'
                raise ScenarioError(f'sensors.{key}: must be {need}, got {_show(value)}')

    @classmethod
    def from_profile(cls, profile=DEFAULT_SENSOR_PROFILE, **overrides):
        """The figures of ``profile`` with ``overrides`` (keys of :data:`SENSOR_KEYS`).

        >>> Sensors.from_profile('ideal').imu_orientation_noise
        0.0
        >>> Sensors.from_profile('ideal', gyro_bias=1e-4).gyro_bias
        0.0001
        """
        if profile not in SENSOR_PROFILES:
            raise ScenarioError(f"sensors.profile: must be one of "
                                f"{', '.join(SENSOR_PROFILES)}, got {_show(profile)}")
        unknown = sorted(set(overrides) - set(SENSOR_KEYS))
        if unknown:
            raise ScenarioError(f"sensors: unknown key(s) {', '.join(unknown)} (allowed: "
                                f"profile, {', '.join(SENSOR_KEYS)})")
        return cls(profile=profile, **{**SENSOR_PROFILES[profile], **overrides})

    @property
    def is_ideal(self):
        """True when every figure is 0 (noiseless, unquantised sensors)."""
        return all(getattr(self, key) == 0.0 for key in SENSOR_KEYS
                   if key != 'bias_correlation_time')

    def figures(self):
        """``{key: value}`` of every figure (without ``profile``)."""
        return {key: getattr(self, key) for key in SENSOR_KEYS}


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
# Parsing helpers: every check names the field as a dotted path.

_MISSING = object()


def _check_keys(data, where, allowed, required=()):
    label = where or 'scenario'
    if not isinstance(data, dict):
        raise ScenarioError(f'{label}: must be a mapping, got {_show(data)}')
    unknown = sorted(str(k) for k in data if k not in allowed)
    if unknown:
        raise ScenarioError(
            f"{label}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(allowed))})")
    for key in required:
        if key not in data:
            raise ScenarioError(f'{_join(where, key)}: required')


def _join(where, key):
    return f'{where}.{key}' if where else str(key)


def _show(value):
    return repr(value) if not isinstance(value, str) else f"'{value}'"


def _number(data, key, where, *, default=_MISSING, positive=False, non_negative=False):
    name = _join(where, key)
    if key not in data or data[key] is None:
        if default is _MISSING:
            raise ScenarioError(f'{name}: required')
        return default
    value = data[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if positive and not (ok and value > 0):
        raise ScenarioError(f'{name}: must be a positive number, got {_show(value)}')
    if non_negative and not (ok and value >= 0):
        raise ScenarioError(f'{name}: must be a non-negative number, got {_show(value)}')
    if not ok:
        raise ScenarioError(f'{name}: must be a finite number, got {_show(value)}')
    return float(value)


def _choice(data, key, where, choices, *, default=_MISSING):
    name = _join(where, key)
    if key not in data:
        if default is _MISSING:
            raise ScenarioError(f'{name}: required (one of: {", ".join(choices)})')
        return default
    value = data[key]
    if value not in choices:
        raise ScenarioError(f'{name}: must be one of {", ".join(choices)}, got {_show(value)}')
    return value


def _ground(data, where):
    _check_keys(data, where, {'friction', 'restitution'})
    return Ground(friction=_number(data, 'friction', where, default=1.0, non_negative=True),
                  restitution=_number(data, 'restitution', where, default=0.0, non_negative=True))


def _start(data, where):
    _check_keys(data, where, {'x', 'y', 'yaw'})
    return Pose2D(x=_number(data, 'x', where, default=0.0),
                  y=_number(data, 'y', where, default=0.0),
                  yaw=_number(data, 'yaw', where, default=0.0))


def _path(data, where):
    kind = _choice(data, 'type', where, ('straight', 'arc', 'waypoints'), default='straight') \
        if isinstance(data, dict) else None
    if kind == 'arc':
        _check_keys(data, where, {'type', 'radius'}, required=('radius',))
        radius = _number(data, 'radius', where)
        if radius == 0.0:
            raise ScenarioError(f'{_join(where, "radius")}: must be non-zero (signed, + = CCW)')
        return PathSpec(type='arc', heading=0.0, radius=radius)
    if kind == 'waypoints':
        _check_keys(data, where, {'type', 'points'}, required=('points',))
        return PathSpec(type='waypoints', points=_points(data['points'], _join(where, 'points')))
    _check_keys(data, where, {'type', 'heading'})
    return PathSpec(type='straight', heading=_number(data, 'heading', where, default=0.0))


def _points(data, where):
    """``[[x, y], ...]``: at least two finite points, no point repeating the one before it."""
    if not isinstance(data, (list, tuple)) or len(data) < 2:
        raise ScenarioError(f'{where}: must be a list of at least 2 [x, y] points (m), '
                            f'got {_show(data)}')
    points = []
    for i, point in enumerate(data):
        name = f'{where}[{i}]'
        if not isinstance(point, (list, tuple)) or len(point) != 2:
            raise ScenarioError(f'{name}: must be an [x, y] pair (m), got {_show(point)}')
        xy = _number({'x': point[0]}, 'x', name), _number({'y': point[1]}, 'y', name)
        if points and math.hypot(xy[0] - points[-1][0], xy[1] - points[-1][1]) < 1e-6:
            raise ScenarioError(f'{name}: repeats the point before it ({xy[0]:g}, {xy[1]:g}); '
                                'consecutive points must differ')
        points.append(xy)
    return tuple(points)


def _drive(data, where):
    _check_keys(data, where, {'linear', 'angular', 'duration'})
    return Drive(linear=_number(data, 'linear', where, default=0.1),
                 angular=_number(data, 'angular', where, default=0.0),
                 duration=_number(data, 'duration', where, default=60.0, positive=True))


def _overrides(data, where, what, refused):
    """A mapping of parameter overrides; ``refused(key)`` is the reason a key may not be set."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: must be a mapping of {what} parameter overrides, '
                            f'got {_show(data)}')
    for key, value in data.items():
        if not isinstance(key, str):
            raise ScenarioError(f'{where}: parameter names must be strings, got {_show(key)}')
        reason = refused(key)
        if reason:
            raise ScenarioError(f'{_join(where, key)}: {reason}')
        if not isinstance(value, (bool, int, float, str)):
            raise ScenarioError(f'{_join(where, key)}: must be a bool, number or string, '
                                f'got {_show(value)}')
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


def _sensors(data, where):
    if data is None:
        return Sensors.from_profile(DEFAULT_SENSOR_PROFILE)
    _check_keys(data, where, {'profile', *SENSOR_KEYS})
    profile = _choice(data, 'profile', where, tuple(SENSOR_PROFILES),
                      default=DEFAULT_SENSOR_PROFILE)
    overrides = {}
    for key in SENSOR_KEYS:
        if key in data:
            if key == 'bias_correlation_time':
                overrides[key] = _number(data, key, where, positive=True)
            else:
                overrides[key] = _number(data, key, where, non_negative=True)
    return Sensors.from_profile(profile, **overrides)


def _heightfield(data, where):
    _check_keys(data, where, _OBSTACLE_KEYS['heightfield'],
                required=('seed', 'rms_height', 'correlation_length', 'extent', 'cell'))
    seed = data['seed']
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise ScenarioError(f'{_join(where, "seed")}: must be an integer >= 0, got {_show(seed)}')
    extent = data['extent']
    name = _join(where, 'extent')
    if not isinstance(extent, (list, tuple)) or len(extent) != 4:
        raise ScenarioError(f'{name}: must be [x_min, x_max, y_min, y_max] (m), '
                            f'got {_show(extent)}')
    values = tuple(_number({k: v}, k, name) for k, v in
                   zip(('x_min', 'x_max', 'y_min', 'y_max'), extent))
    x_min, x_max, y_min, y_max = values
    if not (x_max > x_min and y_max > y_min):
        raise ScenarioError(f'{name}: needs x_min < x_max and y_min < y_max, got {list(values)}')
    field_ = Heightfield(
        seed=seed, extent=values,
        rms_height=_number(data, 'rms_height', where, positive=True),
        correlation_length=_number(data, 'correlation_length', where, positive=True),
        cell=_number(data, 'cell', where, positive=True),
        blend=_number(data, 'blend', where, default=None, non_negative=True))
    short = min(x_max - x_min, y_max - y_min)
    if field_.cell > short / 4:
        raise ScenarioError(f'{_join(where, "cell")}: must be at most a quarter of the '
                            f"extent's shorter side ({short / 4:g} m), got {field_.cell:g}")
    if field_.cell > field_.correlation_length / 2:
        raise ScenarioError(f'{_join(where, "cell")}: must be at most half the '
                            f'correlation_length ({field_.correlation_length / 2:g} m) to '
                            f'resolve the roughness, got {field_.cell:g}')
    if 2 * field_.blend_width >= short:
        raise ScenarioError(f'{_join(where, "blend")}: the edge band on both sides '
                            f'({2 * field_.blend_width:g} m) must be narrower than the '
                            f"extent's shorter side ({short:g} m)")
    if (x_max - x_min) * (y_max - y_min) / field_.cell ** 2 > 4e6:
        raise ScenarioError(f'{_join(where, "cell")}: {field_.cell:g} m gives more than 4e6 '
                            'height samples over this extent; use a coarser cell')
    return field_


def _lateral(data, where):
    if 'y' in data and 'side' in data:
        raise ScenarioError(f'{where}: give either y or side, not both')
    if 'side' in data:
        return {'side': _choice(data, 'side', where, ('right', 'left'))}
    if 'y' in data:
        return {'y': _number(data, 'y', where)}
    raise ScenarioError(f'{where}: required: y or side (right|left)')


_OBSTACLE_KEYS = {
    'ramp': {'type', 'x', 'y', 'side', 'up_length', 'top_length', 'down_length', 'height',
             'width', 'yaw'},
    'box': {'type', 'x', 'y', 'side', 'length', 'width', 'height', 'yaw'},
    'bump': {'type', 'x', 'y', 'side', 'length', 'width', 'height', 'yaw'},
    'heightfield': {'type', 'seed', 'rms_height', 'correlation_length', 'extent', 'cell',
                    'blend'},
}


def _obstacle(data, where):
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: must be a mapping, got {_show(data)}')
    kind = _choice(data, 'type', where, tuple(_OBSTACLE_KEYS))
    if kind == 'heightfield':
        return _heightfield(data, where)
    _check_keys(data, where, _OBSTACLE_KEYS[kind], required=('x',))
    common = dict(x=_number(data, 'x', where), yaw=_number(data, 'yaw', where, default=0.0),
                  **_lateral(data, where))
    if kind == 'ramp':
        ramp = Ramp(up_length=_number(data, 'up_length', where, positive=True),
                    top_length=_number(data, 'top_length', where, default=0.0, non_negative=True),
                    down_length=_number(data, 'down_length', where, positive=True),
                    height=_number(data, 'height', where, positive=True),
                    width=_number(data, 'width', where, default=0.5, positive=True), **common)
        return ramp
    cls = Box if kind == 'box' else Bump
    obstacle = cls(length=_number(data, 'length', where, positive=True),
                   width=_number(data, 'width', where, positive=True),
                   height=_number(data, 'height', where, positive=True), **common)
    if kind == 'bump' and obstacle.height > obstacle.length / 2:
        raise ScenarioError(f'{_join(where, "height")}: a bump is at most a half-cylinder, '
                            f'height <= length / 2, got {obstacle.height} > {obstacle.length / 2}')
    return obstacle


_FAULT_KEYS = {
    'push': {'kind', 'at', 'for', 'force', 'torque'},
    'sensor_dropout': {'kind', 'at', 'for', 'topic'},
    'gyro_stuck': {'kind', 'at', 'for', 'axis', 'value'},
    'gyro_bias_step': {'kind', 'at', 'axis', 'value'},
}


def _vector3(data, key, where):
    """``[x, y, z]``, three finite numbers (zeros when the key is missing)."""
    if key not in data:
        return (0.0, 0.0, 0.0)
    value, name = data[key], _join(where, key)
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ScenarioError(f'{name}: must be a list of 3 numbers [x, y, z], got {_show(value)}')
    return tuple(_number({f'{name}[{i}]': v}, f'{name}[{i}]', '') for i, v in enumerate(value))


def _fault(data, where, duration):
    """One event of ``faults:``; ``duration`` is the drive's (an event must start within it)."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: must be a mapping, got {_show(data)}')
    kind = _choice(data, 'kind', where, FAULT_KINDS)
    _check_keys(data, where, _FAULT_KEYS[kind], required=('at',))
    at = _number(data, 'at', where, non_negative=True)
    if at >= duration:
        raise ScenarioError(f'{_join(where, "at")}: {at:g} s is not within the drive '
                            f'(drive.duration {duration:g} s)')
    window = {}
    if 'for' in _FAULT_KEYS[kind]:
        window['duration'] = _number(data, 'for', where, default=None, positive=True)
    if kind == 'push':
        if 'force' not in data and 'torque' not in data:
            raise ScenarioError(f'{where}: a push needs force [N] or torque [N m] (or both)')
        return Push(at=at, force=_vector3(data, 'force', where),
                    torque=_vector3(data, 'torque', where), **window)
    if kind == 'sensor_dropout':
        return SensorDropout(at=at, topic=_choice(data, 'topic', where, DROPOUT_TOPICS),
                             **window)
    axis = _choice(data, 'axis', where, AXES)
    value = _number(data, 'value', where)
    if kind == 'gyro_stuck':
        return GyroStuck(at=at, axis=axis, value=value, **window)
    return GyroBiasStep(at=at, axis=axis, value=value)


def _faults(data, where, duration):
    if data is None:
        return ()
    if not isinstance(data, list):
        raise ScenarioError(f'{where}: must be a list of events, got {_show(data)}')
    return tuple(_fault(item, f'{where}[{i}]', duration) for i, item in enumerate(data))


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
    _check_keys(data, '', _TOP_KEYS)
    name = data.get('name', default_name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f'name: must be a non-empty string, got {_show(name)}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ScenarioError(f'description: must be a string, got {_show(description)}')
    obstacles_data = data.get('obstacles') or []
    if not isinstance(obstacles_data, list):
        raise ScenarioError(f'obstacles: must be a list, got {_show(obstacles_data)}')
    obstacles = tuple(_obstacle(o, f'obstacles[{i}]') for i, o in enumerate(obstacles_data))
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
        sensors=_sensors(data.get('sensors'), 'sensors'),
        faults=_faults(data.get('faults'), 'faults', drive.duration),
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
    duaxel_control.sim.scenario.ScenarioError: no/such/file.yaml: scenario file not found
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
