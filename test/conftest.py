"""Test-wide ROS 2 environment: loopback-only DDS and a domain of this run's own."""

import os

# Set before any test imports rclpy: the middleware reads these at rclpy.init().
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
