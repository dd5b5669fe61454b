"""One control step of the 3D passive-steering controller (paper Eq. 3 with Algs. 1-2), no ROS.

:class:`DuAxelController` owns the little state the method needs (the Alg. 2 heights, the last
good Newton solution) and turns a commanded twist plus the measured joint and IMU state into
four wheel speeds. The ROS node only converts messages to these plain values and back. Algs. 1
and 2 take the IMU tilt relative to the ground plane learned while the four contacts are
coplanar (:class:`GroundTilt`; docs/model.md, "The IMU's tilt error"), so a slowly varying IMU
roll/pitch error cancels.

Switches (all take effect on the next :meth:`DuAxelController.step`):
- ``roll_compensation``: master switch of the paper's "roll compensation". Off = the 2D law of
  Eq. 2 (target ``Psi_hat``, ``s_comp = 1``). On = Eq. 3 with the terms enabled below.
- ``steer_compensation``: Alg. 1's ``Psi_comp`` (on by default).
- ``velocity_scaling``: Alg. 2's ``s_comp`` (on by default).
"""

from dataclasses import dataclass, field, replace
import math
from typing import NamedTuple

import numpy as np

from duaxel_control.control_law import (feasible_angular, feedforward_angular, nominal_steer,
                                        saturate_wheel_speeds, SteerLaw, wheel_commands)
from duaxel_control.geometry import finite_float, finite_floats, Geometry
from duaxel_control.kinematics import body_contact_points, tilt_rows
from duaxel_control.settings import check_fields, setting, shared_setting
from duaxel_control.steer_compensation import (FLAT_TOLERANCE, newton_steer,
                                               travel_heading_offset)
from duaxel_control.velocity_scaling import VelocityScaler

#: |steer| or |front roll| reading (rad) beyond which the state is refused: a passive steer
#: cannot reach 90 degrees, and an Axel rolled that far is on its side.
MAX_JOINT_READING = math.pi / 2
#: |front roll| (rad) below which the four contacts are taken as coplanar (both Axels parallel
#: within 2.6 counts of a 14-bit encoder: 1 mm of twist over the 1 m track), so the body tilt
#: is that of the ground under the rover.
COPLANAR_FRONT_ROLL = 1e-3
#: Time constant (s) of the ground-tilt reference learned while the contacts are coplanar: it
#: averages the IMU's white noise (8.7e-4 rad per sample to ~3e-5 rad) and follows its slowly
#: varying bias (correlation time ~300 s) and a long hill's tilt.
GROUND_TILT_TIME_CONSTANT = 20.0
_TURN_IN_PLACE = ('turn in place not possible with passive steering: V = 0, wheels held '
                  '(command a forward or backward speed to turn)')


def kp_stability_limit(wheel_separation, control_rate):
    """Largest safe steering gain Kp, (m/s)/rad, for a control loop at ``control_rate`` Hz.

    The feedback adds ``-+Kp e`` to the left/right wheel, a yaw rate ``2 Kp e / d`` of the Axel,
    so the steer error obeys ``de/dt = -(2 Kp / d) e``. Run at period ``T = 1/f`` on a steer
    measured one period earlier (the joint state of the previous cycle), it is
    ``e[k+1] = e[k] - a e[k-1]`` with ``a = 2 Kp T / d``: poles of ``z^2 - z + a``, unstable
    for ``a >= 1`` (``Kp >= d f / 2``), oscillating for ``a > 1/4``, critically damped at
    ``a = 1/4``. The limit returned is that critical gain, ``Kp = d f / 8``: a factor 4 from the
    stability edge with delay, 8 from the delay-free one (``a < 2``, ``Kp < d f``).

    >>> kp_stability_limit(1.0, 50.0)       # DuAxel at 50 Hz
    6.25
    """
    return wheel_separation * control_rate / 8.0


_NEXT_STEP = ' Takes effect on the next step.'


