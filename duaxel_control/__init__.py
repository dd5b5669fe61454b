"""Roll-compensated passive-steering control for the DuAxel rover.

The core (``geometry``, ``kinematics``, ``control_law``, ``steer_compensation``,
``velocity_scaling``, ``controller``) is plain numpy with no ROS import; the ``*_node`` modules
are the rclpy adapters around it.
"""
