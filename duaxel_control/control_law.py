"""Passive-steering kinematic control law of one Axel, 2D (paper Eq. 2) and 3D (Eq. 3).

Per Axel, with commanded twist ``(V, omega)`` of the body (m/s, rad/s), steer target ``Psi*``
(``Psi_hat`` in 2D, ``Psi_comp`` in 3D), measured steer ``Psi`` and slope scales ``s_l, s_r``::

    v_l = s_l (V / cos(Psi*) - omega d/2) - Kp (Psi* - Psi)
    v_r = s_r (V / cos(Psi*) + omega d/2) + Kp (Psi* - Psi)

In the controller, ``omega`` in the differential is :func:`feedforward_angular`'s: the turn
rate to be driven, limited to the one the measured steers make while the Axels swing to their
targets (Eq. 2 exactly once they are on target; see ``docs/model.md``, "Feedforward turn
rate"). Wheel speeds come out in m/s at the contact and are divided by ``r`` for the rad/s that
ros2_control's velocity interface takes. ``Kp`` is in (m/s)/rad. Under this package's steer
convention (CCW positive for both Axels) a faster right wheel yaws its Axel CCW, so the feedback
has the same sign on the rear and the front Axel.
"""

from dataclasses import dataclass
import math

import numpy as np

from duaxel_control.geometry import finite_float
from duaxel_control.settings import check_fields, setting


@dataclass(frozen=True)
class SteerLaw:
    """Eq. 2's two settings, declared once: the controller and the path follower share them."""

    kp: float = setting(
        1.0, 'Steering feedback gain Kp, (m/s)/rad. Too low: the Axels lag their steer '
        'targets; too high: they oscillate. 0 = pure feedforward. Stable only below '
        'wheel_separation * control_rate / 8 (kp_stability_limit).', unit='(m/s)/rad',
        low=0.0, high=10.0)
    max_steer_angle: float = setting(
        0.785, '|Psi| limit of the steer targets, rad, in (0, pi/2). Above the joint range the '
        'feedback pushes against the stop; a passive steer cannot reach 90 degrees (1/cos '
        'blows up).', unit='rad', low=0.0, high=math.pi / 2, low_open=True, high_open=True)

    def __post_init__(self):
        check_fields(self)


def nominal_steer(linear, angular, wheelbase, max_steer):
    """Commanded steer angles ``Psi_hat`` of both Axels for a body twist (Eq. 2).

    ``Psi_hat_front = atan(L / (2 R))`` with the signed turn radius ``R = V / omega`` (+ = CCW),
    i.e. ``atan2(L omega, 2 V)`` with the sign of V carried into the numerator so that reversing
    keeps the same axle geometry; the rear Axel takes ``-Psi_hat``. A turn on the spot (V = 0,
    omega != 0) asks for 90 degrees, which a passively steered rover cannot reach: every angle
    is saturated at ``max_steer`` and the saturation reported. A clipped steer turns the rover
    at :func:`feasible_angular`, not at the commanded omega.

    Args:
        linear: V, m/s (+ forward). angular: omega, rad/s (+ CCW).
        wheelbase: L, m. max_steer: steer joint limit, rad (0 < max_steer < pi/2).

    Returns:
        ``(steer, saturated)``: ``steer`` is ``(Psi_hat_rear, Psi_hat_front)`` (rad), ``saturated``
        is True when the limit clipped it.

    >>> steer, saturated = nominal_steer(1.0, 1.0, 2.0, 0.8)   # R = 1 m, L/2R = 1
    >>> [round(a, 6) for a in steer], saturated
    ([-0.785398, 0.785398], False)
    >>> [round(a, 6) for a in nominal_steer(-1.0, 1.0, 2.0, 0.8)[0]]   # reversing: R = -1 m
    [0.785398, -0.785398]
    >>> nominal_steer(0.0, 0.5, 2.0, 0.8)                    # turn on the spot: saturated
    ((-0.8, 0.8), True)
    """
    linear = finite_float('linear velocity', linear)
    angular = finite_float('angular velocity', angular)
    if not 0.0 < max_steer < math.pi / 2:
        raise ValueError(f'max_steer must be in (0, pi/2) rad, got {max_steer!r}')
    direction = -1.0 if linear < 0.0 else 1.0
    front = math.atan2(wheelbase * angular * direction, 2.0 * abs(linear))
    saturated = abs(front) > max_steer
    front = min(max_steer, max(-max_steer, front))
    return (-front, front), saturated