@dataclass(frozen=True)
class ControllerConfig:
    """Tuning of :class:`DuAxelController`; invalid values raise ``ValueError`` with the reason.

    Each field's range, unit and meaning are its :func:`~duaxel_control.settings.setting`
    (also the ``duaxel_controller`` parameter of the same name); ``kp`` must also stay below
    :func:`kp_stability_limit` of ``wheel_separation`` and ``control_rate``.
    """

    geometry: Geometry
    kp: float = shared_setting(SteerLaw, 'kp')
    max_steer_angle: float = shared_setting(SteerLaw, 'max_steer_angle')
    max_wheel_speed: float = setting(
        10.0, '|omega| limit of each wheel, rad/s; all four wheels are scaled together above '
        'it. Above the motor limit the drives saturate one by one and turn the rover.',
        unit='rad/s', low=0.0, high=100.0, low_open=True)
    roll_compensation: bool = setting(
        True, 'Master switch of the 3D law (Eq. 3); false = the 2D law (Eq. 2), which drifts '
        'off heading on one-sided obstacles.' + _NEXT_STEP)
    steer_compensation: bool = setting(
        True, 'Alg. 1 compensated steer Psi_comp (with roll_compensation).' + _NEXT_STEP)
    velocity_scaling: bool = setting(
        True, 'Alg. 2 slope scaling s_comp of the feedforward (with roll_compensation).'
        + _NEXT_STEP)
    newton_tolerance: float = setting(
        1e-10, 'Alg. 1 convergence threshold on the heading error, rad. Too large leaves a '
        'steer error; too small never converges (then the last good solution is used and a '
        'WARN shown), so at least 1e-14 rad, some 50 ulp of an angle.', unit='rad',
        low=1e-14, high=0.01)
    newton_max_iterations: int = setting(
        10, 'Alg. 1 iteration cap per step, at most 50, so that a solve that never converges '
        'stays well within a control period. Too low reports non-convergence on large rolls.',
        low=1, high=50)
    newton_max_step: float = setting(
        0.5, 'Largest Alg. 1 update of Psi_comp per iteration, rad. Too large can jump to a '
        'wrong solution near singular geometry.', unit='rad', low=0.0, high=1.0, low_open=True)
    max_terrain_slope: float = setting(
        0.6, 'Largest slope Alg. 2 believes, rad, in (0, pi/2); s_comp is capped at 1/cos of '
        'it. Too large lets encoder noise speed the wheels up.', unit='rad', low=0.0,
        high=math.pi / 2, low_open=True, high_open=True)
    slope_min_travel: float = setting(
        0.005, 'Wheel travel the Alg. 2 fit must span before it gives a slope, m. Too small '
        'turns noise into slopes; too large reacts late.', unit='m', low=0.0, high=1.0)
    slope_window: float = setting(
        0.1, 'Wheel travel over which Alg. 2 fits the slope of each wheel, m. Too short lets '
        'sensor noise through; too long smears short obstacles (the slope shows after half '
        'of it).', unit='m', low=0.01, high=2.0)
    ground_reference: str = setting(
        'terrain', "What Algs. 1 and 2 measure the ground against: 'terrain' (the terrain "
        "model: the wheels' contact points along their tracks, placed by the odometry; the "
        "paper's reference wherever the model cannot say, and the diagnostics say why) or "
        "'contacts' (the paper's flat ground with obstacles: the two lowest contacts and the "
        "ground tilt learnt while all four wheels are on one plane). Wrong: 'contacts' on "
        'ground that tilts both ways or under a whole Axel scales the wrong wheels.'
        + _NEXT_STEP, choices=('terrain', 'contacts'))
    control_rate: float = setting(
        50.0, 'Control steps per second (timer on the node clock, so use_sim_time works), '
        'Hz; it also bounds kp. Fixed after start-up.', unit='Hz', low=1.0, high=1000.0,
        read_only=True)

    def __post_init__(self):
        if not isinstance(self.geometry, Geometry):
            raise ValueError(f'geometry must be a Geometry, got {self.geometry!r}')
        check_fields(self)
        limit = kp_stability_limit(self.geometry.wheel_separation, self.control_rate)
        if self.kp > limit:
            raise ValueError(
                f'kp {self.kp:g} (m/s)/rad must be at most wheel_separation * control_rate / 8 '
                f'= {limit:.4g} (m/s)/rad, or the steering feedback overshoots and, with one '
                'period of delay, oscillates (above 4x that it is unstable)')


