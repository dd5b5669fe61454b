"""Body roll and pitch from the gyro and the accelerometer (a complementary filter), no ROS.

Why not the IMU's own orientation: an AHRS of the VN-100 class states its roll/pitch to 0.5 deg
(static accuracy), and that error is a slowly varying bias. Roll compensation reads the body's
tilt relative to the ground under it, and the odometry integrates height along the pitch, so a
bias that drifts by a few tenths of a degree while an Axel is on an obstacle shows up as a
heading error, and 0.5 deg of pitch is 0.9 % of the distance in height. The accelerometer
measures the direction of gravity to its bias (0.04 mg there: 4e-5 rad), and the gyro follows
fast motion; blended, each covers the other's weakness:

1. **Predict** with the gyro ``omega = (p, q, r)`` (body frame, bias-corrected), ZYX Euler rates::

       phi_dot   = p + (q sin(phi) + r cos(phi)) tan(theta)
       theta_dot = q cos(phi) - r sin(phi)

2. **Gravity** from the specific force ``f`` (what an accelerometer reads, body frame) less the
   body's own acceleration ``a = dv/dt + omega x v`` (``v``: body-frame velocity from the
   odometry; zero if not known)::

       g_b = f - a = |g| (-sin(theta), sin(phi) cos(theta), cos(phi) cos(theta))
       phi_a = atan2(g_y, g_z),   theta_a = atan2(-g_x, sqrt(g_y^2 + g_z^2))

3. **Correct** towards ``(phi_a, theta_a)`` with the gain ``dt / time_constant`` (a first-order
   low-pass of the accelerometer's tilt, high-passed gyro on top), skipped while
   ``| |g_b| - g | > accel_gate`` (a bump, a wheel dropping off an edge: the accelerometer is
   not measuring gravity). Until ``time_constant`` seconds of accepted samples have been seen,
   the gain is ``1 / n`` (the running mean of the first ``n`` samples), so the estimate starts
   from the first reading instead of creeping up from zero.
4. **Bias.** A gyro bias ``b`` left in ``(p, q)`` (one that changed after the calibration)
   holds the estimate ``b tau`` ahead of the accelerometer. The difference drives an integral
   term, ``b_hat += dt e / (4 tau^2)`` (``e`` the prediction less the accelerometer's tilt,
   mapped to body rates through the Euler-rate matrix), subtracted from the gyro: a
   critically damped second-order loop (``s^2 + s / tau + 1 / (4 tau^2)``), so a step of the
   bias is followed with a time constant of ``2 tau`` and no error left, at most ``0.74 b tau``
   on the way. ``b_hat`` is clamped to ``max_bias``; the accelerometer being only as good as
   the odometry's acceleration, a lasting unmodelled acceleration ``a`` shifts it by ``a / (g
   tau)``.

What it gives up: a sustained acceleration the odometry does not see (wheels slipping while the
body speeds up) tilts the estimate by ``a / g`` at the time constant's pace; the accelerometer
bias over ``g`` stays. Without an accelerometer reading the gyro alone carries the tilt;
without a gyro, or after a gap longer than ``max_gap`` s, it restarts from the accelerometer
(or, if none, the IMU orientation). The derivation and its error budget are in
``docs/model.md``.
"""

from collections import deque
from dataclasses import dataclass
import math
from typing import NamedTuple

from duaxel_control.geometry import wrap_angle
from duaxel_control.settings import check_fields, setting

#: Standard gravity, m/s^2 (the accelerometer's norm at rest).
GRAVITY = 9.80665


class TiltEstimate(NamedTuple):
    """Roll and pitch of base_link (ZYX Euler, rad), and where they came from."""

    roll: float
    pitch: float
    source: str       #: 'fused', 'gyro' (no accelerometer this step), 'accelerometer', 'imu'


