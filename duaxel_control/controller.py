"""One control step of the 3D passive-steering controller (paper Eq. 3 with Algs. 1-2), no ROS.

:class:`DuAxelController` owns the little state the method needs (the Alg. 2 heights, the last
good Newton solution) and turns a commanded twist plus the measured joint and IMU state into
four wheel speeds. The ROS node only converts messages to these plain values and back.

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

from duaxel_control.control_law import nominal_steer, saturate_wheel_speeds, wheel_commands
from duaxel_control.geometry import finite_float, finite_floats, Geometry
from duaxel_control.kinematics import tilt_rows, tilted_contact_heights
from duaxel_control.steer_compensation import FLAT_TOLERANCE, newton_steer
from duaxel_control.velocity_scaling import VelocityScaler


@dataclass(frozen=True)
class ControllerConfig:
    """Tuning of :class:`DuAxelController`; invalid values raise ``ValueError`` with the reason."""

    geometry: Geometry
    kp: float = 0.1                      #: steering feedback gain Kp, (m/s)/rad
    max_steer_angle: float = 0.785       #: |Psi| limit of the targets, rad
    max_wheel_speed: float = 10.0        #: |omega| limit of each wheel, rad/s
    roll_compensation: bool = True
    steer_compensation: bool = True
    velocity_scaling: bool = True
    newton_tolerance: float = 1e-10      #: rad
    newton_max_iterations: int = 10
    newton_max_step: float = 0.5         #: rad
    max_terrain_slope: float = 0.6       #: rad, caps s_comp at 1/cos of it
    slope_min_travel: float = 0.005      #: m of wheel travel per slope measurement

    def __post_init__(self):
        checks = (
            ('kp', self.kp >= 0, 'must be >= 0 (m/s)/rad'),
            ('max_steer_angle', 0 < self.max_steer_angle < math.pi / 2,
             'must be in (0, pi/2) rad: a passive steer cannot reach 90 degrees'),
            ('max_wheel_speed', self.max_wheel_speed > 0, 'must be > 0 rad/s'),
            ('newton_tolerance', self.newton_tolerance > 0, 'must be > 0 rad'),
            ('newton_max_iterations', self.newton_max_iterations >= 1, 'must be >= 1'),
            ('newton_max_step', self.newton_max_step > 0, 'must be > 0 rad'),
            ('max_terrain_slope', 0 < self.max_terrain_slope < math.pi / 2,
             'must be in (0, pi/2) rad'),
            ('slope_min_travel', self.slope_min_travel >= 0, 'must be >= 0 m'),
        )
        for name, ok, reason in checks:
            value = getattr(self, name)
            if not (math.isfinite(value) and ok):
                raise ValueError(f'{name} {reason}, got {value!r}')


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
    """What one step decided, for the wire and for diagnostics."""

    wheel_speeds: np.ndarray   #: (4,) rad/s, [RL, RR, FL, FR]
    steer_nominal: tuple       #: Psi_hat [rear, front], rad
    steer_target: tuple        #: Psi_comp if steer compensation is active, else Psi_hat, rad
    s_comp: tuple              #: applied feedforward scales, (4,)
    newton_iterations: int
    newton_converged: bool     #: True when Alg. 1 converged (or was not run)
    heading_offset: float      #: psi - alpha of Eq. 9, rad (0 when Alg. 1 is off)
    steer_saturated: bool      #: the command asked for more steer than max_steer_angle
    wheel_saturated: bool      #: all wheels were scaled down to max_wheel_speed


class DuAxelController:
    """Stateful wrapper of the pure control functions; one instance per rover."""

    def __init__(self, config):
        self._config = config
        self._scaler = self._new_scaler(config)
        self.reset()

    @staticmethod
    def _new_scaler(config):
        return VelocityScaler(config.geometry.wheel_radius, max_slope=config.max_terrain_slope,
                              min_travel=config.slope_min_travel)

    @property
    def config(self):
        """The active :class:`ControllerConfig`."""
        return self._config

    def configure(self, **changes):
        """Change tuning fields (validated together); state is kept unless geometry changed."""
        config = replace(self._config, **changes)
        if (config.geometry, config.max_terrain_slope, config.slope_min_travel) != (
                self._config.geometry, self._config.max_terrain_slope,
                self._config.slope_min_travel):
            self._scaler = self._new_scaler(config)
        self._config = config
        return config

    def reset(self):
        """Forget the history (Alg. 2 heights, last good Newton correction)."""
        self._scaler.reset()
        self._correction = (0.0, 0.0)   # last good Psi_comp - Psi_hat, rad

    def step(self, linear, angular, state, dt):
        """Wheel speeds for the commanded twist ``(linear m/s, angular rad/s)`` and ``state``.

        ``dt`` is the time since the previous step (s); Alg. 2 needs it. Raises ``ValueError``
        on a non-finite input, before touching any state.
        """
        c = self._config
        g = c.geometry
        measured = (finite_float('steer_rear', state.steer_rear),
                    finite_float('steer_front', state.steer_front))
        front_roll = finite_float('front_roll', state.front_roll)
        roll = finite_float('body_roll', state.body_roll)
        pitch = finite_float('body_pitch', state.body_pitch)
        nominal, steer_saturated = nominal_steer(linear, angular, g.wheelbase, c.max_steer_angle)
        tilt = tilt_rows(roll, pitch, math.cos, math.sin)
        # Alg. 2 runs every step, so its history is current when the switch is turned on.
        scales = self._scaler.advance(
            tilted_contact_heights(g, tilt, measured[0], measured[1], front_roll),
            finite_floats('wheel_speeds', state.wheel_speeds), finite_float('dt', dt))

        target, iterations, converged, offset = nominal, 0, True, 0.0
        if c.roll_compensation and c.steer_compensation:
            # Warm start from the last good correction carried onto the new command; it is
            # also the fallback if Newton fails on this state.
            carried = (nominal[0] + self._correction[0], nominal[1] + self._correction[1])
            steer, iterations, converged, offset, _ = newton_steer(
                g, tilt, front_roll, nominal, carried, c.newton_tolerance,
                c.newton_max_iterations, c.newton_max_step, FLAT_TOLERANCE)
            limit = c.max_steer_angle
            steer = steer if converged else carried
            target = (min(limit, max(-limit, steer[0])), min(limit, max(-limit, steer[1])))
            if converged:
                self._correction = (target[0] - nominal[0], target[1] - nominal[1])
        if not (c.roll_compensation and c.velocity_scaling):
            scales = (1.0, 1.0, 1.0, 1.0)
        speeds = wheel_commands(linear, angular, target, measured, g, c.kp, scales)
        speeds, wheel_saturated = saturate_wheel_speeds(speeds, c.max_wheel_speed)
        return StepResult(speeds, nominal, target, scales, iterations, converged, offset,
                          steer_saturated, wheel_saturated)