@dataclass(frozen=True)
class RoverState:
    """Measured state the law needs: joint angles (rad), IMU tilt (rad), wheel speeds (rad/s)."""

    steer_rear: float
    steer_front: float
    front_roll: float
    body_roll: float
    body_pitch: float
    wheel_speeds: tuple = field(default=(0.0, 0.0, 0.0, 0.0))


class StepResult(NamedTuple):
    """What one step decided, for the wire and for diagnostics.

    The fields after ``wheel_saturated`` were added later; the first nine keep their order.
    """

    wheel_speeds: np.ndarray   #: (4,) rad/s, [RL, RR, FL, FR]
    steer_nominal: tuple       #: Psi_hat [rear, front], rad
    steer_target: tuple        #: Psi_comp if steer compensation is active, else Psi_hat, rad
    s_comp: tuple              #: applied feedforward scales, (4,)
    newton_iterations: int
    newton_converged: bool     #: True when Alg. 1 converged (or was not run)
    heading_offset: float      #: alpha - psi of Eq. 9 (ground heading from body yaw), rad
    steer_saturated: bool      #: the command asked for more steer than max_steer_angle
    wheel_saturated: bool      #: all wheels were scaled down to max_wheel_speed
    effective_linear: float = 0.0    #: V the wheel commands drive, m/s (after wheel_saturated)
    effective_angular: float = 0.0   #: omega they turn at, rad/s (the feasible one if clipped)
    wheels_held: bool = False        #: V = 0: every wheel commanded 0 (no feedback creep)
    limit: str = ''                  #: what a limit made the rover do instead; '' if none
    #: what Algs. 1 and 2 measured against: 'terrain' (the terrain model's ground) or
    #: 'contacts' (the paper's: the two lowest contacts and the learned ground tilt)
    ground_reference: str = 'contacts'
    ground_note: str = ''            #: why the terrain model was not used; '' if it was


