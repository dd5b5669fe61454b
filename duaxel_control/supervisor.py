"""Input supervision of the controller: freshness, faults, the stop that holds, status, no ROS.

The ``duaxel_controller`` node converts each message (``ros_conversions``) and hands the plain
values to a :class:`Supervisor`; each control step asks it whether the rover may drive
(:meth:`Supervisor.faults`), which twist to drive (:meth:`Supervisor.command`) and, after the
library step, which status to show (:meth:`Supervisor.judge`). Every decision about the
inputs lives here, so it is tested without a middleware.

Times are integer nanoseconds on the node clock (``use_sim_time`` makes that ``/clock``);
durations are seconds. The settings are typed configurations (:class:`SupervisorConfig`,
:class:`~duaxel_control.joint_layout.JointLayout`), each field declared once with its range
and meaning. The checks over time are in :mod:`~duaxel_control.input_checks`.

Rules (``docs/reliability.md`` lists the case behind each):

- an input is *stale* when its last arrival is older than its timeout or, with
  ``sensor_freshness: stamp``, when its header stamp is (a frozen or far-past stamp; a stamp
  far in the future means the clocks disagree);
- an input not received yet is, for ``sensor_startup_grace`` after the first control step, a
  WARN "waiting for joint_states, imu" (wheels stopped: drivers start after the controller),
  then the ERROR of a missing input;
- an *unusable* input (a refused reading, a tipping rover, an IMU without orientation) stops
  the wheels and the stop holds ``fault_hold_time`` after the last unusable message, so
  garbage interleaved with good data gives a stop, not stop-and-go;
- a wheel whose measured speed stays more than ``wheel_tracking_tolerance`` away from its
  command is a WARN after ``wheel_tracking_warn_time`` and an ERROR after
  ``wheel_tracking_error_time``, naming the wheel.
"""

from dataclasses import dataclass
import math

from duaxel_control.input_checks import TrackingMonitor
from duaxel_control.interface import NS_PER_S
from duaxel_control.settings import check_fields, setting
from duaxel_control.status import ERROR, OK, WARN

#: Where each input comes from, for the hint of its fault message.
SOURCES = {'joint_states': 'the joint_state_broadcaster', 'imu': 'the IMU driver',
           'cmd_vel': 'the teleop'}


_STOPS = ' (stop + ERROR)'


