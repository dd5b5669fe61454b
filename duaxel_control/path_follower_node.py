"""ROS 2 node ``duaxel_path_follower``: a thin adapter around :class:`PathFollower`.

Topics (relative names, so a namespace or remapping moves them):

- in ``plan`` (``nav_msgs/Path``, poses in ``odom``) and ``odom`` (``nav_msgs/Odometry``, the
  rover's own estimate, ``odom`` -> ``base_link``; never ``ground_truth/odom``), and
  ``heading_offset`` (``std_msgs/Float64``, rad: the controller's Eq. 9 offset from the body
  yaw to the heading it steers; pure pursuit aims along ``yaw + heading_offset``, 0 until one
  arrives, so with another controller this is plain pure pursuit);
- out ``cmd_vel`` (``geometry_msgs/Twist``) every ``1 / rate`` s on the node clock (so
  ``use_sim_time`` runs it on ``/clock``), and ``/diagnostics`` (``diagnostic_msgs``) at
  ``diagnostics_rate``: status, progress, cross-track error, distance to the goal, goal reached.

Bad input (an empty path, NaN poses, a frame other than ``odom_frame_id``, repeated waypoints, a
corner tighter than the passive limit, stale or missing odometry, a NaN odometry pose) publishes a
zero twist, sets an ERROR diagnostic with the reason and logs it once, and so does a plan that
starts behind the rover; an odometry pose that jumps stops the rover with a WARN until a new
plan. A new valid plan replaces the old one and restarts (its corners rounded, each radius
logged); reaching the goal stops the rover and says so.

Run: ``ros2 run duaxel_control duaxel_path_follower --ros-args --params-file
config/duaxel_path_follower.yaml``; ``--help`` prints the parameters.
"""

import math
import re
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Float64

from duaxel_control.interface import HEADING_OFFSET_TOPIC
from duaxel_control.node_exit import wants_help
from duaxel_control.node_runner import run_until_stopped
from duaxel_control.parameters import at_least, fixed_after_start, ParameterSpec, positive
from duaxel_control.ros_parameters import descriptor
from duaxel_control.path_follower import FollowerConfig, PathFollower, stopped
from duaxel_control.ros_conversions import quaternion_to_rpy, stamp_to_ns

NODE_NAME = 'duaxel_path_follower'
STATUS_NAME = 'duaxel_path_follower: path'
_OK, _WARN, _ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
_LEVELS = {'idle': _OK, 'following': _OK, 'goal_reached': _OK, 'ended': _WARN, 'jumped': _WARN,
           'error': _ERROR}
_NUMBER = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|nan|inf')


def _frame_name(value):
    if not (isinstance(value, str) and value.strip() and value == value.strip()):
        return f'must be a non-empty frame name, got {value!r}'
    return None


def _steer_limit(value):
    if not (isinstance(value, float) and math.isfinite(value) and 0 < value < math.pi / 2):
        return f'must be in (0, pi/2) rad, got {value!r}'
    return None


_FROM_CONTROLLER = ' Take it from config/duaxel_controller.yaml (the same name).'

