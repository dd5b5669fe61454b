"""The ``duaxel_sim`` node: the pybullet plant behind the ROS 2 interface of a Gazebo diff-drive.

Subscribes ``wheel_velocity_controller/commands`` (``std_msgs/Float64MultiArray``, 4 wheel speeds
in rad/s, ``[rear_left, rear_right, front_left, front_right]``). Publishes ``joint_states`` (all
seven joints, as the encoders measure them), ``imu`` (frame ``base_link``, with the sensor
model's noise and biases), the ground truth on ``ground_truth/odom`` (``odom`` -> ``base_link``;
a rover has no such topic, so nothing on the rover side may use it) and ``/clock``, all stamped
with the simulated time. The node itself runs on system time: it is the clock source.

The sensor model is the scenario's ``sensors:`` section; the ``sensors.*`` parameters override
it (at start-up and at run time), see :data:`PARAMETERS`.

Two modes:

* free-run (default): a wall timer paces the physics at ``real_time_factor`` (0 = as fast as
  possible); ``/clock`` is published every timer tick and with every sensor sample, the sensors
  at ``publish_rate``.
* lockstep (``lockstep: true``): nothing moves unless a caller runs :meth:`DuAxelSimNode.advance`,
  then :meth:`~DuAxelSimNode.publish_sensors` / :meth:`~DuAxelSimNode.publish_clock`; made for
  tests and the in-process experiment runner.

The command timeout is measured in simulated time, so lockstep runs are deterministic.
Parameters and topics: ``docs/plant.md``; defaults: ``config/duaxel_sim.yaml``.
"""

import math
import sys
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from duaxel_control.interface import COMMAND_TOPIC, NS_PER_S
from duaxel_control.node_exit import stall_if_requested, TeardownWatchdog, wants_help
from duaxel_control.parameters import ParameterSpec, at_least, non_negative, one_of, positive
from duaxel_control.ros_parameters import descriptor
from duaxel_control.resources import scenario_path, shipped_or_share_path
from duaxel_control.sim.plant import DuAxelPlant, quaternion_matrix
from duaxel_control.sim.scenario import (SENSOR_KEYS, SENSOR_PROFILES, ScenarioError, Sensors,
                                         load_scenario, resolve_scenario)

NODE_NAME = 'duaxel_sim'

#: Reported variance for a noiseless IMU / ground-truth field (never -1: we provide them all).
MIN_VARIANCE = 1e-9

#: The ground-truth topic (nav_msgs/Odometry); the rover side never subscribes to it.
GROUND_TRUTH_TOPIC = 'ground_truth/odom'

#: Value of a ``sensors.<figure>`` parameter that means "as the scenario / profile says".
FROM_SCENARIO = -1.0

#: Parameters of earlier versions and what replaced them (refused with that hint).
REPLACED_PARAMETERS = {
    'imu_noise_orientation': 'sensors.imu_orientation_noise',
    'imu_noise_angular_velocity': 'sensors.imu_angular_velocity_noise',
    'imu_noise_linear_acceleration': 'sensors.imu_linear_acceleration_noise',
}


def _string(value):
    """Check: a string.

    >>> _string(3)
    'must be a string, got 3'
    """
    return None if isinstance(value, str) else f'must be a string, got {value!r}'


def _boolean(value):
    """Check: true or false.

    >>> _boolean('yes')
    "must be true or false, got 'yes'"
    """
    return None if isinstance(value, bool) else f'must be true or false, got {value!r}'


def _integer(value):
    """Check: an integer >= 0.

    >>> _integer(1.5)
    'must be an integer >= 0, got 1.5'
    """
    if not (isinstance(value, int) and not isinstance(value, bool)):
        return f'must be an integer >= 0, got {value!r}'
    return at_least(0)(value)


def _figure_or_unset(name):
    """Check factory: -1 (take the figure from the scenario) or a figure valid for ``name``."""
    base = positive if name == 'bias_correlation_time' else non_negative

    def check(value):
        if isinstance(value, (int, float)) and not isinstance(value, bool) \
                and value == FROM_SCENARIO:
            return None
        reason = base(value)
        return None if reason is None else f'{reason} (or -1 = from the scenario)'
    return check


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

