"""The sensor model a scenario asks for: the profiles' figures and the ``sensors:`` section.

``sensors:`` picks a profile (:data:`SENSOR_PROFILES`; missing = the realistic default
:data:`DEFAULT_SENSOR_PROFILE`, ``ideal`` = noiseless) plus per-figure overrides; the result is
a :class:`Sensors`, which the sensor model (``sensor_model.py``) implements.
"""

from dataclasses import dataclass
import math

from duaxel_control.sim.scenario_fields import check_keys, choice, number, ScenarioError, shown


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
_DEFAULT = SENSOR_PROFILES[DEFAULT_SENSOR_PROFILE]


def _check_profile(profile):
    if profile not in SENSOR_PROFILES:
        raise ScenarioError(f"sensors.profile: must be one of "
                            f"{', '.join(SENSOR_PROFILES)}, got {shown(profile)}")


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
    imu_orientation_noise: float = _DEFAULT['imu_orientation_noise']
    imu_orientation_bias: float = _DEFAULT['imu_orientation_bias']
    imu_angular_velocity_noise: float = _DEFAULT['imu_angular_velocity_noise']
    gyro_bias: float = _DEFAULT['gyro_bias']
    imu_linear_acceleration_noise: float = _DEFAULT['imu_linear_acceleration_noise']
    accelerometer_bias: float = _DEFAULT['accelerometer_bias']
    bias_correlation_time: float = _DEFAULT['bias_correlation_time']
    joint_position_resolution: float = _DEFAULT['joint_position_resolution']
    wheel_speed_noise: float = _DEFAULT['wheel_speed_noise']
    wheel_position_resolution: float = _DEFAULT['wheel_position_resolution']

    def __post_init__(self):
        """Reject an unknown profile and negative or non-finite figures, naming the field."""
        _check_profile(self.profile)
        for key in SENSOR_KEYS:
            value = getattr(self, key)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) \
                and math.isfinite(value) and value >= 0
            if key == 'bias_correlation_time':
                ok = ok and value > 0
            if not ok:
                need = 'a positive number' if key == 'bias_correlation_time' else \
                    'a non-negative number'
                raise ScenarioError(f'sensors.{key}: must be {need}, got {shown(value)}')

    @classmethod
    def from_profile(cls, profile=DEFAULT_SENSOR_PROFILE, **overrides):
        """The figures of ``profile`` with ``overrides`` (keys of :data:`SENSOR_KEYS`).

        >>> Sensors.from_profile('ideal').imu_orientation_noise
        0.0
        >>> Sensors.from_profile('ideal', gyro_bias=1e-4).gyro_bias
        0.0001
        """
        _check_profile(profile)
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



def parse_sensors(data, where):
    """The :class:`Sensors` of a ``sensors:`` section (``None``: the default profile)."""
    if data is None:
        return Sensors.from_profile(DEFAULT_SENSOR_PROFILE)
    check_keys(data, where, {'profile', *SENSOR_KEYS})
    profile = choice(data, 'profile', where, tuple(SENSOR_PROFILES),
                     default=DEFAULT_SENSOR_PROFILE)
    overrides = {}
    for key in SENSOR_KEYS:
        if key in data:
            if key == 'bias_correlation_time':
                overrides[key] = number(data, key, where, positive=True)
            else:
                overrides[key] = number(data, key, where, non_negative=True)
    return Sensors.from_profile(profile, **overrides)