#: The schema of the node's parameters (``duaxel_control.parameters.ParameterSpec``).
PARAMETERS = (
    ParameterSpec('cruise_speed', 0.3, 'V on a straight path, m/s, > 0. Too high for the '
                  'steer to settle: the rover swings about the path.', positive,
                  range=(0.0, 5.0), unit='m/s'),
    ParameterSpec('lookahead', 0.4, 'Lookahead distance at standstill, m, > 0; '
                  'settling_lookahead * V * d / (2 kp) is added. Too short: the rover weaves; '
                  'too long: it cuts corners.', positive, range=(0.0, 20.0), unit='m'),
    ParameterSpec('settling_lookahead', 0.5, 'Share of the steer settling distance '
                  'V d / (2 kp) added to the lookahead, in [0, 2]. Too small: the rover weaves '
                  'with a slow steer; too large: it cuts corners.', None, range=(0.0, 2.0)),
    ParameterSpec('goal_tolerance', 0.05, 'Distance to the last waypoint within which the '
                  'goal counts as reached, m, > 0: the rover brakes to stop at the end of the '
                  'path and reports goal_reached if it is that close.', positive,
                  range=(0.0, 10.0), unit='m'),
    ParameterSpec('min_speed', 0.05, 'Slowest driving speed (curvature and goal slow-downs '
                  'stop here), m/s, in (0, cruise_speed].', positive, range=(0.0, 5.0),
                  unit='m/s'),
    ParameterSpec('max_lateral_acceleration', 0.1, 'V^2 |kappa| limit that slows the rover '
                  'in turns, m/s^2, > 0.', positive, range=(0.0, 10.0), unit='m/s^2'),
    ParameterSpec('approach_deceleration', 0.2, 'Braking profile into the goal, m/s^2, > 0. '
                  'Too high overshoots the goal tolerance.', positive, range=(0.0, 10.0),
                  unit='m/s^2'),
    ParameterSpec('odom_timeout', 0.5, 'Age of the latest odom after which the rover is '
                  'stopped with an ERROR, s, > 0. Too long drives blind.', positive,
                  range=(0.0, 60.0), unit='s'),
    ParameterSpec('wheelbase', 1.2, 'L, between the steering joints, m: sets the passive '
                  'limit R_min = L / (2 tan(max_steer_angle)).' + _FROM_CONTROLLER, positive,
                  range=(0.0, 10.0), unit='m'),
    ParameterSpec('wheel_separation', 1.0, 'd, m: with kp sets the steer settling time '
                  'd / (2 kp).' + _FROM_CONTROLLER, positive, range=(0.0, 10.0), unit='m'),
    ParameterSpec('kp', 1.0, 'The controller steering gain, (m/s)/rad, > 0: with '
                  'wheel_separation sets the settling time.' + _FROM_CONTROLLER, positive,
                  range=(0.0, 100.0), unit='(m/s)/rad'),
    ParameterSpec('max_steer_angle', 0.785, '|Psi| limit of the controller, rad, in (0, pi/2):'
                  ' no command is tighter than the passive turn limit it allows, and a path '
                  'corner that needs more is refused.' + _FROM_CONTROLLER, _steer_limit,
                  range=(0.0, math.pi / 2), unit='rad'),
    ParameterSpec('rate', 20.0, 'cmd_vel publications per second (timer on the node clock), '
                  'Hz. Fixed after start-up.', positive, read_only=True,
                  range=(0.1, 1000.0), unit='Hz'),
    ParameterSpec('diagnostics_rate', 2.0, 'Rate of /diagnostics, Hz, in [1, 100]. Fixed '
                  'after start-up.', at_least(1.0), read_only=True, range=(1.0, 100.0),
                  unit='Hz'),
    ParameterSpec('odom_frame_id', 'odom', 'Frame the plan and the odometry must be in; any '
                  'other is refused (the follower does not transform). Fixed after start-up.',
                  _frame_name, read_only=True),
)
SPECS = {spec.name: spec for spec in PARAMETERS}
_CONFIG_FIELDS = ('cruise_speed', 'lookahead', 'settling_lookahead', 'goal_tolerance', 'min_speed',
                  'max_lateral_acceleration', 'approach_deceleration', 'odom_timeout',
                  'wheelbase', 'wheel_separation', 'kp', 'max_steer_angle')


def follower_config(values):
    """The library's :class:`FollowerConfig` from parameter values (raises ``ValueError``)."""
    return FollowerConfig(**{name: float(values[name]) for name in _CONFIG_FIELDS})


def check_values(values):
    """Every problem of a complete ``{name: value}`` set (empty list = fine)."""
    reasons = []
    for spec in PARAMETERS:
        value = values[spec.name]
        if isinstance(spec.default, float) and isinstance(value, int) and \
                not isinstance(value, bool):
            value = values[spec.name] = float(value)
        if type(value) is not type(spec.default):
            reasons.append(f'{spec.name} must be a {spec.type_name}, got {value!r}')
            continue
        reason = spec.check(value) if spec.check else None
        if reason:
            reasons.append(f'{spec.name} {reason}')
    if not reasons:
        try:
            follower_config(values)
        except ValueError as error:
            reasons.append(str(error))
    return reasons


