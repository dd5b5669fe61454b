"""One schema for every parameter of the ``duaxel_controller`` node.

Each :class:`ParameterSpec` has a name (ros2_controllers' where one exists), a default whose Python
type is the ROS type, a description that says what the value is, its unit and what goes wrong
when it is wrong, and a check. The node declares them all from here
(:func:`duaxel_control.ros_parameters.declare_parameters`, with ``ParameterDescriptor`` ranges),
validates every run-time change with :func:`validate_change` from its one
``add_on_set_parameters_callback``, and builds the library's
:class:`~duaxel_control.controller.ControllerConfig` with :func:`controller_config`. No ROS
here: the rclpy side is :mod:`duaxel_control.ros_parameters`. The table in
``docs/controller.md`` is :func:`markdown_table` (a test keeps them equal).

Checks are plain functions returning ``None`` (fine) or a reason that completes the sentence
"<name> ..."; cross-parameter rules live in :func:`check_values`.

>>> values = default_values()
>>> check_values({**values, 'wheelbase': -1.0})
['wheelbase must be > 0, got -1.0']
>>> check_values({**values, 'wheel_radius': 0.02})
['wheel_radius must be in [0.05, 1] m for a rover of this class, got 0.02']
>>> controller_config(values).geometry.wheelbase
1.2
"""

from array import array
from dataclasses import dataclass, fields, MISSING
import math

from duaxel_control.controller import ControllerConfig, kp_stability_limit
from duaxel_control.geometry import Geometry
from duaxel_control.speed_limiter import SpeedLimiter


class ParameterError(ValueError):
    """Invalid parameter values; the message lists every problem, one per line."""


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _bound(value):
    return f'{value:.4g}' if isinstance(value, float) else str(value)


def positive(value):
    """Check: a finite number > 0.

    >>> positive(0.0)
    'must be > 0, got 0.0'
    """
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        return f'must be > 0, got {value!r}'
    return None



def non_negative(value):
    """Check: a finite number >= 0.

    >>> non_negative(float('nan'))
    'must be >= 0, got nan'
    """
    if not (_is_number(value) and math.isfinite(value) and value >= 0):
        return f'must be >= 0, got {value!r}'
    return None



def at_least(low):
    """Check factory: a finite number >= ``low``.

    >>> at_least(1)(0)
    'must be >= 1, got 0'
    """
    def check(value):
        if not (_is_number(value) and math.isfinite(value) and value >= low):
            return f'must be >= {low}, got {value!r}'
        return None
    return check



def in_range(low, high, *, low_open=False, unit=''):
    """Check factory: a finite number in ``[low, high]`` (``(low, high]`` with ``low_open``).

    Every numeric parameter's check is this one, built from its declared range, so the
    ``ParameterDescriptor`` a GUI shows and the check that refuses a value agree (rclpy
    itself lets a value 1e-6 relative beyond a floating-point range through).

    >>> in_range(0.0, 10.0, low_open=True, unit=' s')(0.0)
    'must be in (0, 10] s, got 0.0'
    >>> in_range(0.0, 10.0)(100.0001)
    'must be in [0, 10], got 100.0001'
    """
    def check(value):
        above = value > low if low_open else value >= low
        if not (_is_number(value) and math.isfinite(value) and above and value <= high):
            return (f"must be in {'(' if low_open else '['}{_bound(low)}, {_bound(high)}]"
                    f'{unit}, got {value!r}')
        return None
    return check


def open_interval(low, high, unit=''):
    """Check factory: a finite number in ``(low, high)``.

    >>> open_interval(0.0, 1.0, ' rad')(1.0)
    'must be in (0, 1) rad, got 1.0'
    """
    def check(value):
        if not (_is_number(value) and math.isfinite(value) and low < value < high):
            return f'must be in ({low:.4g}, {high:.4g}){unit}, got {value!r}'
        return None
    return check


def one_of(*choices):
    """Check factory: one of ``choices``.

    >>> one_of('timer', 'manual')('clock')
    "must be one of 'timer', 'manual', got 'clock'"
    """
    def check(value):
        if value not in choices:
            return f"must be one of {', '.join(repr(c) for c in choices)}, got {value!r}"
        return None
    return check


def joint_name(value):
    """Check: a non-empty joint name without surrounding blanks.

    >>> joint_name(' ')
    "must be a non-empty joint name, got ' '"
    """
    if not (isinstance(value, str) and value.strip() and value == value.strip()):
        return f'must be a non-empty joint name, got {value!r}'
    return None


