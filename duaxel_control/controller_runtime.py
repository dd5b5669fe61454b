"""Everything ``duaxel_controller`` decides, without ROS: messages in, one control step out.

:class:`ControllerRuntime` owns the library objects of one rover's control and wires them in
the order of a control period:

- the **inputs**: each ``joint_states``, ``imu`` and ``cmd_vel`` message is converted
  (:mod:`~duaxel_control.ros_conversions`: plausibility, units) and handed to the
  :class:`~duaxel_control.supervisor.Supervisor`, which judges freshness and faults; the IMU's
  body rates and accelerometer also feed the tilt filter
  (:class:`~duaxel_control.tilt_estimator.ImuOdometryPairing`), whose tilt is cross-checked
  against the AHRS's and the accelerometer's (:mod:`~duaxel_control.tilt_check`); a steer or
  roll reading that moved faster than its joint can is refused
  (:class:`~duaxel_control.input_checks.JointRateCheck`);
- one **control step** (:meth:`ControllerRuntime.step`): the supervisor's faults (stop at
  once, ERROR) and the inputs it still waits for at start-up (stopped, WARN), the commanded
  twist through the speed limiters, the 3D odometry
  (:class:`~duaxel_control.odometry.Odometry3D`), the terrain model on the odometry's pose
  (:class:`~duaxel_control.terrain_model.TerrainModel`, with ``ground_reference: terrain``),
  the library step (:class:`~duaxel_control.controller.DuAxelController`), the status. Until
  the odometry's start-up gyro calibration has had a still window
  (:mod:`~duaxel_control.gyro_bias`), the wheels are held at zero with a WARN saying how long to
  keep still.

Messages are duck-typed: anything with the attributes of ``sensor_msgs/JointState``,
``sensor_msgs/Imu`` (and their ``header.stamp``) will do, so the node passes the messages it
receives and a ROS-free loop passes the messages it builds. Times are integer nanoseconds on
the node clock. Nothing here logs: every method returns the text the node should log.

Nothing escapes an input: a conversion or filter that raises refuses that message with the
reason (the stop holds ``fault_hold_time``), so a value no check foresaw cannot kill the node.
"""

from collections import deque
from dataclasses import fields
import math
import traceback
from typing import NamedTuple

from duaxel_control.controller import DuAxelController, RoverState
from duaxel_control.input_checks import JointRateCheck
from duaxel_control.odometry import Odometry3D
from duaxel_control.ros_conversions import (finite_twist, imu_sample, select_joints,
                                            stamp_to_ns, Tilt)
from duaxel_control.speed_limiter import limit_twist
from duaxel_control.status import ERROR, OK, result_values, short, WARN
from duaxel_control.supervisor import Supervisor
from duaxel_control.terrain_model import GroundEstimate, TerrainModel
from duaxel_control.tilt_check import TiltCrossCheck
from duaxel_control.tilt_estimator import ImuOdometryPairing

#: Jumps back of the node clock within :data:`CLOCK_JUMP_WINDOW` (s of control steps) that
#: are not a simulation reset but two clocks: a WARN on the status while they go on.
CLOCK_JUMPS_WARN = 3
CLOCK_JUMP_WINDOW = 5.0
#: The twist limiters' axes, in ``(linear, angular)`` order.
AXES = ('linear.x', 'angular.z')
ZERO_COMMAND = (0.0, 0.0, 0.0, 0.0)


class ControlOutput(NamedTuple):
    """What one control step publishes, and why."""

    command: tuple            #: 4 finite wheel speeds, rad/s, ``[RL, RR, FL, FR]``
    heading_offset: float     #: Eq. 9's ``alpha - psi`` of this step, rad (0 on a stop)
    odometry: object          #: the new ``OdometryState`` to publish, or None (not updated)
    result: object            #: the library's ``StepResult``, None when the step stopped
    level: int                #: OK, WARN or ERROR
    message: str              #: the status text
    log: tuple = ()           #: ``(level, text)`` lines to log besides the status


