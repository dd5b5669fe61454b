"""What the plant reports: an IMU sample, the base's true pose, a wheel's contact."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuReading:
    """An IMU sample at the base_link origin.

    ``orientation_xyzw``: the body's orientation, the body-to-world rotation ``R_WB`` as a unit
    quaternion ``[x, y, z, w]`` (a vector in base_link maps to the world as ``R_WB v``);
    ``angular_velocity`` (rad/s) and ``linear_acceleration`` (m/s^2, specific force: +9.81 on z
    when level and still) in the body frame.
    """

    orientation_xyzw: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


@dataclass(frozen=True)
class BasePose:
    """Ground truth of base_link, all in the world frame.

    Position (m), orientation ``[x, y, z, w]``, linear (m/s) and angular (rad/s) velocity.
    """

    position: np.ndarray
    orientation_xyzw: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray


@dataclass(frozen=True)
class WheelContact:
    """One wheel's contact with the terrain.

    ``point``: the normal-force-weighted mean contact point on the terrain (world frame, m; NaN
    when not in contact); ``normal_force`` (N, summed); ``on_obstacle``: touching an obstacle
    rather than the ground plane.
    """

    wheel: str
    in_contact: bool
    point: np.ndarray
    normal_force: float
    on_obstacle: bool