@dataclass(frozen=True)
class SupervisorConfig:
    """How the inputs are judged: timeouts, freshness, the fault hold, plausibility bounds."""

    cmd_vel_timeout: float = setting(
        0.5, 'Age after which the last cmd_vel is dropped and the rover brakes to a stop '
        'through the deceleration limits, s. Too long: a dead teleop keeps the rover driving.',
        unit='s', low=0.0, high=10.0, low_open=True)
    sensor_timeout: float = setting(
        0.5, 'Age of joint_states or imu (arrival and, with sensor_freshness stamp, header '
        'stamp) after which the wheels are stopped at once and an ERROR shown, s, above one '
        'control period. Too long drives blind on stale steer angles.', unit='s', low=0.0,
        high=10.0, low_open=True)
    sensor_startup_grace: float = setting(
        5.0, 'Time after the first control step during which a joint_states or imu not received '
        "yet is a WARN 'waiting for joint_states, imu' rather than an ERROR, s (the wheels stay "
        'stopped either way); 0 = an ERROR from the first step. Waiting for drivers that start '
        'with or after the controller is not a fault; too long hides a driver that never comes.',
        unit='s', low=0.0, high=60.0)
    sensor_freshness: str = setting(
        'stamp', "How the age of joint_states and imu is judged: 'stamp' (arrival and header "
        "stamp against the node clock: a frozen or far-past stamp is stale) or 'arrival' "
        "(arrival only, for drivers that do not stamp). Wrong: 'stamp' with an unstamped "
        "driver stops the rover (ERROR 'not stamped').", choices=('stamp', 'arrival'))
    fault_hold_time: float = setting(
        0.5, 'Shortest stop after an unusable joint_states or imu (or a failed step), s, at '
        'least 0.1 s: garbage interleaved with good data (up to 0.1 s apart) gives a stop, '
        'not stop-and-go. Too long delays the restart after one glitch.', unit='s', low=0.1,
        high=10.0)
    max_tilt: float = setting(
        0.8, 'Tilt of the body (angle between its z axis and the vertical, from the imu) '
        'beyond which the rover stops with ERROR tipping, rad, in (0, pi/2]. Too high drives '
        'on towards a roll-over.', unit='rad', low=0.0, high=math.pi / 2, low_open=True)
    wheel_tracking_tolerance: float = setting(
        1.0, "Difference between a wheel's measured speed (joint_states velocity) and its "
        'command beyond which the wheel is not following, rad/s. Too low warns while the '
        'drives accelerate.', unit='rad/s', low=0.0, high=100.0, low_open=True)
    wheel_tracking_warn_time: float = setting(
        0.4, 'How long a wheel may not follow before a WARN naming it, s.', unit='s', low=0.0,
        high=10.0, low_open=True)
    wheel_tracking_error_time: float = setting(
        0.8, 'How long a wheel may not follow before an ERROR naming it (a stalled, spinning '
        'or disconnected drive), s, at least wheel_tracking_warn_time.', unit='s', low=0.0,
        high=10.0, low_open=True)
    steer_joint_limit: float = setting(
        1.1, '|angle| of a steering joint above which a joint_states reading is refused as '
        'implausible' + _STOPS + ', rad, in (0, pi), above max_steer_angle. Set a little above '
        'the joint range (urdf/duaxel.urdf: 1.0 rad): too low stops the rover at the joint '
        'stop; too high lets an encoder fault or degrees published as radians drive the '
        'feedback.', unit='rad', low=0.0, high=math.pi, low_open=True, high_open=True)
    roll_joint_limit: float = setting(
        0.6, '|angle| of the front roll joint above which a joint_states reading is refused as '
        'implausible' + _STOPS + ', rad, in (0, pi). Set a little above the joint range '
        '(urdf/duaxel.urdf: 0.5 rad): too low stops the rover on big obstacles; too high lets '
        'a bad reading steer the roll compensation.', unit='rad', low=0.0, high=math.pi,
        low_open=True, high_open=True)
    steer_rate_limit: float = setting(
        10.0, 'Rate of a steering joint above which a joint_states reading is refused as '
        'implausible' + _STOPS + ', rad/s: its change since the last accepted reading, less '
        'JOINT_RATE_MARGIN, over the stamps between them. Set to what the joint can do '
        '(urdf/duaxel.urdf: 10 rad/s): too low refuses fast steering; too high lets a second, '
        'hung driver interleave a frozen angle with the real one.', unit='rad/s', low=0.0,
        high=1000.0, low_open=True)
    roll_rate_limit: float = setting(
        10.0, 'Rate of the front roll joint above which a joint_states reading is refused as '
        'implausible' + _STOPS + ', rad/s, as steer_rate_limit (urdf/duaxel.urdf: 10 '
        'rad/s).', unit='rad/s', low=0.0, high=1000.0, low_open=True)
    wheel_velocity_limit: float = setting(
        30.0, '|velocity| of a wheel joint above which a joint_states reading is refused as '
        'implausible' + _STOPS + ', rad/s, above max_wheel_speed: faster than the drives can '
        'turn. Too low stops the rover when a wheel spins free; too high lets a garbage '
        'reading into the odometry and Alg. 2.', unit='rad/s', low=0.0, high=1000.0,
        low_open=True)
    gyro_range: float = setting(
        34.9, "Full scale of the IMU's gyro, rad/s, per axis (2000 deg/s for a VN-100 class "
        'unit): an imu with a rate beyond it is refused' + _STOPS + ', since the gyro cannot '
        'have measured it. Too low refuses real motion; too high lets garbage rates into the '
        'tilt and heading.', unit='rad/s', low=0.0, high=1000.0, low_open=True)
    accelerometer_range: float = setting(
        156.9, "Full scale of the IMU's accelerometer, m/s^2, per axis (16 g for a VN-100 "
        'class unit): an imu with an acceleration beyond it is refused' + _STOPS + '.',
        unit='m/s^2', low=0.0, high=10000.0, low_open=True)

    def __post_init__(self):
        check_fields(self)
        if self.wheel_tracking_error_time < self.wheel_tracking_warn_time:
            raise ValueError('wheel_tracking_error_time must be at least '
                             'wheel_tracking_warn_time')

    def joint_limits(self, layout):
        """``{joint: (largest plausible |position|, parameter)}`` of the steer and roll joints."""
        steer = (self.steer_joint_limit, 'steer_joint_limit')
        roll = (self.roll_joint_limit, 'roll_joint_limit')
        return {layout.rear_steer_joint: steer, layout.front_steer_joint: steer,
                layout.front_roll_joint: roll}

    def rate_limits(self, layout):
        """``{joint: (largest plausible |rate|, parameter)}`` of the steer and roll joints."""
        steer = (self.steer_rate_limit, 'steer_rate_limit')
        roll = (self.roll_rate_limit, 'roll_rate_limit')
        return {layout.rear_steer_joint: steer, layout.front_steer_joint: steer,
                layout.front_roll_joint: roll}

    def velocity_limits(self, layout):
        """``{wheel joint: (largest plausible |velocity|, parameter)}``, rad/s."""
        return dict.fromkeys(layout.wheel_joints,
                             (self.wheel_velocity_limit, 'wheel_velocity_limit'))