def wheel_joint_names(value):
    """Check: four joint names ``[rear_left, rear_right, front_left, front_right]``.

    >>> wheel_joint_names(['a', 'b', 'c'])
    "must list 4 joints [rear_left, rear_right, front_left, front_right], got ['a', 'b', 'c']"
    """
    names = list(value) if isinstance(value, (list, tuple)) else None
    if names is None or len(names) != 4:
        return ('must list 4 joints [rear_left, rear_right, front_left, front_right], '
                f'got {value!r}')
    for name in names:
        reason = joint_name(name)
        if reason:
            return f'entry {reason}'
    return None


def frame_id(value):
    """Check: a non-empty tf frame name without a leading slash (tf2 refuses those).

    >>> frame_id('/odom')
    "must be a non-empty frame name without a leading '/', got '/odom'"
    """
    if not (isinstance(value, str) and value.strip() == value and value
            and not value.startswith('/')):
        return f"must be a non-empty frame name without a leading '/', got {value!r}"
    return None


def covariance_diagonal(value):
    """Check: six finite variances >= 0, ``[x, y, z, roll, pitch, yaw]`` (m^2, rad^2).

    >>> covariance_diagonal([0.1] * 5)
    'must list 6 finite variances >= 0 [x, y, z, roll, pitch, yaw], got [0.1, 0.1, 0.1, 0.1, 0.1]'
    """
    entries = list(value) if isinstance(value, (list, tuple)) else None
    if entries is None or len(entries) != 6 or not all(
            _is_number(v) and math.isfinite(v) and v >= 0 for v in entries):
        return ('must list 6 finite variances >= 0 [x, y, z, roll, pitch, yaw], '
                f'got {value!r}')
    return None


def odom_tf_possible(value):
    """Check: ``enable_odom_tf`` may be true only where ``tf2_msgs`` is installed.

    The PyPI ROS 2 wheels ship no ``tf2_msgs``, so there ``true`` is refused at start-up
    rather than silently publishing nothing.
    """
    if not isinstance(value, bool):
        return f'must be true or false, got {value!r}'
    if value:
        try:
            import tf2_msgs.msg  # noqa: F401
        except ImportError:
            return ('is true, but tf2_msgs is not installed (the PyPI ROS 2 wheels have no '
                    'tf2_msgs), so /tf cannot be published: set it false, or install '
                    'ros-jazzy-tf2-msgs (a ROS install has it)')
    return None


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: name, default (its Python type is the ROS type), description, check.

    ``range`` (inclusive, for the ``ParameterDescriptor``; ``low_open`` excludes the lower
    bound) is also the check when no ``check`` is given, so the two cannot disagree.
    ``read_only`` parameters are fixed after start-up: a change is refused, setting the
    value they have is not (``ros2 param load`` of a dump).
    """

    name: str
    default: object
    description: str
    check: object = None
    read_only: bool = False
    range: tuple = None
    unit: str = ''
    low_open: bool = False

    def __post_init__(self):
        if self.check is None and self.range is not None:
            unit = f' {self.unit}' if self.unit else ''
            object.__setattr__(self, 'check', in_range(*self.range, low_open=self.low_open,
                                                       unit=unit))

    @property
    def type_name(self):
        """ROS type of the parameter, as written in the docs table."""
        if isinstance(self.default, bool):
            return 'bool'
        if isinstance(self.default, int):
            return 'int'
        if isinstance(self.default, float):
            return 'double'
        if isinstance(self.default, str):
            return 'string'
        if self.default and all(isinstance(v, float) for v in self.default):
            return 'double[]'
        return 'string[]'


#: The library's defaults (:class:`ControllerConfig`): the schema takes its defaults from
#: here, so the node and the library cannot drift apart.
LIBRARY_DEFAULTS = {f.name: f.default for f in fields(ControllerConfig)
                    if f.default is not MISSING}
#: DuAxel's geometry (paper Table 1, urdf/duaxel.urdf), the geometry parameters' defaults.
DUAXEL_GEOMETRY = {'wheelbase': 1.2, 'wheel_separation': 1.0, 'wheel_radius': 0.25,
                   'axle_drop': 0.15}

_LENGTH = ('m. Must match the rover (urdf/duaxel.urdf): a wrong value biases the steer '
           'feedforward (1/cos term, turn speeds) and the roll compensation geometry.')
_PLAUSIBLE = " Bounds: a rover of DuAxel's class (0.5-2 m tracks, 0.1-0.5 m wheels)."


def _library(name, description, **kwargs):
    """A parameter of :class:`ControllerConfig`, with the library's default."""
    return ParameterSpec(name, LIBRARY_DEFAULTS[name], description, **kwargs)