def usage():
    """The ``--help`` text: what the node does and its parameters."""
    lines = [f'usage: ros2 run duaxel_control {NODE_NAME} [--ros-args --params-file FILE '
             '| -p NAME:=VALUE ...]', '',
             'Follows nav_msgs/Path on "plan" (frame odom) with pure pursuit on "odom" '
             '(nav_msgs/Odometry),', 'publishing geometry_msgs/Twist on "cmd_vel" and its '
             'progress on /diagnostics.', '', 'parameters:']
    for spec in PARAMETERS:
        lines.append(f'  {spec.name} ({spec.type_name}, default {spec.default!r}'
                     f"{', read-only' if spec.read_only else ''})")
        lines.append(f'      {spec.description}')
    return '\n'.join(lines)


class PathFollowerNode(Node):
    """The ``duaxel_path_follower`` node; keyword arguments go to ``rclpy.node.Node``.

    Raises ``ValueError`` (listing every problem) when a parameter override is invalid. For
    tests and in-process runners: :meth:`step` runs one decision now (cancel
    :attr:`step_timer` to be the only caller); :attr:`last_command` is the library's latest
    :class:`~duaxel_control.path_follower.FollowerCommand`; :attr:`commands_published`,
    :attr:`plans_received` and :attr:`odom_received` count, :attr:`latest_odom_stamp_ns` is the
    latest odom's stamp.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        from rclpy.exceptions import (InvalidParameterTypeException,
                                      InvalidParameterValueException)
        values, problems = {}, []
        for spec in PARAMETERS:
            try:
                values[spec.name] = self.declare_parameter(spec.name, spec.default,
                                                           descriptor(spec)).value
            except InvalidParameterTypeException as error:
                problems.append(f'{spec.name} must be a {spec.type_name} (e.g. '
                                f'{spec.default!r}): {error}')
            except InvalidParameterValueException as error:
                problems.append(f'{spec.name} is outside its range {spec.range}: {error}')
        values = {**{spec.name: spec.default for spec in PARAMETERS}, **values}
        problems += check_values(values)
        if problems:
            message = f'invalid parameters of {NODE_NAME}:\n  - ' + '\n  - '.join(problems)
            self.get_logger().error(message)
            self.destroy_node()
            raise ValueError(message)
        self._values = values
        self._frame = values['odom_frame_id']
        self._follower = PathFollower(follower_config(values))
        self._odom_pose = None          # (x, y, yaw) of the latest usable odom
        self._odom_received_ns = None   # node clock at its receipt
        self._odom_error = None
        self._plan_error = None
        self.plans_received = 0
        self.odom_received = 0
        #: Header stamp (ns) of the latest odom received, usable or not (``None``: none yet).
        self.latest_odom_stamp_ns = None
        #: The controller's latest Eq. 9 heading offset (rad; 0 until one arrives, and with a
        #: controller that publishes none: then this is plain pure pursuit on the body yaw).
        self.heading_offset = 0.0
        self.heading_offsets_received = 0
        self.commands_published = 0
        self.last_command = None
        self._last_step_ns = None       # node clock at the previous step
        self._logged = None
        self._cmd_pub = self.create_publisher(Twist, 'cmd_vel', 10)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Path, 'plan', self._on_plan, 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.create_subscription(Float64, HEADING_OFFSET_TOPIC, self._on_heading_offset, 10)
        #: The ``rate`` timer that calls :meth:`step`; an in-process lockstep runner cancels it
        #: and calls :meth:`step` itself.
        self.step_timer = self.create_timer(1.0 / values['rate'], self.step)
        self.create_timer(1.0 / values['diagnostics_rate'], self.publish_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"following plans at {values['rate']:g} Hz, cruise {values['cruise_speed']:g} m/s,"
            f' turn limit R_min {self._follower.config.min_turn_radius:.2f} m')

    # --- inputs -----------------------------------------------------------------------------
    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _on_plan(self, msg):
        self.plans_received += 1
        frame = msg.header.frame_id
        for i, pose in enumerate(msg.poses):
            if pose.header.frame_id not in ('', frame):
                self._follower.clear()
                self._plan_error = (f"path waypoint {i} is in frame '{pose.header.frame_id}' "
                                    f"but the path in '{frame}'")
                return
        points = [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
        reason = self._follower.set_path(points, frame)
        self._plan_error = None
        if reason is None:
            length = sum(math.dist(a, b) for a, b in zip(points, points[1:]))
            rounded = ''.join(f', corner at waypoint {i} rounded at R = {radius:.2f} m'
                              for i, radius in self._follower.rounded_corners)
            self.get_logger().info(f'new plan: {len(points)} waypoints, {length:.2f} m{rounded}')

    def _on_odom(self, msg):
        self.odom_received += 1
        self._odom_received_ns = self._now_ns()
        stamp = msg.header.stamp
        self.latest_odom_stamp_ns = stamp_to_ns(stamp)
        if msg.header.frame_id != self._frame:
            self._odom_pose = None
            self._odom_error = (f"odom is in frame '{msg.header.frame_id}', expected "
                                f"'{self._frame}'")
            return
        position, q = msg.pose.pose.position, msg.pose.pose.orientation
        tilt, reason = quaternion_to_rpy(q.x, q.y, q.z, q.w)
        if reason is None and not (math.isfinite(position.x) and math.isfinite(position.y)):
            reason = f'odom position is not finite: ({position.x}, {position.y})'
        if reason is not None:
            self._odom_pose, self._odom_error = None, f'odom pose unusable: {reason}'
            return
        self._odom_pose, self._odom_error = (position.x, position.y, tilt.yaw), None

    def _on_heading_offset(self, msg):
        # A non-finite value is passed on: the library stops the rover and says why.
        self.heading_offsets_received += 1
        self.heading_offset = float(msg.data)

    # --- parameters -------------------------------------------------------------------------
    def _on_set_parameters(self, parameters):
        changes = {p.name: p.value for p in parameters if p.name in SPECS}
        if not changes:
            return SetParametersResult(successful=True)
        fixed = fixed_after_start(self._values, changes, SPECS)
        if fixed:
            self.get_logger().warning(f'parameter change refused: {fixed}')
            return SetParametersResult(successful=False, reason=fixed)
        candidate = {**self._values, **changes}
        problems = check_values(candidate)
        if problems:
            reason = '; '.join(problems)
            self.get_logger().warning(f'parameter change refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        self._values = candidate
        self._follower.configure(follower_config(candidate))
        self.get_logger().info(f'parameters changed: {changes}')
        return SetParametersResult(successful=True)

    @property
    def follower(self):
        """The wrapped :class:`~duaxel_control.path_follower.PathFollower`."""
        return self._follower

    # --- the step ---------------------------------------------------------------------------
    def step(self):
        """Decide and publish one ``cmd_vel`` (the rate timer calls this)."""
        now_ns = self._now_ns()
        if self._plan_error is not None:
            command = stopped('error', f'path refused: {self._plan_error}')
        elif self._odom_error is not None and self._follower.path is not None:
            command = stopped('error', f'{self._odom_error}: stopped')
        else:
            age = (None if self._odom_received_ns is None
                   else (now_ns - self._odom_received_ns) / 1e9)
            pose = self._odom_pose if self._odom_pose is not None else (0.0, 0.0, 0.0)
            elapsed = (None if self._last_step_ns is None
                       else (now_ns - self._last_step_ns) / 1e9)
            command = self._follower.step(pose, age, self.heading_offset, elapsed)
        self._last_step_ns = now_ns
        if command.status in ('error', 'ended', 'jumped', 'goal_reached', 'idle'):
            command = command._replace(linear=0.0, angular=0.0)
        self.last_command = command
        self._log(command)
        twist = Twist()
        linear, angular = float(command.linear), float(command.angular)
        if not (math.isfinite(linear) and math.isfinite(angular)):    # never on the wire
            linear = angular = 0.0
        twist.linear.x, twist.angular.z = linear, angular
        self._cmd_pub.publish(twist)
        self.commands_published += 1

    def _log(self, command):
        """One log line per change of status or wording (numbers aside)."""
        signature = (command.status, _NUMBER.sub('#', command.message))
        if command.status == 'following':
            signature = ('following',)
        if signature == self._logged:
            return
        self._logged = signature
        level = _LEVELS[command.status]
        if level == _ERROR:
            self.get_logger().error(command.message)
        elif level == _WARN:
            self.get_logger().warning(command.message)
        else:
            self.get_logger().info(command.message)

    def publish_zero(self):
        """Publish one zero twist (shutdown path)."""
        self._cmd_pub.publish(Twist())
        self.commands_published += 1

    def wait_for_zero_acked(self, timeout_sec=1.0):
        """Block until the subscribers acknowledged the published twists (reliable QoS)."""
        return self._cmd_pub.wait_for_all_acked(Duration(seconds=timeout_sec))

    # --- diagnostics ------------------------------------------------------------------------
    def diagnostic_status(self):
        """The ``DiagnosticStatus`` named :data:`STATUS_NAME` of the latest step."""
        command = self.last_command
        if command is None:
            return DiagnosticStatus(level=_OK, name=STATUS_NAME, hardware_id='duaxel',
                                    message='waiting for the first step')
        path = self._follower.path
        age = (None if self._odom_received_ns is None
               else (self._now_ns() - self._odom_received_ns) / 1e9)
        pairs = {
            'status': command.status,
            'progress': f'{command.progress:.4f}',
            'cross_track_error': f'{command.cross_track_error:.4f}',
            'distance_to_goal': f'{command.distance_to_goal:.4f}',
            'goal_reached': str(command.status == 'goal_reached').lower(),
            'curvature': f'{command.curvature:.4f}',
            'linear': f'{command.linear:.4f}', 'angular': f'{command.angular:.4f}',
            'waypoints': str(0 if path is None else len(path)),
            'odom_age': 'never' if age is None else f'{age:.3f}',
            'heading_offset': f'{self.heading_offset:.5f}',
        }
        return DiagnosticStatus(level=_LEVELS[command.status], name=STATUS_NAME,
                                message=command.message, hardware_id='duaxel',
                                values=[KeyValue(key=k, value=v) for k, v in pairs.items()])

    def publish_diagnostics(self):
        """Publish the status on ``/diagnostics`` (the diagnostics timer calls this)."""
        msg = DiagnosticArray(status=[self.diagnostic_status()])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(msg)


def main(args=None):
    """Entry point of ``ros2 run duaxel_control duaxel_path_follower``; returns the exit code.

    Spins until Ctrl-C (SIGINT), SIGTERM or shutdown, then publishes one zero twist and waits
    for its acknowledgement; everything after the stop runs under a
    :class:`~duaxel_control.node_exit.TeardownWatchdog`, so the process is gone within 2 s even
    if DDS teardown stalls (then exit code 1). ``--help``: the usage. Invalid parameters: the
    reasons on stderr and exit code 1.
    """
    if wants_help(sys.argv if args is None else ['duaxel_path_follower', *args]):
        print(usage())
        return 0

    def start():
        node = PathFollowerNode()
        return node, lambda timeout: rclpy.spin_once(node, timeout_sec=timeout)

    def final_zero(node, timeout):
        node.publish_zero()
        node.wait_for_zero_acked(timeout)

    return run_until_stopped(NODE_NAME, start, final_zero=final_zero, refusals=ValueError,
                             args=args)


if __name__ == '__main__':
    sys.exit(main())