class ControllerRuntime:
    """The controller of one rover as plain objects, built from its settings.

    ``settings`` is a :class:`~duaxel_control.parameters.ControllerSettings` (the typed form of
    the node's parameters).

    ``topics`` maps ``'joint_states'``/``'imu'`` to their resolved names, for the hints of the
    fault messages. The attributes after a step: :attr:`last_result` (``None`` after a stop),
    :attr:`last_command`, :attr:`last_twist` (the limited twist), :attr:`odometry_state`.
    """

    def __init__(self, settings, topics=None):
        self.settings = settings
        self.controller = DuAxelController(settings.control)
        self.limiters = {axis: settings.limits.limiter(axis) for axis in AXES}
        self.layout = settings.joints
        self.supervisor = Supervisor(settings.supervision, settings.control, settings.limits,
                                     topics=topics)
        self.odometry = Odometry3D(settings.geometry, settings.odometry_config)
        self.terrain = terrain_model(settings.control)
        self.tilt = ImuOdometryPairing(time_constant=settings.tilt.tilt_time_constant)
        self.tilt_check = TiltCrossCheck(*_check_settings(settings))
        self.joint_rates = JointRateCheck(())
        self._clock_jumps = deque()       # step counts of the recent jumps back
        self._check_stamp_ns = None       # stamp of the imu sample last cross-checked
        self.tilt_disagreement = 0.0      # the cross-check's largest filtered difference, rad
        self._limits_of(settings)
        self._gyro = None                 # body rates of the latest usable imu, rad/s
        self._specific_force = None       # its accelerometer, m/s^2 (None: not reported)
        self._skipped_stamps = 0          # imu samples skipped for their stamp, logged so far
        self.tilt_source = None           # what the latest tilt came from (TiltEstimate)
        self._fused = None                # the tilt filter's latest TiltEstimate
        #: The latest odometry estimate published (None until the first).
        self.odometry_state = None
        self.last_result = None
        self.last_command = ZERO_COMMAND
        self.last_twist = (0.0, 0.0)
        self.last_step_ns = None
        self.steps = 0

    def _limits_of(self, settings):
        supervision = settings.supervision
        self._joint_limits = supervision.joint_limits(self.layout)
        rates = supervision.rate_limits(self.layout)
        names = self.layout.names
        self.joint_rates.limits = [(k, name, rates[name]) for k, name in enumerate(names)
                                   if name in rates]
        self._velocity_limits = supervision.velocity_limits(self.layout)
        self._period = 1.0 / settings.control.control_rate
        self._jump_window_steps = round(CLOCK_JUMP_WINDOW / self._period)

    # --- parameters -------------------------------------------------------------------------
    def configure(self, settings):
        """Take new settings (:class:`~duaxel_control.parameters.ControllerSettings`).

        What was learnt is kept where it still applies: the limiters' motion, the inputs'
        history, the odometry's pose and gyro bias; the tilt filter restarts if its source or
        time constant changed. The joint names and the control rate are fixed after start-up.
        """
        old, self.settings = self.settings, settings
        self.controller.configure(**{f.name: getattr(settings.control, f.name)
                                     for f in fields(settings.control)})
        for axis in AXES:
            self.limiters[axis] = settings.limits.limiter(axis).keep_history(self.limiters[axis])
        self.supervisor.configure(settings.supervision, settings.control, settings.limits)
        if (settings.geometry, settings.odometry_config) != (old.geometry, old.odometry_config):
            self.odometry = self.odometry.with_model(settings.geometry, settings.odometry_config)
        if _terrain_settings(settings.control) != _terrain_settings(old.control):
            self.terrain = terrain_model(settings.control)
        if _filter_settings(settings.tilt) != _filter_settings(old.tilt):
            self.tilt = ImuOdometryPairing(time_constant=settings.tilt.tilt_time_constant)
        self.tilt_check.configure(*_check_settings(settings))
        self._limits_of(settings)

    # --- inputs -----------------------------------------------------------------------------
    def receive_twist(self, now_ns, linear, angular, stamp_ns=None):
        """A ``cmd_vel`` arrived (``stamp_ns``: a ``TwistStamped``'s stamp); a warning or None."""
        try:
            value, reason = finite_twist(linear, angular)
        except (TypeError, ValueError, OverflowError) as failure:
            value, reason = None, _unexpected('cmd_vel', failure)
        return self.supervisor.receive_twist(now_ns, value, reason, stamp_ns)

    def receive_joint_state(self, now_ns, msg):
        """A ``JointState`` arrived. Returns the text to log as an ERROR, or None."""
        try:
            value, error = select_joints(
                msg.name, msg.position, msg.velocity, self.layout.names,
                velocities_needed=self.layout.wheel_joints, limits=self._joint_limits,
                velocity_limits=self._velocity_limits)
            stamp_ns = stamp_to_ns(msg.header.stamp)
            if value is not None:
                error = self.joint_rates.check(stamp_ns or now_ns, value.positions)
                if error:
                    value = None
        except Exception as failure:  # noqa: BLE001 - no message may kill the controller
            value, error, stamp_ns = None, _unexpected('joint_states', failure), None
        return self.supervisor.receive_sensor('joint_states', now_ns, stamp_ns, value, error)

    def receive_imu(self, now_ns, msg):
        """An ``Imu`` arrived. Returns the text to log as an ERROR, or None."""
        try:
            stamp_ns = stamp_to_ns(msg.header.stamp)
            supervision = self.settings.supervision
            sample, error = imu_sample(msg, gyro_range=supervision.gyro_range,
                                       accelerometer_range=supervision.accelerometer_range)
            self._gyro = self._specific_force = value = None
            if sample is not None:
                self._gyro = sample.angular_velocity
                self._specific_force = sample.specific_force
                self.odometry.gyro_bias.sensor_noise(
                    _largest_variance(msg.angular_velocity_covariance),
                    _largest_variance(msg.linear_acceleration_covariance))
                value = self._body_tilt(stamp_ns or now_ns, sample)
                error = self._cross_check(stamp_ns or now_ns, sample)
                if error:
                    value = None
        except Exception as failure:  # noqa: BLE001 - no message may kill the controller
            self._gyro, self._specific_force, self.tilt_source = None, None, None
            self._fused = None
            self.tilt.reset()
            value, error, stamp_ns = None, _unexpected('imu', failure), None
        return self.supervisor.receive_sensor('imu', now_ns, stamp_ns, value, error)

    def _cross_check(self, stamp_ns, sample):
        """The tilt sources of one imu judged together (:mod:`~duaxel_control.tilt_check`).

        Returns the reason to refuse the imu, or None; the WARN goes to the supervisor. The
        same with either ``tilt_source``: the AHRS's orientation, the filter's fused tilt
        (run beside the AHRS with ``tilt_source: orientation``) and the accelerometer's.
        """
        previous, self._check_stamp_ns = self._check_stamp_ns, stamp_ns
        if previous is not None and stamp_ns <= previous:
            return None                          # a skipped sample: nothing new to judge
        dt = 0.0 if previous is None else min((stamp_ns - previous) / 1e9, 1.0)
        estimator = self.tilt.estimator
        orientation = sample.orientation
        estimate = self._fused
        fused = ((estimate.roll, estimate.pitch)
                 if estimate is not None and estimate.source in ('fused', 'gyro') else None)
        verdict = self.tilt_check.update(dt, {
            'ahrs': (orientation.roll, orientation.pitch), 'fused': fused,
            'accelerometer': estimator.accelerometer_tilt}, gated=estimator.gated)
        self.supervisor.tilt_warning = verdict.warning
        self.tilt_disagreement = verdict.disagreement
        return verdict.error

    def _body_tilt(self, stamp_ns, sample):
        """The roll and pitch the controller and odometry use, from one (usable) imu.

        ``tilt_source`` 'orientation': the IMU's own. 'fused': the gyro (less the odometry's
        standstill bias) and the accelerometer (less the odometry's acceleration) through
        :class:`~duaxel_control.tilt_estimator.ImuOdometryPairing`. The filter runs with
        either source (its estimate is :attr:`_fused`, a source of the cross-check). The yaw
        stays the IMU's (nothing uses it).
        """
        orientation, gyro = sample.orientation, sample.angular_velocity
        bias = None
        if gyro is not None and self.odometry_state is not None:
            bias = self.odometry_state.gyro_bias
            gyro = (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2])
        estimate = self.tilt.update(stamp_ns, (orientation.roll, orientation.pitch), gyro,
                                    sample.specific_force, gyro_bias=bias)
        self._fused = estimate
        if self.settings.tilt.tilt_source != 'fused':
            self.tilt_source = 'imu'
            return orientation
        self.tilt_source = estimate.source
        return Tilt(estimate.roll, estimate.pitch, orientation.yaw)

    def drop(self, name, now_ns, reason):
        """A message of input ``name`` not even read (oversize); returns the warning."""
        return self.supervisor.drop_sensor(name, now_ns, reason)

    def input_stamps(self):
        """Header stamps (ns) of the latest ``joint_states``, ``imu`` and stamped ``cmd_vel``."""
        inputs = self.supervisor
        return {'joint_states': inputs.joints.stamp_ns, 'imu': inputs.imu.stamp_ns,
                'cmd_vel': inputs.cmd.stamp_ns}

    def input_counts(self):
        """How many messages of each input arrived (usable, refused or dropped unread)."""
        inputs = self.supervisor
        return {'joint_states': inputs.joints.count, 'imu': inputs.imu.count,
                'cmd_vel': inputs.cmd.count}

    # --- the control step -------------------------------------------------------------------
    def step(self, now_ns):
        """One control step at ``now_ns``; returns the :class:`ControlOutput` to publish.

        Raises only on a programming error (the node turns that into :meth:`fail`).
        """
        log = []
        dt = self._advance_clock(now_ns, log)
        supervisor = self.supervisor
        faults, waiting = supervisor.faults(now_ns), supervisor.waiting(now_ns)
        if faults or waiting:
            clock = [supervisor.clock_warning] if supervisor.clock_warning else []
            return self._stop('wheels stopped: ' + '; '.join(faults + waiting + clock), log,
                              level=ERROR if faults else WARN)

        desired, fresh, cmd_age = supervisor.command(now_ns)
        # After a gap (a fault stop, a paused sim) the limiters ramp from rest instead of
        # jumping by the whole gap's worth of acceleration.
        limiter_dt = min(dt, 2.0 * self._period)
        linear, angular = limit_twist(self.limiters['linear.x'], self.limiters['angular.z'],
                                      desired[0], desired[1], limiter_dt)
        joints = supervisor.joints.value
        state = self._rover_state(joints)
        odometry = self._update_odometry(now_ns, dt, state, joints.velocities, log)
        self._log_skipped_stamps(log)
        calibration = self.odometry.calibration
        if self.odometry_state is not None and not calibration.calibrated:
            # The gyro bias is not known yet: hold the wheels until a still window has it.
            return self._stop(f'{calibration.message}: wheels held', log, odometry, level=WARN)
        ground = self._ground(odometry, state, dt)
        try:
            result = self.controller.step(linear, angular, state, dt, ground)
        except ValueError as error:
            supervisor.hold(now_ns, 'a failed control step')
            return self._stop(f'control step failed ({error}): wheels stopped', log, odometry)
        speeds = tuple(float(v) for v in result.wheel_speeds)
        if len(speeds) != 4 or not math.isfinite(sum(speeds)):
            supervisor.hold(now_ns, 'a non-finite control output')
            return self._stop(f'control law gave non-finite wheel speeds {list(speeds)}: '
                              'wheels stopped — report this with the inputs in the '
                              'diagnostics', log, odometry)
        measured = state.wheel_speeds if joints.velocities is not None else None
        tracking = supervisor.tracking.update(now_ns, self.last_command, measured)
        self.last_result = result
        self.last_twist = (linear, angular)
        level, message = supervisor.judge(now_ns, result, desired, fresh, cmd_age,
                                          moving=self.last_twist != (0.0, 0.0),
                                          tracking=tracking)
        self.last_command = speeds
        offset = float(result.heading_offset)
        return ControlOutput(speeds, offset if math.isfinite(offset) else 0.0, odometry, result,
                             level, message, tuple(log))

    def fail(self, error):
        """The stop after an unexpected exception in :meth:`step` (``error``, with traceback)."""
        reason = f'control step failed ({type(error).__name__}: {error})'
        now_ns = self.last_step_ns if self.last_step_ns is not None else 0
        self.supervisor.hold(now_ns, 'a failed control step')
        return self._stop(short(reason, 100) + ': wheels stopped (traceback in the log)',
                          [(ERROR, f'control step failed:\n{traceback.format_exc()}')])

    def _advance_clock(self, now_ns, log):
        """``dt`` since the previous step (s); a clock that jumped back resets the history."""
        previous, self.last_step_ns = self.last_step_ns, now_ns
        self.steps += 1
        self._clock_warning_expires()
        if previous is None:
            return self._period
        if now_ns >= previous:
            return (now_ns - previous) / 1e9
        # A simulation reset: the rover restarted from rest on a new timeline.
        jumps = self._clock_jumps
        jumps.append(self.steps)
        while jumps and self.steps - jumps[0] > self._jump_window_steps:
            jumps.popleft()
        self.controller.reset()
        for limiter in self.limiters.values():
            limiter.reset()
        self.supervisor.clock_jumped_back(now_ns)
        self.odometry.reset(_pose(self.odometry.state))   # the pose is kept
        self.terrain.reset()
        self.tilt.reset()
        self.tilt_check.reset()
        self.joint_rates.reset()
        self._check_stamp_ns = None
        log.append((WARN, f'clock jumped back by {(previous - now_ns) / 1e9:.3f} s (simulation '
                          'reset?): controller history reset, inputs received before the jump '
                          'dropped'))
        if len(jumps) >= CLOCK_JUMPS_WARN:
            warning = (f'clock jumped back {len(jumps)} times in {CLOCK_JUMP_WINDOW:g} s: '
                       'another /clock publisher (a second simulator or bag player)?')
            self.supervisor.clock_warning = warning
            log.append((WARN, warning))
        return self._period

    def _clock_warning_expires(self):
        """The repeated-jump warning stays a window after the last jump back."""
        jumps = self._clock_jumps
        if jumps and self.steps - jumps[-1] > self._jump_window_steps:
            jumps.clear()
            self.supervisor.clock_warning = None

    def _rover_state(self, joints):
        """The library's :class:`RoverState` from the latest joint_states and imu."""
        tilt, layout = self.supervisor.imu.value, self.layout
        wheel_speeds = (layout.wheel_speeds(joints.velocities) if joints.velocities is not None
                        else self.last_command)
        steer_rear, steer_front = layout.steer(joints.positions)
        return RoverState(steer_rear=steer_rear, steer_front=steer_front,
                          front_roll=layout.front_roll(joints.positions),
                          body_roll=tilt.roll, body_pitch=tilt.pitch, wheel_speeds=wheel_speeds)

    def _update_odometry(self, now_ns, dt, state, velocities, log):
        """Advance the odometry from this step's (checked) readings; the new state or None.

        Without wheel velocities or gyro rates there is nothing to integrate (None).
        """
        if velocities is None or self._gyro is None:
            return None
        try:
            odometry = self.odometry.update(
                dt, self.layout.wheel_speeds(velocities), state.steer_rear, state.steer_front,
                state.front_roll, state.body_roll, state.body_pitch, self._gyro,
                self._specific_force)
        except ValueError as error:   # the estimate skips a step; the rover keeps driving
            log.append((WARN, f'odometry step skipped: {error}'))
            return None
        self.odometry_state = odometry
        if dt > 0.0:
            self.tilt.odometry_step(now_ns, odometry.linear)
        return odometry

    def _ground(self, odometry, state, dt):
        """The ground of this step for the library step: the terrain model's, or None.

        ``ground_reference: contacts`` gives None (the paper's reference, nothing to say);
        without an odometry estimate the model has no pose to place the contacts with.
        """
        if self.settings.control.ground_reference != 'terrain':
            return None
        if odometry is None:
            return GroundEstimate(False, 'no odometry to place the contact points with')
        return self.terrain.update((odometry.x, odometry.y, odometry.yaw, state.body_roll,
                                    state.body_pitch), state.steer_rear, state.steer_front,
                                   state.front_roll, state.wheel_speeds, dt)

    def _log_skipped_stamps(self, log):
        """A WARN for imu samples skipped since the last one (a repeated or older stamp)."""
        skipped = self.tilt.skipped_stamps
        if skipped > self._skipped_stamps:
            log.append((WARN, f'imu stamp not after the previous one: {skipped} samples skipped '
                              'so far (the tilt filter kept its state)'))
            self._skipped_stamps = skipped

    def _stop(self, reason, log, odometry=None, level=ERROR):
        """Zero command, limiters and library history reset, ``reason`` at ``level``."""
        for limiter in self.limiters.values():
            limiter.reset()
        self.controller.reset()
        self.supervisor.tracking.reset()
        self.last_result = None
        self.last_twist = (0.0, 0.0)
        self.last_command = ZERO_COMMAND
        return ControlOutput(ZERO_COMMAND, 0.0, odometry, None, level, reason, tuple(log))

    def zero(self):
        """Forget the limiters' speeds and command zero (the shutdown path)."""
        for limiter in self.limiters.values():
            limiter.reset()
        self.last_command = ZERO_COMMAND
        return ZERO_COMMAND

    # --- diagnostics ------------------------------------------------------------------------
    def diagnostic_values(self, now_ns, result_keys=()):
        """``{key: value}`` of the latest step for ``/diagnostics`` (values not yet text).

        The step result's fields follow the library's ``StepResult``; after a stop they read
        ``n/a`` (``result_keys``: the keys of the last result shown, kept by the caller).
        """
        if self.last_result is not None:
            pairs = result_values(self.last_result)
        else:
            pairs = {key: 'n/a' for key in result_keys}
        control = self.settings.control
        pairs.update({name: getattr(control, name) for name in (
            'roll_compensation', 'steer_compensation', 'velocity_scaling')})
        pairs.update({
            'linear_limited': self.last_twist[0], 'angular_limited': self.last_twist[1],
            'wheel_commands': [round(v, 6) for v in self.last_command],
            'step_time_ns': 'n/a' if self.last_step_ns is None else self.last_step_ns,
        })
        state = self.odometry_state
        if state is None:
            pairs.update({'odom_residual': 'n/a', 'odom_distance': 'n/a'})
        else:
            bias = self.odometry.gyro_bias
            pairs.update({'odom_residual': state.residual, 'odom_distance': state.distance,
                          'odom_gyro_bias': [round(b, 9) for b in state.gyro_bias],
                          'odom_gyro_bias_z': state.gyro_bias[2],
                          'odom_bias_windows_refused': bias.windows_refused,
                          'odom_bias_windows_accepted': bias.windows_accepted})
        calibration = self.odometry.calibration
        pairs.update({'gyro_calibration': calibration.message,
                      'gyro_calibration_restarts': calibration.restarts,
                      'imu_stamps_skipped': self.tilt.skipped_stamps,
                      'tilt_disagreement': round(self.tilt_disagreement, 6),
                      'accelerometer_gated_time': round(self.tilt_check.gated_time, 3),
                      'accelerometer_gated_total': round(self.tilt_check.gated_total, 3),
                      'tilt_bias': [round(b, 9) for b in self.tilt.estimator.bias]})
        pairs.update(self.supervisor.ages(now_ns))
        return pairs