def length(low, high):
    """Check factory: a length in metres, > 0 and within the plausible ``[low, high]``.

    >>> length(0.05, 1.0)(0.02)
    'must be in [0.05, 1] m for a rover of this class, got 0.02'
    >>> length(0.05, 1.0)(-1.0)
    'must be > 0, got -1.0'
    """
    plausible = in_range(low, high, unit=' m for a rover of this class')

    def check(value):
        if not (_is_number(value) and math.isfinite(value) and value > 0):
            return f'must be > 0, got {value!r}'
        return plausible(value)
    return check


def _geometry(name, description, low, high):
    return ParameterSpec(name, DUAXEL_GEOMETRY[name], description + _LENGTH + _PLAUSIBLE,
                         check=length(low, high), range=(low, high), unit='m')


def _axis_specs(axis, unit, velocity, acceleration, deceleration, what):
    prefix = f'{axis}.'
    return (
        ParameterSpec(prefix + 'max_velocity', velocity,
                      f'Largest |{what}| sent to the law, {unit}. Higher commands are clamped; '
                      'too high lets a bad cmd_vel drive the rover fast.', range=(0.0, 10.0),
                      low_open=True, unit=unit),
        ParameterSpec(prefix + 'max_acceleration', acceleration,
                      f'Rate at which |{what}| may grow, {unit}/s. Too high jerks the Axels '
                      'and slips the wheels; too low makes the rover sluggish.',
                      range=(0.0, 100.0), low_open=True, unit=unit + '/s'),
        ParameterSpec(prefix + 'max_deceleration', deceleration,
                      f'Rate at which |{what}| may shrink (braking, also on a cmd_vel '
                      f'timeout), {unit}/s. Too low lengthens the stopping distance.',
                      range=(0.0, 100.0), low_open=True, unit=unit + '/s'),
        ParameterSpec(prefix + 'max_jerk', 0.0,
                      f'Limit of the change of acceleration, {unit}/s^2; 0 = no jerk limit. '
                      'Too low makes braking overshoot the deceleration ramp.',
                      range=(0.0, 1000.0), unit=unit + '/s^2'),
    )


