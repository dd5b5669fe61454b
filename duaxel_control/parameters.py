"""The parameters of the rover's nodes, ``duaxel_controller`` and ``duaxel_path_follower``.

Every parameter is a field of a library configuration, declared once with its default, range,
unit and meaning (:mod:`duaxel_control.settings`); a node's parameters are the fields of its
settings dataclass, :class:`ControllerSettings` and :class:`FollowerSettings`, seen as flat ROS
names by a :class:`~duaxel_control.parameter_schema.ParameterSchema` (:data:`CONTROLLER`,
:data:`FOLLOWER`). From that one source come the nodes' declarations and run-time checks
(:mod:`duaxel_control.ros_parameters`), the typed configurations they build, their ``--help``,
the docs tables, and the campaigns' validation of sampled values. No ROS here.

>>> values = CONTROLLER.defaults()
>>> CONTROLLER.check({**values, 'wheelbase': -1.0})
['wheelbase must be in [0.2, 5] m for a rover of this class, got -1.0']
>>> CONTROLLER.build(values).control.geometry.wheelbase
1.2
"""

from dataclasses import dataclass, field
import math

from duaxel_control.controller import ControllerConfig
from duaxel_control.geometry import Geometry
from duaxel_control.joint_layout import JointLayout
from duaxel_control.odometry import OdometryConfig
from duaxel_control.parameter_files import flatten_parameters, node_parameters
from duaxel_control.path_follower import FollowerConfig
from duaxel_control.parameter_schema import ParameterError, ParameterSchema, parameter_specs
from duaxel_control.settings import check_fields, setting
from duaxel_control.speed_limiter import TwistLimits
from duaxel_control.supervisor import SupervisorConfig
from duaxel_control.tilt_estimator import TiltConfig

__all__ = ['CONTROLLER', 'ControllerNodeConfig', 'ControllerSettings', 'FOLLOWER',
           'FollowerNodeConfig', 'FollowerSettings', 'OdometrySettings', 'ParameterError',
           'controller_parameters', 'flatten_parameters', 'node_parameters']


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
    entries = list(value)
    if len(entries) != 6 or not all(math.isfinite(v) and v >= 0 for v in entries):
        return ('must list 6 finite variances >= 0 [x, y, z, roll, pitch, yaw], '
                f'got {entries!r}')
    return None


def odom_tf_possible(value):
    """Check: ``enable_odom_tf`` may be true only where ``tf2_msgs`` is installed.

    The PyPI ROS 2 wheels ship no ``tf2_msgs``, so there ``true`` is refused at start-up
    rather than silently publishing nothing.
    """
    if value:
        try:
            import tf2_msgs.msg  # noqa: F401
        except ImportError:
            return ('is true, but tf2_msgs is not installed (the PyPI ROS 2 wheels have no '
                    'tf2_msgs), so /tf cannot be published: set it false, or install '
                    'ros-jazzy-tf2-msgs (a ROS install has it)')
    return None


_FIXED = ' Fixed after start-up.'


@dataclass(frozen=True)
class OdometrySettings:
    """The odometry's parameters; the rest of :class:`OdometryConfig` is its noise model."""

    odom_startup_calibration: bool = setting(
        True, 'Hold the wheels at start-up until the odometry has averaged the gyro bias over '
        'a still window (10 s with the wheels, joints, gyro and accelerometer still; a hand on '
        'the rover restarts it, and /diagnostics says so). False: drive at once from a zero '
        'bias, learnt at later standstills: an uncalibrated MEMS gyro turns its bias into '
        'heading error.' + _FIXED, read_only=True)
    odom_gyro_bias_tracking_time: float = setting(
        300.0, "Time over which the odometry averages the gyro's disagreement with the wheels "
        'while driving to follow the z gyro bias, s; 0 disables it (the bias is then learnt at '
        "standstill only) and the wheels' body rates on level ground. About the gyro bias's "
        'correlation time (300 s for a VN-100 class unit). A disagreement larger than the bias '
        'can have drifted is taken for slip and left out. 0 lets a wandering bias integrate '
        'into the heading without bound.'
        + _FIXED, unit='s', low=0.0, high=86400.0, read_only=True)

    def config(self, control):
        """The :class:`OdometryConfig` with this calibration and tracking time (0 = off).

        Alg. 2's settings are those of ``control`` (the controller's
        :class:`ControllerConfig`), so the odometry's slope fit is the controller's.
        """
        tracking = self.odom_gyro_bias_tracking_time
        return OdometryConfig(
            gyro_bias_tracking_time=tracking if tracking > 0.0 else math.inf,
            startup_calibration=self.odom_startup_calibration,
            max_terrain_slope=control.max_terrain_slope,
            slope_min_travel=control.slope_min_travel, slope_window=control.slope_window)