def euler_rates(roll, pitch, gyro):
    """``(phi_dot, theta_dot)`` of ZYX Euler angles from body rates ``gyro = (p, q, r)``, rad/s.

    >>> [round(v, 12) for v in euler_rates(0.0, 0.0, (0.1, 0.2, 0.3))]
    [0.1, 0.2]
    """
    p, q, r = gyro
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    cp = math.copysign(max(abs(cp), 1e-6), cp)
    return p + (q * sr + r * cr) * math.sin(pitch) / cp, q * cr - r * sr


def gravity_tilt(gravity_body):
    """``(phi, theta)`` of a body whose frame sees gravity's reaction as ``gravity_body``.

    ``gravity_body`` is the specific force at rest, body frame (``+|g|`` on z when level).

    >>> phi, theta = 0.1, -0.2
    >>> g = (-math.sin(theta), math.sin(phi) * math.cos(theta), math.cos(phi) * math.cos(theta))
    >>> [round(v, 12) for v in gravity_tilt(g)]
    [0.1, -0.2]
    """
    gx, gy, gz = gravity_body
    return math.atan2(gy, gz), math.atan2(-gx, math.sqrt(gy * gy + gz * gz))


def body_acceleration(linear, angular, previous_linear, dt):
    """``a = dv/dt + omega x v`` of the body in its own frame, m/s^2 (zeros without history).

    ``linear``/``previous_linear``: body-frame velocities (m/s) ``dt`` s apart; ``angular``:
    body rates, rad/s.

    >>> body_acceleration((1.0, 0.0, 0.0), (0.0, 0.0, 0.5), (1.0, 0.0, 0.0), 0.02)
    (0.0, 0.5, 0.0)
    """
    vx, vy, vz = linear
    wx, wy, wz = angular
    if previous_linear is None or not dt > 0.0:
        dvx = dvy = dvz = 0.0
    else:
        dvx = (vx - previous_linear[0]) / dt
        dvy = (vy - previous_linear[1]) / dt
        dvz = (vz - previous_linear[2]) / dt
    return (dvx + wy * vz - wz * vy, dvy + wz * vx - wx * vz, dvz + wx * vy - wy * vx)