#: The whole schema, in the order of the YAML file and the docs table.
PARAMETERS = (
    _geometry('wheelbase', 'L, distance between the rear and front steering joints, ',
              0.3, 5.0),
    _geometry('wheel_separation', 'd, distance between the two wheel centres of one Axel, ',
              0.2, 3.0),
    _geometry('wheel_radius', 'r, wheel radius (also scales every wheel speed: rad/s = m/s '
              '/ r), ', 0.05, 1.0),
    _geometry('axle_drop', 'b, height of a steering joint above its wheel axis, ', 0.01, 1.0),
    _library('kp', 'Steering feedback gain Kp, (m/s)/rad. Too low: the Axels lag their steer '
             'targets; too high: they oscillate. 0 = pure feedforward. Stable only below '
             'wheel_separation * control_rate / 2 (see check_values).', range=(0.0, 10.0),
             unit='(m/s)/rad'),
    _library('roll_compensation', 'Master switch of the 3D law (Eq. 3); false = the 2D law '
             '(Eq. 2), which drifts off heading on one-sided obstacles. Takes effect on the '
             'next step.'),
    _library('steer_compensation', 'Alg. 1 compensated steer Psi_comp (with '
             'roll_compensation). Takes effect on the next step.'),
    _library('velocity_scaling', 'Alg. 2 slope scaling s_comp of the feedforward (with '
             'roll_compensation). Takes effect on the next step.'),
    _library('max_steer_angle', '|Psi| limit of the steer targets, rad, in (0, pi/2). Above '
             'the joint range the feedback pushes against the stop; a passive steer cannot '
             'reach 90 degrees (1/cos blows up).', check=open_interval(0.0, math.pi / 2, ' rad'),
             range=(0.0, math.pi / 2), unit='rad'),
    _library('max_wheel_speed', '|omega| limit of each wheel, rad/s; all four wheels are '
             'scaled together above it. Above the motor limit the drives saturate one by one '
             'and turn the rover.', range=(0.0, 100.0), low_open=True, unit='rad/s'),
    *_axis_specs('linear.x', 'm/s', 1.0, 0.5, 1.0, 'V'),
    *_axis_specs('angular.z', 'rad/s', 1.0, 1.0, 2.0, 'omega'),
    _library('newton_tolerance', 'Alg. 1 convergence threshold on the heading error, rad. Too '
             'large leaves a steer error; too small never converges (then the last good '
             'solution is used and a WARN shown).', range=(0.0, 0.01), low_open=True,
             unit='rad'),
    _library('newton_max_iterations', 'Alg. 1 iteration cap per step. Too low reports '
             'non-convergence on large rolls.', range=(1, 1000)),
    _library('newton_max_step', 'Largest Alg. 1 update of Psi_comp per iteration, rad. Too '
             'large can jump to a wrong solution near singular geometry.', range=(0.0, 1.0),
             low_open=True, unit='rad'),
    _library('max_terrain_slope', 'Largest slope Alg. 2 believes, rad, in (0, pi/2); s_comp '
             'is capped at 1/cos of it. Too large lets encoder noise speed the wheels up.',
             check=open_interval(0.0, math.pi / 2, ' rad'), range=(0.0, math.pi / 2),
             unit='rad'),
    _library('slope_min_travel', 'Wheel travel over which Alg. 2 measures one rise, m. Too '
             'small turns noise into slopes; too large reacts late.', range=(0.0, 1.0),
             unit='m'),
    _library('slope_window', 'Wheel travel over which Alg. 2 fits the slope of each wheel, m. Too '
             'short lets sensor noise through; too long smears short obstacles (the slope '
             'shows after half of it).', range=(0.01, 2.0), unit='m'),
    _library('control_rate', 'Control steps per second (timer on the node clock, so '
             'use_sim_time works), Hz; it also bounds kp. Fixed after start-up.',
             read_only=True, range=(1.0, 1000.0), unit='Hz'),
    ParameterSpec('control_trigger', 'timer', "What runs a control step: 'timer' (every "
                  "1/control_rate), 'joint_states' (on each joint_states arrival, lowest "
                  "latency) or 'manual' (only the owner's step() call: in-process lockstep "
                  'runners and tests). Fixed after start-up.',
                  one_of('timer', 'joint_states', 'manual'), read_only=True),
    ParameterSpec('diagnostics_rate', 2.0, 'Rate of /diagnostics, Hz. Fixed after start-up.',
                  read_only=True, range=(1.0, 100.0), unit='Hz'),
    ParameterSpec('cmd_vel_timeout', 0.5, 'Age after which the last cmd_vel is dropped and '
                  'the rover brakes to a stop through the deceleration limits, s. Too long: a '
                  'dead teleop keeps the rover driving.', range=(0.0, 10.0), low_open=True,
                  unit='s'),
    ParameterSpec('sensor_timeout', 0.5, 'Age of joint_states or imu (arrival and, with '
                  'sensor_freshness stamp, header stamp) after which the wheels are stopped at '
                  'once and an ERROR shown, s, above one control period. Too long drives blind '
                  'on stale steer angles.', range=(0.0, 10.0), low_open=True, unit='s'),
    ParameterSpec('sensor_freshness', 'stamp', "How the age of joint_states and imu is "
                  "judged: 'stamp' (arrival and header stamp against the node clock: a frozen "
                  "or far-past stamp is stale) or 'arrival' (arrival only, for drivers that do "
                  "not stamp). Wrong: 'stamp' with an unstamped driver stops the rover (ERROR "
                  "'not stamped').", one_of('stamp', 'arrival')),
    ParameterSpec('fault_hold_time', 0.5, 'Shortest stop after an unusable joint_states or '
                  'imu (or a failed step), s: garbage interleaved with good data gives a '
                  'stop, not stop-and-go. Too long delays the restart after one glitch.',
                  range=(0.0, 10.0), unit='s'),
    ParameterSpec('max_tilt', 0.8, 'Tilt of the body (angle between its z axis and the '
                  'vertical, from the imu) beyond which the rover stops with ERROR tipping, '
                  'rad, in (0, pi/2]. Too high drives on towards a roll-over.',
                  range=(0.0, math.pi / 2), low_open=True, unit='rad'),
    ParameterSpec('tilt_source', 'fused', "Where body roll and pitch come from: 'fused' "
                  '(gyro and accelerometer blended, tilt_estimator: free of the slowly varying '
                  "bias of an AHRS's orientation, 0.5 deg on a VN-100 class unit) or "
                  "'orientation' (the imu's own orientation). 'fused' falls back to the "
                  'orientation while the imu has no accelerometer reading. Wrong: '
                  "'orientation' with a biased AHRS turns its bias drift into heading error "
                  'on obstacles and into height drift in odom.', one_of('fused', 'orientation')),
    ParameterSpec('tilt_time_constant', 5.0, "Time over which the 'fused' tilt averages the "
                  'accelerometer, s. Too short: vibration and accelerations the odometry does '
                  'not see tilt it; too long: the gyro bias does (bias x time constant).',
                  range=(0.1, 100.0), unit='s'),
    ParameterSpec('wheel_tracking_tolerance', 1.0, "Difference between a wheel's measured "
                  'speed (joint_states velocity) and its command beyond which the wheel is '
                  'not following, rad/s. Too low warns while the drives accelerate.',
                  range=(0.0, 100.0), low_open=True, unit='rad/s'),
    ParameterSpec('wheel_tracking_warn_time', 0.4, 'How long a wheel may not follow before '
                  'a WARN naming it, s.', range=(0.0, 10.0), low_open=True, unit='s'),
    ParameterSpec('wheel_tracking_error_time', 0.8, 'How long a wheel may not follow before '
                  'an ERROR naming it (a stalled, spinning or disconnected drive), s, at '
                  'least wheel_tracking_warn_time.', range=(0.0, 10.0), low_open=True,
                  unit='s'),
    ParameterSpec('max_message_size', 65536, 'Largest serialized joint_states, imu or cmd_vel '
                  'read, bytes; a larger one is dropped unread (its arrival counted, the '
                  'last good reading kept) so one huge message cannot stall a control period. '
                  'Fixed after start-up.', read_only=True, range=(1024, 16777216),
                  unit='bytes'),
    ParameterSpec('steer_joint_limit', 1.1, '|angle| of a steering joint above which a '
                  'joint_states reading is refused as implausible (stop + ERROR), rad, in '
                  '(0, pi), above max_steer_angle. Set a little above the joint range '
                  '(urdf/duaxel.urdf: 1.0 rad): too low stops the rover at the joint stop; '
                  'too high lets an encoder fault or degrees published as radians drive the '
                  'feedback.', open_interval(0.0, math.pi, ' rad'), range=(0.0, math.pi),
                  unit='rad'),
    ParameterSpec('roll_joint_limit', 0.6, '|angle| of the front roll joint above which a '
                  'joint_states reading is refused as implausible (stop + ERROR), rad, in '
                  '(0, pi). Set a little above the joint range (urdf/duaxel.urdf: 0.5 rad): '
                  'too low stops the rover on big obstacles; too high lets a bad reading '
                  'steer the roll compensation.', open_interval(0.0, math.pi, ' rad'),
                  range=(0.0, math.pi), unit='rad'),
    ParameterSpec('wheel_velocity_limit', 30.0, '|velocity| of a wheel joint above which a '
                  'joint_states reading is refused as implausible (stop + ERROR), rad/s, above '
                  'max_wheel_speed: faster than the drives can turn. Too low stops the rover '
                  'when a wheel spins free; too high lets a garbage reading into the odometry '
                  'and Alg. 2.', range=(0.0, 1000.0), low_open=True, unit='rad/s'),
    ParameterSpec('gyro_range', 34.9, "Full scale of the IMU's gyro, rad/s, per axis (2000 "
                  'deg/s for a VN-100 class unit): an imu with a rate beyond it is refused '
                  '(stop + ERROR), since the gyro cannot have measured it. Too low refuses '
                  'real motion; too high lets garbage rates into the tilt and heading.',
                  range=(0.0, 1000.0), low_open=True, unit='rad/s'),
    ParameterSpec('accelerometer_range', 156.9, "Full scale of the IMU's accelerometer, "
                  'm/s^2, per axis (16 g for a VN-100 class unit): an imu with an acceleration '
                  'beyond it is refused (stop + ERROR).', range=(0.0, 10000.0), low_open=True,
                  unit='m/s^2'),
    ParameterSpec('rear_steer_joint', 'rear_steer_joint', 'JointState name of the rear '
                  'steering joint (rad, CCW +). Wrong: no joint_states is usable (ERROR).',
                  joint_name, read_only=True),
    ParameterSpec('front_steer_joint', 'front_steer_joint', 'JointState name of the front '
                  'steering joint (rad, CCW +). Wrong: no joint_states is usable (ERROR).',
                  joint_name, read_only=True),
    ParameterSpec('front_roll_joint', 'front_roll_joint', 'JointState name of the front roll '
                  'joint (rad, about body x). Wrong: no joint_states is usable (ERROR).',
                  joint_name, read_only=True),
    ParameterSpec('wheel_joints', ['rear_left_wheel_joint', 'rear_right_wheel_joint',
                                   'front_left_wheel_joint', 'front_right_wheel_joint'],
                  'JointState names of the wheels, [rear_left, rear_right, front_left, '
                  'front_right] (the command order). Wrong order: Alg. 2 reads the speed of '
                  'one wheel for another.', wheel_joint_names, read_only=True),
    ParameterSpec('sensor_qos', 'reliable', "Reliability of the joint_states and imu "
                  "subscriptions: 'reliable' (the ROS default, as joint_state_broadcaster "
                  "publishes) or 'best_effort' (matches every publisher, including IMU drivers "
                  "on the sensor-data QoS). Wrong: a best-effort publisher never connects to a "
                  "reliable subscription (ERROR 'no imu received yet'). Fixed after start-up.",
                  one_of('reliable', 'best_effort'), read_only=True),
    ParameterSpec('odom_frame_id', 'odom', 'Frame of the odom pose (REP-105), the header '
                  'frame of odom. Fixed after start-up.', frame_id, read_only=True),
    ParameterSpec('base_frame_id', 'base_link', 'Body frame of the odom estimate, its '
                  'child_frame_id. Fixed after start-up.', frame_id, read_only=True),
    ParameterSpec('enable_odom_tf', False, 'Also publish odom -> base_link on /tf (needs '
                  'tf2_msgs, which the PyPI wheels lack: true is refused there). Fixed '
                  'after start-up.', odom_tf_possible, read_only=True),
    ParameterSpec('pose_covariance_diagonal', [0.0] * 6,
                  'Added to the diagonal of the pose covariance the odometry propagates, '
                  '[x, y, z, roll, pitch, yaw] (m^2, rad^2): errors it does not model (a '
                  "floor for a fusing filter). 0: odom carries the estimate's own.",
                  covariance_diagonal),
    ParameterSpec('twist_covariance_diagonal', [0.0] * 6,
                  'Added to the diagonal of the twist covariance the odometry estimates (which '
                  'grows with the slip residual), [v_x, v_y, v_z, omega_x, omega_y, omega_z] '
                  '((m/s)^2, (rad/s)^2).', covariance_diagonal),
    ParameterSpec('odom_startup_calibration', True, 'Hold the wheels at start-up until the '
                  'odometry has averaged the gyro bias over a still window (10 s with the '
                  'wheels, joints, gyro and accelerometer still; a hand on the rover restarts '
                  'it, and /diagnostics says so). False: drive at once from a zero bias, learnt '
                  'at later standstills: an uncalibrated MEMS gyro turns its bias into heading '
                  'error. Fixed after start-up.', read_only=True),
    ParameterSpec('odom_gyro_bias_tracking_time', 300.0, 'Time over which the odometry '
                  "averages the gyro's disagreement with the wheels while driving to follow "
                  'the z gyro bias, s; 0 disables (the bias is then learnt at standstill '
                  "only). About the gyro bias's correlation time (300 s for a VN-100 class "
                  'unit). A disagreement larger than the bias can have drifted is taken for '
                  'slip and left out. 0 lets a wandering bias integrate into the heading '
                  'without bound. Fixed after start-up.',
                  range=(0.0, 86400.0), unit='s', read_only=True),
    ParameterSpec('use_stamped_vel', False, 'Subscribe cmd_vel as TwistStamped (a zero stamp '
                  'means now; a stamp older than cmd_vel_timeout is ignored) instead of '
                  'Twist. Wrong: no cmd_vel is received (type mismatch; a WARN names this '
                  'parameter). Fixed after start-up.', read_only=True),
)

