"""Input supervision of the controller: freshness, faults, the stop that holds, status, no ROS.

The ``duaxel_controller`` node converts each message (``ros_conversions``) and hands the plain
values to a :class:`Supervisor`; each control step asks it whether the rover may drive
(:meth:`Supervisor.faults`), which twist to drive (:meth:`Supervisor.command`) and, after the
library step, which status to show (:meth:`Supervisor.judge`). Every decision about the
inputs lives here, so it is tested without a middleware.

Times are integer nanoseconds on the node clock (``use_sim_time`` makes that ``/clock``);
durations are seconds. ``values`` is the ``{name: value}`` dict of
:mod:`duaxel_control.parameters`.

Rules (``docs/reliability.md`` lists the case behind each):

- an input is *stale* when its last arrival is older than its timeout or, with
  ``sensor_freshness: stamp``, when its header stamp is (a frozen or far-past stamp; a stamp
  far in the future means the clocks disagree);
- an *unusable* input (a refused reading, a tipping rover, an IMU without orientation) stops
  the wheels and the stop holds ``fault_hold_time`` after the last unusable message, so
  garbage interleaved with good data gives a stop, not stop-and-go;
- a wheel whose measured speed stays more than ``wheel_tracking_tolerance`` away from its
  command is a WARN after ``wheel_tracking_warn_time`` and an ERROR after
  ``wheel_tracking_error_time``, naming the wheel.
"""

from dataclasses import fields, is_dataclass
import math
import re

from duaxel_control.interface import NS_PER_S, WHEELS

#: Status levels, equal to ``diagnostic_msgs/DiagnosticStatus`` OK, WARN, ERROR.
OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
#: Longest text of one diagnostic message or value (``ros2 topic echo`` cuts at 128).
MAX_TEXT = 128

#: Where each input comes from, for the hint of its fault message.
SOURCES = {'joint_states': 'the joint_state_broadcaster', 'imu': 'the IMU driver',
           'cmd_vel': 'the teleop'}
_NUMBER = re.compile(r'[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|nan|inf')


class JointLayout:
    """Where each joint of the controller sits in a :class:`~.ros_conversions.JointSelection`.

    The node selects ``(rear_steer, front_steer, front_roll, *wheels)`` out of each
    ``JointState``; these names say which is which instead of ``positions[0..2]``.

    >>> layout = JointLayout('rs', 'fs', 'fr', ['rl', 'rr', 'fl', 'fr_w'])
    >>> layout.names
    ('rs', 'fs', 'fr', 'rl', 'rr', 'fl', 'fr_w')
    >>> layout.wheel_speeds((0.1, 0.2, 0.3, 1.0, 2.0, 3.0, 4.0))
    (1.0, 2.0, 3.0, 4.0)
    """

    STEER_REAR, STEER_FRONT, FRONT_ROLL = 0, 1, 2
    WHEELS = slice(3, 7)

    def __init__(self, rear_steer, front_steer, front_roll, wheels):
        self.names = (rear_steer, front_steer, front_roll, *wheels)
        self.steer_joints = (rear_steer, front_steer)
        self.roll_joint = front_roll
        self.wheel_joints = tuple(wheels)

    @classmethod
    def from_values(cls, values):
        """The layout named by the joint parameters."""
        return cls(values['rear_steer_joint'], values['front_steer_joint'],
                   values['front_roll_joint'], values['wheel_joints'])

    def limits(self, values):
        """``{joint: (largest plausible |position|, parameter)}`` of the steer and roll joints."""
        steer = (values['steer_joint_limit'], 'steer_joint_limit')
        roll = (values['roll_joint_limit'], 'roll_joint_limit')
        return {self.names[0]: steer, self.names[1]: steer, self.names[2]: roll}

    def velocity_limits(self, values):
        """``{wheel joint: (largest plausible |velocity|, parameter)}``, rad/s."""
        limit = (values['wheel_velocity_limit'], 'wheel_velocity_limit')
        return dict.fromkeys(self.wheel_joints, limit)

    def steer(self, positions):
        """``(rear, front)`` steer angles Psi, rad."""
        return positions[self.STEER_REAR], positions[self.STEER_FRONT]

    def front_roll(self, positions):
        """Front roll joint angle, rad."""
        return positions[self.FRONT_ROLL]

    def wheel_speeds(self, velocities):
        """Wheel speeds in command order, rad/s."""
        return tuple(velocities[self.WHEELS])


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


def short(text, limit=MAX_TEXT):
    """``text`` cut to ``limit`` characters with an ellipsis.

    >>> short('x' * 200)[-4:], len(short('x' * 200))
    ('xxx…', 128)
    """
    return text if len(text) <= limit else text[:limit - 1] + '…'


