"""The gyro's bias: start-up calibration, zero-velocity updates, yaw tracking that slip cannot drag.

No ROS. :class:`Odometry3D <duaxel_control.odometry.Odometry3D>` owns one :class:`GyroBias` and
subtracts its estimate ``b_g`` from the gyro; the figures come from
:class:`~duaxel_control.odometry.OdometryConfig` (a VN-100 class MEMS gyro by default). What it
does, per sample (``docs/odometry.md``, "Gyro bias"):

1. **Stillness.** A sample is still when the wheels and joints are (the odometry's kinematic
   test) *and* the gyro and the accelerometer agree with the mean of the current still window:
   per axis ``|x - mean| <= K sigma sqrt(1 + 1/n)`` with ``sigma`` the sensor's white noise per
   sample (``gyro_white_noise``, ``accelerometer_white_noise``), ``n`` the samples in the window
   and ``K =`` :data:`STILL_SIGMAS`; and the gyro reads no more than ``K sigma`` plus what the
   bias can be: ``gyro_turn_on_bias`` before the calibration, ``K_b sqrt 2 sigma_b`` from the
   estimate after it. A hand on the rover (a nudge, a lift) moves the gyro or the tilt far
   beyond that while the wheels stay still. At the end of a calibration window the means of its
   two halves must agree too, within ``K sigma sqrt(4 / n)`` (a slow tilt, a turn speeding
   up). A rotation slower than the turn-on bias and steady for the whole window cannot be told
   from a bias by any test on the gyro: the wheels and the accelerometer must show it.
2. **Start-up calibration.** The bias is the mean of the first still window of
   ``gyro_bias_time`` seconds (all three axes). A sample that is not still discards the window
   and says so (``moved during calibration: restarting``); until a window completes,
   :attr:`GyroBias.calibrated` is false, and the controller holds the wheels.
3. **Zero-velocity updates.** At every later standstill the bias follows the gyro, each still
   sample with gain ``dt / gyro_bias_time``, committed :data:`COMMIT_DELAY` seconds late: a
   disturbance (or the wheels moving off) drops the samples not yet committed, where its
   onset below the test's threshold lies. The estimate (here and in step 2) is kept within
   the datasheet's ``+-gyro_turn_on_bias`` per axis: an offset that creeps up by less than the
   still test's band per sample is followed no farther.
4. **Yaw tracking while driving (the odometry's step 2b).** The odometry hands in ``e = g_z -
   omega_kin,z`` each driving step: the bias left in the gyro's z rate plus the error of the
   wheels' own yaw rate (slip, and the contact model on uneven ground). Its integral is the
   divergence of the gyro's heading from the wheels'. A bias error makes it grow steadily, at a
   rate the gyro's stability bounds; the wheels on rough ground make it wander, back and forth
   within a degree or so; a slip that lasts (a skid in a steady turn, a wheel
   spinning on loose ground) makes it grow at the slip's rate, far faster than any bias. So
   the disagreement is averaged over windows of :data:`TRACKING_WINDOW` (10 s) of driving. A
   window whose mean ``m`` puts the bias, ``b_z + m``, within::

       |b - b_0| <= K_b sqrt(s_0^2 + 2 sigma_b^2 (1 - exp(-(t - t_0) / tau)))

   of the latest zero-velocity estimate ``b_0`` (made at ``t_0``, with the variance ``s_0^2``
   it left; ``sigma_b`` the in-run stability ``gyro_bias_stability``, ``tau`` the correlation
   time ``gyro_bias_tracking_time``, ``K_b =`` :data:`BIAS_SIGMAS`) counts at once. Another
   counts only once the mean over it and the windows after it, over :data:`TRACKING_HORIZON`
   (30 s), lies within that bound widened by the wheels' heading wander ``H / T_h`` (``H =``
   :data:`HEADING_WANDER`); otherwise it is refused (slip, not bias). A window that counts is a
   measurement of the bias left, of the variance its 1 s parts scatter by (at least the gyro's
   white noise over its samples): the Kalman gain against the estimate's own variance (the
   calibration's, growing as the bias wanders, ``2 sigma_b^2 / tau`` per second) weighs it,
   so a clean drive on flat ground corrects the bias within seconds and rough ground's
   windows move it little. ``b_z`` is kept within the bound. So a lasting slip whose yaw-rate
   error exceeds the widened bound (some 8e-4 rad/s: 0.5 % of a 0.15 rad/s turn) never reaches
   the bias, not even its first seconds; a smaller one can move the bias by at most the bound,
   the bias's own possible excursion.
"""

