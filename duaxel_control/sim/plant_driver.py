"""The plant as ``duaxel_sim`` drives it, without ROS: time, commands, sensor samples.

:class:`PlantDriver` wraps a :class:`~duaxel_control.sim.plant.DuAxelPlant`: it steps the
physics with the last accepted wheel command and zeroes the wheels when no command came for
``command_timeout`` simulated seconds (at the exact physics step it expires), keeps the
simulated clock in integer nanoseconds, and reads one :class:`SensorSample` per sensor period,
in the order the sensor model draws its noise. :meth:`PlantDriver.in_odom` gives the ground
truth in the rover's ``odom`` frame (origin and x axis at the start pose, z up), where the
controller's odometry starts at zero too. The ``duaxel_sim`` node turns the samples into
messages; a ROS-free loop (:mod:`~duaxel_control.sim.library_loop`) hands them to the
controller directly, so both see the same numbers.
"""

import math
from typing import NamedTuple

import numpy as np

from duaxel_control.sim.scenario import load_scenario, resolve_scenario
from duaxel_control.sim.sim_settings import sensors_from_parameters

#: Reported variance for a noiseless IMU / ground-truth field (never -1: we provide them all).
MIN_VARIANCE = 1e-9
#: The shipped scenario of a node started without one.
DEFAULT_SCENARIO = 'ramp_right'


def diagonal_covariance(*stddevs):
    """Row-major 3x3 covariance with ``sum(stddev^2)`` (at least 1e-9) on the diagonal.

    Independent errors (white noise, bias) add their variances; :data:`MIN_VARIANCE` is the
    floor.

    >>> diagonal_covariance(0.1)[0], diagonal_covariance(0.0)[4], diagonal_covariance(0.1)[1]
    (0.010000000000000002, 1e-09, 0.0)
    >>> round(diagonal_covariance(0.3, 0.4)[8], 12)
    0.25
    """
    variance = max(sum(float(s) ** 2 for s in stddevs), MIN_VARIANCE)
    return [variance, 0.0, 0.0, 0.0, variance, 0.0, 0.0, 0.0, variance]


def imu_covariances(sensors):
    """``(orientation, angular velocity, linear acceleration)`` covariances of the model.

    Each is a row-major 3x3 list: white variance + bias variance, per axis.
    """
    return (diagonal_covariance(sensors.imu_orientation_noise, sensors.imu_orientation_bias),
            diagonal_covariance(sensors.imu_angular_velocity_noise, sensors.gyro_bias),
            diagonal_covariance(sensors.imu_linear_acceleration_noise,
                                sensors.accelerometer_bias))


def plant_from_settings(settings):
    """The scenario and the :class:`DuAxelPlant` of ``duaxel_sim``'s settings (``SimSettings``).

    pybullet is imported here, when a plant is built: ``duaxel_sim --help`` never loads it.
    """
    from duaxel_control.sim.plant import DuAxelPlant

    plant = settings.plant
    scenario = load_scenario(resolve_scenario(plant.scenario or DEFAULT_SCENARIO))
    return scenario, DuAxelPlant(
        scenario, physics_rate=plant.physics_rate, seed=plant.seed, gui=plant.gui,
        wheel_torque_limit=plant.wheel_torque_limit, joint_damping=plant.joint_damping,
        sensors=sensors_from_parameters(scenario.sensors, settings.sensors))


class SensorSample(NamedTuple):
    """One sensor period: what the encoders and the IMU measured, as plain floats."""

    stamp_ns: int                 #: simulated time of the sample
    joint_names: list             #: all seven joints
    positions: list               #: rad, as the encoders measure them
    velocities: list              #: rad/s
    orientation: tuple            #: IMU quaternion (x, y, z, w)
    angular_velocity: tuple       #: IMU body rates, rad/s
    linear_acceleration: tuple    #: IMU specific force, m/s^2
    pose: object                  #: the true :class:`~duaxel_control.sim.plant_readings.BasePose`
    dropped: frozenset            #: sensor topics a scenario dropout holds back now


def yawed(q_xyzw, yaw):
    """The quaternion ``q_xyzw`` turned by ``yaw`` (rad) about the world z axis, ``Rz(yaw) R``.

    >>> [round(v, 9) for v in yawed((0.0, 0.0, math.sin(0.5), math.cos(0.5)), -1.0)]
    [0.0, 0.0, 0.0, 1.0]
    """
    x, y, z, w = (float(v) for v in q_xyzw)
    sz, cz = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
    return (cz * x - sz * y, cz * y + sz * x, cz * z + sz * w, cz * w - sz * z)


