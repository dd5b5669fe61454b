"""The rover's sensors as a model: IMU noise and biases, encoder quantisation, gyro faults.

:class:`SensorModel` turns the plant's true values into what a rover's IMU and encoders report,
with the figures of a scenario's :class:`~duaxel_control.sim.sensor_profiles.Sensors` (white noise,
first-order Gauss-Markov biases, quantisation) and the gyro events of its ``faults:``
(:class:`~duaxel_control.sim.faults.FaultSchedule`: a stuck channel, a bias step). numpy only:
no pybullet, no ROS; the plant (``plant.py``) feeds it.

Frames and units: the IMU's rates and specific force in the body frame (base_link), rad/s and
m/s^2; orientations as unit quaternions ``[x, y, z, w]`` of ``R_WB``
(:mod:`duaxel_control.rotations`); joint positions in rad, velocities in rad/s.
"""

import math

import numpy as np

from duaxel_control.rotations import compose_rotation_vector
from duaxel_control.sim.faults import FaultSchedule
from duaxel_control.sim.sensor_profiles import Sensors

#: Every joint the plant reports, in URDF order.
JOINT_NAMES = (
    'rear_steer_joint',
    'rear_left_wheel_joint',
    'rear_right_wheel_joint',
    'front_roll_joint',
    'front_steer_joint',
    'front_left_wheel_joint',
    'front_right_wheel_joint',
)
#: The wheel joints in command order.
WHEEL_JOINTS = (
    'rear_left_wheel_joint',
    'rear_right_wheel_joint',
    'front_left_wheel_joint',
    'front_right_wheel_joint',
)
#: The unactuated joints.
PASSIVE_JOINTS = ('rear_steer_joint', 'front_roll_joint', 'front_steer_joint')

#: Joints whose encoders the sensor model quantises at ``joint_position_resolution``.
ENCODED_PASSIVE_JOINTS = PASSIVE_JOINTS