from collections import deque
import math
from typing import NamedTuple

#: Still-test threshold, in standard deviations of the sensor's white noise. Six: a false
#: restart of a Gaussian sensor's 10 s calibration once in some 10^5 (6 axes, 500 samples).
STILL_SIGMAS = 6.0
#: Bound of the yaw tracking, in standard deviations of the bias's possible excursion.
BIAS_SIGMAS = 3.0
#: Zero-velocity samples are folded into the bias this late (s), so that a disturbance, or the
#: wheels moving off, found now drops the samples of its onset.
COMMIT_DELAY = 0.5
#: Driving time of one window of the yaw tracking's disagreement (s).
TRACKING_WINDOW = 10.0
#: A window whose wheels agree to within this RMS slip residual (m/s, the odometry's step 3:
#: some five times the encoders' own on level ground) is clean: its wheels measure the yaw
#: rate to their noise, and it counts at once if it could be a bias.
CLEAN_RESIDUAL = 1e-3
#: Driving time of the parts whose scatter gives a window's noise (s).
TRACKING_PART = 1.0
#: Driving time over which a window is judged (s): the mean of its disagreement and the
#: next windows'. Long enough that the wheels' wander on rough ground averages down, short
#: enough that a bias that moved is followed on a drive of a few minutes.
TRACKING_HORIZON = 30.0
#: How far the wheels' heading may wander from the gyro's over :data:`TRACKING_HORIZON` on
#: rough ground without slip that lasts, rad (1.1 deg: the wheels alone lose 0.7-1.1 deg over
#: rough_course's 140 s).
HEADING_WANDER = 0.02
#: The restart message stays this long after a disturbance (s), long enough to reach
#: ``/diagnostics`` at its rate.
RESTART_MESSAGE_TIME = 1.0


class CalibrationStatus(NamedTuple):
    """Where the start-up calibration stands, for the controller and ``/diagnostics``."""

    state: str          #: 'calibrating' | 'restarting' | 'calibrated'
    message: str        #: what a person reads, e.g. 'calibrating gyro: keep still, 6 s left'
    remaining: float    #: s of still samples still needed (0 once calibrated)
    restarts: int       #: windows discarded because the rover moved

    @property
    def calibrated(self):
        """True once a still window has given the bias."""
        return self.state == 'calibrated'


