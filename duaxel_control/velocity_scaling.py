"""Feedforward velocity scaling ``s_comp`` per wheel (paper Alg. 2).

A wheel climbing a slope of angle ``slope`` covers ``r omega dt`` along the surface but only
``r omega dt cos(slope)`` over the ground plane, so it looks slow to the 2D law. Alg. 2 reads the
slope from the rise of the wheel's contact point between control steps::

    slope = asin(dh_wheel / (r omega_wheel dt)),    s_comp = 1 / cos(slope)

``dh_wheel`` is the change of the contact point's height in {W}, corrected by the body's own
height change ``dh_rover`` (Alg. 2 line 6). DuAxel does not measure ``dh_rover``; the project
estimates it from the model by taking the lowest contact point to be on the ground: on a
one-sided obstacle those are the flatter side's wheels, which stay on flat ground, so heights
are measured above the lowest contact (:func:`ground_heights`). The assumption suits the
paper's terrain, flat ground with obstacles standing on it; a wheel dropping into a ditch below
the others would instead be read as the other wheels rising.

Robustness choices, each a keyword of :class:`VelocityScaler`:
- the asin argument is clamped to ``+-sin(max_slope)``, so ``s_comp <= 1/cos(max_slope)``;
- the rise is measured over at least ``min_travel`` metres of wheel travel (several control
  steps at low speed), which keeps encoder and IMU noise from turning into slopes;
- a (nearly) still wheel gets ``s_comp = 1`` and restarts its measurement.
"""

import math

from duaxel_control.geometry import finite_float, finite_floats


def slope_scale(height_change, travel, max_slope):
    """``s_comp = 1 / cos(asin(dh / travel))`` (Alg. 2 lines 8-9), asin argument clamped.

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
    """Contact heights above the lowest contact point (the Alg. 2 ``dh_rover`` estimate), m.

    >>> [round(h, 12) for h in ground_heights([-0.4, -0.3, -0.4, -0.35])]
    [0.0, 0.1, 0.0, 0.05]
    """
    lowest = min(contact_z)
    return tuple(z - lowest for z in contact_z)


class VelocityScaler:
    """Per-wheel Alg. 2 estimator; keeps each wheel's previous height ``P_W^{t-1}(z)``.

    Args:
        wheel_radius: r, m.
        max_slope: clamp of the slope, rad.
        min_travel: wheel travel over which one rise is measured, m (0 = every step, as Alg. 2).
        still_speed: below this |omega| (rad/s) a wheel counts as still.

    Climbing a 10% ramp at 0.1 m/s gives the textbook scale:

    >>> scaler = VelocityScaler(0.25, min_travel=0.0)
    >>> slope = math.atan(0.1)
    >>> for k in range(3):                            # 0.002 m of travel per 0.02 s step
    ...     s = scaler.update([0, 0.002 * k * math.sin(slope), 0, 0], [0.4] * 4, 0.02)
    >>> round(s[1] - 1 / math.cos(slope), 12), s[0]
    (0.0, 1.0)
    """

    def __init__(self, wheel_radius, *, max_slope=0.6, min_travel=0.005, still_speed=1e-3):
        if not (math.isfinite(wheel_radius) and wheel_radius > 0):
            raise ValueError(f'wheel_radius must be a positive length, got {wheel_radius!r}')
        if not 0.0 < max_slope < math.pi / 2:
            raise ValueError(f'max_slope must be in (0, pi/2) rad, got {max_slope!r}')
        if not (math.isfinite(min_travel) and min_travel >= 0):
            raise ValueError(f'min_travel must be >= 0 m, got {min_travel!r}')
        self.wheel_radius = wheel_radius
        self.max_slope = max_slope
        self.min_travel = min_travel
        self.still_speed = still_speed
        self.reset()

    def reset(self):
        """Forget the previous heights (after a pause, a time jump, or re-enabling)."""
        self._reference = [None] * 4   # height where each wheel's current measurement started
        self._travel = [0.0] * 4       # distance rolled since then, m
        self.scales = (1.0, 1.0, 1.0, 1.0)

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
        lowest = min(contact_z)
        heights = [z - lowest for z in contact_z]     # ground_heights, inline
        speeds = wheel_speeds
        scales = list(self.scales)
        reference, travel = self._reference, self._travel
        roll_per_speed = self.wheel_radius * dt   # m of travel per rad/s of wheel speed
        for k, (height, speed) in enumerate(zip(heights, speeds)):
            speed = abs(speed)
            if speed < self.still_speed or reference[k] is None:
                reference[k], travel[k], scales[k] = height, 0.0, 1.0
                continue
            travel[k] += roll_per_speed * speed
            if travel[k] >= self.min_travel:
                scales[k] = slope_scale(height - reference[k], travel[k], self.max_slope)
                reference[k], travel[k] = height, 0.0
        self.scales = tuple(scales)
        return self.scales
