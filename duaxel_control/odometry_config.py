"""The noise model of the 3D odometry (:class:`OdometryConfig`), no ROS.

One frozen dataclass of the standard deviations and switches that
:class:`~duaxel_control.odometry.Odometry3D` weighs its rows with (``docs/odometry.md``); the
controller's ``odom_*`` parameters build it.
"""

from dataclasses import dataclass
import math


@dataclass(frozen=True)
class OdometryConfig:
    """Noise model of :class:`~duaxel_control.odometry.Odometry3D` (1 sigma).

    Invalid values raise ``ValueError``.

    The weights of the least squares are their inverse squares, so only ratios matter for the
    estimate; the absolute values set the covariances.
    """

    wheel_speed_noise: float = 0.02     #: rolling rows, m/s per wheel (slip, encoder)
    lateral_noise: float = 0.02         #: lateral rows, m/s per wheel (side slip)
    normal_noise: float = 0.05          #: normal rows, m/s per wheel (terrain not flat)
    gyro_noise: float = 0.002           #: rad/s per axis
    joint_rate_noise: float = 0.05      #: steer/roll joint rates by differencing, rad/s
    tilt_noise: float = 0.005           #: IMU roll/pitch, rad (pose covariance and process)
    #: all |wheel rates| below this (rad/s) and the joints still, and the gyro and
    #: accelerometer as still as their white noise allows (``gyro_bias``): standing, the gyro
    #: reads its bias. The first still ``gyro_bias_time`` s calibrate it (s; ``inf``: no
    #: standstill learning); later standstills update it with gain ``dt / gyro_bias_time``.
    #: The window trades the white noise left in the average (variance ``N^2 / (4 T)``, ``N``
    #: the rate noise density) against the bias's drift within it (``sigma_b^2 T / tau``, a
    #: Gauss-Markov bias of correlation time ``tau``): least at ``T = N sqrt(tau) / (2
    #: sigma_b)``, 11 s for a VN-100 class gyro (6.1e-5 rad/s/sqrt(Hz), 4.8e-5 rad/s, 300 s).
    standstill_wheel_rate: float = 0.02
    gyro_bias_time: float = 10.0
    #: hold ``calibrated`` false (the controller holds the wheels) until a still window of
    #: ``gyro_bias_time`` has given the bias; False: start from a zero bias (an IMU whose
    #: driver removes its own), learnt at standstills
    startup_calibration: bool = True
    #: the IMU's own figures (1 sigma), which the stillness test and the bias bounds read
    #: (``gyro_bias``): white noise of one gyro reading (rad/s) and one accelerometer reading
    #: (m/s^2), and the gyro's in-run bias stability (rad/s, the Gauss-Markov bias's sigma).
    #: A VN-100 class unit at 50 Hz (docs/plant.md, ``mems_vn100``); a figure set too low
    #: makes the rover's own vibration look like a hand on it (calibration never ends).
    #: ``gyro_turn_on_bias``: the largest bias the gyro can have at power-on (rad/s); with the
    #: wheels still, a faster reading is the rover being moved
    gyro_white_noise: float = 3.1e-4
    accelerometer_white_noise: float = 6.9e-3
    gyro_bias_stability: float = 4.8e-5
    gyro_turn_on_bias: float = 0.01
    #: while driving, the yaw-axis bias follows the disagreement of the gyro with the body
    #: rate the wheels and joints alone give (odometry step 2b), averaged over this time (s;
    #: ``inf`` disables): the bias's own correlation time, 300 s for a VN-100 class gyro (the
    #: plant's ``bias_correlation_time``), where the disagreement stays within what the
    #: bias can have moved (``gyro_bias``; beyond it, it is slip). The controller's parameter
    #: ``odom_gyro_bias_tracking_time`` (0 there = ``inf`` here)
    gyro_bias_tracking_time: float = 300.0
    #: the wheels' scale error (relative, 1 sigma: the rolling radius as known, the slope
    #: correction's under-count), a constant error of every distance, for the covariance
    wheel_scale_noise: float = 5e-4
    #: a slip that all four wheels share (relative, 1 sigma; loose ground in a turn), which no
    #: residual of the rows shows: the wheels' yaw rate is off by that much of the turn rate.
    #: On level ground it sets the wheels' share of the heading against the gyro's (step 2c):
    #: driving straight the wheels', turning the gyro's
    uniform_slip_noise: float = 0.05
    #: per-wheel terrain slope from Alg. 2 (``velocity_scaling.VelocityScaler``, with the
    #: controller's ``max_terrain_slope``, ``slope_min_travel`` and ``slope_window``)
    #: corrects each wheel's rolling target to ``r omega cos(slope)``
    slope_correction: bool = True
    max_terrain_slope: float = 0.6
    slope_min_travel: float = 0.005
    slope_window: float = 0.1

    def __post_init__(self):
        for name in ('wheel_speed_noise', 'lateral_noise', 'normal_noise', 'gyro_noise',
                     'joint_rate_noise', 'tilt_noise', 'gyro_white_noise',
                     'accelerometer_white_noise', 'gyro_bias_stability',
                     'gyro_turn_on_bias'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite standard deviation > 0, got {value!r}')
        if not (isinstance(self.standstill_wheel_rate, (int, float))
                and math.isfinite(self.standstill_wheel_rate) and self.standstill_wheel_rate >= 0):
            raise ValueError('standstill_wheel_rate must be >= 0 rad/s, got '
                             f'{self.standstill_wheel_rate!r}')
        if not 0 < self.max_terrain_slope < math.pi / 2:
            raise ValueError('max_terrain_slope must be in (0, pi/2) rad, got '
                             f'{self.max_terrain_slope!r}')
        if not (math.isfinite(self.slope_min_travel) and self.slope_min_travel >= 0):
            raise ValueError(f'slope_min_travel must be >= 0 m, got {self.slope_min_travel!r}')
        if not (isinstance(self.gyro_bias_time, (int, float)) and self.gyro_bias_time > 0):
            raise ValueError(f'gyro_bias_time must be > 0 s (inf disables), got '
                             f'{self.gyro_bias_time!r}')
        for name in ('wheel_scale_noise', 'uniform_slip_noise'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be a finite ratio >= 0, got {value!r}')
        if not (isinstance(self.gyro_bias_tracking_time, (int, float))
                and self.gyro_bias_tracking_time > 0):
            raise ValueError(f'gyro_bias_tracking_time must be > 0 s (inf disables), got '
                             f'{self.gyro_bias_tracking_time!r}')