@dataclass(frozen=True)
class ControllerNodeConfig:
    """What only the node uses: its triggers, rates, inputs' QoS and its odom message."""

    control_trigger: str = setting(
        'timer', "What runs a control step: 'timer' (every 1/control_rate), 'joint_states' "
        "(on each joint_states arrival, lowest latency) or 'manual' (only the owner's step() "
        'call: in-process lockstep runners and tests).' + _FIXED,
        choices=('timer', 'joint_states', 'manual'), read_only=True)
    diagnostics_rate: float = setting(
        2.0, 'Rate of /diagnostics, Hz.' + _FIXED, unit='Hz', low=1.0, high=100.0,
        read_only=True)
    terrain_publish_rate: float = setting(
        2.0, 'Rate at which the terrain model goes out on terrain/contact_points and '
        'terrain/surface, Hz; 0 = not published (the model still runs).' + _FIXED, unit='Hz',
        low=0.0, high=50.0, read_only=True)
    max_message_size: int = setting(
        65536, 'Largest serialized joint_states, imu or cmd_vel read, bytes; a larger one is '
        'dropped unread (its arrival counted, the last good reading kept) so one huge message '
        'cannot stall a control period.' + _FIXED, unit='bytes', low=1024, high=16777216,
        read_only=True)
    sensor_qos: str = setting(
        'reliable', "Reliability of the joint_states and imu subscriptions: 'reliable' (the "
        "ROS default, as joint_state_broadcaster publishes) or 'best_effort' (matches every "
        'publisher, including IMU drivers on the sensor-data QoS). Wrong: a best-effort '
        "publisher never connects to a reliable subscription (the status names it)."
        + _FIXED, choices=('reliable', 'best_effort'), read_only=True)
    use_stamped_vel: bool = setting(
        False, 'Subscribe cmd_vel as TwistStamped (a zero stamp means now; a stamp older than '
        'cmd_vel_timeout is ignored) instead of Twist. Wrong: no cmd_vel is received (type '
        'mismatch; a WARN names this parameter).' + _FIXED, read_only=True)
    odom_frame_id: str = setting(
        'odom', 'Frame of the odom pose (REP-105), the header frame of odom.' + _FIXED,
        check=frame_id, read_only=True)
    base_frame_id: str = setting(
        'base_link', 'Body frame of the odom estimate, its child_frame_id.' + _FIXED,
        check=frame_id, read_only=True)
    enable_odom_tf: bool = setting(
        False, 'Also publish odom -> base_link on /tf (needs tf2_msgs, which the PyPI wheels '
        'lack: true is refused there).' + _FIXED, check=odom_tf_possible, read_only=True)
    pose_covariance_diagonal: list = setting(
        [0.0] * 6, 'Added to the diagonal of the pose covariance the odometry propagates, '
        '[x, y, z, roll, pitch, yaw] (m^2, rad^2): errors it does not model (a floor for a '
        "fusing filter). 0: odom carries the estimate's own.", check=covariance_diagonal)
    twist_covariance_diagonal: list = setting(
        [0.0] * 6, 'Added to the diagonal of the twist covariance the odometry estimates '
        '(which grows with the slip residual), [v_x, v_y, v_z, omega_x, omega_y, omega_z] '
        '((m/s)^2, (rad/s)^2).', check=covariance_diagonal)

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class ControllerSettings:
    """Everything ``duaxel_controller`` is configured with, as typed configurations."""

    control: ControllerConfig = field(default_factory=lambda: ControllerConfig(Geometry()))
    limits: TwistLimits = field(default_factory=TwistLimits)
    supervision: SupervisorConfig = field(default_factory=SupervisorConfig)
    joints: JointLayout = field(default_factory=JointLayout)
    tilt: TiltConfig = field(default_factory=TiltConfig)
    odometry: OdometrySettings = field(default_factory=OdometrySettings)
    node: ControllerNodeConfig = field(default_factory=ControllerNodeConfig)

    @property
    def geometry(self):
        """The rover's :class:`~duaxel_control.geometry.Geometry`."""
        return self.control.geometry

    @property
    def odometry_config(self):
        """The :class:`OdometryConfig` of the odometry (Alg. 2 settings shared)."""
        return self.odometry.config(self.control)