class _StillWindow:
    """Running means of the gyro and the accelerometer over one still window (step 1)."""

    def __init__(self, gyro_sigma, accel_sigma):
        self.set_sigmas(gyro_sigma, accel_sigma)
        self.clear()

    def set_sigmas(self, gyro_sigma, accel_sigma):
        """The white noise per sample the tests judge by, rad/s and m/s^2."""
        self._gyro_sigma = gyro_sigma
        self._accel_sigma = accel_sigma
        self._gyro_limit = STILL_SIGMAS * gyro_sigma

    def clear(self):
        self.n = 0
        self.duration = 0.0
        self.gyro = [0.0, 0.0, 0.0]          # running means
        self.accel = None
        # By half of the window: samples, samples with an accelerometer reading, sums.
        self.halves = [[0, 0, [0.0] * 6], [0, 0, [0.0] * 6]]

    def consistent(self, gyro, accel, bias, bias_bound):
        """True if the sample agrees with the window's mean, and the gyro with ``bias``.

        ``bias_bound``: how far (rad/s) the bias can be from ``bias``: beyond that and the
        sensor's noise, the gyro reads a rotation (the wheels still, the rover carried).
        """
        limit = self._gyro_limit + bias_bound
        if (abs(gyro[0] - bias[0]) > limit or abs(gyro[1] - bias[1]) > limit
                or abs(gyro[2] - bias[2]) > limit):
            return False
        n = self.n
        if n == 0:
            return True
        scale = STILL_SIGMAS * math.sqrt(1.0 + 1.0 / n)
        limit = scale * self._gyro_sigma
        mean = self.gyro
        if (abs(gyro[0] - mean[0]) > limit or abs(gyro[1] - mean[1]) > limit
                or abs(gyro[2] - mean[2]) > limit):
            return False
        if accel is not None and self.accel is not None:
            limit = scale * self._accel_sigma
            mean = self.accel
            if (abs(accel[0] - mean[0]) > limit or abs(accel[1] - mean[1]) > limit
                    or abs(accel[2] - mean[2]) > limit):
                return False
        return True

    def add(self, dt, gyro, accel, half):
        """Fold the sample into the means; ``half`` (0 or 1) is its half of the window."""
        self.n += 1
        self.duration += dt
        gain = 1.0 / self.n
        mean = self.gyro
        mean[0] += gain * (gyro[0] - mean[0])
        mean[1] += gain * (gyro[1] - mean[1])
        mean[2] += gain * (gyro[2] - mean[2])
        if accel is not None:
            if self.accel is None:
                self.accel = list(accel)
            else:
                mean = self.accel
                mean[0] += gain * (accel[0] - mean[0])
                mean[1] += gain * (accel[1] - mean[1])
                mean[2] += gain * (accel[2] - mean[2])
        counts = self.halves[half]
        counts[0] += 1
        sums = counts[2]
        sums[0] += gyro[0]
        sums[1] += gyro[1]
        sums[2] += gyro[2]
        if accel is not None:
            counts[1] += 1
            sums[3] += accel[0]
            sums[4] += accel[1]
            sums[5] += accel[2]

    def halves_agree(self):
        """The means of the two halves agree within ``K sigma sqrt(1/n_1 + 1/n_2)``."""
        (n1, a1, first), (n2, a2, second) = self.halves
        for axes, sigma, c1, c2 in ((range(3), self._gyro_sigma, n1, n2),
                                    (range(3, 6), self._accel_sigma, a1, a2)):
            if c1 == 0 or c2 == 0:
                continue
            limit = STILL_SIGMAS * math.sqrt(1.0 / c1 + 1.0 / c2) * sigma
            for axis in axes:
                if abs(first[axis] / c1 - second[axis] / c2) > limit:
                    return False
        return True


