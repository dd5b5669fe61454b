"""Feedforward velocity scaling ``s_comp`` per wheel (paper Alg. 2), robust to sensor noise.

A wheel climbing a slope of angle ``slope`` covers ``r omega dt`` along the surface but only
``r omega dt cos(slope)`` over the ground plane, so it looks slow to the 2D law. Alg. 2 reads the
slope from the rise of the wheel's contact point between control steps::

    slope = asin(dh_wheel / (r omega_wheel dt)),    s_comp = 1 / cos(slope)

Read literally, that differences two noisy heights over a few millimetres of travel: the
contact height comes from the IMU tilt on a lever arm of ~0.5 m, so 0.001-0.005 rad of
orientation noise is 0.5-3 mm of height noise, i.e. slopes of the order of 1 rad per step, and
``1/cos`` turns any zero-mean slope noise into a positive speed bias (``E[1/cos(x)] ~ 1 +
var(x)/2``) that differs from wheel to wheel: a heading random walk. This module estimates the
slope as the derivative of height with respect to travel instead, by least squares over a
travel window (derivation and trade-offs in ``docs/model.md``, "Velocity scaling"):

- each wheel keeps the samples ``(s_i, z_i)`` of its last ``window`` metres of travel ``s``
  (``r |omega| dt`` summed), with ``z`` its contact height above the ground estimate;
- the fitted line ``z = a + m s`` gives ``m = sin(slope)`` (``s`` is measured along the
  surface), with the slope's variance ``var_m = sigma^2 / Sxx`` from the fit's residuals;
- ``m^2`` is unbiased by that variance, ``sin^2 = max(0, m^2 - var_m)`` (on flat ground the fit
  is pure noise and the estimate falls back to 0 about half of the time), then clamped to
  ``sin^2(max_slope)`` and ``s_comp = 1 / sqrt(1 - sin^2)``.

What it gives up: the fit is a weighted average of the terrain slope over the last ``window``
of travel (weights ``6 u (W - u) / W^3``), so it follows a slope change after about ``W / 2``
of travel and fully after ``W``; an obstacle shorter than ``W`` is scaled at a fraction of its
slope. The default ``W = 0.1 m`` is 1/6 of the paper's ramp flank (0.6 m).

``dh_rover`` (the body's own rise, Alg. 2 line 6) is not measured on DuAxel. Heights are taken
above the mean of the two lowest contact points (:func:`ground_heights`): on a one-sided
obstacle those are the flatter side's wheels, on a step under one Axel the other Axel's, which
stay on flat ground. Averaging two contacts halves the reference's noise compared with the
single lowest contact. A wheel dropping into a ditch below all the others is misread as the
others rising; the paper's terrain (flat ground with obstacles on it) has none.

Robustness: no slope is estimated before the window spans half its length (or
``min_travel`` if longer), after a start or a restart. Samples are spaced by travel, not by
time: one per ``window / max_samples`` of rolling (0.2 mm by default), its height the mean of
the steps it spans, so the window holds at most ``max_samples`` samples at any speed and a
creeping wheel (1 mm/s) fits its slope over the same travel as a fast one. A (nearly) still
wheel gets ``s_comp = 1`` and adds no sample: its window stays through a stop, the terrain
under it having not changed, and its slope is there again when it moves off. A reversal
restarts the window once the wheel has rolled back by ``window / 100`` (1 mm; the encoder
noise of a wheel at rest, a random walk of some 0.1 mm over a minute, never does); so does one
step longer than the window (a pause, a time jump). ``dt <= 0`` changes nothing.
"""

import math

import numpy as np

from duaxel_control.compiled import kernel
from duaxel_control.geometry import finite_float, finite_floats