class SensorModel:
    """The noise of the rover's IMU and encoders, per :class:`~.sensor_profiles.Sensors`.

    Each error source draws from its own stream (``numpy.random.SeedSequence(seed).spawn``), so
    switching one figure off leaves the others' samples unchanged, and the same seed and call
    sequence give the same samples. Biases are first-order Gauss-Markov processes with time
    constant ``tau = bias_correlation_time``, kept as unit-variance states ``z`` and reported
    as ``sigma z``; between two reads ``dt`` apart the exact discretisation
    ``z <- z exp(-dt / tau) + sqrt(1 - exp(-2 dt / tau)) N(0, 1)`` holds, so the statistics do
    not depend on how often the sensors are read. A figure of 0 draws nothing and adds
    nothing: :data:`~.sensor_profiles.SENSOR_PROFILES` ``'ideal'`` is exactly noiseless.

    ``faults`` (a :class:`~.faults.FaultSchedule`) applies its gyro events to the rates last,
    over the noise: a bias step adds its value, a stuck channel reads its value alone.
    """

    _STREAMS = ('orientation', 'orientation_bias', 'gyro', 'gyro_bias', 'accel', 'accel_bias',
                'wheel_speed')

    def __init__(self, sensors, seed=0, faults=None):
        """Start the bias states from their stationary distribution N(0, 1) at time 0."""
        streams = np.random.SeedSequence(int(seed)).spawn(len(self._STREAMS))
        self._rng = {name: np.random.default_rng(s) for name, s in zip(self._STREAMS, streams)}
        # Unit-variance bias states, as plain floats (per axis): three components each.
        self._bias = {name: self._rng[name].standard_normal(3).tolist()
                      for name in ('orientation_bias', 'gyro_bias', 'accel_bias')}
        self._bias_time = 0.0
        self._masks = {}
        self.sensors = sensors
        self.faults = FaultSchedule() if faults is None else faults

    @property
    def sensors(self):
        """The :class:`~.sensor_profiles.Sensors` figures in force (may be replaced at run time)."""
        return self._sensors

    @sensors.setter
    def sensors(self, sensors):
        if not isinstance(sensors, Sensors):
            raise TypeError(f'sensors: expected a sensor_profiles.Sensors, got {sensors!r}')
        self._sensors = sensors
        self._ideal = sensors.is_ideal

    def _advance_biases(self, time):
        dt = time - self._bias_time
        if dt <= 0.0:
            return
        decay = math.exp(-dt / self._sensors.bias_correlation_time)
        spread = math.sqrt(max(0.0, 1.0 - decay * decay))
        for name, (x, y, z) in self._bias.items():
            nx, ny, nz = self._rng[name].standard_normal(3).tolist()
            self._bias[name] = [x * decay + spread * nx, y * decay + spread * ny,
                                z * decay + spread * nz]
        self._bias_time = time

    def biases(self, time):
        """``{'orientation', 'gyro', 'accel'}`` bias vectors (rad, rad/s, m/s^2) at ``time``."""
        self._advance_biases(time)
        s = self._sensors
        return {'orientation': s.imu_orientation_bias * np.array(self._bias['orientation_bias']),
                'gyro': s.gyro_bias * np.array(self._bias['gyro_bias']),
                'accel': s.accelerometer_bias * np.array(self._bias['accel_bias'])}

    def _white(self, name, sigma):
        """Three white samples of ``sigma`` from the stream ``name`` (zeros for 0), floats."""
        return self._rng[name].normal(0.0, sigma, 3).tolist() if sigma > 0 else [0.0] * 3

    def imu(self, time, orientation_xyzw, angular_velocity, specific_force):
        """The measured ``(orientation, angular velocity, specific force)`` at ``time`` (s).

        Orientation: the true ``R_WB`` composed, in the body frame, with the small rotation
        ``bias + white`` (rad, per axis); rates and specific force: true + bias + white; then
        the gyro events of :attr:`faults` at ``time``.
        """
        orientation, angular, force = self._noisy_imu(time, orientation_xyzw, angular_velocity,
                                                      specific_force)
        if self.faults.has_gyro_faults:
            angular = np.array(self.faults.gyro(time, angular))
        return orientation, angular, force

    def _noisy_imu(self, time, orientation_xyzw, angular_velocity, specific_force):
        s = self._sensors
        if self._ideal:
            return np.asarray(orientation_xyzw, dtype=float), angular_velocity, specific_force
        self._advance_biases(time)
        # The vector sums, bias (sigma_bias * state) + white, per component in floats: the
        # same IEEE operations in the same order as with arrays, for a fraction of the calls.
        state = self._bias
        scale, (bx, by, bz) = s.imu_orientation_bias, state['orientation_bias']
        wx, wy, wz = self._white('orientation', s.imu_orientation_noise)
        error = (scale * bx + wx, scale * by + wy, scale * bz + wz)
        orientation = compose_rotation_vector(orientation_xyzw, error) if any(error) else \
            np.asarray(orientation_xyzw, dtype=float)
        scale, (bx, by, bz) = s.gyro_bias, state['gyro_bias']
        wx, wy, wz = self._white('gyro', s.imu_angular_velocity_noise)
        x, y, z = (float(v) for v in angular_velocity)
        angular = np.array([x + scale * bx + wx, y + scale * by + wy, z + scale * bz + wz])
        scale, (bx, by, bz) = s.accelerometer_bias, state['accel_bias']
        wx, wy, wz = self._white('accel', s.imu_linear_acceleration_noise)
        x, y, z = (float(v) for v in specific_force)
        force = np.array([x + scale * bx + wx, y + scale * by + wy, z + scale * bz + wz])
        return orientation, angular, force

    def joints(self, names, positions, velocities):
        """Measured joint ``(positions, velocities)``: encoders quantised, wheel speeds noisy.

        Steer and roll positions are rounded to ``joint_position_resolution``, wheel positions
        to ``wheel_position_resolution`` (the encoder counts; the reported speeds integrate to
        them up to zero-mean noise); wheel velocities get white ``wheel_speed_noise``. Passive
        joint velocities are passed through.
        """
        s = self._sensors
        positions = np.array(positions, dtype=float)
        velocities = np.array(velocities, dtype=float)
        if self._ideal:
            return positions, velocities
        key = tuple(names)
        masks = self._masks.get(key)
        if masks is None:   # the positions of the passive and of the wheel joints in names
            passive = [n in ENCODED_PASSIVE_JOINTS for n in names]
            wheel = [n in WHEEL_JOINTS for n in names]
            masks = self._masks[key] = (np.flatnonzero(passive), np.flatnonzero(wheel),
                                        all(p or w for p, w in zip(passive, wheel)), {})
        passive, wheel, every_joint_encoded, steps = masks
        joint_step, wheel_step = s.joint_position_resolution, s.wheel_position_resolution
        if every_joint_encoded and joint_step > 0 and wheel_step > 0:
            # _quantise on all of them at once: each joint's own resolution, elementwise.
            resolution = steps.get((joint_step, wheel_step))
            if resolution is None:
                resolution = steps[(joint_step, wheel_step)] = np.empty(len(key))
                resolution[passive], resolution[wheel] = joint_step, wheel_step
            positions = np.round(positions / resolution) * resolution
        else:
            positions[passive] = _quantise(positions[passive], joint_step)
            positions[wheel] = _quantise(positions[wheel], wheel_step)
        if s.wheel_speed_noise > 0:
            velocities[wheel] += self._rng['wheel_speed'].normal(
                0.0, s.wheel_speed_noise, len(wheel))
        return positions, velocities


def _quantise(values, resolution):
    """Round to the nearest multiple of ``resolution`` (0 = unchanged).

    >>> _quantise(np.array([0.26, -0.26]), 0.1).tolist()
    [0.30000000000000004, -0.30000000000000004]
    """
    if resolution <= 0:
        return values
    return np.round(values / resolution) * resolution
