"""What both odometries share, and the planar baseline (:class:`PlanarOdometry`), no ROS.

:class:`OdometryState` is one estimate (pose, twist, covariances, slip); the pose keeper holds
the pose, its covariance and the wheel positions for differencing, and checks the inputs of an
update (:func:`_checked`). :class:`PlanarOdometry` is ros2_controllers' diff_drive odometry on
both Axels, the baseline the 3D odometry (:class:`~duaxel_control.odometry.Odometry3D`) is
measured against.
"""

import math
from typing import NamedTuple

import numpy as np

from duaxel_control.geometry import finite_float, finite_floats, Geometry, wrap_angle
from duaxel_control.odometry_config import OdometryConfig
from duaxel_control.rotations import quaternion_from_rpy

#: Below this |heading change| per step the arc is integrated as a straight chord, rad.
_ARC_EPSILON = 1e-6


class OdometryState(NamedTuple):
    """One odometry estimate: ``odom`` -> ``base_link`` pose, body twist, covariances, slip.

    ``pose_covariance`` is over ``(x, y, z, roll, pitch, yaw)`` and ``twist_covariance`` over
    ``(v_x, v_y, v_z, omega_x, omega_y, omega_z)``, both row-major 6x6 as in
    ``nav_msgs/Odometry``.
    """

    x: float                    #: m, odom frame
    y: float
    z: float
    roll: float                 #: rad, ZYX Euler of base_link in odom
    pitch: float
    yaw: float                  #: rad, in (-pi, pi]
    linear: tuple               #: (v_x, v_y, v_z) of base_link in base_link, m/s
    angular: tuple              #: (omega_x, omega_y, omega_z) in base_link, rad/s
    pose_covariance: np.ndarray   #: (6, 6)
    twist_covariance: np.ndarray  #: (6, 6)
    residual: float             #: slip indicator, RMS constraint misfit, m/s
    distance: float             #: path length travelled, integral of |v| dt, m
    gyro_bias: tuple = (0.0, 0.0, 0.0)   #: estimate subtracted from the gyro, rad/s
    standing: bool = False      #: this step was a standstill (the bias was updated)

    @property
    def position(self):
        """``(x, y, z)`` in ``odom``, m."""
        return (self.x, self.y, self.z)

    @property
    def orientation(self):
        """Unit quaternion ``(x, y, z, w)`` of ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
        return quaternion_from_rpy(self.roll, self.pitch, self.yaw)


def _chord_factor(heading_change):
    """``sinc(dpsi / 2)``: chord over arc length of a circular step (1 on a straight)."""
    half = heading_change / 2
    return 1.0 if abs(half) < _ARC_EPSILON else math.sin(half) / half


class OdometryInputs(NamedTuple):
    """One step's inputs of an odometry's ``update``, in its argument order (s, rad/s, rad)."""

    dt: float
    wheel_rates: tuple
    steer_rear: float
    steer_front: float
    front_roll: float
    body_roll: float
    body_pitch: float
    gyro: tuple


def _checked(dt, wheel_rates, steer_rear, steer_front, front_roll, body_roll, body_pitch,
             gyro):
    """The inputs as floats (the fields of :class:`OdometryInputs`), or ``ValueError``.

    The error names the first bad input; when all are fine one sum checks them.
    """
    if len(wheel_rates) != 4:
        raise ValueError('wheel_rates must be 4 values [rear_left, rear_right, front_left, '
                         f'front_right] rad/s, got {len(wheel_rates)}')
    if len(gyro) != 3:
        raise ValueError(f'gyro must be 3 body rates (x, y, z) rad/s, got {len(gyro)}')
    rl, rr, fl, fr = wheel_rates
    gx, gy, gz = gyro
    rl, rr, fl, fr, gx, gy, gz = (float(rl), float(rr), float(fl), float(fr), float(gx),
                                  float(gy), float(gz))
    dt, steer_rear, steer_front, front_roll, body_roll, body_pitch = (
        float(dt), float(steer_rear), float(steer_front), float(front_roll), float(body_roll),
        float(body_pitch))
    # One sum: any non-finite input makes it non-finite (then the first bad one is named).
    if not math.isfinite(dt + steer_rear + steer_front + front_roll + body_roll + body_pitch
                         + rl + rr + fl + fr + gx + gy + gz):
        for name, value in (('dt', dt), ('steer_rear', steer_rear), ('steer_front', steer_front),
                            ('front_roll', front_roll), ('body_roll', body_roll),
                            ('body_pitch', body_pitch)):
            finite_float(name, value)
        finite_floats('wheel_rates', (rl, rr, fl, fr))
        finite_floats('gyro', (gx, gy, gz))
    if dt < 0:
        raise ValueError(f'dt must be >= 0 s, got {dt}')
    return (dt, (rl, rr, fl, fr), steer_rear, steer_front, front_roll, body_roll, body_pitch,
            (gx, gy, gz))


def _checked_force(specific_force):
    """An accelerometer reading as 3 finite floats, or ``ValueError``."""
    if len(specific_force) != 3:
        raise ValueError('specific_force must be 3 accelerometer values (x, y, z) m/s^2, got '
                         f'{len(specific_force)}')
    return finite_floats('specific_force', specific_force)


class _PoseKeeper:
    """State shared by both odometries: pose, covariance, wheel positions for differencing."""

    def _set_model(self, geometry, config):
        if not isinstance(geometry, Geometry):
            raise TypeError(f'geometry must be a Geometry, got {type(geometry).__name__}')
        self._geometry = geometry
        self._config = OdometryConfig() if config is None else config

    def reset(self, pose=None):
        """Restart at ``pose = (x, y, z, roll, pitch, yaw)`` (zeros if None), zero covariance.

        Raises ``ValueError`` on a non-finite pose or one of the wrong length.
        """
        pose = (0.0,) * 6 if pose is None else finite_floats('pose', pose)
        if len(pose) != 6:
            raise ValueError(f'pose must be (x, y, z, roll, pitch, yaw), got {len(pose)} values')
        self._pose = [pose[0], pose[1], pose[2], pose[3], pose[4], wrap_angle(pose[5])]
        self._covariance = np.zeros((6, 6))
        self._distance = 0.0
        self._wheel_positions = None
        self._last = None

    @property
    def state(self):
        """The latest :class:`OdometryState` (the reset pose, zero twist, before any update)."""
        if self._last is None:
            x, y, z, roll, pitch, yaw = self._pose
            return OdometryState(x, y, z, roll, pitch, yaw, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                 self._covariance.copy(), np.zeros((6, 6)), 0.0, self._distance)
        return self._last

    def update_from_positions(self, dt, wheel_positions, *args):
        """:meth:`update` with wheel joint positions (rad) instead of rates.

        The rates are the differences over ``dt``; the first call after a reset only records
        the positions (zero rates). Other arguments as :meth:`update`.
        """
        positions = finite_floats('wheel_positions', wheel_positions)
        previous, self._wheel_positions = self._wheel_positions, positions
        dt_checked = finite_float('dt', dt)
        if previous is None or dt_checked <= 0.0:
            rates = (0.0, 0.0, 0.0, 0.0)
        else:
            rates = tuple((now - before) / dt_checked for now, before in zip(positions, previous))
        return self.update(dt, rates, *args)


class PlanarOdometry(_PoseKeeper):
    """Baseline: ros2_controllers' diff_drive odometry on both Axels, flat ground.

    ``v = r (omega_l + omega_r) / 2`` and ``w = r (omega_r - omega_l) / d``, averaged over the
    two Axels, integrated exactly on an arc (``integrateExact``: ``x += v/w (sin(psi + w dt) -
    sin(psi))``, ``y -= v/w (cos(psi + w dt) - cos(psi))``; the midpoint rule below
    ``1e-6`` rad). It ignores steer, roll and the IMU (the same :meth:`update` signature, so
    the two are interchangeable), and therefore miscounts slopes and turns. ``z``, roll and
    pitch stay at their reset values. ``residual`` is the RMS misfit of the four wheels to the
    fitted ``(v, w)`` (m/s); the covariance follows from ``wheel_speed_noise``.

    >>> odometry = PlanarOdometry(Geometry(1.2, 1.0, 0.25, 0.15))
    >>> state = odometry.update(1.0, (4.0,) * 4, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,) * 3)
    >>> state.x, state.y, state.yaw
    (1.0, 0.0, 0.0)
    """

    def __init__(self, geometry, config=None, pose=None):
        self._set_model(geometry, config)
        self.reset(pose)

    def update(self, dt, wheel_rates, steer_rear, steer_front, front_roll, body_roll,
               body_pitch, gyro, specific_force=None):
        """Advance by ``dt`` s from the wheel rates; the other inputs are checked, not used."""
        inputs = OdometryInputs(*_checked(dt, wheel_rates, steer_rear, steer_front, front_roll,
                                   body_roll, body_pitch, gyro))
        if specific_force is not None:
            _checked_force(specific_force)
        g = self._geometry
        r, d, dt = g.wheel_radius, g.wheel_separation, inputs.dt
        rl, rr, fl, fr = (r * w for w in inputs.wheel_rates)
        linear = (rl + rr + fl + fr) / 4
        angular = ((rr - rl) + (fr - fl)) / (2 * d)
        half = angular * d / 2
        misfit = ((rl - linear + half) ** 2 + (rr - linear - half) ** 2
                  + (fl - linear + half) ** 2 + (fr - linear - half) ** 2)
        residual = math.sqrt(misfit / 4)
        x, y, z, roll, pitch, yaw = self._pose
        dyaw = angular * dt
        if abs(dyaw) < _ARC_EPSILON:
            mid = yaw + dyaw / 2
            dx, dy = linear * dt * math.cos(mid), linear * dt * math.sin(mid)
        else:
            radius = linear / angular
            dx = radius * (math.sin(yaw + dyaw) - math.sin(yaw))
            dy = -radius * (math.cos(yaw + dyaw) - math.cos(yaw))
        self._pose = [x + dx, y + dy, z, roll, pitch, wrap_angle(yaw + dyaw)]
        self._distance += abs(linear) * dt
        # Process model: white wheel-speed errors; var(v) = sigma^2 / 4, var(w) = sigma^2 / d^2.
        sigma2 = self._config.wheel_speed_noise ** 2
        var_v, var_w = sigma2 / 4, sigma2 / d ** 2
        mid = yaw + dyaw / 2
        jacobian = np.array([[1.0, 0.0, -dy], [0.0, 1.0, dx], [0.0, 0.0, 1.0]])
        inputs_jacobian = np.array([[dt * math.cos(mid), 0.0], [dt * math.sin(mid), 0.0],
                                    [0.0, dt]])
        planar = self._covariance[np.ix_((0, 1, 5), (0, 1, 5))]
        planar = (jacobian @ planar @ jacobian.T
                  + inputs_jacobian @ np.diag([var_v, var_w]) @ inputs_jacobian.T)
        covariance = np.zeros((6, 6))
        covariance[np.ix_((0, 1, 5), (0, 1, 5))] = planar
        self._covariance = covariance
        twist_covariance = np.zeros((6, 6))
        twist_covariance[0, 0], twist_covariance[5, 5] = var_v, var_w
        self._last = OdometryState(self._pose[0], self._pose[1], z, roll, pitch, self._pose[5],
                                   (linear, 0.0, 0.0), (0.0, 0.0, angular), covariance,
                                   twist_covariance, residual, self._distance)
        return self._last