#: The node's parameters (tabled in docs/plant.md), the schema of ``duaxel_control.parameters``.
PARAMETERS = (
    ParameterSpec(
        'scenario', '', 'Scenario: a YAML file or the name of a shipped scenario (ramp_left); '
        'a relative path is also looked for in the package share; empty = the shipped '
        'ramp_right. A missing or malformed scenario stops the node.', _string,
        read_only=True),
    ParameterSpec(
        'physics_rate', 240.0, 'Physics steps per simulated second [Hz]. Much lower makes the '
        'contacts jittery; higher costs proportionally more CPU.', positive, read_only=True,
        unit='Hz'),
    ParameterSpec(
        'publish_rate', 50.0, 'joint_states / imu / ground_truth/odom rate [Hz of simulated '
        'time], at most physics_rate. Too low starves the controller of fresh steer angles.',
        positive, read_only=True, unit='Hz'),
    ParameterSpec(
        'real_time_factor', 1.0, 'Free-run pacing: simulated seconds per wall second; 0 = as '
        'fast as possible. Ignored in lockstep.', non_negative),
    ParameterSpec(
        'lockstep', False, 'true: physics advances only through advance() (tests, the '
        'in-process experiment runner); no timer drives it.', _boolean, read_only=True),
    ParameterSpec(
        'seed', 0, 'Seed of the sensor noise streams; the same seed, scenario and commands '
        'give the same run.', _integer, read_only=True),
    ParameterSpec(
        'sensors.profile', '', "Sensor profile: '' = the scenario's sensors: section (itself "
        f"defaulting to the realistic profile), or one of {', '.join(SENSOR_PROFILES)}, which "
        "replaces the scenario's section ('ideal' = noiseless).",
        one_of('', *SENSOR_PROFILES)),
    *(ParameterSpec(f'sensors.{key}', FROM_SCENARIO,
                    f'{_SENSOR_WHAT[key]} [{_SENSOR_UNITS[key]}]; -1 = as the profile / '
                    'scenario says.', _figure_or_unset(key), unit=_SENSOR_UNITS[key])
      for key in SENSOR_KEYS),
    ParameterSpec(
        'command_timeout', 0.5, 'Wheels go to zero when no valid command arrived for this long '
        '[s of simulated time]; 0 disables the timeout (commands hold forever).', non_negative,
        unit='s'),
    ParameterSpec('gui', False, 'Open the pybullet GUI (needs a display).', _boolean,
                  read_only=True),
    ParameterSpec(
        'wheel_torque_limit', 30.0, 'Maximum torque of each wheel motor [N m]. Too low and the '
        'rover stalls on ramps or lags its commands; too high and a command step spins the '
        'wheels.', positive, read_only=True, unit='N m'),
    ParameterSpec(
        'joint_damping', 0.5, 'Viscous damping of the passive steer and roll joints '
        '[N m s/rad].', non_negative, read_only=True, unit='N m s/rad'),
)

#: ``{name: spec}`` of :data:`PARAMETERS`.
SPECS = {spec.name: spec for spec in PARAMETERS}


def sensors_from_parameters(scenario_sensors, values):
    """The :class:`~duaxel_control.sim.scenario.Sensors` from the scenario and ``sensors.*``.

    A non-empty ``sensors.profile`` replaces the scenario's section; every ``sensors.<figure>``
    other than -1 overrides that figure.

    >>> s = sensors_from_parameters(Sensors(), {'sensors.profile': 'ideal',
    ...                                         'sensors.gyro_bias': 1e-4})
    >>> s.profile, s.gyro_bias, s.imu_orientation_noise
    ('ideal', 0.0001, 0.0)
    """
    profile = values.get('sensors.profile', '')
    base = Sensors.from_profile(profile) if profile else scenario_sensors
    figures = base.figures()
    for key in SENSOR_KEYS:
        value = values.get(f'sensors.{key}', FROM_SCENARIO)
        if value != FROM_SCENARIO:
            figures[key] = float(value)
    return Sensors(profile=base.profile, **figures)


