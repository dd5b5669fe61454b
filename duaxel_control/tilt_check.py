"""The IMU's tilt sources judged against each other, and tipping by any trustworthy one, no ROS.

An IMU of the VN-100 class gives the tilt three ways: the AHRS's own orientation (``ahrs``),
the fused estimate of :mod:`~duaxel_control.tilt_estimator` (``fused``: gyro and
accelerometer) and the accelerometer's gravity direction of the same sample (``accelerometer``,
only when the filter's gate let it through). Each fails on its own: a dead or offset gyro
drags the fused tilt away at ``b tau``; an AHRS can report an attitude its own filter lost; a
saturated accelerometer is gated out and the gyro alone carries the fused tilt. Within the
sensor model they agree to the AHRS's static accuracy (0.5 deg, 1 sigma) and the body
accelerations the odometry does not see; further apart, one of them is wrong.

Per pair of sources present in a sample, the difference ``d = max(|roll_a - roll_b|,
|pitch_a - pitch_b|)`` (rad) is low-passed over ``tilt_check_time`` (vibration and single
bumps average out); the largest filtered difference is

- above ``tilt_disagreement_warn``: a WARN naming the pair;
- above ``tilt_disagreement_stop``: the imu is refused (stop + ERROR naming the pair).

A source is *outvoted* when the two others are present, agree with each other (filtered
difference at most the warn bound) and each disagrees with it beyond that bound; every other
source present is trustworthy, and the rover is tipping if any trustworthy source's tilt
``acos(cos(roll) cos(pitch))`` exceeds ``max_tilt``.

The time the accelerometer has been gated out without a break is kept too
(:attr:`TiltCrossCheck.gated_time`): the fused tilt rests on the gyro alone meanwhile; longer
than ``accelerometer_gated_warn_time`` is a WARN.
"""

import math
from typing import NamedTuple

#: The source names, in the order they are reported.
SOURCES = ('ahrs', 'fused', 'accelerometer')
PAIRS = (('ahrs', 'fused'), ('ahrs', 'accelerometer'), ('fused', 'accelerometer'))


def body_tilt(roll, pitch):
    """Angle between the body z axis and the vertical, rad, of ZYX roll and pitch.

    >>> round(body_tilt(0.3, 0.0), 12), round(body_tilt(0.0, -0.4), 12)
    (0.3, 0.4)
    """
    return math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))


def tilt_difference(a, b):
    """``max(|roll_a - roll_b|, |pitch_a - pitch_b|)`` of two ``(roll, pitch)``, rad (roll wrapped).

    >>> round(tilt_difference((3.1, 0.0), (-3.1, 0.1)), 12)
    0.1
    """
    roll = (a[0] - b[0] + math.pi) % (2.0 * math.pi) - math.pi
    return max(abs(roll), abs(a[1] - b[1]))


class TiltVerdict(NamedTuple):
    """What the cross-check says of one sample."""

    error: object         #: text refusing the imu (disagreement past the stop, tipping), or None
    warning: object       #: text of a WARN (disagreement, long gating), or None
    disagreement: float   #: the largest filtered difference of a pair, rad (0 with < 2 sources)