class Supervisor:
    """Judges the inputs of the controller; one per node. ``values`` are the parameters."""

    def __init__(self, values, topics=None):
        self.values = dict(values)
        self.topics = dict(topics or {})       # input name -> resolved topic, for the hints
        self.cmd, self.joints, self.imu = Input('cmd_vel'), Input('joint_states'), Input('imu')
        self._cmd_warning = None                # (text, ns) of the last refused cmd_vel
        self._sensor_warning = None             # (text, ns) of the last dropped message
        self._hold_until_ns = None              # the stop holds until then (node clock)
        self._hold_reason = None
        #: A warning about the ROS graph (e.g. a cmd_vel publisher of the other type), or None.
        self.graph_warning = None
        self.tracking = TrackingMonitor(values)

    def configure(self, values):
        """Take new parameter values (validated by the caller); the input history is kept."""
        self.values = dict(values)
        self.tracking.configure(values)

    # --- inputs -----------------------------------------------------------------------------
    def _hold(self, now_ns, reason):
        hold = self.values['fault_hold_time']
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
                if tilt > self.values['max_tilt']:
                    data.value, data.error = None, (
                        f'tipping: tilt {tilt:.2f} rad (roll {value.roll:.2f}, pitch '
                        f"{value.pitch:.2f}) beyond max_tilt {self.values['max_tilt']:g} rad")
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
        timeout = self.values['cmd_vel_timeout']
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
        self.tracking.reset()

    # --- per step ---------------------------------------------------------------------------
    def faults(self, now_ns):
        """Reasons the wheels must stop now (empty: the sensors may be driven on)."""
        timeout = self.values['sensor_timeout']
        by_stamp = self.values['sensor_freshness'] == 'stamp'
        faults = []
        for data in (self.joints, self.imu):
            name, source = data.name, SOURCES[data.name]
            age = data.age(now_ns)
            stamp_age = data.stamp_age(now_ns)
            if age is None:
                since = ' since the clock jumped back' if data.count else ''
                topic = self.topics.get(name, name)
                faults.append(f'no {name} received yet{since}: check that {source} '
                              f'publishes {topic}')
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
            faults.append(f'{self._hold_reason} {self.values["fault_hold_time"]:g} s ago or '
                          f'less: stop held {left:.2f} s more (fault_hold_time)')
        return faults

    def hold(self, now_ns, reason):
        """Start the stop hold for a fault found outside the inputs (a failed step)."""
        self._hold(now_ns, reason)

    def command(self, now_ns):
        """``(desired twist, fresh, age)``: the latest cmd_vel, or zero once it timed out."""
        age = self.cmd.age(now_ns)
        fresh = age is not None and age <= self.values['cmd_vel_timeout']
        return (self.cmd.value if fresh else (0.0, 0.0)), fresh, age

    def judge(self, now_ns, result, desired, fresh, cmd_age, moving, tracking=()):
        """``(level, message)`` of a step that drove: warnings, or OK with what it does.

        ``result`` is the library's ``StepResult``; ``moving`` whether the limited twist is not
        zero; ``tracking`` the ``(level, reason)`` list of :class:`TrackingMonitor`.
        """
        values = self.values
        warnings, errors = [], []
        for warning in (self._cmd_warning, self._sensor_warning):
            if warning and (now_ns - warning[1]) / NS_PER_S <= values['cmd_vel_timeout']:
                warnings.append(warning[0])
        if fresh:
            for axis, wanted, unit in (('linear.x', desired[0], 'm/s'),
                                       ('angular.z', desired[1], 'rad/s')):
                limit = values[f'{axis}.max_velocity']
                if abs(wanted) > limit:
                    warnings.append(f'cmd_vel {axis} {wanted:g} {unit} beyond {axis}.'
                                    f'max_velocity {limit:g} {unit}: clamped')
        if result.steer_saturated:
            warnings.append(
                'turn radius below the passive-steering limit: steer held at max_steer_angle '
                f"{values['max_steer_angle']:g} rad — command a larger turn radius")
        if result.wheel_saturated:
            warnings.append(f"wheel speeds scaled down to max_wheel_speed "
                            f"{values['max_wheel_speed']:g} rad/s — command a lower speed")
        if not result.newton_converged:
            warnings.append(f'steer compensation did not converge in {result.newton_iterations}'
                            ' iterations: using the last good solution')
        if not fresh and cmd_age is not None and moving:
            # The teleop link died while driving: worth a warning until the rover stands.
            warnings.append(f'cmd_vel lost: none for {cmd_age:.1f} s (cmd_vel_timeout '
                            f"{values['cmd_vel_timeout']:g} s): braking to a stop — check "
                            'the teleop link')
        if self.graph_warning:
            warnings.append(self.graph_warning)
        for level, reason in tracking:
            (errors if level == ERROR else warnings).append(reason)
        if errors:
            return ERROR, '; '.join(errors + warnings)
        if warnings:
            return WARN, '; '.join(warnings)
        if not fresh:
            shown = 'no cmd_vel received yet' if cmd_age is None else \
                f'no cmd_vel for {cmd_age:.1f} s'
            return OK, (f"{shown} (cmd_vel_timeout {values['cmd_vel_timeout']:g} s): "
                        + ('stopping' if moving else 'standing still'))
        return OK, 'running'

    def ages(self, now_ns):
        """``{'cmd_vel_age': text, ...}``: seconds since each input arrived, or 'never'."""
        return {f'{data.name}_age': 'never' if data.age(now_ns) is None
                else f'{data.age(now_ns):.3f}' for data in (self.cmd, self.joints, self.imu)}