def feasible_angular(linear, steer_front, wheelbase):
    """Turn rate ``omega = 2 V tan(Psi_front) / L`` that a front steer ``Psi_front`` gives (Eq. 2).

    The inverse of :func:`nominal_steer` for the front Axel (the rear mirrors it), for either
    sign of V. When the nominal steer is clipped at ``max_steer``, this is the tightest turn the
    rover can make at speed V, so the feedforward wheel differential ``omega d/2`` must use it
    instead of the commanded omega: the differential of a tighter turn than the Axels can steer
    winds both into their joint stops and the rover crabs sideways. V = 0 gives 0 (no turn on
    the spot with passive steering).

    Args:
        linear: V, m/s. steer_front: Psi_front, rad (|Psi_front| < pi/2). wheelbase: L, m.

    >>> steer, _ = nominal_steer(0.5, 0.25, 1.2, 0.785)     # R = 2 m: within the limit
    >>> round(feasible_angular(0.5, steer[1], 1.2), 12)
    0.25
    >>> steer, _ = nominal_steer(0.5, 1.0, 1.2, 0.785)      # R = 0.5 m: clipped at 0.785 rad
    >>> round(feasible_angular(0.5, steer[1], 1.2), 4)       # R = L / (2 tan 0.785) = 0.6 m
    0.8327
    """
    return 2.0 * linear * math.tan(steer_front) / wheelbase


def geometric_angular(linear, steer_target, steer_measured, wheelbase, max_steer):
    """Body yaw rate the *measured* steer angles give under the feedforward speeds, rad/s.

    Each Axel's midpoint rolls at ``V / cos(Psi*)`` along its own heading, so its steering
    joint moves sideways at ``V sin(Psi) / cos(Psi*)`` and the body (length L between the
    joints) turns at ``V (sin Psi_f / cos Psi*_f - sin Psi_r / cos Psi*_r) / L``; at the target
    this is :func:`feasible_angular`. Measured angles are clipped to ``max_steer`` first.

    >>> round(geometric_angular(0.5, (-0.6, 0.6), (-0.6, 0.6), 1.2, 0.785), 12) == round(
    ...     feasible_angular(0.5, 0.6, 1.2), 12)
    True
    >>> geometric_angular(0.5, (-0.6, 0.6), (0.0, 0.0), 1.2, 0.785)   # still straight
    0.0
    """
    rear = min(max_steer, max(-max_steer, steer_measured[0]))
    front = min(max_steer, max(-max_steer, steer_measured[1]))
    return linear * (math.sin(front) / math.cos(steer_target[1])
                     - math.sin(rear) / math.cos(steer_target[0])) / wheelbase


def feedforward_angular(linear, turn, steer_target, steer_measured, wheelbase, max_steer):
    """Turn rate for Eq. 2's wheel differential: ``turn``, but no more than the steers make.

    ``turn`` is the rate the rover is to turn at (the command, or :func:`feasible_angular` of a
    clipped steer). While the Axels are still swinging towards their targets, the rate their
    measured angles make (:func:`geometric_angular`) is smaller; a faster differential would
    yaw both Axels the same way (the crab mode, see ``docs/model.md``) and can wind them into
    their joint stops. So the result is ``turn`` limited to ``[0, geometric]`` in the turn's
    direction: equal to ``turn`` once the steers are on target (then this is Eq. 2 exactly),
    0 while they are still straight, and 0 for a straight command.

    >>> feedforward_angular(0.5, 0.25, (-0.29, 0.29), (0.0, 0.0), 1.2, 0.785)   # not yet
    0.0
    >>> steer = nominal_steer(0.5, 0.25, 1.2, 0.785)[0]
    >>> round(feedforward_angular(0.5, 0.25, steer, steer, 1.2, 0.785), 12)  # on target: Eq. 2
    0.25
    """
    if turn == 0.0 or linear == 0.0:
        return turn
    made = geometric_angular(linear, steer_target, steer_measured, wheelbase, max_steer)
    if turn > 0.0:
        return min(turn, made) if made > 0.0 else 0.0
    return max(turn, made) if made < 0.0 else 0.0