def slope_scale(height_change, travel, max_slope):
    """``s_comp = 1 / cos(asin(dh / travel))`` (Alg. 2 lines 8-9), asin argument clamped.

    The literal one-difference form of Alg. 2, for reference and checking; the estimator
    (:class:`VelocityScaler`) fits a line instead.

    Args:
        height_change: dh of the contact point, m (+ climbing, - descending).
        travel: distance the wheel rolled along the surface, ``r |omega| dt``, m (> 0).
        max_slope: largest slope believed, rad (0 < max_slope < pi/2).

    >>> round(slope_scale(0.5, 1.0, 1.0), 12)        # a 30 degree slope
    1.154700538379
    >>> slope_scale(-0.5, 1.0, 1.0) == slope_scale(0.5, 1.0, 1.0)   # down-slopes too
    True
    >>> round(slope_scale(5.0, 1.0, math.pi / 4), 12)  # noise: clamped to 45 degrees
    1.414213562373
    """
    sine = max(-math.sin(max_slope), min(math.sin(max_slope), height_change / travel))
    return 1.0 / math.sqrt(1.0 - sine * sine)


def ground_heights(contact_z):
    """Contact heights above the mean of the two lowest contacts (the ``dh_rover`` estimate), m.

    >>> [round(h, 12) for h in ground_heights([-0.4, -0.3, -0.4, -0.35])]
    [0.0, 0.1, 0.0, 0.05]
    """
    a, b, c, d = contact_z
    low = sorted((a, b, c, d))
    ground = 0.5 * (low[0] + low[1])
    return (a - ground, b - ground, c - ground, d - ground)


def _fit_sine_squared(n, sx, sxx, sy, syy, sxy):
    """Noise-unbiased ``sin^2(slope)`` of the least-squares line through ``n`` samples.

    From the sums of x, x^2, y, y^2 and x*y (x the travel, y the height, about any origin):
    slope ``m = Sxy / Sxx``, its variance ``var_m = SSE / ((n - 2) Sxx)``, and
    ``max(0, m^2 - var_m)``, since ``E[m^2] = sin^2 + var_m``.

    >>> round(_fit_sine_squared(3, 3.0, 5.0, 1.5, 1.25, 2.5), 12)   # y = x / 2, exact
    0.25
    """
    sxx -= sx * sx / n
    if not sxx > 1e-18:
        return 0.0
    sxy -= sx * sy / n
    syy -= sy * sy / n
    m = sxy / sxx
    residual = syy - m * sxy
    if residual < 0.0:
        residual = 0.0
    sine2 = m * m - residual / ((n - 2) * sxx)
    return sine2 if sine2 > 0.0 else 0.0


# One row of VelocityScaler._state per wheel, floats (the counts are exact in a float): active
# (0: no window yet), direction of travel (+-1), s the travel at the latest sample since the
# window started (m), (s0, z0) the origin of the sums, n and the sums of x, x^2, y, y^2, x y
# (x = s - s0, y = z - z0), the travel and the height sum and the count of the steps rolled
# since the latest sample, the net travel the other way, the window's s_comp, its latest fitted
# sin(slope), and the ring index of its oldest sample.
(_ACTIVE, _HEADING, _S, _S0, _Z0, _N, _SX, _SXX, _SY, _SYY, _SXY, _PENDING, _PENDING_Z,
 _PENDING_STEPS, _BACK, _SCALE, _SINE, _OLDEST) = range(18)
_STATE_FIELDS = 18
# A scaler's constants, in VelocityScaler._params.
(_WINDOW, _STILL, _MIN_SPAN, _MAX_SAMPLES, _MAX_SINE2, _MAX_SCALE, _SPACING, _REVERSAL,
 _REBASE, _RADIUS) = range(10)


@kernel('void(float64[:, ::1], float64[:, :, ::1], int64, float64, float64)')
def _start_window(state, samples, k, direction, z):
    """Wheel k's window afresh: one sample ``(0, z, 0, 0)`` at height z, moving ``direction``."""
    sine = state[k, _SINE]
    for field in range(_STATE_FIELDS):
        state[k, field] = 0.0
    state[k, _ACTIVE] = 1.0
    state[k, _HEADING] = direction
    state[k, _Z0] = z
    state[k, _N] = 1.0
    state[k, _SCALE] = 1.0
    state[k, _SINE] = sine
    samples[k, 0, 0] = 0.0
    samples[k, 0, 1] = z
    samples[k, 0, 2] = 0.0
    samples[k, 0, 3] = 0.0