def _filter_settings(tilt):
    """What the tilt filter restarts for (the cross-check's bounds apply as they are)."""
    return tilt.tilt_source, tilt.tilt_time_constant


def _check_settings(settings):
    """The :class:`TiltCrossCheck` arguments of a ``ControllerSettings``."""
    tilt = settings.tilt
    return (tilt.tilt_disagreement_warn, tilt.tilt_disagreement_stop, tilt.tilt_check_time,
            settings.supervision.max_tilt, tilt.accelerometer_gated_warn_time)


def terrain_model(config):
    """The :class:`TerrainModel` of a :class:`~duaxel_control.controller.ControllerConfig`."""
    return TerrainModel(config.geometry, max_slope=config.max_terrain_slope,
                        min_travel=config.slope_min_travel, slope_window=config.slope_window)


def _terrain_settings(config):
    return (config.geometry, config.max_terrain_slope, config.slope_min_travel,
            config.slope_window)


def _largest_variance(covariance):
    """The largest diagonal entry of a row-major 3x3 covariance (0 if it has none)."""
    if len(covariance) != 9:
        return 0.0
    return max(float(covariance[0]), float(covariance[4]), float(covariance[8]))


def _pose(state):
    """``(x, y, z, roll, pitch, yaw)`` of an :class:`~duaxel_control.odometry.OdometryState`."""
    return (state.x, state.y, state.z, state.roll, state.pitch, state.yaw)


def _unexpected(name, error):
    """The refusal text of a message whose conversion raised ``error``."""
    return f'{name} unreadable ({type(error).__name__}: {short(str(error), 80)})'


__all__ = ['AXES', 'ControllerRuntime', 'ControlOutput', 'ERROR', 'OK', 'WARN']