SPECS = {spec.name: spec for spec in PARAMETERS}


def default_values():
    """Every parameter at its default, ``{name: value}``."""
    return {spec.name: (list(spec.default) if isinstance(spec.default, list) else spec.default)
            for spec in PARAMETERS}


def _type_matches(spec, value):
    if isinstance(spec.default, bool):
        return isinstance(value, bool)
    if isinstance(spec.default, (int, float)):
        return _is_number(value) and (isinstance(spec.default, float) or isinstance(value, int))
    if isinstance(spec.default, str):
        return isinstance(value, str)
    item = float if spec.type_name == 'double[]' else str
    # rclpy hands double arrays over as array('d'), string arrays as lists
    return isinstance(value, (list, tuple, array)) and all(isinstance(v, item) for v in value)


def check_values(values):
    """Every problem of a complete ``{name: value}`` set, as a list of reasons (empty = fine).

    Runs each parameter's check, then the rules that span parameters (distinct joint names,
    ``sensor_timeout`` above one control period), then the library's own
    :class:`~duaxel_control.controller.ControllerConfig` validation.

    >>> print(*check_values({**default_values(), 'front_roll_joint': 'rear_steer_joint'}))
    joint names must be distinct: 'rear_steer_joint' is used twice (rear_steer_joint, \
front_roll_joint)
    """
    reasons = []
    for spec in PARAMETERS:
        value = values[spec.name]
        if not _type_matches(spec, value):
            reasons.append(f'{spec.name} must be a {spec.type_name}, got {value!r}')
            continue
        reason = spec.check(value) if spec.check else None
        if reason:
            reasons.append(f'{spec.name} {reason}')
    if reasons:
        return reasons
    names = [values['rear_steer_joint'], values['front_steer_joint'],
             values['front_roll_joint'], *values['wheel_joints']]
    labels = ['rear_steer_joint', 'front_steer_joint', 'front_roll_joint',
              *(f'wheel_joints[{k}]' for k in range(len(values['wheel_joints'])))]
    for name in dict.fromkeys(names):
        if names.count(name) > 1:
            where = ', '.join(label for label, n in zip(labels, names) if n == name)
            times = 'twice' if names.count(name) == 2 else f'{names.count(name)} times'
            reasons.append(f'joint names must be distinct: {name!r} is used {times} ({where})')
    if values['max_steer_angle'] >= values['steer_joint_limit']:
        reasons.append(f"max_steer_angle {values['max_steer_angle']:g} rad must be below "
                       f"steer_joint_limit {values['steer_joint_limit']:g} rad, or the rover "
                       'stops whenever it steers to its target limit')
    if values['wheel_velocity_limit'] <= values['max_wheel_speed']:
        reasons.append(f"wheel_velocity_limit {values['wheel_velocity_limit']:g} rad/s must be "
                       f"above max_wheel_speed {values['max_wheel_speed']:g} rad/s, or the "
                       'rover stops whenever a wheel reaches its command limit')
    if values['control_trigger'] == 'timer' and \
            values['sensor_timeout'] <= 1.0 / values['control_rate']:
        reasons.append(f"sensor_timeout {values['sensor_timeout']} s must exceed one control "
                       f"period (1/control_rate = {1.0 / values['control_rate']:.4g} s), or "
                       'every step is a sensor timeout')
    bound = kp_stability_limit(values['wheel_separation'], values['control_rate'])
    if values['kp'] > bound:
        reasons.append(f"kp {values['kp']:g} (m/s)/rad must be at most wheel_separation * "
                       f'control_rate / 8 = {bound:.4g} (m/s)/rad, or the steering feedback '
                       'overshoots and, with one period of delay, oscillates')
    if values['wheel_tracking_error_time'] < values['wheel_tracking_warn_time']:
        reasons.append('wheel_tracking_error_time must be at least wheel_tracking_warn_time')
    if not reasons:
        try:
            controller_config(values)
        except ValueError as error:
            reasons.append(str(error))
    return reasons


