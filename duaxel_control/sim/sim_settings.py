"""The parameters of ``duaxel_sim``, declared once (no ROS): the plant's settings and its sensors.

:data:`SIM` is the node's :class:`~duaxel_control.parameter_schema.ParameterSchema`; the
``sensors.*`` parameters override the scenario's ``sensors:`` section figure by figure
(:func:`sensors_from_parameters`), ``-1`` meaning "as the scenario says".
"""

from dataclasses import dataclass, field, make_dataclass

from duaxel_control.parameter_schema import ParameterSchema
from duaxel_control.settings import check_fields, setting
from duaxel_control.sim.sensor_profiles import SENSOR_KEYS, SENSOR_PROFILES, Sensors

#: Value of a ``sensors.<figure>`` parameter that means "as the scenario / profile says".
FROM_SCENARIO = -1.0

_SENSOR_UNITS = {
    'imu_orientation_noise': 'rad', 'imu_orientation_bias': 'rad',
    'imu_angular_velocity_noise': 'rad/s', 'gyro_bias': 'rad/s',
    'imu_linear_acceleration_noise': 'm/s^2', 'accelerometer_bias': 'm/s^2',
    'bias_correlation_time': 's', 'joint_position_resolution': 'rad',
    'wheel_speed_noise': 'rad/s', 'wheel_position_resolution': 'rad',
}
_SENSOR_WHAT = {
    'imu_orientation_noise': 'IMU orientation white noise, 1 sigma per axis',
    'imu_orientation_bias': 'IMU orientation slowly varying bias, 1 sigma per axis',
    'imu_angular_velocity_noise': 'gyro white noise, 1 sigma per axis',
    'gyro_bias': 'gyro slowly varying bias, 1 sigma per axis',
    'imu_linear_acceleration_noise': 'accelerometer white noise, 1 sigma per axis',
    'accelerometer_bias': 'accelerometer slowly varying bias, 1 sigma per axis',
    'bias_correlation_time': 'time constant of every bias (first-order Gauss-Markov), > 0',
    'joint_position_resolution': 'steer and roll encoder resolution (quantisation step)',
    'wheel_speed_noise': 'wheel speed white noise, 1 sigma',
    'wheel_position_resolution': 'wheel encoder resolution (quantisation step)',
}


def _figure_or_unset(name):
    """Check factory: -1 (take the figure from the scenario) or a figure valid for ``name``.

    >>> _figure_or_unset('gyro_bias')(-0.5)
    'must be >= 0 (or -1 = from the scenario), got -0.5'
    """
    positive = name == 'bias_correlation_time'

    def check(value):
        if value == FROM_SCENARIO or (value > 0 if positive else value >= 0):
            return None
        return f"must be {'>' if positive else '>='} 0 (or -1 = from the scenario), got {value!r}"
    return check


def _sensor_figure(key):
    return setting(FROM_SCENARIO, f'{_SENSOR_WHAT[key]} [{_SENSOR_UNITS[key]}]; -1 = as the '
                   'profile / scenario says.', unit=_SENSOR_UNITS[key],
                   check=_figure_or_unset(key), parameter=f'sensors.{key}')


#: The ``sensors.*`` overrides: the profile, then one figure per sensor key.
SensorOverrides = make_dataclass('SensorOverrides', [
    ('profile', str, setting(
        '', "Sensor profile: '' = the scenario's sensors: section (itself defaulting to the "
        f"realistic profile), or one of {', '.join(SENSOR_PROFILES)}, which replaces the "
        "scenario's section ('ideal' = noiseless).", choices=('', *SENSOR_PROFILES),
        parameter='sensors.profile'))]
    + [(key, float, _sensor_figure(key)) for key in SENSOR_KEYS],
    frozen=True, namespace={'__post_init__': check_fields,
                            '__doc__': 'The sensors.* parameters (-1: as the scenario says).'})


_FIXED = ' Fixed after start-up.'


@dataclass(frozen=True)
class PlantSettings:
    """How the plant runs: scenario, rates, pacing, seed, motors."""

    scenario: str = setting(
        '', 'Scenario: a YAML file or the name of a shipped scenario (ramp_left); a relative '
        'path is also looked for in the package share; empty = the shipped ramp_right. A '
        'missing or malformed scenario stops the node.' + _FIXED, read_only=True)
    physics_rate: float = setting(
        240.0, 'Physics steps per simulated second [Hz]. Much lower makes the contacts '
        'jittery; higher costs proportionally more CPU.' + _FIXED, unit='Hz', low=0.0,
        low_open=True, read_only=True)
    publish_rate: float = setting(
        50.0, 'joint_states / imu / ground_truth/odom rate [Hz of simulated time], at most '
        'physics_rate. Too low starves the controller of fresh steer angles.' + _FIXED,
        unit='Hz', low=0.0, low_open=True, read_only=True)
    real_time_factor: float = setting(
        1.0, 'Free-run pacing: simulated seconds per wall second; 0 = as fast as possible. '
        'Ignored in lockstep.', low=0.0)
    lockstep: bool = setting(
        False, 'true: physics advances only through advance() (tests, the in-process '
        'experiment runner); no timer drives it.' + _FIXED, read_only=True)
    seed: int = setting(
        0, 'Seed of the sensor noise streams; the same seed, scenario and commands give the '
        'same run.' + _FIXED, low=0, read_only=True)
    command_timeout: float = setting(
        0.5, 'Wheels go to zero when no valid command arrived for this long [s of simulated '
        'time]; 0 disables the timeout (commands hold forever).', unit='s', low=0.0)
    gui: bool = setting(False, 'Open the pybullet GUI (needs a display).' + _FIXED,
                        read_only=True)
    wheel_torque_limit: float = setting(
        30.0, 'Maximum torque of each wheel motor [N m]. Too low and the rover stalls on ramps '
        'or lags its commands; too high and a command step spins the wheels.' + _FIXED,
        unit='N m', low=0.0, low_open=True, read_only=True)
    joint_damping: float = setting(
        0.5, 'Viscous damping of the passive steer and roll joints [N m s/rad].' + _FIXED,
        unit='N m s/rad', low=0.0, read_only=True)

    def __post_init__(self):
        check_fields(self)
        if self.publish_rate > self.physics_rate:
            raise ValueError(f'publish_rate must be at most physics_rate ({self.physics_rate} '
                             f'Hz), got {self.publish_rate}')


@dataclass(frozen=True)
class SimSettings:
    """Everything ``duaxel_sim`` is configured with."""

    plant: PlantSettings = field(default_factory=PlantSettings)
    sensors: SensorOverrides = field(default_factory=SensorOverrides)


#: The parameters of ``duaxel_sim``.
SIM = ParameterSchema('duaxel_sim', SimSettings)


def sensors_from_parameters(scenario_sensors, overrides):
    """The :class:`~duaxel_control.sim.sensor_profiles.Sensors` from the scenario and the overrides.

    ``overrides`` is a :class:`SensorOverrides`: a non-empty profile replaces the scenario's
    section; every figure other than -1 overrides that figure.

    >>> s = sensors_from_parameters(Sensors(), SensorOverrides(profile='ideal', gyro_bias=1e-4))
    >>> s.profile, s.gyro_bias, s.imu_orientation_noise
    ('ideal', 0.0001, 0.0)
    """
    base = Sensors.from_profile(overrides.profile) if overrides.profile else scenario_sensors
    figures = base.figures()
    for key in SENSOR_KEYS:
        value = getattr(overrides, key)
        if value != FROM_SCENARIO:
            figures[key] = float(value)
    return Sensors(profile=base.profile, **figures)
