"""Everything ``duaxel_path_follower`` decides, without ROS: plan and odometry in, one twist out.

:class:`FollowerRuntime` owns the :class:`~duaxel_control.path_follower.PathFollower` and the
little the node adds around it: a plan in the wrong frame is refused, an odometry message is
checked (frame, finite pose) and timed, the controller's Eq. 9 heading offset is kept, and the
command is zero unless the follower is following. Messages are duck-typed (the attributes of
``nav_msgs/Path`` poses and ``nav_msgs/Odometry``); times are integer nanoseconds on the node
clock. Nothing here logs: the node logs what :meth:`FollowerRuntime.step` returns.
"""

import math

from duaxel_control.path_follower import PathFollower, stopped
from duaxel_control.ros_conversions import quaternion_to_rpy, stamp_to_ns

#: Serialised size of one ``geometry_msgs/PoseStamped`` of a plan at most, bytes: its stamp
#: and pose (64), the frame id's length and padding, and a frame id of up to 50 characters.
PATH_POSE_BYTES = 128
#: Statuses under which the command is zero (the follower is not driving the rover).
HOLDING = ('error', 'ended', 'jumped', 'off_path', 'goal_reached', 'idle')


class FollowerRuntime:
    """The path follower of one rover; ``settings`` a ``FollowerSettings``."""

    def __init__(self, settings):
        self.settings = settings
        self.follower = PathFollower(settings.follower)
        self._odom_pose = None          # (x, y, yaw) of the latest usable odom
        self._odom_received_ns = None   # node clock at its receipt
        self._odom_error = None
        self._plan_error = None
        #: Header stamp (ns) of the latest odom received, usable or not (``None``: none yet).
        self.latest_odom_stamp_ns = None
        #: The controller's latest Eq. 9 heading offset (rad; 0 until one arrives, and with a
        #: controller that publishes none: then this is plain pure pursuit on the body yaw).
        self.heading_offset = 0.0
        self.last_command = None
        self._last_step_ns = None       # node clock at the previous step

    def configure(self, settings):
        """Take new (validated) settings; the plan and progress are kept."""
        self.settings = settings
        self.follower.configure(settings.follower)

    @property
    def frame(self):
        """The frame the plan and the odometry must be in."""
        return self.settings.node.odom_frame_id

    def receive_plan(self, msg):
        """A ``nav_msgs/Path`` arrived; returns the text to log (INFO) for a new plan, or None.

        A waypoint in another frame than the path's refuses the plan; the library refuses what
        it cannot follow (the reason shows in the next step's status).
        """
        frame = msg.header.frame_id
        for i, pose in enumerate(msg.poses):
            if pose.header.frame_id not in ('', frame):
                self.follower.clear()
                self._plan_error = (f"path waypoint {i} is in frame '{pose.header.frame_id}' "
                                    f"but the path in '{frame}'")
                return None
        points = [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
        reason = self.follower.set_path(points, frame)
        self._plan_error = None
        if reason is not None:
            return None
        length = sum(math.dist(a, b) for a, b in zip(points, points[1:]))
        rounded = ''.join(f', corner at waypoint {i} rounded at R = {radius:.2f} m'
                          for i, radius in self.follower.rounded_corners)
        return f'new plan: {len(points)} waypoints, {length:.2f} m{rounded}'

    def refuse_plan(self, reason):
        """A plan not even read (too large): the current one is dropped, the rover stops."""
        self.follower.clear()
        self._plan_error = reason

    def plan_byte_limit(self):
        """Largest serialised plan read, bytes (``max_path_poses`` of :data:`PATH_POSE_BYTES`)."""
        return self.settings.follower.max_path_poses * PATH_POSE_BYTES + 1024

    def receive_odom(self, now_ns, msg):
        """A ``nav_msgs/Odometry`` (the rover's own estimate) arrived at ``now_ns``."""
        self._odom_received_ns = now_ns
        self.latest_odom_stamp_ns = stamp_to_ns(msg.header.stamp)
        if msg.header.frame_id != self.frame:
            self._odom_pose = None
            self._odom_error = f"odom is in frame '{msg.header.frame_id}', expected '{self.frame}'"
            return
        position, q = msg.pose.pose.position, msg.pose.pose.orientation
        tilt, reason = quaternion_to_rpy(q.x, q.y, q.z, q.w)
        if reason is None and not (math.isfinite(position.x) and math.isfinite(position.y)):
            reason = f'odom position is not finite: ({position.x}, {position.y})'
        if reason is not None:
            self._odom_pose, self._odom_error = None, f'odom pose unusable: {reason}'
            return
        self._odom_pose, self._odom_error = (position.x, position.y, tilt.yaw), None

    def receive_heading_offset(self, value):
        """The controller's Eq. 9 heading offset (rad); a non-finite one stops the rover."""
        self.heading_offset = float(value)

    def odom_age(self, now_ns):
        """Seconds since the latest odom arrived, or None."""
        return (None if self._odom_received_ns is None
                else (now_ns - self._odom_received_ns) / 1e9)

    def step(self, now_ns):
        """One decision at ``now_ns``: the ``FollowerCommand`` (zero unless following)."""
        if self._plan_error is not None:
            command = stopped('error', f'path refused: {self._plan_error}')
        elif self._odom_error is not None and self.follower.path is not None:
            command = stopped('error', f'{self._odom_error}: stopped')
        else:
            pose = self._odom_pose if self._odom_pose is not None else (0.0, 0.0, 0.0)
            elapsed = (None if self._last_step_ns is None
                       else (now_ns - self._last_step_ns) / 1e9)
            command = self.follower.step(pose, self.odom_age(now_ns), self.heading_offset,
                                         elapsed)
        self._last_step_ns = now_ns
        if command.status in HOLDING:
            command = command._replace(linear=0.0, angular=0.0)
        if not (math.isfinite(command.linear) and math.isfinite(command.angular)):
            command = command._replace(linear=0.0, angular=0.0)      # never on the wire
        self.last_command = command
        return command

    def diagnostic_values(self, now_ns):
        """``{key: text}`` of the latest step for ``/diagnostics``."""
        command, path = self.last_command, self.follower.path
        age = self.odom_age(now_ns)
        return {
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