class DuAxelController:
    """Stateful wrapper of the pure control functions; one instance per rover.

    ``learn_ground_tilt=False`` takes the IMU tilt as that of level ground instead of learning
    the ground plane's (:class:`GroundTilt`): a switch for studies of the method (the
    compensation ablation), not a tuning of the rover.
    """

    def __init__(self, config, *, learn_ground_tilt=True):
        self._config = config
        self._learn_ground_tilt = bool(learn_ground_tilt)
        self._scaler = self._new_scaler(config)
        self.reset()

    @staticmethod
    def _new_scaler(config):
        return VelocityScaler(config.geometry.wheel_radius, max_slope=config.max_terrain_slope,
                              min_travel=config.slope_min_travel, window=config.slope_window)

    @property
    def config(self):
        """The active :class:`ControllerConfig`."""
        return self._config

    def configure(self, **changes):
        """Change tuning fields (validated together); state is kept unless Alg. 2's changed."""
        config = replace(self._config, **changes)
        if self._scaler_settings(config) != self._scaler_settings(self._config):
            self._scaler = self._new_scaler(config)
        self._config = config
        return config

    @staticmethod
    def _scaler_settings(config):
        return (config.geometry, config.max_terrain_slope, config.slope_min_travel,
                config.slope_window)

    def reset(self):
        """Forget the history (Alg. 2 windows, last good Newton correction)."""
        self._scaler.reset()
        self._correction = (0.0, 0.0)   # last good Psi_comp - Psi_hat, rad
        self._ground = GroundTilt(max_tilt=self._config.max_terrain_slope)

    def step(self, linear, angular, state, dt, ground=None):
        """Wheel speeds for the commanded twist ``(linear m/s, angular rad/s)`` and ``state``.

        ``dt`` is the time since the previous step (s); Alg. 2 needs it. ``ground`` is the
        terrain model's :class:`~duaxel_control.terrain_model.GroundEstimate` of this step:
        when valid, Algs. 1 and 2 measure against it; otherwise (or ``None``) against the
        paper's reference, and ``StepResult.ground_note`` says why. Raises ``ValueError``
        (and only that) on a non-finite input or a steer/roll reading beyond +-pi/2, before
        touching any state; every other finite input gives finite wheel speeds within
        ``max_wheel_speed``.

        The wheel differential's turn rate is ``control_law.feedforward_angular``'s: no more
        than the measured steers make (no crab mode while the Axels swing to their targets),
        the commanded one once they are on target.

        Limits, each reported in :class:`StepResult`:

        - a turn tighter than the passive limit ``L / (2 tan max_steer_angle)``: the steer is
          clipped and the wheel differential is that of the clipped steer's turn
          (``effective_angular = 2 V tan(max_steer_angle) / L``), so the Axels are not driven
          into their stops;
        - ``V = 0`` (a stop, or a turn on the spot, which passive steering cannot do): every
          wheel is held at 0 (``wheels_held``); the steer feedback alone would otherwise keep
          counter-rotating the wheels towards the steer target;
        - a wheel above ``max_wheel_speed``: all four scaled by one factor (``wheel_saturated``).
        """
        c = self._config
        g = c.geometry
        (steer_rear, steer_front, front_roll, roll, pitch, linear, angular, wheel_speeds,
         dt) = _checked_step_inputs(linear, angular, state, dt,
                                    c.max_wheel_speed * g.wheel_radius)
        measured = (steer_rear, steer_front)
        nominal, steer_saturated = nominal_steer(linear, angular, g.wheelbase, c.max_steer_angle)
        # Algs. 1 and 2 work on the tilt relative to the ground plane last seen under all four
        # wheels (docs/model.md, "IMU tilt error"): an IMU roll or pitch error is common to that
        # reference and to the reading, and cancels.
        ground_roll, ground_pitch = (self._ground.update(roll, pitch, front_roll, dt)
                                     if self._learn_ground_tilt else (0.0, 0.0))
        tilt = tilt_rows(roll - ground_roll, pitch - ground_pitch, math.cos, math.sin)
        # The contact points in {EE} (one set per step: Alg. 2's heights here, the travel aim
        # below), their heights in {W} by tilt's last row (kinematics.tilted_contact_heights).
        points = body_contact_points(g, steer_rear, steer_front, front_roll, math.cos, math.sin)
        t20, t21, t22 = tilt[2]
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = points
        # Alg. 2 runs every step, so its history is current when the switch is turned on.
        scales = self._scaler.advance(
            (t20 * x0 + t21 * y0 + t22 * z0, t20 * x1 + t21 * y1 + t22 * z1,
             t20 * x2 + t21 * y2 + t22 * z2, t20 * x3 + t21 * y3 + t22 * z3),
            wheel_speeds, dt)
        reference, ground_note = 'contacts', ''
        aim = nominal           # Psi_hat less each Axel's drift off Eq. 10 on its ground
        if ground is not None and ground.valid:
            # The terrain model's slopes are level ones: Eqs. 9-10 project onto the level
            # plane with the body tilt as it is, not onto the ground plane last seen under all
            # four wheels (docs/model.md, "Ground reference").
            reference, scales = 'terrain', ground.s_comp
            tilt = tilt_rows(roll, pitch, math.cos, math.sin)
            if c.roll_compensation and c.steer_compensation:
                aim = _travel_aim(tilt, points, nominal, ground.slopes)
        elif ground is not None:
            ground_note = ground.reason

        target, iterations, converged, offset = nominal, 0, True, 0.0
        if c.roll_compensation and c.steer_compensation:
            # Warm start from the last good correction carried onto the new command; it is
            # also the fallback if Newton fails on this state.
            carried = (nominal[0] + self._correction[0], nominal[1] + self._correction[1])
            solve = newton_steer(g, tilt, front_roll, aim, initial=carried, fallback=carried,
                                 tolerance=c.newton_tolerance,
                                 max_iterations=c.newton_max_iterations,
                                 max_step=c.newton_max_step, flat_tolerance=FLAT_TOLERANCE,
                                 max_steer=c.max_steer_angle)
            limit = c.max_steer_angle
            target = (min(limit, max(-limit, solve.steer[0])),
                      min(limit, max(-limit, solve.steer[1])))
            iterations, converged, offset = solve.iterations, solve.converged, solve.heading_offset
            if converged:
                self._correction = (target[0] - nominal[0], target[1] - nominal[1])
        if not (c.roll_compensation and c.velocity_scaling):
            scales = (1.0, 1.0, 1.0, 1.0)
        # The turn the (clipped) steer makes: the commanded one unless saturated.
        turn = feasible_angular(linear, nominal[1], g.wheelbase) if steer_saturated else angular
        # While the Axels swing to their targets, the differential asks for no more turn than
        # their present angles make (no crab mode); on target it is Eq. 2's.
        differential = feedforward_angular(linear, turn, target, measured, g.wheelbase,
                                           c.max_steer_angle)
        note = ''
        if linear == 0.0:
            speeds, wheel_saturated, turn = np.zeros(4), False, 0.0
            if angular != 0.0:
                note = _TURN_IN_PLACE
        else:
            raw = wheel_commands(linear, differential, target, measured, g, c.kp, scales)
            speeds, wheel_saturated = saturate_wheel_speeds(raw, c.max_wheel_speed)
            if steer_saturated:
                note = (f'turn tighter than the passive-steering limit: steer held at '
                        f'{c.max_steer_angle:g} rad, turning at {turn:.4g} rad/s (radius '
                        f'{abs(linear / turn) if turn else math.inf:.3g} m) instead of '
                        f'{angular:g} rad/s')
        share = c.max_wheel_speed / float(np.max(np.abs(raw))) if wheel_saturated else 1.0
        return StepResult(speeds, nominal, target, scales, iterations, converged, offset,
                          steer_saturated, wheel_saturated, linear * share, turn * share,
                          linear == 0.0, note, reference, ground_note)


