"""ROS 2 node ``duaxel_path_follower``: a thin adapter around :class:`FollowerRuntime`.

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

import re
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry, Path
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64

from duaxel_control.follower_runtime import FollowerRuntime
from duaxel_control.interface import FOLLOWER_TOPICS, HEADING_OFFSET_TOPIC
from duaxel_control.node_exit import node_usage, wants_help
from duaxel_control.node_runner import run_until_stopped
from duaxel_control.parameters import FOLLOWER, ParameterError
from duaxel_control.resources import shipped_or_share_path
from duaxel_control.ros_parameters import declare_and_watch, node_arguments

NODE_NAME = 'duaxel_path_follower'
STATUS_NAME = 'duaxel_path_follower: path'
_OK, _WARN, _ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
_LEVELS = {'idle': _OK, 'following': _OK, 'goal_reached': _OK, 'ended': _WARN, 'jumped': _WARN,
           'off_path': _ERROR, 'error': _ERROR}
_NUMBER = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|nan|inf')


SUMMARY = ("Follows a nav_msgs/Path on plan with pure pursuit on the rover's own odom, never "
           'asking for a turn tighter than the passive Axels can make, and stops at its end.')


def usage():
    """The ``--help`` text: what the node does, its topics and every parameter."""
    config = shipped_or_share_path('config', 'duaxel_path_follower.yaml')
    return node_usage(NODE_NAME, SUMMARY, FOLLOWER_TOPICS, FOLLOWER, examples=(
        f'{NODE_NAME} --ros-args --params-file {config} -p use_sim_time:=true',))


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
        try:
            values = declare_and_watch(self, FOLLOWER, self._on_parameters_changed,
                                       arguments=node_arguments(kwargs))
        except ParameterError as error:
            self.get_logger().error(str(error))
            self.destroy_node()
            raise
        settings = FOLLOWER.build(values)
        #: The ROS-free :class:`~duaxel_control.follower_runtime.FollowerRuntime` deciding it all.
        self.runtime = FollowerRuntime(settings)
        self.plans_received = 0
        self.odom_received = 0
        self.heading_offsets_received = 0
        self.commands_published = 0
        self._logged = None
        self._cmd_pub = self.create_publisher(Twist, 'cmd_vel', 10)
        self._twist = Twist()
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # Raw, depth 1: a plan beyond max_path_poses is refused before it is deserialised
        # (reading 10^5 poses alone takes seconds), and a burst keeps the newest.
        self.create_subscription(Path, 'plan', self._on_plan_bytes, 1, raw=True)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self.create_subscription(Float64, HEADING_OFFSET_TOPIC, self._on_heading_offset, 10)
        node = settings.node
        #: The ``rate`` timer that calls :meth:`step`; an in-process lockstep runner cancels it
        #: and calls :meth:`step` itself.
        self.step_timer = self.create_timer(1.0 / node.rate, self.step)
        self.create_timer(1.0 / node.diagnostics_rate, self.publish_diagnostics)
        follower = settings.follower
        self.get_logger().info(
            f'following plans at {node.rate:g} Hz, cruise {follower.cruise_speed:g} m/s, turn '
            f'limit R_min {follower.min_turn_radius:.2f} m')

    # --- the runtime's state, for in-process runners and tests -----------------------------
    @property
    def follower(self):
        """The wrapped :class:`~duaxel_control.path_follower.PathFollower`."""
        return self.runtime.follower

    @property
    def last_command(self):
        """The latest :class:`~duaxel_control.path_follower.FollowerCommand` (None before)."""
        return self.runtime.last_command

    @property
    def latest_odom_stamp_ns(self):
        """Header stamp (ns) of the latest odom received, usable or not (None: none yet)."""
        return self.runtime.latest_odom_stamp_ns

    @property
    def heading_offset(self):
        """The controller's latest Eq. 9 heading offset, rad."""
        return self.runtime.heading_offset

    # --- inputs -----------------------------------------------------------------------------
    def _now_ns(self):
        return self.get_clock().now().nanoseconds

    def _on_plan_bytes(self, data):
        limit = self.runtime.plan_byte_limit()
        if len(data) > limit:
            self.plans_received += 1
            poses = self.runtime.settings.follower.max_path_poses
            self.runtime.refuse_plan(f'plan of {len(data)} bytes, above the {limit} bytes of '
                                     f'max_path_poses {poses}: not read; split the plan')
            return
        try:
            msg = deserialize_message(data, Path)
        except Exception as error:  # noqa: BLE001 - no message may kill the follower
            self.plans_received += 1
            self.runtime.refuse_plan(f'plan unreadable ({type(error).__name__})')
            return
        self._on_plan(msg)

    def _on_plan(self, msg):
        self.plans_received += 1
        text = self.runtime.receive_plan(msg)
        if text:
            self.get_logger().info(text)

    def _on_odom(self, msg):
        self.odom_received += 1
        self.runtime.receive_odom(self._now_ns(), msg)

    def _on_heading_offset(self, msg):
        # A non-finite value is passed on: the library stops the rover and says why.
        self.heading_offsets_received += 1
        self.runtime.receive_heading_offset(msg.data)

    # --- parameters -------------------------------------------------------------------------
    def _on_parameters_changed(self, values, changed):
        self.runtime.configure(FOLLOWER.build(values))

    # --- the step ---------------------------------------------------------------------------
    def step(self):
        """Decide and publish one ``cmd_vel`` (the rate timer calls this)."""
        command = self.runtime.step(self._now_ns())
        self._log(command)
        twist = self._twist
        twist.linear.x, twist.angular.z = float(command.linear), float(command.angular)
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
        command = self.runtime.last_command
        if command is None:
            return DiagnosticStatus(level=_OK, name=STATUS_NAME, hardware_id='duaxel',
                                    message='waiting for the first step')
        pairs = self.runtime.diagnostic_values(self._now_ns())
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
        print(usage(), end='')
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