def controller_config(values):
    """The library's :class:`ControllerConfig` from parameter values (raises ``ValueError``)."""
    geometry = Geometry(float(values['wheelbase']), float(values['wheel_separation']),
                        float(values['wheel_radius']), float(values['axle_drop']))
    return ControllerConfig(
        geometry=geometry, kp=float(values['kp']),
        max_steer_angle=float(values['max_steer_angle']),
        max_wheel_speed=float(values['max_wheel_speed']),
        roll_compensation=bool(values['roll_compensation']),
        steer_compensation=bool(values['steer_compensation']),
        velocity_scaling=bool(values['velocity_scaling']),
        newton_tolerance=float(values['newton_tolerance']),
        newton_max_iterations=int(values['newton_max_iterations']),
        newton_max_step=float(values['newton_max_step']),
        max_terrain_slope=float(values['max_terrain_slope']),
        slope_min_travel=float(values['slope_min_travel']),
        slope_window=float(values['slope_window']),
        control_rate=float(values['control_rate']))


def speed_limiter(values, axis):
    """A :class:`~duaxel_control.speed_limiter.SpeedLimiter` for ``axis`` from parameter values.

    ``axis`` is ``'linear.x'`` or ``'angular.z'``.

    >>> speed_limiter(default_values(), 'linear.x').max_deceleration
    1.0
    """
    return SpeedLimiter(values[f'{axis}.max_velocity'], values[f'{axis}.max_acceleration'],
                        values[f'{axis}.max_deceleration'], values[f'{axis}.max_jerk'])