class OdomOrigin(NamedTuple):
    """Where the rover's ``odom`` frame sits in the plant's world frame (m, rad).

    The start pose: the scenario's start ``x``, ``y`` and ``yaw``, and the height ``z`` of
    base_link once the rover has settled (the experiment maps the odometry to the world with
    the same pose). ``odom`` is world-aligned in roll and pitch (z up), as the odometry is.
    """

    x: float
    y: float
    z: float
    yaw: float


class PlantDriver:
    """Time, wheel commands with their timeout and sensor samples of one plant.

    ``command_timeout`` (simulated s, 0 = never) may be changed between steps.
    :attr:`odom_origin` is the start pose (:class:`OdomOrigin`), taken when the driver is made.
    """

    def __init__(self, plant, command_timeout):
        self.plant = plant
        self.command_timeout = float(command_timeout)
        start = plant.scenario.start
        self.odom_origin = OdomOrigin(float(start.x), float(start.y),
                                      float(plant.base_pose().position[2]), float(start.yaw))
        #: Accepted / rejected wheel commands.
        self.commands_received = 0
        self.commands_rejected = 0
        self._deadline_step = None     # plant step at which the last command times out

    @property
    def physics_rate(self):
        """Physics steps per simulated second, Hz."""
        return self.plant.physics_rate

    def command(self, data):
        """Take a wheel command (4 speeds, rad/s); the reason it is refused, or None.

        A refused command (a wrong length, a non-finite speed) stops the wheels.
        """
        data = np.asarray(data, dtype=float)
        if data.shape != (4,) or not np.isfinite(data).all():
            self.commands_rejected += 1
            self.plant.set_wheel_commands(np.zeros(4))
            self._deadline_step = None
            return (f'expected 4 wheel speeds, got {data.size}' if data.shape != (4,)
                    else f'non-finite wheel speed in {data.tolist()}')
        self.plant.set_wheel_commands(data)
        self.commands_received += 1
        if self.command_timeout > 0:
            self._deadline_step = self.plant.steps + max(
                1, math.ceil(self.command_timeout * self.physics_rate - 1e-9))
        else:
            self._deadline_step = None
        return None

    def advance(self, n_steps):
        """Step the physics ``n_steps`` times; True if a command timed out meanwhile.

        The command timeout is applied at the exact step it expires.
        """
        remaining = int(n_steps)
        if remaining < 0:
            raise ValueError(f'advance: n_steps must be >= 0, got {n_steps}')
        timed_out = False
        while remaining > 0:
            chunk = remaining
            if self._deadline_step is not None:
                until = self._deadline_step - self.plant.steps
                if until <= 0:
                    timed_out |= self._timeout()
                    continue
                chunk = min(chunk, until)
            self.plant.step(chunk)
            remaining -= chunk
        if self._deadline_step is not None and self._deadline_step <= self.plant.steps:
            timed_out |= self._timeout()
        return timed_out

    def _timeout(self):
        self._deadline_step = None
        if np.any(self.plant.wheel_commands != 0.0):
            self.plant.set_wheel_commands(np.zeros(4))
            return True
        return False

    def sim_time_ns(self):
        """The simulated time in integer nanoseconds (exact for integer physics rates)."""
        steps = self.plant.steps
        rate = self.physics_rate
        if float(rate).is_integer():
            rate = int(rate)
            return (steps * 1_000_000_000 + rate // 2) // rate
        return round(steps * 1e9 / rate)

    def in_odom(self, pose):
        """``(position, orientation_xyzw)`` of a world-frame :class:`BasePose` in ``odom``.

        The translation by the start pose, then the rotation by minus its yaw; the velocities of
        ``pose`` are frame-free once expressed in the body frame, as ``nav_msgs/Odometry`` has
        them.
        """
        origin = self.odom_origin
        dx, dy, dz = (float(pose.position[k]) - (origin.x, origin.y, origin.z)[k]
                      for k in range(3))
        c, s = math.cos(origin.yaw), math.sin(origin.yaw)
        return (c * dx + s * dy, -s * dx + c * dy, dz), yawed(pose.orientation_xyzw, -origin.yaw)

    def sample(self):
        """Read the encoders, then the IMU (the sensor model's noise order), now."""
        plant = self.plant
        names, positions, velocities = plant.measured_joint_state()
        pose = plant.base_pose()       # once for both the IMU and the ground truth
        reading = plant.imu(pose)
        faults, now = plant.faults, plant.time
        dropped = frozenset(topic for topic in ('joint_states', 'imu')
                            if faults.dropped(topic, now))
        return SensorSample(
            self.sim_time_ns(), names, positions.tolist(), velocities.tolist(),
            tuple(map(float, reading.orientation_xyzw)),
            tuple(map(float, reading.angular_velocity)),
            tuple(map(float, reading.linear_acceleration)), pose, dropped)