class Input:
    """Latest message of one input: arrival and header stamp (ns), value, reason, count."""

    __slots__ = ('count', 'error', 'name', 'received_ns', 'stamp_ns', 'value')

    def __init__(self, name):
        self.name = name
        self.received_ns = None
        self.stamp_ns = None        # None: not stamped (a plain Twist) or not received yet
        self.value = None
        self.error = None
        self.count = 0

    def age(self, now_ns):
        """Seconds since the last arrival, None if none yet."""
        return None if self.received_ns is None else (now_ns - self.received_ns) / NS_PER_S

    def stamp_age(self, now_ns):
        """Seconds since the last header stamp (negative: in the future), None if none."""
        return None if self.stamp_ns is None else (now_ns - self.stamp_ns) / NS_PER_S


class Supervisor:
    """Judges the inputs of the controller; one per node.

    ``config`` is its :class:`SupervisorConfig`; ``control`` (a
    :class:`~duaxel_control.controller.ControllerConfig`) and ``limits`` (a
    :class:`~duaxel_control.speed_limiter.TwistLimits`) only give the limits its warnings
    name. ``topics`` maps input names to resolved topics, for the hints.
    """

    def __init__(self, config, control, limits, topics=None):
        self.topics = dict(topics or {})       # input name -> resolved topic, for the hints
        self.cmd, self.joints, self.imu = Input('cmd_vel'), Input('joint_states'), Input('imu')
        self._cmd_warning = None                # (text, ns) of the last refused cmd_vel
        self._sensor_warning = None             # (text, ns) of the last dropped message
        self._hold_until_ns = None              # the stop holds until then (node clock)
        self._hold_reason = None
        #: A warning about the ROS graph (e.g. a cmd_vel publisher of the other type), or None.
        self.graph_warning = None
        #: A warning about the imu's tilt sources (disagreement, gated accelerometer), or None.
        self.tilt_warning = None
        #: A warning about the node clock (it keeps jumping back), or None.
        self.clock_warning = None
        #: ``{input name: text}``: why an input may not arrive, from the ROS graph (a publisher
        #: whose QoS the subscription cannot match); said instead of the generic hint.
        self.input_hints = {}
        self._first_step_ns = None              # the first faults() call: the grace's start
        self._grace_over = False                # a clock jump ends the start-up grace
        self.tracking = TrackingMonitor(config)
        self.configure(config, control, limits)

    def configure(self, config, control, limits):
        """Take new (validated) configurations; the input history is kept."""
        self.config, self.control, self.limits = config, control, limits
        self.tracking.configure(config)

    # --- inputs -----------------------------------------------------------------------------
    def _hold(self, now_ns, reason):
        hold = self.config.fault_hold_time
        self._hold_until_ns = now_ns + round(hold * NS_PER_S)
        self._hold_reason = reason

    def receive_sensor(self, name, now_ns, stamp_ns, value, error):
        """A ``joint_states`` or ``imu`` reading (converted) arrived; ``error`` refuses it.

        Returns the text to log (an ERROR) for an unusable reading, else None.
        """
        data = self.joints if name == 'joint_states' else self.imu
        data.received_ns, data.stamp_ns, data.count = now_ns, stamp_ns, data.count + 1
        data.value, data.error = value, error
        if name == 'imu' and not error:
            if not (math.isfinite(value.roll) and math.isfinite(value.pitch)):
                # An estimator gone wrong is not level ground: the tilt is unknown.
                data.value, data.error = None, (
                    f'tilt unknown (roll {value.roll}, pitch {value.pitch}): the tilt '
                    'estimate is not finite')
            else:
                tilt = math.acos(max(-1.0, min(1.0, math.cos(value.roll)
                                               * math.cos(value.pitch))))
                if tilt > self.config.max_tilt:
                    data.value, data.error = None, (
                        f'tipping: tilt {tilt:.2f} rad (roll {value.roll:.2f}, pitch '
                        f'{value.pitch:.2f}) beyond max_tilt {self.config.max_tilt:g} rad')
        if data.error:
            self._hold(now_ns, f'{name} unusable')
            return f'{name} unusable: {data.error}'
        return None

    def drop_sensor(self, name, now_ns, reason):
        """A message that was not even read (oversize): counted, the previous reading kept."""
        data = {'joint_states': self.joints, 'imu': self.imu, 'cmd_vel': self.cmd}[name]
        data.count += 1
        self._sensor_warning = (f'{name} message dropped: {reason}', now_ns)
        return self._sensor_warning[0]

    def receive_twist(self, now_ns, twist, reason, stamp_ns=None):
        """A ``cmd_vel`` arrived: ``twist`` ``(linear, angular)`` or ``reason`` it is refused.

        ``stamp_ns`` is the header stamp of a ``TwistStamped`` (None or 0: "now"). A stamped
        command's age counts from its stamp; one older than ``cmd_vel_timeout`` is refused; one
        stamped in the future counts from its arrival (with a warning). Returns the text to
        log as a warning, or None.
        """
        self.cmd.count += 1
        timeout = self.config.cmd_vel_timeout
        command_ns = now_ns
        if stamp_ns:
            self.cmd.stamp_ns = stamp_ns
            command_ns = min(stamp_ns, now_ns)
            age = (now_ns - command_ns) / NS_PER_S
            if age > timeout:
                return self._refuse_twist(
                    f'stamped {age:.2f} s ago, older than cmd_vel_timeout {timeout:g} s — '
                    'check the clocks (use_sim_time?)', now_ns)
        if reason:
            return self._refuse_twist(reason + ' (treated as no new command)', now_ns)
        self.cmd.value, self.cmd.error, self.cmd.received_ns = twist, None, command_ns
        self._cmd_warning = None
        ahead = 0.0 if not stamp_ns else (stamp_ns - now_ns) / NS_PER_S
        if ahead > timeout:
            self._cmd_warning = (f'cmd_vel stamped {ahead:.2f} s in the future, taken as '
                                 'received now — check the clocks (use_sim_time?)', now_ns)
            return self._cmd_warning[0]
        return None

    def _refuse_twist(self, reason, now_ns):
        self._cmd_warning = (f'cmd_vel refused: {reason}', now_ns)
        return self._cmd_warning[0]

    def clock_jumped_back(self, now_ns):
        """A simulation reset: drop every input received "in the future" of ``now_ns``.

        Their receipt times belong to the old timeline; kept, they would look fresh (negative
        age) until the clock caught up, e.g. a dead teleop's last cmd_vel driving on.
        """
        for data in (self.cmd, self.joints, self.imu):
            if data.received_ns is not None and data.received_ns > now_ns:
                data.received_ns, data.stamp_ns, data.value = None, None, None
        for name in ('_cmd_warning', '_sensor_warning'):
            warning = getattr(self, name)
            if warning and warning[1] > now_ns:
                setattr(self, name, None)
        self._hold_until_ns = None
        self._grace_over = True
        self.tracking.reset()

    # --- per step ---------------------------------------------------------------------------
    def _in_grace(self, now_ns):
        """Seconds left of the start-up grace at ``now_ns``, or None once it is over."""
        if self._first_step_ns is None:
            self._first_step_ns = now_ns
            for data in (self.joints, self.imu):
                # Arrived at node time 0: before the clock ran (use_sim_time, no /clock yet),
                # so of unknown age by arrival; it counts from the first step (its stamp is
                # still judged).
                if data.received_ns == 0:
                    data.received_ns = now_ns
        left = self.config.sensor_startup_grace - (now_ns - self._first_step_ns) / NS_PER_S
        return None if self._grace_over or left <= 0.0 else left

    def _awaited(self, now_ns):
        """The inputs never received while the start-up grace lasts, and the seconds left."""
        left = self._in_grace(now_ns)
        if left is None:
            return (), None
        return tuple(d for d in (self.joints, self.imu) if d.count == 0), left

    def waiting(self, now_ns):
        """The WARN reasons of inputs not received yet within the start-up grace (or empty).

        Their wheels stay stopped as for a fault; :meth:`faults` leaves them out until
        ``sensor_startup_grace`` after the first step has passed.
        """
        awaited, left = self._awaited(now_ns)
        if not awaited:
            return []
        names = ', '.join(d.name for d in awaited)
        topics = ', '.join(self.topics.get(d.name, d.name) for d in awaited)
        return [f'waiting for {names} ({topics}): an ERROR in {left:.1f} s (sensor_startup_grace '
                f'{self.config.sensor_startup_grace:g} s)'] + [
                    self.input_hints[d.name] for d in awaited if d.name in self.input_hints]

    def faults(self, now_ns):
        """Reasons the wheels must stop now (empty: the sensors may be driven on).

        An input not received yet is left to :meth:`waiting` during the start-up grace.
        """
        timeout = self.config.sensor_timeout
        by_stamp = self.config.sensor_freshness == 'stamp'
        awaited, _ = self._awaited(now_ns)
        faults = []
        for data in (self.joints, self.imu):
            name, source = data.name, SOURCES[data.name]
            age = data.age(now_ns)
            stamp_age = data.stamp_age(now_ns)
            if data in awaited:
                continue
            if age is None:
                since = ' since the clock jumped back' if data.count else ''
                topic = self.topics.get(name, name)
                hint = self.input_hints.get(name, f'check that {source} publishes {topic}')
                faults.append(f'no {name} received yet{since}: {hint}')
            elif age > timeout:
                faults.append(f'no {name} for {age:.1f} s (sensor_timeout {timeout:g} s): '
                              f'check {source}')
            elif data.error:
                hint = 'the joint name parameters and ' if name == 'joint_states' else ''
                faults.append(f'{name} unusable ({data.error}): check {hint}{source}')
            elif by_stamp and data.stamp_ns == 0:
                faults.append(f'{name} not stamped (header.stamp 0): stamp it, or set '
                              'sensor_freshness: arrival')
            elif by_stamp and stamp_age is not None and abs(stamp_age) > timeout:
                when = f'{stamp_age:.1f} s ago' if stamp_age > 0 else \
                    f'{-stamp_age:.1f} s in the future'
                faults.append(f'{name} stamped {when} (sensor_timeout {timeout:g} s): frozen '
                              f'driver or clocks apart — check {source} (or sensor_freshness)')
        if not faults and self._hold_until_ns is not None and now_ns < self._hold_until_ns:
            left = (self._hold_until_ns - now_ns) / NS_PER_S
            faults.append(f'{self._hold_reason} {self.config.fault_hold_time:g} s ago or '
                          f'less: stop held {left:.2f} s more (fault_hold_time)')
        return faults

    def hold(self, now_ns, reason):
        """Start the stop hold for a fault found outside the inputs (a failed step)."""
        self._hold(now_ns, reason)

    def command(self, now_ns):
        """``(desired twist, fresh, age)``: the latest cmd_vel, or zero once it timed out."""
        age = self.cmd.age(now_ns)
        fresh = age is not None and age <= self.config.cmd_vel_timeout
        return (self.cmd.value if fresh else (0.0, 0.0)), fresh, age

    def judge(self, now_ns, result, desired, fresh, cmd_age, moving, tracking=()):
        """``(level, message)`` of a step that drove: warnings, or OK with what it does.

        ``result`` is the library's ``StepResult``; ``moving`` whether the limited twist is not
        zero; ``tracking`` the ``(level, reason)`` list of :class:`TrackingMonitor`.
        """
        timeout, limits = self.config.cmd_vel_timeout, self.limits
        warnings, errors = [], []
        for warning in (self._cmd_warning, self._sensor_warning):
            if warning and (now_ns - warning[1]) / NS_PER_S <= timeout:
                warnings.append(warning[0])
        if fresh:
            for axis, wanted, unit, limit in (
                    ('linear.x', desired[0], 'm/s', limits.linear_max_velocity),
                    ('angular.z', desired[1], 'rad/s', limits.angular_max_velocity)):
                if abs(wanted) > limit:
                    warnings.append(f'cmd_vel {axis} {wanted:g} {unit} beyond {axis}.'
                                    f'max_velocity {limit:g} {unit}: clamped')
        if result.steer_saturated:
            warnings.append(
                'turn radius below the passive-steering limit: steer held at max_steer_angle '
                f'{self.control.max_steer_angle:g} rad — command a larger turn radius')
        if result.wheel_saturated:
            warnings.append(f'wheel speeds scaled down to max_wheel_speed '
                            f'{self.control.max_wheel_speed:g} rad/s — command a lower speed')
        if not result.newton_converged:
            warnings.append(f'steer compensation did not converge in {result.newton_iterations}'
                            ' iterations: using the last good solution')
        if not fresh and cmd_age is not None and moving:
            # The teleop link died while driving: worth a warning until the rover stands.
            warnings.append(f'cmd_vel lost: none for {cmd_age:.1f} s (cmd_vel_timeout '
                            f'{timeout:g} s): braking to a stop — check '
                            'the teleop link')
        for warning in (self.tilt_warning, self.clock_warning, self.graph_warning):
            if warning:
                warnings.append(warning)
        warnings += self.input_hints.values()       # a publisher the inputs cannot match
        for level, reason in tracking:
            (errors if level == ERROR else warnings).append(reason)
        if errors:
            return ERROR, '; '.join(errors + warnings)
        if warnings:
            return WARN, '; '.join(warnings)
        if not fresh:
            shown = 'no cmd_vel received yet' if cmd_age is None else \
                f'no cmd_vel for {cmd_age:.1f} s'
            return OK, (f'{shown} (cmd_vel_timeout {timeout:g} s): '
                        + ('stopping' if moving else 'standing still'))
        return OK, 'running'

    def ages(self, now_ns):
        """``{'cmd_vel_age': text, ...}``: seconds since each input arrived, or 'never'."""
        return {f'{data.name}_age': 'never' if data.age(now_ns) is None
                else f'{data.age(now_ns):.3f}' for data in (self.cmd, self.joints, self.imu)}