class TiltCrossCheck:
    """The cross-check of the module docstring; one per IMU.

    Args:
        warn: filtered difference above which a pair disagrees (WARN), rad.
        stop: filtered difference above which the imu is refused, rad (``>= warn``).
        time_constant: s of the difference's low-pass.
        max_tilt: tilt of a trustworthy source beyond which the rover is tipping, rad.
        gated_warn_time: s of gated-out accelerometer after which a WARN is given.

    An AHRS claiming a roll of 1.2 rad against a fused tilt and an accelerometer that agree
    on level is outvoted (no tipping), and refused for the disagreement:

    >>> check = TiltCrossCheck(warn=0.1, stop=0.3, time_constant=0.5, max_tilt=0.8)
    >>> level = (0.0, 0.0)
    >>> for _ in range(50):
    ...     verdict = check.update(0.02, {'ahrs': (1.2, 0.0), 'fused': level,
    ...                                   'accelerometer': level}, gated=False)
    >>> verdict.error
    'tilt sources disagree: ahrs roll 1.20 pitch 0.00 rad against fused roll 0.00 pitch 0.00 \
rad and accelerometer roll 0.00 pitch 0.00 rad, 1.04 rad apart (filtered) beyond \
tilt_disagreement_stop 0.3 rad'
    """

    def __init__(self, warn=0.1, stop=0.3, time_constant=0.5, max_tilt=0.8,
                 gated_warn_time=2.0):
        self.configure(warn, stop, time_constant, max_tilt, gated_warn_time)
        self.reset()

    def configure(self, warn, stop, time_constant, max_tilt, gated_warn_time):
        """Take new bounds; what was filtered is kept."""
        self.warn, self.stop = float(warn), float(stop)
        self.time_constant = float(time_constant)
        self.max_tilt = float(max_tilt)
        self.gated_warn_time = float(gated_warn_time)

    def reset(self):
        """Forget the filtered differences and the gated time."""
        self._filtered = dict.fromkeys(PAIRS, 0.0)
        self.gated_time = 0.0      #: s the accelerometer has been gated out without a break
        self.gated_total = 0.0     #: s it has been gated out in all

    def update(self, dt, tilts, gated):
        """One imu sample: ``tilts`` maps source names to ``(roll, pitch)`` (rad) or None.

        ``dt``: s since the previous sample (its weight in the low-pass); ``gated``: the
        sample's accelerometer reading was there but gated out. Returns a
        :class:`TiltVerdict`.
        """
        dt = dt if dt > 0.0 else 0.0
        if gated:
            self.gated_time += dt
            self.gated_total += dt
        elif tilts.get('accelerometer') is not None:
            self.gated_time = 0.0
        gain = min(1.0, dt / self.time_constant) if self.time_constant > 0.0 else 1.0
        present = {name: tilt for name, tilt in tilts.items()
                   if tilt is not None and all(math.isfinite(v) for v in tilt)}
        for pair in PAIRS:
            a, b = pair
            if a in present and b in present:
                d = tilt_difference(present[a], present[b])
                self._filtered[pair] += gain * (d - self._filtered[pair])
        worst, pair = max(((self._filtered[p], p) for p in PAIRS
                           if p[0] in present and p[1] in present), default=(0.0, None))
        error = warning = None
        if pair is not None and worst > self.warn:
            odd = self.outvoted(present)
            if odd is not None:       # the one the two others agree against comes first
                a, b = (n for n in SOURCES if n != odd)
                text = (f'{_shown(odd, present)} against {_shown(a, present)} and '
                        f'{_shown(b, present)}')
            else:
                text = f'{_shown(pair[0], present)} against {_shown(pair[1], present)}'
            text += f', {worst:.2f} rad apart (filtered)'
            if worst > self.stop:
                error = (f'tilt sources disagree: {text} beyond tilt_disagreement_stop '
                         f'{self.stop:g} rad')
            else:
                warning = (f'tilt sources disagree: {text} beyond tilt_disagreement_warn '
                           f'{self.warn:g} rad')
        tipping = self._tipping(present)
        if tipping:
            error = tipping if error is None else f'{tipping}; {error}'
        if self.gated_time > self.gated_warn_time:
            gated_out = (f'accelerometer gated out for {self.gated_time:.1f} s (beyond '
                         f'accelerometer_gated_warn_time {self.gated_warn_time:g} s): the tilt '
                         'rests on the gyro alone — saturated or shaken accelerometer?')
            warning = gated_out if warning is None else f'{warning}; {gated_out}'
        return TiltVerdict(error, warning, worst)

    def outvoted(self, present):
        """The source the two others agree against, or None."""
        if len(present) < 3:
            return None
        for name in SOURCES:
            others = [p for p in PAIRS if name not in p]
            against = [p for p in PAIRS if name in p]
            if (all(self._agree(p, self.warn) for p in others)
                    and all(not self._agree(p, self.warn) for p in against)):
                return name
        return None

    def _agree(self, pair, bound):
        return self._filtered[pair] <= bound

    def _tipping(self, present):
        """The tipping text of the first trustworthy source beyond ``max_tilt``, or None."""
        odd = self.outvoted(present)
        for name in SOURCES:
            if name not in present or name == odd:
                continue
            roll, pitch = present[name]
            tilt = body_tilt(roll, pitch)
            if tilt > self.max_tilt:
                return (f'tipping: {name} tilt {tilt:.2f} rad (roll {roll:.2f}, pitch '
                        f'{pitch:.2f}) beyond max_tilt {self.max_tilt:g} rad')
        return None


def _shown(name, present):
    roll, pitch = present[name]
    return f'{name} roll {roll:.2f} pitch {pitch:.2f} rad'