class TiltEstimator:
    """Complementary filter of the module docstring; one per IMU.

    Args:
        time_constant: s over which the accelerometer's tilt is averaged (> 0).
        accel_gate: |norm of gravity estimate - g| above which a sample is not used, m/s^2.
        max_gap: s between samples beyond which the filter restarts.
        max_bias: clamp of the tracked x/y gyro bias (step 4), rad/s; 0 disables the
            tracking.

    Level and still, the estimate is the accelerometer's tilt, whatever the IMU's orientation
    (here biased by 0.01 rad in roll) says:

    >>> f = TiltEstimator(time_constant=1.0)
    >>> for _ in range(100):
    ...     estimate = f.update(0.02, (0.01, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, GRAVITY))
    >>> round(estimate.roll, 12), round(estimate.pitch, 12), estimate.source
    (0.0, 0.0, 'fused')
    """

    def __init__(self, time_constant=5.0, accel_gate=0.5, max_gap=0.5, max_bias=0.01):
        for name, value in (('time_constant', time_constant), ('accel_gate', accel_gate),
                            ('max_gap', max_gap)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        if not (isinstance(max_bias, (int, float)) and math.isfinite(max_bias)
                and max_bias >= 0):
            raise ValueError(f'max_bias must be a finite rate >= 0, got {max_bias!r}')
        self.time_constant = float(time_constant)
        self.accel_gate = float(accel_gate)
        self.max_gap = float(max_gap)
        self.max_bias = float(max_bias)
        self._bias_gain = 1.0 / (4.0 * self.time_constant ** 2)
        self.bias = (0.0, 0.0)    #: tracked gyro bias left in (p, q), rad/s (step 4)
        #: Times the estimate left the plausible range (not finite, ``|roll| > pi`` or
        #: ``|pitch| > pi/2``) and the filter restarted from the sample at hand.
        self.restarts = 0
        self.reset()

    def reset(self):
        """Forget the estimate (it restarts from the next reading); the bias term is kept."""
        self.roll = None
        self.pitch = None
        self._samples = 0         # accelerometer samples folded in since the restart
        #: ``(roll, pitch)`` of the last sample's gravity direction (rad), None when it had
        #: no accelerometer reading or the gate refused it.
        self.accelerometer_tilt = None
        #: The last sample's accelerometer reading was there but gated out (step 3).
        self.gated = False

    def rebase_bias(self, change):
        """The gyro's bias correction upstream moved by ``change`` (x, y), rad/s.

        The tracked term takes it back, so that the bias subtracted in all stays continuous
        (a zero-velocity update of the odometry is then followed by the tracking, not added
        to what it had already found).
        """
        limit = self.max_bias
        bx, by = self.bias
        self.bias = (max(-limit, min(limit, bx - change[0])),
                     max(-limit, min(limit, by - change[1])))

    def update(self, dt, orientation_tilt, gyro, specific_force, acceleration=(0.0, 0.0, 0.0)):
        """Fold in one IMU sample; return the :class:`TiltEstimate`.

        Args:
            dt: s since the previous sample (``<= 0`` or ``> max_gap``: restart).
            orientation_tilt: ``(roll, pitch)`` of the IMU's own orientation, rad; used only
                when neither the gyro nor the accelerometer can give the tilt.
            gyro: body rates ``(p, q, r)``, rad/s, bias-corrected; ``None`` if not available.
            specific_force: accelerometer ``(x, y, z)``, m/s^2; ``None`` if not available.
            acceleration: the body's own acceleration, body frame, m/s^2
                (:func:`body_acceleration`).
        Inputs are assumed finite (the node checks the message).
        """
        gap = not (0.0 < dt <= self.max_gap)
        if gap or gyro is None:
            self.reset()
        gravity = None
        self.gated = False
        if specific_force is not None:
            gravity = (specific_force[0] - acceleration[0], specific_force[1] - acceleration[1],
                       specific_force[2] - acceleration[2])
            norm = math.sqrt(gravity[0] * gravity[0] + gravity[1] * gravity[1]
                             + gravity[2] * gravity[2])     # inf, not OverflowError, if huge
            if not abs(norm - GRAVITY) <= self.accel_gate:
                gravity = None
                self.gated = True
        self.accelerometer_tilt = None if gravity is None else gravity_tilt(gravity)
        if self.roll is None:
            if gravity is None:
                # Nothing better than the AHRS until a usable accelerometer sample arrives.
                self.reset()
                return TiltEstimate(float(orientation_tilt[0]), float(orientation_tilt[1]),
                                    'imu')
            self.roll, self.pitch = gravity_tilt(gravity)
            self._samples = 1
            return TiltEstimate(self.roll, self.pitch, 'accelerometer' if gyro is None
                                else 'fused')
        bx, by = self.bias
        roll_rate, pitch_rate = euler_rates(self.roll, self.pitch,
                                            (gyro[0] - bx, gyro[1] - by, gyro[2]))
        roll = self.roll + roll_rate * dt
        pitch = self.pitch + pitch_rate * dt
        if not _plausible(roll, pitch):
            # Rates no body can have (a sensor gone wrong): restart, never keep such a state.
            self.restarts += 1
            self.reset()
            return self.update(dt, orientation_tilt, None, specific_force, acceleration)
        if gravity is None:
            self.roll, self.pitch = roll, pitch
            return TiltEstimate(roll, pitch, 'gyro')
        roll_a, pitch_a = gravity_tilt(gravity)
        self._samples += 1
        settled = self._samples * dt >= self.time_constant
        gain = max(dt / self.time_constant, 1.0 / self._samples)
        roll_error, pitch_error = wrap_angle(roll_a - roll), pitch_a - pitch
        self.roll = roll + gain * roll_error
        self.pitch = pitch + gain * pitch_error
        if settled and self.max_bias > 0.0:
            self._track_bias(dt, roll_error, pitch_error)
        return TiltEstimate(self.roll, self.pitch, 'fused')

    def _track_bias(self, dt, roll_error, pitch_error):
        """Step 4: the prediction's lead over the accelerometer, as body-rate bias.

        A bias ``(b_p, b_q)`` adds ``(b_p + b_q sin(phi) tan(theta), b_q cos(phi))`` to the
        Euler rates (:func:`euler_rates`); the leads ``-error`` are mapped back through that
        2x2 matrix.
        """
        sr, cr = math.sin(self.roll), math.cos(self.roll)
        cr = math.copysign(max(abs(cr), 1e-6), cr)
        cp = math.cos(self.pitch)
        cp = math.copysign(max(abs(cp), 1e-6), cp)
        lead_q = -pitch_error / cr
        lead_p = -roll_error - lead_q * sr * math.sin(self.pitch) / cp
        gain = self._bias_gain * dt
        limit = self.max_bias
        bx, by = self.bias
        self.bias = (max(-limit, min(limit, bx + gain * lead_p)),
                     max(-limit, min(limit, by + gain * lead_q)))


def _plausible(roll, pitch):
    """A tilt the filter may keep: finite, ``|roll| <= pi``, ``|pitch| <= pi/2``, rad."""
    return abs(roll) <= math.pi and abs(pitch) <= math.pi / 2



class ImuOdometryPairing:
    """Feeds :class:`TiltEstimator` IMU samples with the body acceleration the odometry saw.

    An accelerometer sample is the mean over the interval before its stamp; the odometry's
    acceleration is its velocity change over its latest step. Each sample is paired with the
    step whose end is nearest its stamp: the previous sample when the odometry has not yet run
    on this one's interval (a control step follows the IMU), else this one. Without odometry
    (no wheel velocities) the accelerometer is taken as it is; while the odometry has only one
    step, not at all. A sample without an accelerometer reading, or (once the odometry runs)
    without rates, gives the IMU's orientation and restarts the filter.

    A sample stamped at or before the previous one (a driver repeating a message, two
    samples out of order) is skipped and counted in :attr:`skipped_stamps`: the filter keeps
    its state and the previous estimate is returned. One more than ``max_gap`` behind is a new
    timeline (an IMU restarted): the filter starts over from it.
    """

    def __init__(self, time_constant=5.0):
        self.estimator = TiltEstimator(time_constant=time_constant)
        self._odometry = deque(maxlen=2)     # (stamp ns, body velocity m/s) of its steps
        self.skipped_stamps = 0              #: samples skipped for a repeated or older stamp
        self.reset()

    def reset(self):
        """Forget the filter, the pending sample and the odometry's steps."""
        self.estimator.reset()
        self._stamp_ns = None               # stamp of the sample last fed
        self._pending = None                # (stamp ns, specific force) of that sample
        self._last = None                   # the estimate it gave
        self._bias = None                   # the upstream gyro bias correction then
        self._odometry.clear()

    def odometry_step(self, stamp_ns, linear):
        """One odometry step ended at ``stamp_ns`` with body velocity ``linear`` (m/s)."""
        self._odometry.append((stamp_ns, linear))

    def update(self, stamp_ns, orientation_tilt, gyro, specific_force, gyro_bias=None):
        """Fold in one IMU sample; returns the :class:`TiltEstimate`.

        ``stamp_ns``: its stamp; ``orientation_tilt``: the IMU's own ``(roll, pitch)``, rad;
        ``gyro``: bias-corrected body rates (rad/s) or ``None``; ``specific_force``: the
        accelerometer (m/s^2) or ``None``; ``gyro_bias``: the bias that was subtracted from the
        gyro (rad/s, the odometry's estimate), so that the filter's own bias term follows its
        changes (:meth:`TiltEstimator.rebase_bias`).
        """
        previous = self._stamp_ns
        if previous is not None and stamp_ns <= previous:
            if previous - stamp_ns <= self.estimator.max_gap * 1e9 and self._last is not None:
                self.skipped_stamps += 1
                return self._last
            previous = self._pending = None          # a new timeline
        if gyro_bias is not None:
            if self._bias is not None:
                self.estimator.rebase_bias((gyro_bias[0] - self._bias[0],
                                            gyro_bias[1] - self._bias[1]))
            self._bias = (gyro_bias[0], gyro_bias[1])
        if specific_force is None:
            self.estimator.reset()
            self._stamp_ns = self._pending = None
            self._last = TiltEstimate(float(orientation_tilt[0]), float(orientation_tilt[1]),
                                      'imu')
            return self._last
        self._stamp_ns = stamp_ns
        dt = 0.0 if previous is None else (stamp_ns - previous) / 1e9
        pending, self._pending = self._pending, (stamp_ns, specific_force)
        force, acceleration = specific_force, (0.0, 0.0, 0.0)
        history = self._odometry
        if gyro is not None and len(history) == 2:
            (start, velocity_start), (end, velocity_end) = history
            if pending is not None and abs(end - pending[0]) < abs(end - stamp_ns):
                force = pending[1]
            acceleration = body_acceleration(velocity_end, gyro, velocity_start,
                                             (end - start) / 1e9)
        elif history:
            force = None      # the odometry is starting: its acceleration is not known yet
        self._last = self.estimator.update(dt, orientation_tilt, gyro, force, acceleration)
        return self._last


@dataclass(frozen=True)
class TiltConfig:
    """Where the controller's body roll and pitch come from, and the fused filter's blend."""

    tilt_source: str = setting(
        'fused', "Where body roll and pitch come from: 'fused' (gyro and accelerometer "
        "blended, tilt_estimator: free of the slowly varying bias of an AHRS's orientation, "
        "0.5 deg on a VN-100 class unit) or 'orientation' (the imu's own orientation). "
        "'fused' falls back to the orientation while the imu has no accelerometer reading. "
        "Wrong: 'orientation' with a biased AHRS turns its bias drift into heading error on "
        'obstacles and into height drift in odom.', choices=('fused', 'orientation'))
    tilt_time_constant: float = setting(
        5.0, "Time over which the 'fused' tilt averages the accelerometer, s. Too short: "
        'vibration and accelerations the odometry does not see tilt it; too long: the gyro '
        'bias does (bias x time constant).', unit='s', low=0.1, high=100.0)
    tilt_disagreement_warn: float = setting(
        0.1, "Filtered difference of roll or pitch between two of the imu's tilt sources (the "
        "AHRS orientation, the 'fused' tilt, the accelerometer's gravity direction) above which "
        'a WARN names them, rad: some 11 sigma of a VN-100 class AHRS (0.5 deg static). Too '
        'low warns on the accelerations the odometry does not see.', unit='rad', low=0.01,
        high=1.0)
    tilt_disagreement_stop: float = setting(
        0.3, 'Filtered difference of two tilt sources above which the imu is refused (stop + '
        'ERROR naming them), rad, at least tilt_disagreement_warn. Too high drives on a dead or '
        'offset gyro, or an AHRS that lost its attitude, for seconds.', unit='rad', low=0.02,
        high=1.5)
    tilt_check_time: float = setting(
        0.5, "Time constant of the low-pass on the tilt sources' differences, s: vibration and "
        'single bumps average out. Too long delays the stop on a source gone wrong.', unit='s',
        low=0.02, high=5.0)
    accelerometer_gated_warn_time: float = setting(
        2.0, 'Time the accelerometer may be gated out without a break (|gravity estimate| '
        "not g: saturated, shaken) before a WARN, s; the 'fused' tilt rests on the gyro alone "
        'meanwhile.', unit='s', low=0.1, high=60.0)

    def __post_init__(self):
        check_fields(self)
        if self.tilt_disagreement_stop < self.tilt_disagreement_warn:
            raise ValueError('tilt_disagreement_stop must be at least tilt_disagreement_warn')
