"""Test-wide ROS 2 environment: loopback-only DDS, a domain of this run's own, a context."""

import os

# Set before any test imports rclpy: the middleware reads these at rclpy.init().
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))

import pytest  # noqa: E402  (after the environment, which must come first)


@pytest.fixture(scope='module')
def context():
    """A private rclpy context per test module, so modules never share nodes or graphs."""
    import rclpy  # here, so the core library's tests also run where rclpy is not installed

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)