@kernel('UniTuple(float64, 8)(float64[:, ::1], float64[:, :, ::1], float64[::1], float64, '
        'float64, float64, float64, float64, float64, float64, float64, float64)')
def advance_windows(state, samples, params, z0, z1, z2, z3, w0, w1, w2, w3, dt):
    """One step of the four wheels' windows (:meth:`VelocityScaler.advance_heights`, dt > 0).

    ``state`` (4 x ``_STATE_FIELDS``) and ``samples`` (4 x capacity x ``(s, z, x, y)``, a ring
    from ``state[k, _OLDEST]``) change in place. Returns the four ``s_comp`` of this step and
    the four latest fitted ``sin(slope)``. Other kernels step a scaler's windows
    (:attr:`VelocityScaler.windows`) by calling it within their own step.
    """
    window, still, min_span = params[_WINDOW], params[_STILL], params[_MIN_SPAN]
    max_samples, max_sine2, max_scale = params[_MAX_SAMPLES], params[_MAX_SINE2], params[_MAX_SCALE]
    spacing, reversal, rebase = params[_SPACING], params[_REVERSAL], params[_REBASE]
    roll_per_speed = params[_RADIUS] * dt   # m of travel per rad/s of wheel speed
    capacity = samples.shape[1]
    heights, speeds = (z0, z1, z2, z3), (w0, w1, w2, w3)
    scales = [1.0, 1.0, 1.0, 1.0]
    for k in range(4):
        speed, z = speeds[k], heights[k]
        if -still < speed < still:
            continue
        if speed > 0.0:
            direction, travel = 1.0, roll_per_speed * speed
        else:
            direction, travel = -1.0, roll_per_speed * -speed
        row = state[k]
        if row[_ACTIVE] == 0.0 or not travel <= window:
            _start_window(state, samples, k, direction, z)
            continue
        back = row[_BACK]
        if row[_HEADING] != direction:
            # Rolling back: a reversal once it has gone on for long enough.
            back += travel
            if back > reversal:
                _start_window(state, samples, k, direction, z)
            else:
                row[_BACK] = back
            continue
        if back > 0.0:
            back -= travel
            if not back > 0.0:
                back = 0.0
        # The steps since the latest sample, until they span one spacing.
        gap = row[_PENDING] + travel
        if gap < spacing:
            row[_PENDING] = gap
            row[_PENDING_Z] = row[_PENDING_Z] + z
            row[_PENDING_STEPS] = row[_PENDING_STEPS] + 1.0
            row[_BACK] = back
            scales[k] = row[_SCALE]
            continue
        if row[_PENDING_STEPS] != 0.0:
            z = (row[_PENDING_Z] + z) / (row[_PENDING_STEPS] + 1.0)
        s, s0, z0_ = row[_S] + gap, row[_S0], row[_Z0]
        n, oldest = row[_N], int(row[_OLDEST])
        x, y = s - s0, z - z0_
        latest = samples[k, (oldest + int(n)) % capacity]
        latest[0], latest[1], latest[2], latest[3] = s, z, x, y
        sx = row[_SX] + x
        sxx = row[_SXX] + x * x
        sy = row[_SY] + y
        syy = row[_SYY] + y * y
        sxy = row[_SXY] + x * y
        n += 1.0
        span = s - samples[k, oldest, 0]      # the window's travel, oldest to latest
        while n > 3.0 and (span > window or n > max_samples):
            x, y = samples[k, oldest, 2], samples[k, oldest, 3]
            sx -= x
            sxx -= x * x
            sy -= y
            syy -= y * y
            sxy -= x * y
            n -= 1.0
            oldest = (oldest + 1) % capacity
            span = s - samples[k, oldest, 0]
        if s - s0 > rebase:
            # Move the origin to the oldest sample and re-sum: the sums stay small and the
            # rounding of the running additions and removals does not pile up.
            s0, z0_ = samples[k, oldest, 0], samples[k, oldest, 1]
            sx = sxx = sy = syy = sxy = 0.0
            for i in range(int(n)):
                sample = samples[k, (oldest + i) % capacity]
                x, y = sample[0] - s0, sample[1] - z0_
                sample[2], sample[3] = x, y
                sx += x
                sxx += x * x
                sy += y
                syy += y * y
                sxy += x * y
        scale = 1.0
        if n >= 3.0 and span >= min_span:
            # _fit_sine_squared(n, sx, sxx, sy, syy, sxy), inline: the same operations.
            fit_xx = sxx - sx * sx / n
            if fit_xx > 1e-18:
                fit_xy = sxy - sx * sy / n
                m = fit_xy / fit_xx
                row[_SINE] = m
                residual = syy - sy * sy / n - m * fit_xy
                if residual < 0.0:
                    residual = 0.0
                sine2 = m * m - residual / ((n - 2.0) * fit_xx)
                if sine2 > 0.0:
                    scale = 1.0 / math.sqrt(1.0 - sine2) if sine2 < max_sine2 else max_scale
                    scales[k] = scale
        row[_S], row[_S0], row[_Z0], row[_N], row[_OLDEST] = s, s0, z0_, n, float(oldest)
        row[_SX], row[_SXX], row[_SY], row[_SYY], row[_SXY] = sx, sxx, sy, syy, sxy
        row[_PENDING] = row[_PENDING_Z] = row[_PENDING_STEPS] = 0.0
        row[_BACK], row[_SCALE] = back, scale
    return (scales[0], scales[1], scales[2], scales[3],
            state[0, _SINE], state[1, _SINE], state[2, _SINE], state[3, _SINE])