def _controller_rules(settings):
    """The rules that span the controller's configurations, as reasons (empty: fine)."""
    control, supervision, node = settings.control, settings.supervision, settings.node
    reasons = []
    if control.max_steer_angle >= supervision.steer_joint_limit:
        reasons.append(f'max_steer_angle {control.max_steer_angle:g} rad must be below '
                       f'steer_joint_limit {supervision.steer_joint_limit:g} rad, or the rover '
                       'stops whenever it steers to its target limit')
    if supervision.wheel_velocity_limit <= control.max_wheel_speed:
        reasons.append(f'wheel_velocity_limit {supervision.wheel_velocity_limit:g} rad/s must '
                       f'be above max_wheel_speed {control.max_wheel_speed:g} rad/s, or the '
                       'rover stops whenever a wheel reaches its command limit')
    period = 1.0 / control.control_rate
    if node.control_trigger == 'timer' and supervision.sensor_timeout <= period:
        reasons.append(f'sensor_timeout {supervision.sensor_timeout} s must exceed one control '
                       f'period (1/control_rate = {period:.4g} s), or every step is a sensor '
                       'timeout')
    return reasons


#: The parameters of ``duaxel_controller``.
CONTROLLER = ParameterSchema('duaxel_controller', ControllerSettings, rules=(_controller_rules,))


@dataclass(frozen=True)
class FollowerNodeConfig:
    """What only ``duaxel_path_follower`` uses: its rates and frame."""

    rate: float = setting(
        20.0, 'cmd_vel publications per second (timer on the node clock), Hz.' + _FIXED,
        unit='Hz', low=0.1, high=1000.0, read_only=True)
    diagnostics_rate: float = setting(
        2.0, 'Rate of /diagnostics, Hz.' + _FIXED, unit='Hz', low=1.0, high=100.0,
        read_only=True)
    odom_frame_id: str = setting(
        'odom', 'Frame the plan and the odometry must be in; any other is refused (the '
        'follower does not transform).' + _FIXED, check=frame_id, read_only=True)

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class FollowerSettings:
    """Everything ``duaxel_path_follower`` is configured with."""

    follower: FollowerConfig = field(default_factory=FollowerConfig)
    node: FollowerNodeConfig = field(default_factory=FollowerNodeConfig)


#: The parameters of ``duaxel_path_follower``.
FOLLOWER = ParameterSchema('duaxel_path_follower', FollowerSettings)
#: The follower's parameters that must be the controller's (the same names in both files).
SHARED_WITH_CONTROLLER = tuple(spec.name for spec in parameter_specs(FollowerConfig)
                               if spec.name in CONTROLLER.by_name)


def controller_parameters(path=None):
    """The controller's parameters as its YAML file sets them (default: the shipped file).

    Off-rover tools start from the same values as the rover: the shipped
    ``config/duaxel_controller.yaml`` is the file a rover engineer tunes.
    """
    from duaxel_control.resources import share_path

    path = share_path('config', 'duaxel_controller.yaml') if path is None else path
    return node_parameters(path, CONTROLLER.node_name)