def _travel_aim(tilt, points, nominal, slopes):
    """``Psi_hat`` less each Axel's travel off its Eq. 10 heading on its ground, rad.

    An Axel with a tilted axle on ground that rises along its travel moves sideways of the
    normal of its projected axle (:func:`~duaxel_control.steer_compensation.
    travel_heading_offset`); its ground here is its flatter wheel's: both wheels' when they
    are on one slope, the flat side's when one wheel is on an obstacle (the paper's premise).
    Evaluated at the measured steers (``points``: the contact points in {EE} there,
    :func:`~duaxel_control.kinematics.body_contact_points`): it changes with the steer at
    second order only, so the Newton solve keeps it fixed.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = tilt
    aim = []
    for k in (0, 1):
        left, right = points[2 * k], points[2 * k + 1]
        bx, by, bz = right[0] - left[0], right[1] - left[1], right[2] - left[2]
        axle = (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
                r20 * bx + r21 * by + r22 * bz)
        sine = min(slopes[2 * k], slopes[2 * k + 1], key=abs)
        aim.append(nominal[k] - travel_heading_offset(axle, math.asin(max(-1.0, min(1.0,
                                                                                sine)))))
    return tuple(aim)


class GroundTilt:
    """Roll and pitch of the ground plane under the rover as the IMU reads them, rad.

    While the front roll joint reads (nearly) zero the two Axels are parallel and the four
    contacts lie in one plane parallel to the body's x-y plane, so the IMU roll and pitch are
    those of the ground plus the IMU's own orientation error. This keeps a first-order low-pass
    of them (time constant ``time_constant`` s; the running mean of the readings until that many
    seconds have been seen, so it starts from the first reading) and holds it while the contacts
    are not coplanar (an Axel on an obstacle), or the reading is steeper than ``max_tilt`` rad
    (no ground the rover is meant for: the tilt is taken as it is). ``body tilt - ground
    tilt`` is then the rover's tilt relative to the ground it stands on, free of a slowly
    varying IMU error.

    >>> g = GroundTilt()
    >>> [tuple(round(v, 6) for v in g.update(0.002, 0.01, 0.0, 0.02)) for _ in range(2)]
    [(0.002, 0.01), (0.002, 0.01)]
    >>> tuple(round(v, 6) for v in g.update(0.1, 0.2, 0.1, 0.02))   # an Axel rolled: held
    (0.002, 0.01)
    """

    def __init__(self, time_constant=GROUND_TILT_TIME_CONSTANT,
                 coplanar_roll=COPLANAR_FRONT_ROLL, max_tilt=0.6):
        self.time_constant = time_constant
        self.coplanar_roll = coplanar_roll
        self.max_tilt = max_tilt
        self.roll = 0.0
        self.pitch = 0.0
        self._seen = 0.0     # s of coplanar readings averaged so far (up to time_constant)

    def update(self, roll, pitch, front_roll, dt):
        """Fold in one reading (body roll, pitch and front roll, rad; ``dt`` s).

        Returns ``(ground roll, ground pitch)``, rad.
        """
        if (dt > 0.0 and -self.coplanar_roll < front_roll < self.coplanar_roll
                and abs(roll) <= self.max_tilt and abs(pitch) <= self.max_tilt):
            self._seen = min(self.time_constant, self._seen + dt)
            gain = dt / self._seen
            self.roll += (roll - self.roll) * gain
            self.pitch += (pitch - self.pitch) * gain
        return self.roll, self.pitch


def _checked_step_inputs(linear, angular, state, dt, max_ground_speed):
    """The step's inputs as floats, the twist bounded (:func:`_bounded_twist`).

    Returns ``(steer_rear, steer_front, front_roll, roll, pitch, linear, angular,
    wheel_speeds, dt)``. One sum checks that every input is finite; when it is not (or a
    joint reading is beyond +-pi/2, or a conversion fails) the inputs are checked one by one
    in their order and the first bad one raises (``ValueError``, named).
    """
    try:
        steer_rear, steer_front = float(state.steer_rear), float(state.steer_front)
        front_roll = float(state.front_roll)
        roll, pitch = float(state.body_roll), float(state.body_pitch)
        linear, angular = float(linear), float(angular)
        wheel_speeds = tuple(map(float, state.wheel_speeds))
        dt = float(dt)
        plausible = (math.isfinite(steer_rear + steer_front + front_roll + roll + pitch
                                   + linear + angular + sum(wheel_speeds) + dt)
                     and abs(steer_rear) <= MAX_JOINT_READING
                     and abs(steer_front) <= MAX_JOINT_READING
                     and abs(front_roll) <= MAX_JOINT_READING)
    except Exception:  # noqa: BLE001 - the checks one by one raise what the input deserves
        plausible = False
    if plausible:
        cap = 1e6 * max_ground_speed
        peak = max(abs(linear), abs(angular))
        if peak > cap:
            linear, angular = linear * (cap / peak), angular * (cap / peak)
        return (steer_rear, steer_front, front_roll, roll, pitch, linear, angular,
                wheel_speeds, dt)
    steer_rear = _joint_reading('steer_rear', state.steer_rear)
    steer_front = _joint_reading('steer_front', state.steer_front)
    front_roll = _joint_reading('front_roll', state.front_roll)
    roll = finite_float('body_roll', state.body_roll)
    pitch = finite_float('body_pitch', state.body_pitch)
    linear, angular = _bounded_twist(linear, angular, max_ground_speed)
    wheel_speeds = finite_floats('wheel_speeds', state.wheel_speeds)
    dt = finite_float('dt', dt)
    return steer_rear, steer_front, front_roll, roll, pitch, linear, angular, wheel_speeds, dt


def _joint_reading(name, value):
    value = finite_float(name, value)
    if not abs(value) <= MAX_JOINT_READING:
        raise ValueError(f'{name} {value:g} rad is beyond +-pi/2: not a reading of a DuAxel '
                         'joint (encoder fault, degrees sent as radians?)')
    return value


def _bounded_twist(linear, angular, max_ground_speed):
    """The twist, scaled down by one factor (curvature kept) if it is absurdly large.

    A command above ``1e6`` times the top wheel ground speed (m/s, and rad/s over a 1 m lever)
    is saturated by the wheel limit anyway; scaling it first keeps ``V / cos(Psi)`` and the
    differential far from float overflow. Raises ``ValueError`` if not finite.
    """
    linear = finite_float('linear velocity', linear)
    angular = finite_float('angular velocity', angular)
    cap = 1e6 * max_ground_speed
    peak = max(abs(linear), abs(angular))
    if peak > cap:
        linear, angular = linear * (cap / peak), angular * (cap / peak)
    return linear, angular