class VelocityScaler:
    """Per-wheel Alg. 2 estimator: ``s_comp`` from a height-vs-travel fit over a window.

    Args:
        wheel_radius: r, m.
        max_slope: clamp of the slope, rad; ``s_comp <= 1/cos(max_slope)``.
        min_travel: travel the window must span before a slope is estimated, m; at least half
            the window is required anyway (a fit over fewer samples is mostly noise).
        window: travel over which the slope is fitted, m (> 0).
        still_speed: below this |omega| (rad/s) a wheel counts as still.
        max_samples: samples kept per wheel at most (>= 3).

    Climbing a 10% ramp at 0.1 m/s gives the textbook scale:

    >>> scaler = VelocityScaler(0.25, min_travel=0.0, window=0.004)
    >>> slope = math.atan(0.1)
    >>> for k in range(3):                            # 0.002 m of travel per 0.02 s step
    ...     s = scaler.update([0, 0, 0, 0.002 * k * math.sin(slope)], [0.4] * 4, 0.02)
    >>> round(s[3] - 1 / math.cos(slope), 12), s[0]
    (0.0, 1.0)
    """

    def __init__(self, wheel_radius, *, max_slope=0.6, min_travel=0.005, window=0.1,
                 still_speed=1e-3, max_samples=500):
        if not (math.isfinite(wheel_radius) and wheel_radius > 0):
            raise ValueError(f'wheel_radius must be a positive length, got {wheel_radius!r}')
        if not 0.0 < max_slope < math.pi / 2:
            raise ValueError(f'max_slope must be in (0, pi/2) rad, got {max_slope!r}')
        if not (math.isfinite(min_travel) and min_travel >= 0):
            raise ValueError(f'min_travel must be >= 0 m, got {min_travel!r}')
        if not (math.isfinite(window) and window > 0):
            raise ValueError(f'window must be > 0 m, got {window!r}')
        if not (math.isfinite(still_speed) and still_speed >= 0):
            raise ValueError(f'still_speed must be >= 0 rad/s, got {still_speed!r}')
        if not max_samples >= 3:
            raise ValueError(f'max_samples must be >= 3, got {max_samples!r}')
        self.wheel_radius = wheel_radius
        self.max_slope = max_slope
        self.min_travel = min_travel
        self.window = window
        self.still_speed = still_speed
        self.max_samples = int(max_samples)
        self._max_sine2 = math.sin(max_slope) ** 2
        # The cap 1/cos(max_slope), taken from the cosine itself: near pi/2, 1 - sin^2
        # rounds to 0 while cos does not.
        self._max_scale = 1.0 / math.cos(max_slope)
        self._min_span = max(min_travel, 0.5 * window)
        self._spacing = window / self.max_samples
        self._reversal = 0.01 * window
        self._rebase = 8.0 * window          # travel past the origin that re-sums
        self._params = np.array([window, still_speed, self._min_span, self.max_samples,
                                 self._max_sine2, self._max_scale, self._spacing,
                                 self._reversal, self._rebase, wheel_radius])
        # The four windows (``advance_windows``): a row of floats each, and a ring of samples
        # ``(s, z, s - s0, z - z0)`` (what the sums took in, taken out as it is when the sample
        # leaves), one more than the window keeps (a sample joins before the oldest leave).
        self._state = np.zeros((4, _STATE_FIELDS))
        self._samples = np.zeros((4, self.max_samples + 1, 4))
        self.reset()

    def reset(self):
        """Forget every window (after a pause, a time jump, or re-enabling)."""
        self._state[:] = 0.0
        self.scales = (1.0, 1.0, 1.0, 1.0)
        #: each wheel's fitted ``m = sin(slope)`` (signed, + climbing; 0 before a fit)
        self.slope_sines = (0.0, 0.0, 0.0, 0.0)

    @property
    def windows(self):
        """The windows' arrays ``(state, samples, params)``, for :func:`advance_windows`.

        A kernel stepping them itself takes the scales and sines from that function's result;
        :attr:`scales` and :attr:`slope_sines` are those of this object's own last step.
        """
        return self._state, self._samples, self._params

    def window_sizes(self):
        """Samples in each wheel's window (0 if none), order ``[RL, RR, FL, FR]``."""
        return tuple(int(row[_N]) if row[_ACTIVE] else 0 for row in self._state)

    def update(self, contact_z, wheel_speeds, dt):
        """Advance one control step; returns ``s_comp`` of the four wheels.

        Args:
            contact_z: contact point heights in {W} (e.g. ``kinematics.contact_heights``), m,
                order ``[RL, RR, FL, FR]``; only their changes and differences matter.
            wheel_speeds: omega of each wheel, rad/s (measured, or the last command).
            dt: time since the previous update, s. ``dt <= 0`` (a repeated or backwards clock)
                changes nothing and returns the previous scales.
        """
        return self.advance(finite_floats('contact_z', contact_z),
                            finite_floats('wheel_speeds', wheel_speeds), finite_float('dt', dt))

    def advance(self, contact_z, wheel_speeds, dt):
        """:meth:`update` for inputs already known to be finite floats (the controller's path)."""
        if dt <= 0.0:
            return self.scales
        # ground_heights(contact_z), inline (this runs twice per control step: the
        # controller's and the odometry's).
        a, b, c, d = contact_z
        low = sorted((a, b, c, d))
        ground = 0.5 * (low[0] + low[1])
        return self.advance_heights((a - ground, b - ground, c - ground, d - ground),
                                    wheel_speeds, dt)

    def advance_heights(self, heights, wheel_speeds, dt):
        """:meth:`advance` for heights already taken from a ground reference of the caller's.

        ``heights`` (m, order ``[RL, RR, FL, FR]``) are fitted against each wheel's travel as
        they are; e.g. the terrain model's heights along each wheel's own Axel normal
        (:mod:`~duaxel_control.terrain_model`). Finite floats, unchecked.
        """
        if dt <= 0.0:
            return self.scales
        z0, z1, z2, z3 = heights
        w0, w1, w2, w3 = wheel_speeds
        fitted = advance_windows(self._state, self._samples, self._params, z0, z1, z2, z3,
                                 w0, w1, w2, w3, dt)
        self.scales, self.slope_sines = fitted[:4], fitted[4:]
        return self.scales
