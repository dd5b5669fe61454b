"""The controller node's ``odom`` output: :class:`~duaxel_control.odometry.Odometry3D` on the wire.

As ros2_controllers' diff_drive_controller: a ``nav_msgs/Odometry`` in ``odom_frame_id`` with
child ``base_frame_id`` (REP-105) every control step and, with ``enable_odom_tf``, the same pose
on ``/tf``. The covariances are the estimate's: the pose covariance the odometry propagates and
the twist covariance of its least squares (grown with the slip residual), each plus the
diagonal of ``pose_covariance_diagonal`` / ``twist_covariance_diagonal`` (errors it does not
model; 0 by default). The estimate itself (3D contact kinematics, heading from the gyro and the
wheels, never from the IMU's yaw) is the ROS-free library, run by the controller's runtime;
this class only converts.
"""

from nav_msgs.msg import Odometry
import numpy as np


def tf_message_type():
    """``tf2_msgs/msg/TFMessage``, or ``None`` where ``tf2_msgs`` is not installed."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


class OdometryPublisher:
    """Publishes an ``OdometryState`` on ``odom`` (and ``/tf`` if asked); no estimation here."""

    def __init__(self, node, config):
        self._config = config             # a ControllerNodeConfig: frames, covariances, tf
        self._pub = node.create_publisher(Odometry, 'odom', 10)
        self._tf_pub = None
        if config.enable_odom_tf:
            tf_type = tf_message_type()   # the parameter check refused true without it
            self._tf_pub = node.create_publisher(tf_type, '/tf', 10)
        # The message is kept: each step writes the stamp, pose, twist and covariances; the
        # frame ids only when their parameters change (it is serialised on publish).
        self._msg = Odometry()
        self._fixed = None                # the parameter values _msg carries
        self._added = None                # the diagonals added to the covariances (6x6 each)

    def configure(self, config):
        """New settings (frame ids and covariance diagonals apply from the next message)."""
        self._config = config

    def publish(self, stamp, state):
        """Publish ``state`` (an ``OdometryState``) with the header stamp ``stamp``."""
        config = self._config
        msg = self._msg
        fixed = (config.odom_frame_id, config.base_frame_id,
                 tuple(config.pose_covariance_diagonal),
                 tuple(config.twist_covariance_diagonal))
        if fixed != self._fixed:
            msg.header.frame_id, msg.child_frame_id = fixed[0], fixed[1]
            self._added = (np.diag(np.asarray(fixed[2], dtype=float)),
                           np.diag(np.asarray(fixed[3], dtype=float)))
            self._fixed = fixed
        msg.pose.covariance = (state.pose_covariance + self._added[0]).ravel().tolist()
        msg.twist.covariance = (state.twist_covariance + self._added[1]).ravel().tolist()
        msg.header.stamp = stamp
        pose = msg.pose.pose
        pose.position.x, pose.position.y, pose.position.z = state.x, state.y, state.z
        qx, qy, qz, qw = state.orientation
        pose.orientation.x, pose.orientation.y = qx, qy
        pose.orientation.z, pose.orientation.w = qz, qw
        twist = msg.twist.twist
        twist.linear.x, twist.linear.y, twist.linear.z = state.linear
        twist.angular.x, twist.angular.y, twist.angular.z = state.angular
        self._pub.publish(msg)
        if self._tf_pub is not None:
            self._publish_tf(msg)

    def _publish_tf(self, odom):
        from geometry_msgs.msg import TransformStamped
        transform = TransformStamped()
        transform.header = odom.header
        transform.child_frame_id = odom.child_frame_id
        position = odom.pose.pose.position
        transform.transform.translation.x = position.x
        transform.transform.translation.y = position.y
        transform.transform.translation.z = position.z
        transform.transform.rotation = odom.pose.pose.orientation
        self._tf_pub.publish(tf_message_type()(transforms=[transform]))