def sim_time_msg(nanoseconds):
    """Return a ``builtin_interfaces/Time`` for a non-negative time in integer nanoseconds.

    >>> m = sim_time_msg(2_500_000_001)
    >>> (m.sec, m.nanosec)
    (2, 500000001)
    """
    return TimeMsg(sec=int(nanoseconds // NS_PER_S), nanosec=int(nanoseconds % NS_PER_S))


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


class DuAxelSimNode(Node):
    """The ``duaxel_sim`` node; ``plant`` is its :class:`~duaxel_control.sim.plant.DuAxelPlant`.

    Raises :class:`~duaxel_control.sim.scenario.ScenarioError` on a bad scenario file and
    ``rclpy.exceptions.InvalidParameterValueException`` on an invalid parameter.
    """

    def __init__(self, **kwargs):
        """Declare and validate the parameters, build the plant, wire the topics."""
        super().__init__(NODE_NAME, **kwargs)
        self._ready = False
        overrides = getattr(self, '_parameter_overrides', {})
        for old, new in REPLACED_PARAMETERS.items():
            if old in overrides:
                raise InvalidParameterValueException(
                    old, overrides[old].value, f"was replaced by {new} (and the scenario's "
                    'sensors: section); see docs/plant.md')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        for spec in PARAMETERS:
            described = descriptor(spec)
            # Float parameters accept integers (`-p physics_rate:=240`); the check judges.
            described.dynamic_typing = isinstance(spec.default, float)
            self.declare_parameter(spec.name, spec.default, described)
        value = {spec.name: self.get_parameter(spec.name).value for spec in PARAMETERS}
        if value['publish_rate'] > value['physics_rate']:
            raise InvalidParameterValueException(
                'publish_rate', value['publish_rate'],
                f"must be at most physics_rate ({value['physics_rate']} Hz)")

        path = resolve_scenario(value['scenario']) if value['scenario'] else \
            scenario_path('ramp_right')
        self.scenario = load_scenario(path)
        self.physics_rate = float(value['physics_rate'])
        self.publish_rate = float(value['publish_rate'])
        self.real_time_factor = float(value['real_time_factor'])
        self.lockstep = value['lockstep']
        self.command_timeout = float(value['command_timeout'])
        self._sensor_values = {name: v for name, v in value.items()
                               if name.startswith('sensors.')}
        self.plant = DuAxelPlant(
            self.scenario, physics_rate=self.physics_rate, seed=value['seed'], gui=value['gui'],
            wheel_torque_limit=float(value['wheel_torque_limit']),
            joint_damping=float(value['joint_damping']),
            sensors=sensors_from_parameters(self.scenario.sensors, self._sensor_values))

        #: Accepted / rejected wheel command messages.
        self.commands_received = 0
        self.commands_rejected = 0
        self._deadline_step = None  # plant step at which the last command times out
        self._last_publish_index = -1

        self._joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self._imu_pub = self.create_publisher(Imu, 'imu', 10)
        self._odom_pub = self.create_publisher(Odometry, GROUND_TRUTH_TOPIC, 10)
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._command_sub = self.create_subscription(
            Float64MultiArray, COMMAND_TOPIC, self._on_command, 10)
        self._build_messages()

        self._timer = None
        if not self.lockstep:
            self._restart_pacing()
            tick = 1.0 / max(self.publish_rate, 100.0) if self.real_time_factor > 0 else 1e-4
            self._timer = self.create_timer(tick, self._on_tick)
        self._ready = True
        self.get_logger().info(
            f"duaxel_sim ready: scenario '{self.scenario.name}' ({self.scenario.source}), "
            f"{'lockstep' if self.lockstep else f'free-run x{self.real_time_factor:g}'}, "
            f'physics {self.physics_rate:g} Hz, sensors {self.publish_rate:g} Hz '
            f"(profile '{self.plant.sensors.profile}'"
            f"{', noiseless' if self.plant.sensors.is_ideal else ''}), seed {value['seed']}")

    # ------------------------------------------------------------------------------------------
    # parameters

    def _on_set_parameters(self, parameters):
        for parameter in parameters:
            spec = SPECS.get(parameter.name)
            if (spec is not None and spec.read_only and self._ready
                    and parameter.value != self.get_parameter(parameter.name).value):
                return SetParametersResult(
                    successful=False, reason=f'{parameter.name}: read-only, fixed after '
                    'start-up: restart duaxel_sim to change it')
            if spec is None or spec.check is None:
                continue
            reason = spec.check(parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=f'{parameter.name}: {reason}')
        if self._ready:
            try:
                self._apply_runtime(parameters)
            except ScenarioError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_runtime(self, parameters):
        sensor_values = dict(self._sensor_values)
        for parameter in parameters:
            if parameter.name.startswith('sensors.'):
                sensor_values[parameter.name] = parameter.value
        sensors = sensors_from_parameters(self.scenario.sensors, sensor_values)
        for parameter in parameters:
            if parameter.name == 'real_time_factor':
                self.real_time_factor = float(parameter.value)
                self._restart_pacing()
            elif parameter.name == 'command_timeout':
                self.command_timeout = float(parameter.value)
        if sensor_values != self._sensor_values:
            self._sensor_values = sensor_values
            self.plant.sensors = sensors

    # ------------------------------------------------------------------------------------------
    # commands

    def _on_command(self, msg):
        data = np.asarray(msg.data, dtype=float)
        if data.shape != (4,) or not np.isfinite(data).all():
            self.commands_rejected += 1
            problem = (f'expected 4 wheel speeds, got {data.size}' if data.shape != (4,)
                       else f'non-finite wheel speed in {data.tolist()}')
            self.get_logger().error(
                f'{COMMAND_TOPIC}: command rejected ({problem}; order [rear_left, rear_right, '
                f'front_left, front_right] rad/s); wheels stopped', throttle_duration_sec=1.0)
            self.plant.set_wheel_commands(np.zeros(4))
            self._deadline_step = None
            return
        self.plant.set_wheel_commands(data)
        self.commands_received += 1
        if self.command_timeout > 0:
            self._deadline_step = self.plant.steps + max(
                1, math.ceil(self.command_timeout * self.physics_rate - 1e-9))
        else:
            self._deadline_step = None

    def _timeout_commands(self):
        self._deadline_step = None
        if np.any(self.plant.wheel_commands != 0.0):
            self.plant.set_wheel_commands(np.zeros(4))
            self.get_logger().warning(
                f'no wheel command for {self.command_timeout:g} s (simulated): wheels stopped',
                throttle_duration_sec=5.0)

    # ------------------------------------------------------------------------------------------
    # lockstep API

    def advance(self, n_steps):
        """Step the physics ``n_steps`` times with the latest accepted command; no publishing.

        The command timeout is applied at the exact step it expires.
        """
        remaining = int(n_steps)
        if remaining < 0:
            raise ValueError(f'advance: n_steps must be >= 0, got {n_steps}')
        while remaining > 0:
            chunk = remaining
            if self._deadline_step is not None:
                until = self._deadline_step - self.plant.steps
                if until <= 0:
                    self._timeout_commands()
                    continue
                chunk = min(chunk, until)
            self.plant.step(chunk)
            remaining -= chunk
        if self._deadline_step is not None and self._deadline_step <= self.plant.steps:
            self._timeout_commands()

    def sim_time_ns(self):
        """The simulated time in integer nanoseconds (exact for integer physics rates)."""
        steps = self.plant.steps
        rate = self.physics_rate
        if rate.is_integer():
            rate = int(rate)
            return (steps * 1_000_000_000 + rate // 2) // rate
        return round(steps * 1e9 / rate)

    def _build_messages(self):
        """The outgoing messages, kept: each sample writes only the fields that change.

        One ``builtin_interfaces/Time`` is every header's stamp; the frame ids, joint names
        and the ground truth's covariances never change; the IMU covariances change with the
        sensor model (:meth:`_imu_covariances`). A message is serialised when published, so
        the next sample can rewrite it.
        """
        self._stamp = TimeMsg()
        self._clock_msg = Clock()
        self._joint_msg = JointState()
        self._joint_msg.header.stamp = self._stamp
        self._joint_msg.name = self.plant.joint_names
        self._imu_msg = Imu()
        self._imu_msg.header.stamp = self._stamp
        self._imu_msg.header.frame_id = 'base_link'
        self._imu_sensors = None      # the Sensors whose covariances _imu_msg carries
        truth = self._truth_msg = Odometry()
        truth.header.stamp = self._stamp
        truth.header.frame_id = 'odom'
        truth.child_frame_id = 'base_link'
        truth.pose.covariance = np.diag([MIN_VARIANCE] * 6).ravel().tolist()
        truth.twist.covariance = np.diag([MIN_VARIANCE] * 6).ravel().tolist()

    def _imu_covariances(self, imu, sensors):
        """The model's covariances on ``imu``: white variance + bias variance, per axis."""
        imu.orientation_covariance = diagonal_covariance(sensors.imu_orientation_noise,
                                                         sensors.imu_orientation_bias)
        imu.angular_velocity_covariance = diagonal_covariance(
            sensors.imu_angular_velocity_noise, sensors.gyro_bias)
        imu.linear_acceleration_covariance = diagonal_covariance(
            sensors.imu_linear_acceleration_noise, sensors.accelerometer_bias)
        self._imu_sensors = sensors

    def publish_clock(self):
        """Publish ``/clock`` with the current simulated time."""
        clock = self._clock_msg.clock
        clock.sec, clock.nanosec = divmod(self.sim_time_ns(), NS_PER_S)
        self._clock_pub.publish(self._clock_msg)

    def publish_sensors(self):
        """Publish ``joint_states``, ``imu`` and ``ground_truth/odom``, stamped now (sim time).

        ``joint_states`` and ``imu`` are the measured values (sensor model on); the IMU
        covariances are the model's: white variance + bias variance, per axis. The ground
        truth is built only while a subscription is matched to it (volatile QoS: a message
        published to nobody reaches nobody, later subscribers included).
        """
        stamp = self._stamp
        stamp.sec, stamp.nanosec = divmod(self.sim_time_ns(), NS_PER_S)
        plant = self.plant
        names, positions, velocities = plant.measured_joint_state()
        joints = self._joint_msg
        joints.name = names
        joints.position = positions.tolist()
        joints.velocity = velocities.tolist()
        self._joint_pub.publish(joints)

        pose = plant.base_pose()       # once for both the IMU and the ground truth
        reading = plant.imu(pose)
        sensors = plant.sensors
        imu = self._imu_msg
        if sensors is not self._imu_sensors:
            self._imu_covariances(imu, sensors)
        q = reading.orientation_xyzw
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = map(float, q)
        w = reading.angular_velocity
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = map(float, w)
        a = reading.linear_acceleration
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = \
            map(float, a)
        self._imu_pub.publish(imu)

        # The ground truth is a pure query (no noise stream advances), and with the volatile
        # QoS a message nobody is matched to reaches no one: skip it then.
        if self._odom_pub.get_subscription_count() == 0:
            return
        rotation = quaternion_matrix(pose.orientation_xyzw)
        odom = self._truth_msg
        position = odom.pose.pose.position
        position.x, position.y, position.z = map(float, pose.position)
        orientation = odom.pose.pose.orientation
        orientation.x, orientation.y, orientation.z, orientation.w = \
            map(float, pose.orientation_xyzw)
        linear = rotation.T @ pose.linear_velocity
        angular = rotation.T @ pose.angular_velocity
        twist = odom.twist.twist
        twist.linear.x, twist.linear.y, twist.linear.z = map(float, linear)
        twist.angular.x, twist.angular.y, twist.angular.z = map(float, angular)
        self._odom_pub.publish(odom)

    # ------------------------------------------------------------------------------------------
    # free-run pacing

    def _restart_pacing(self):
        self._wall_origin = time.monotonic()
        self._step_origin = self.plant.steps

    def _on_tick(self):
        if self.real_time_factor > 0:
            elapsed = time.monotonic() - self._wall_origin
            target = self._step_origin + int(elapsed * self.real_time_factor * self.physics_rate)
            due = target - self.plant.steps
            max_due = max(1, int(0.25 * self.physics_rate))
            if due > max_due:  # fell behind (slow machine, debugger): do not try to catch up
                self.get_logger().warning(
                    f'physics cannot keep up with real_time_factor {self.real_time_factor:g}; '
                    'running slower', throttle_duration_sec=5.0)
                due = max_due
                self._restart_pacing()
        else:
            # as fast as possible: a batch of 0.1 s per tick keeps the executor overhead small
            due = max(1, round(0.1 * self.physics_rate))
        published = False
        for _ in range(due):
            self.advance(1)
            index = int(self.plant.steps * self.publish_rate // self.physics_rate)
            published = index != self._last_publish_index
            if published:
                self._last_publish_index = index
                self.publish_clock()
                self.publish_sensors()
        if due > 0 and not published:
            self.publish_clock()

    def destroy_node(self):
        """Close the plant, then destroy the node."""
        if getattr(self, 'plant', None) is not None:
            self.plant.close()
        return super().destroy_node()


USAGE = """\
usage: ros2 run duaxel_control duaxel_sim [-h] [--ros-args ...]

The DuAxel simulator (a ROS 2 node named duaxel_sim): a pybullet plant of the rover driving a
scenario's terrain, behind the ROS 2 interface of a Gazebo diff-drive. It is the clock source.

Topics:
  in   wheel_velocity_controller/commands  std_msgs/Float64MultiArray, rad/s,
                      [rear_left, rear_right, front_left, front_right]
  out  joint_states   sensor_msgs/JointState (all seven joints)
  out  imu            sensor_msgs/Imu (frame base_link)
  out  odom           nav_msgs/Odometry (ground truth, odom -> base_link)
  out  /clock         rosgraph_msgs/Clock (simulated time: run the controller with
                      use_sim_time:=true)

Key parameters (defaults in the shipped YAML; more in docs/plant.md):
  scenario             scenario YAML ("" = the shipped ramp_right); shipped ones are in
                       {scenarios}
  real_time_factor     free-run pacing, 0 = as fast as possible
  physics_rate, publish_rate   Hz; command_timeout [s]; seed; imu_noise_*; gui

Set parameters after --ros-args:
  duaxel_sim --ros-args -p scenario:={example} -p real_time_factor:=2.0
  duaxel_sim --ros-args --params-file {config}

SIGINT/SIGTERM: exit 0 (within 2 s, even if teardown stalls).
"""


def main(args=None):
    """Run the ``duaxel_sim`` node until SIGINT/SIGTERM; exit 1 on a bad scenario or parameter.

    ``-h``/``--help`` prints :data:`USAGE` and returns 0 without starting ROS. The teardown runs
    under a :class:`~duaxel_control.node_exit.TeardownWatchdog`: the process is gone within
    2 s of the signal even if DDS teardown stalls (then exit code 1, logged).
    """
    argv = sys.argv if args is None else args
    if wants_help(argv):
        scenarios = shipped_or_share_path('config', 'scenarios')
        config = shipped_or_share_path('config', 'duaxel_sim.yaml')
        print(USAGE.format(scenarios=scenarios, config=config,
                           example=f'{scenarios}/flat.yaml'), end='')
        return 0
    rclpy.init(args=args)
    node = None
    code = 0
    watchdog = TeardownWatchdog(NODE_NAME)
    try:
        executor = SingleThreadedExecutor()
        node = DuAxelSimNode()
        executor.add_node(node)
        executor.spin()
    # Each clause arms the watchdog first: leaving it frees a half-built node (DDS teardown).
    except (KeyboardInterrupt, ExternalShutdownException):
        watchdog.arm()
    except (ScenarioError, ParameterException, ValueError) as exc:
        watchdog.arm()
        print(f'{NODE_NAME}: error: {exc}', file=sys.stderr)
        code = 1
    except Exception:
        if rclpy.ok():
            raise
        watchdog.arm()
        # A signal shut the context down while the node was starting: a normal exit.
    finally:
        with watchdog:
            if node is not None:
                stall_if_requested()
                node.destroy_node()
            rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