def axel_wheel_speeds(linear, angular, steer_target, steer_measured, wheel_separation, kp,
                      scale_left=1.0, scale_right=1.0):
    """Left and right wheel ground speeds of one Axel, m/s (Eq. 2; Eq. 3 with the scales).

    >>> axel_wheel_speeds(0.1, 0.0, 0.0, 0.0, 1.0, 0.1)           # straight: both at V
    (0.1, 0.1)
    >>> np.round(axel_wheel_speeds(0.1, 0.0, 0.1, 0.0, 1.0, 0.1), 6)  # steer left: right faster
    array([0.090502, 0.110502])
    """
    feedforward = linear / math.cos(steer_target)
    turn = angular * wheel_separation / 2.0
    feedback = kp * (steer_target - steer_measured)
    return (scale_left * (feedforward - turn) - feedback,
            scale_right * (feedforward + turn) + feedback)


def wheel_commands(linear, angular, steer_target, steer_measured, geometry, kp, s_comp=None):
    """Angular speeds of all four wheels, rad/s, order ``[RL, RR, FL, FR]`` (Eqs. 2-3).

    Args:
        linear, angular: commanded body twist V (m/s), omega (rad/s).
        steer_target: ``[rear, front]`` target steer (``Psi_hat`` or ``Psi_comp``), rad.
        steer_measured: ``[rear, front]`` measured steer ``Psi``, rad.
        geometry: :class:`~duaxel_control.geometry.Geometry`.
        kp: feedback gain Kp, (m/s)/rad.
        s_comp: per-wheel feedforward scales (Alg. 2), ones if None (the 2D law).

    >>> from duaxel_control.geometry import Geometry
    >>> wheel_commands(0.25, 0.0, [0, 0], [0, 0], Geometry(1.2, 1.0, 0.25, 0.15), 0.1)
    array([1., 1., 1., 1.])
    """
    scales = (1.0, 1.0, 1.0, 1.0) if s_comp is None else s_comp
    rear = axel_wheel_speeds(linear, angular, steer_target[0], steer_measured[0],
                             geometry.wheel_separation, kp, scales[0], scales[1])
    front = axel_wheel_speeds(linear, angular, steer_target[1], steer_measured[1],
                              geometry.wheel_separation, kp, scales[2], scales[3])
    r = geometry.wheel_radius
    return np.array([rear[0] / r, rear[1] / r, front[0] / r, front[1] / r])


def saturate_wheel_speeds(wheel_speeds, max_wheel_speed):
    """Scale all four wheel speeds by one factor so none exceeds ``max_wheel_speed`` (rad/s).

    One common factor keeps the ratios between wheels, hence the turn radius and the steering
    feedback's direction; clipping wheels one by one would turn the rover.

    >>> saturate_wheel_speeds(np.array([1.0, 4.0, 1.0, -2.0]), 2.0)
    (array([ 0.5,  2. ,  0.5, -1. ]), True)
    """
    wheel_speeds = np.asarray(wheel_speeds, dtype=float)
    peak = max(map(abs, wheel_speeds.tolist()))
    if peak <= max_wheel_speed:
        return wheel_speeds, False
    return wheel_speeds * (max_wheel_speed / peak), True