class TrackingMonitor:
    """Measured wheel speeds against the commands the wheels were given.

    :meth:`update` takes the command in force over the last period and the wheel speeds
    measured at its end (rad/s, command order); a wheel more than ``wheel_tracking_tolerance``
    away for ``wheel_tracking_warn_time`` is a WARN, for ``wheel_tracking_error_time`` an
    ERROR (a stalled, spinning or disconnected drive), each naming the wheel.

    >>> monitor = TrackingMonitor({'wheel_tracking_tolerance': 1.0,
    ...     'wheel_tracking_warn_time': 0.2, 'wheel_tracking_error_time': 0.5})
    >>> [monitor.update(k * 10**8, (2.0, 2.0, 2.0, 2.0), (2.0, 0.0, 2.0, 2.0)) for k in (0, 3)]
    [[], [(1, 'wheel rear_right not following: 0 rad/s measured, 2 rad/s commanded, for 0.3 s \
(wheel_tracking_tolerance 1 rad/s): stalled, spinning or disconnected drive?')]]
    """

    def __init__(self, values):
        self.configure(values)
        self.reset()

    def configure(self, values):
        """Take the tolerance and the times from the parameter values."""
        self.tolerance = values['wheel_tracking_tolerance']
        self.warn_ns = round(values['wheel_tracking_warn_time'] * NS_PER_S)
        self.error_ns = round(values['wheel_tracking_error_time'] * NS_PER_S)

    def reset(self):
        """Forget when each wheel started to deviate."""
        self._since = [None] * len(WHEELS)

    def update(self, now_ns, commanded, measured):
        """``[(level, reason), ...]`` for the wheels that do not follow (empty: all do)."""
        if commanded is None or measured is None:
            self.reset()
            return []
        verdicts = []
        for k, (wheel, want, got) in enumerate(zip(WHEELS, commanded, measured)):
            if not abs(got - want) > self.tolerance:
                self._since[k] = None
                continue
            if self._since[k] is None or self._since[k] > now_ns:
                self._since[k] = now_ns
            lasted = now_ns - self._since[k]
            if lasted < self.warn_ns:
                continue
            level = ERROR if lasted >= self.error_ns else WARN
            verdicts.append((level, f'wheel {wheel} not following: {got:.3g} rad/s measured, '
                             f'{want:.3g} rad/s commanded, for {lasted / NS_PER_S:.1f} s '
                             f'(wheel_tracking_tolerance {self.tolerance:g} rad/s): stalled, '
                             'spinning or disconnected drive?'))
        return verdicts


class StatusLog:
    """Decides which status changes reach the log: level or wording changes, throttled.

    A status is logged when its level or its wording (numbers aside) changes; an OK after an
    OK is not; one wording that flaps is logged at most once per ``min_interval`` wall
    seconds. :meth:`update` returns ``(level, text)`` to log, or None.

    >>> log = StatusLog()
    >>> log.update(ERROR, 'no imu for 0.6 s', 0.0), log.update(ERROR, 'no imu for 0.7 s', 0.1)
    ((2, 'no imu for 0.6 s'), None)
    >>> log.update(OK, 'running', 0.2)
    (0, 'recovered: running')
    """

    def __init__(self, min_interval=1.0, memory=100):
        self.min_interval = min_interval
        self.memory = memory
        self._logged = None                 # (level, message without numbers) last logged
        self._logged_at = {}                # that signature -> wall time it was last logged

    def update(self, level, message, wall_s):
        """The log line for a new status at wall time ``wall_s`` (s), or None."""
        signature = (level, _NUMBER.sub('#', message))
        if signature == self._logged:
            return None
        previous, self._logged = self._logged, signature
        if level == OK and (previous is None or previous[0] == OK):
            return None
        if wall_s - self._logged_at.get(signature, -math.inf) < self.min_interval:
            return None
        if len(self._logged_at) > self.memory:          # bounded memory
            self._logged_at.clear()
        self._logged_at[signature] = wall_s
        return level, (f'recovered: {message}' if level == OK else message)