def validate_change(current, changes):
    """Candidate values after ``changes`` (``{name: value}``), or ``None`` and the reason.

    Unknown names (e.g. ``use_sim_time``) are not ours and pass through. A change is judged
    with all the other current values, so a rule spanning two parameters is enforced too.
    (Read-only parameters: :func:`fixed_after_start`.)

    >>> validate_change(default_values(), {'kp': -1.0})
    (None, 'kp must be in [0, 10] (m/s)/rad, got -1.0')
    >>> validate_change(default_values(), {'kp': 0.5})[0]['kp']
    0.5
    """
    candidate = dict(current)
    candidate.update({name: value for name, value in changes.items() if name in SPECS})
    reasons = check_values(candidate)
    if reasons:
        return None, '; '.join(reasons)
    return candidate, None


def fixed_after_start(current, changes, specs=None):
    """The reason a run-time change touches a read-only parameter, or None.

    ``specs`` maps names to :class:`ParameterSpec` (default: this node's :data:`SPECS`; the
    other nodes pass their own).

    Setting a read-only parameter to the value it has is not a change (``ros2 param load`` of
    a ``ros2 param dump`` sets them all).

    >>> fixed_after_start(default_values(), {'control_rate': 50.0}) is None
    True
    >>> fixed_after_start(default_values(), {'control_rate': 100.0})
    'control_rate is fixed after start-up (50.0): restart the node to change it'
    """
    specs = SPECS if specs is None else specs
    fixed = [f'{name} is fixed after start-up ({current[name]!r}): restart the node to '
             'change it' for name, value in changes.items()
             if name in specs and specs[name].read_only and value != current[name]]
    return '; '.join(fixed) or None