class GyroBias:
    """The bias estimate of one gyro (module docstring, steps 1-4).

    Args:
        config: :class:`~duaxel_control.odometry.OdometryConfig` (its ``gyro_white_noise``,
            ``accelerometer_white_noise``, ``gyro_bias_stability``, ``gyro_bias_time``,
            ``gyro_bias_tracking_time`` and ``startup_calibration``).

    Ten still seconds of a gyro reading its bias calibrate it:

    >>> from duaxel_control.odometry import OdometryConfig
    >>> bias = GyroBias(OdometryConfig())
    >>> bias.calibration.message
    'calibrating gyro: keep still, 10 s left'
    >>> for _ in range(500):
    ...     standing = bias.update(0.02, True, (1e-3, 0.0, -2e-3), (0.0, 0.0, 9.8))
    >>> bias.calibration.message, [round(b, 12) for b in bias.bias]
    ('gyro calibrated', [0.001, 0.0, -0.002])
    """

    def __init__(self, config):
        self._window_time = float(config.gyro_bias_time)
        self._tracking_time = float(config.gyro_bias_tracking_time)
        self._white = float(config.gyro_white_noise)
        self._stability = float(config.gyro_bias_stability)
        self._turn_on_bias = float(config.gyro_turn_on_bias)
        self._window = _StillWindow(config.gyro_white_noise, config.accelerometer_white_noise)
        self._model_sigmas = (self._white, float(config.accelerometer_white_noise))
        self._sigmas = self._model_sigmas     # the still test's, raised by the IMU's own figures
        self.bias = (0.0, 0.0, 0.0)
        # No standstill learning at all with an infinite window: then nothing to calibrate.
        self._calibrated = not (config.startup_calibration and math.isfinite(self._window_time))
        self._restarts = 0
        self._restarted_at = None
        self._time = 0.0
        self._pending = deque()               # (dt, gyro) of zero-velocity samples not folded in
        self._pending_time = 0.0
        # The tracking's reference: the bias of the latest zero-velocity update, when it was
        # made and the variance it left (step 4); the window of driving disagreements.
        self._reference = 0.0
        # Without a calibration the bias is believed removed to the gyro's stability.
        self._reference_variance = self._stability ** 2
        self._since_reference = 0.0
        self._track_sum = 0.0
        self._track_time = 0.0
        self._track_count = 0                 # steps in the current window
        self._track_misfit = 0.0              # its integral of residual^2, (m/s)^2 s
        self._track_turn = 0.0                # its integral of |yaw rate|, rad
        self._track_share = 0.0               # its seconds of the gyro's z in the heading
        self._scale_noise = float(config.wheel_scale_noise)
        self._part_sum = self._part_time = 0.0
        self._parts = []                      # means of the current window's parts, rad/s
        self._windows = deque()               # [mean, duration, noise, judged] of 30 s
        self._walk = 2.0 * self._stability ** 2 / self._tracking_time   # (rad/s)^2 per s
        self._variance = self._reference_variance   # of the z bias estimate's error
        #: rad the odometry should take off its heading: what a bias error found from a clean
        #: window turned it by over that window (it zeroes this as it applies it).
        self.heading_correction = 0.0
        #: The windows folded in since the odometry last read them, ``(gain, heading_time)``
        #: each: the z bias error became ``(1 - gain)`` of itself plus ``gain`` times the
        #: window's noise, and ``heading_time`` s of it were taken off the heading (the
        #: odometry's covariance follows; it clears this as it applies them).
        self.measurements = []
        #: True while a still window is open (:meth:`update` must see the next sample even
        #: if the wheels move: that ends the window).
        self.watching = False
        self.windows_refused = 0              #: driving windows taken for slip (step 4)
        self.windows_accepted = 0

    def sensor_noise(self, gyro_variance, accel_variance):
        """The IMU's own noise figures: its message's covariance diagonals, (rad/s)^2, (m/s^2)^2.

        The still test (step 1) judges by the larger of each and the model's white noise, so
        an IMU noisier than the model (a cheaper unit, a vibrating mount) still calibrates;
        a driver's covariance also carries its bias, which only widens the test a little. 0,
        negative (unknown, ROS's -1) or non-finite figures leave the model's.
        """
        model_gyro, model_accel = self._model_sigmas
        gyro = math.sqrt(gyro_variance) if 0.0 < gyro_variance < math.inf else 0.0
        accel = math.sqrt(accel_variance) if 0.0 < accel_variance < math.inf else 0.0
        sigmas = (max(model_gyro, gyro), max(model_accel, accel))
        if sigmas != self._sigmas:
            self._sigmas = sigmas
            self._window.set_sigmas(*sigmas)

    @property
    def calibrated(self):
        """True once the start-up calibration is done (or it is switched off)."""
        return self._calibrated

    @property
    def calibration(self):
        """The :class:`CalibrationStatus` now."""
        if self._calibrated:
            return CalibrationStatus('calibrated', 'gyro calibrated', 0.0, self._restarts)
        remaining = max(0.0, self._window_time - self._window.duration)
        if (self._restarted_at is not None
                and self._time - self._restarted_at < RESTART_MESSAGE_TIME):
            return CalibrationStatus('restarting', 'moved during calibration: restarting',
                                     self._window_time, self._restarts)
        return CalibrationStatus('calibrating', 'calibrating gyro: keep still, '
                                 f'{math.ceil(remaining - 1e-9):.0f} s left', remaining,
                                 self._restarts)

    @property
    def z_variance(self):
        """Variance of the z bias estimate's error now, (rad/s)^2 (step 4's Kalman variance)."""
        return self._variance

    @property
    def tracking_bound(self):
        """Half-width of the band the z bias is kept in around ``b_0`` (step 4), rad/s."""
        variance = self._reference_variance + 2.0 * self._stability ** 2 * (
            1.0 - math.exp(-self._since_reference / self._tracking_time))
        return BIAS_SIGMAS * math.sqrt(variance)

    def update(self, dt, kinematic_still, gyro, specific_force=None):
        """One sample; returns True if the rover stands (the gyro then reads its bias alone).

        ``kinematic_still``: the wheels and joints did not move this step; ``gyro``: the raw
        body rates (rad/s); ``specific_force``: the accelerometer (m/s^2) or ``None``.
        """
        self._time += dt
        window = self._window
        if not (kinematic_still and dt > 0.0):
            if window.n:
                self._end_window(disturbed=not self._calibrated)
            return False
        bound = (self._turn_on_bias if not self._calibrated
                 else BIAS_SIGMAS * math.sqrt(2.0) * self._stability)
        if not window.consistent(gyro, specific_force, self.bias, bound):
            self._end_window(disturbed=True)
            return False
        self.watching = True
        if self._calibrated:
            window.add(dt, gyro, specific_force, 0)
            self._zero_velocity_update(dt, gyro)
            return True
        half = 0 if window.duration < self._window_time / 2 else 1
        window.add(dt, gyro, specific_force, half)
        if window.duration >= self._window_time - 1e-9:
            if window.halves_agree():
                self.bias = self._bounded(window.gyro)
                self._calibrated = True
                self._set_reference(self._white ** 2 / window.n)
                window.clear()
                self.watching = False
            else:
                self._end_window(disturbed=True)
                return False
        return True

    def track(self, dt, excess_z, residual=0.0, yaw_rate=0.0, heading_share=1.0):
        """Step 4: one driving step's ``g_z - omega_kin,z`` (rad/s), over ``dt`` s.

        ``residual``: the odometry's slip indicator that step (m/s); ``yaw_rate``: the body's
        yaw rate (rad/s): they say how far the wheels' own yaw rate can be trusted.
        ``heading_share``: the share of the gyro's z rate in the heading that step (1: all of
        it; less where the odometry fuses it with the wheels'), which the heading correction
        of a clean window counts.
        """
        if not self._calibrated or not math.isfinite(self._tracking_time):
            return
        self._since_reference += dt
        self._variance += self._walk * dt            # the bias wanders while nothing says
        self._track_sum += excess_z * dt
        self._track_time += dt
        self._track_count += 1
        self._track_misfit += residual * residual * dt
        self._track_turn += abs(yaw_rate) * dt
        self._track_share += heading_share * dt
        self._part_sum += excess_z * dt
        self._part_time += dt
        if self._part_time >= TRACKING_PART - 1e-9:
            self._parts.append(self._part_sum / self._part_time)
            self._part_sum = self._part_time = 0.0
        if self._track_time < TRACKING_WINDOW - 1e-9:
            return
        windows = self._windows
        duration = self._track_time
        clean = self._track_misfit / duration <= CLEAN_RESIDUAL ** 2
        # mean, duration, noise (a clean window's; None: the wheels wander), judged
        noise = (self._window_noise(self._track_turn / duration) if clean else None)
        window = [self._track_sum / duration, duration, noise, False]
        windows.append(window)
        heading_time, self._track_share = self._track_share, 0.0
        self._track_sum = self._track_time = self._track_misfit = self._track_turn = 0.0
        self._track_count = 0
        self._parts.clear()
        bound = self.tracking_bound
        if clean and abs(self.bias[2] + window[0] - self._reference) <= bound:
            # Clean, and a bias on its own: at once; the heading the bias error turned over
            # the window (through the gyro's share of it) is taken back too (the wheels
            # measured it).
            before = self.bias[2]
            self._accept(window, bound, heading_time)
            self.heading_correction -= (self.bias[2] - before) * heading_time
        span = sum(w[1] for w in windows)
        while span >= TRACKING_HORIZON - 1e-9:
            mean = sum(w[0] * w[1] for w in windows) / span
            head = windows.popleft()
            span -= head[1]
            if head[3]:
                continue
            if abs(self.bias[2] + mean - self._reference) > bound + HEADING_WANDER / (
                    span + head[1]):
                self.windows_refused += 1
            else:
                self._accept(head, bound)

    def _accept(self, window, bound, heading_time=0.0):
        """Fold one window in: a measurement of the bias left, of variance ``window[2]``.

        A window whose wheels wander (``None``) moves the bias by ``W / tau`` of its mean, a
        first-order average over ``tau``; a clean one by the Kalman gain against the bias
        estimate's own variance, if that is more. ``heading_time``: the seconds of the bias
        change the heading is corrected by (:attr:`measurements`).
        """
        self.windows_accepted += 1
        window[3] = True
        bx, by, bz = self.bias
        gain = window[1] / self._tracking_time
        if window[2] is not None:
            gain = max(gain, self._variance / (self._variance + window[2]))
        moved = min(self._reference + bound, max(self._reference - bound,
                                                  bz + gain * window[0])) - bz
        self._variance *= 1.0 - gain
        self.measurements.append((gain, heading_time))
        self.bias = self._bounded((bx, by, bz + moved))
        # The windows still waiting measured their disagreement against the bias before.
        for other in self._windows:
            other[0] -= moved

    def _window_noise(self, turn_rate):
        """Variance of a clean window's mean disagreement, (rad/s)^2.

        The means of its :data:`TRACKING_PART` parts scatter by what the wheels' yaw rate and
        the gyro's noise do within the window: their variance over their count is the mean's,
        at least the gyro's white noise over the window's samples; and the wheels' scale,
        known to ``wheel_scale_noise``, errs by that much of the mean turn rate.
        """
        parts = self._parts
        count = len(parts)
        noise = self._white ** 2 / max(1, self._track_count)
        if count >= 2:
            average = sum(parts) / count
            noise = max(noise, sum((p - average) ** 2 for p in parts) / (count - 1) / count)
        return noise + (self._scale_noise * turn_rate) ** 2

    def _zero_velocity_update(self, dt, gyro):
        """Step 3: queue the sample; fold in those older than :data:`COMMIT_DELAY`."""
        pending = self._pending
        pending.append((dt, gyro))
        self._pending_time += dt
        while pending and self._pending_time - pending[0][0] >= COMMIT_DELAY:
            old_dt, old = pending.popleft()
            self._pending_time -= old_dt
            gain = min(1.0, old_dt / self._window_time)
            bx, by, bz = self.bias
            self.bias = self._bounded((bx + gain * (old[0] - bx), by + gain * (old[1] - by),
                                       bz + gain * (old[2] - bz)))
            # The z variance after the sample (white noise of the reading, gain k):
            # (1 - k)^2 s^2 + k^2 N^2, from the variance the drive since the last update added.
            variance = (self._reference_variance + 2.0 * self._stability ** 2 * (
                1.0 - math.exp(-self._since_reference / self._tracking_time)))
            self._set_reference((1.0 - gain) ** 2 * variance
                                + gain ** 2 * self._white ** 2)

    def _bounded(self, bias):
        """``bias`` with each axis within the datasheet's ``+-gyro_turn_on_bias``.

        No gyro of the class has a larger bias; a still gyro that reads more (an offset a
        fault put there, creeping by less than the still test's band each sample) is not
        learnt beyond it.
        """
        limit = self._turn_on_bias
        return tuple(max(-limit, min(limit, float(b))) for b in bias)

    def _set_reference(self, variance):
        self._reference = self.bias[2]
        self._reference_variance = self._variance = variance
        self._since_reference = 0.0
        self._track_sum = self._track_time = self._track_misfit = self._track_turn = 0.0
        self._track_share = 0.0
        self._track_count = 0
        self._part_sum = self._part_time = 0.0
        self._parts.clear()
        self._windows.clear()

    def _end_window(self, disturbed):
        """The still window ends: the rover moved off (or was moved, ``disturbed``)."""
        self._window.clear()
        self.watching = False
        self._pending.clear()
        self._pending_time = 0.0
        if disturbed and not self._calibrated:
            self._restarts += 1
            self._restarted_at = self._time