def _field_items(result):
    if hasattr(result, '_asdict'):
        return result._asdict().items()
    if is_dataclass(result):
        return ((f.name, getattr(result, f.name)) for f in fields(result))
    raise TypeError(f'not a NamedTuple or dataclass: {type(result).__name__}')


#: Element names of a per-Axel pair and of a per-wheel quadruple in the diagnostics.
_ELEMENT_NAMES = {2: ('rear', 'front'), 4: WHEELS}


def result_values(result, skip=('wheel_speeds',)):
    """``{key: value}`` of every field of a step result, sequences split per Axel / wheel.

    The diagnostics follow the library's ``StepResult`` as it grows, with no second list.

    >>> from typing import NamedTuple
    >>> class R(NamedTuple):
    ...     steer_target: tuple
    ...     converged: bool
    >>> result_values(R((0.1, 0.2), True))
    {'steer_target_rear': 0.1, 'steer_target_front': 0.2, 'converged': True}
    """
    pairs = {}
    for name, value in _field_items(result):
        if name in skip:
            continue
        if isinstance(value, (tuple, list)) or getattr(value, 'ndim', 0) == 1:
            value = list(value)
            labels = _ELEMENT_NAMES.get(len(value), tuple(range(len(value))))
            pairs.update({f'{name}_{label}': v for label, v in zip(labels, value)})
        else:
            pairs[name] = value
    return pairs


def shown(value):
    """A diagnostic value as text: bools lower case, floats to 6 digits, at most 128 chars.

    >>> shown(True), shown(0.123456789), shown([1.0, 2.0])
    ('true', '0.123457', '[1.0, 2.0]')
    """
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f'{value:.6g}'
    if hasattr(value, 'item') and getattr(value, 'ndim', 1) == 0:
        return shown(value.item())
    return short(str(value))


def summary(message, limit=MAX_TEXT):
    """``(short message, [reasons])``: the first reason (cut) and how many more, all reasons.

    A status joins its reasons with ``'; '``; the diagnostic message shows the first one and
    the count, each reason goes to its own value.

    >>> summary('a; b; c')
    ('a; b; c', ['a', 'b', 'c'])
    >>> summary('a' * 100 + '; ' + 'b' * 100)[0][-12:]
    'aa (+1 more)'
    """
    reasons = message.split('; ')
    if len(message) <= limit:
        return message, reasons
    more = f' (+{len(reasons) - 1} more)' if len(reasons) > 1 else ''
    return short(reasons[0], limit - len(more)) + more, reasons


def reason_values(reasons, limit=MAX_TEXT):
    """``{key: text}``: reason ``k`` as ``reason_k``, continued in ``reason_k_2``, ... (<= limit).

    >>> reason_values(['ab', 'cdefg'], limit=3)
    {'reason_1': 'ab', 'reason_2': 'cde', 'reason_2_2': 'fg'}
    """
    values = {}
    for k, reason in enumerate(reasons, 1):
        for part, start in enumerate(range(0, max(len(reason), 1), limit), 1):
            values[f'reason_{k}' + (f'_{part}' if part > 1 else '')] = \
                reason[start:start + limit]
    return values


class ClockWatch:
    """Notices a node clock that does not move while the wall clock does (no ``/clock``).

    Call :meth:`check` with the node time (ns) and a wall time (s) now and then; it returns
    the wall seconds the node clock has stood still once that reaches ``after``, else None.

    >>> watch = ClockWatch(after=3.0)
    >>> watch.check(0, 0.0), watch.check(0, 2.0), watch.check(0, 3.5), watch.check(5, 4.0)
    (None, None, 3.5, None)
    """

    def __init__(self, after=3.0):
        self.after = after
        self._node_ns = None
        self._since = None

    def check(self, node_ns, wall_s):
        """Seconds the node clock stood still, once at least ``after``; else None."""
        if self._node_ns is None or node_ns != self._node_ns:
            self._node_ns, self._since = node_ns, wall_s
            return None
        still = wall_s - self._since
        return still if still >= self.after else None