def coerce(name, value):
    """``value`` as the schema's type where the intent is unambiguous, for a double parameter.

    ``ros2 param set /duaxel_controller kp 1`` sends an INTEGER; ``ros2 param load`` of a dump
    sends ``1.0e-10`` as the STRING ``'1e-10'`` (YAML 1.1 has no float without a dot). Both
    become the DOUBLE the schema wants; everything else is left for the checks to judge.

    >>> coerce('kp', 1), coerce('newton_tolerance', '1e-10'), coerce('kp', 'fast')
    (1.0, 1e-10, 'fast')
    >>> coerce('newton_max_iterations', 3), coerce('roll_compensation', 1)
    (3, 1)
    """
    spec = SPECS.get(name)
    if spec is None or not isinstance(spec.default, float) or isinstance(value, bool):
        return value
    if isinstance(value, int):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def markdown_table():
    """The parameters table of ``docs/controller.md`` (name, type, default, description)."""
    rows = ['| name | type | default | read-only | description |',
            '|---|---|---|---|---|']
    for spec in PARAMETERS:
        default = spec.default
        shown = ('[' + ', '.join(str(v) for v in default) + ']' if isinstance(default, list)
                 else str(default).lower() if isinstance(default, bool) else repr(default)
                 if isinstance(default, str) else f'{default:g}')
        rows.append(f"| `{spec.name}` | {spec.type_name} | `{shown}` | "
                    f"{'yes' if spec.read_only else 'no'} | {spec.description} |")
    return '\n'.join(rows)


def flatten_parameters(tree, prefix=''):
    """YAML nesting to ROS names: ``{'linear': {'x': {'a': 1}}}`` -> ``{'linear.x.a': 1}``.

    >>> flatten_parameters({'kp': 0.1, 'linear': {'x': {'max_velocity': 1.0}}})
    {'kp': 0.1, 'linear.x.max_velocity': 1.0}
    """
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten_parameters(value, name + '.'))
        else:
            flat[name] = value
    return flat


def controller_parameters(path=None):
    """The node's parameters as its YAML file sets them, ``{ROS name: value}`` (flattened).

    Reads ``duaxel_controller: ros__parameters:`` of ``path`` (default: the shipped
    ``config/duaxel_controller.yaml``, the file a rover engineer tunes), so off-rover tools start
    from the same values as the rover. Raises ``ValueError`` naming the file if the layout is
    not that of a ROS 2 parameters file.
    """
    import yaml  # here: the node itself gets its file through rcl, not through this function

    from duaxel_control.resources import share_path

    path = share_path('config', 'duaxel_controller.yaml') if path is None else path
    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    try:
        values = document['duaxel_controller']['ros__parameters']
    except (KeyError, TypeError) as error:
        raise ValueError(f'{path}: expected duaxel_controller: ros__parameters: ...') from error
    if not isinstance(values, dict):
        raise ValueError(f'{path}: ros__parameters must be a mapping, got {values!r}')
    return flatten_parameters(values)
