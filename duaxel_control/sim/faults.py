"""Field events a scenario injects at simulated times: pushes, sensor dropouts, gyro faults.

A scenario's ``faults:`` section (``docs/plant.md``) is a list of these events; the plant,
its sensor model and ``duaxel_sim`` ask one :class:`FaultSchedule` which of them are active at
a time ``t`` (s after the plant settled, the plant's clock):

* :class:`Push`: an external force ``force`` (N) and torque ``torque`` (N m), world frame, on the
  body (base_link, at its centre of mass), every physics step of ``at <= t < at + duration``;
  a hand on the rover.
* :class:`SensorDropout`: nothing published on ``topic`` (``imu`` or ``joint_states``) over the
  window; the sensor goes on sampling, so the other samples are those of a run without it.
* :class:`GyroStuck`: the gyro's ``axis`` channel (body frame) reads ``value`` (rad/s) over the
  window, whatever the rate and the noise.
* :class:`GyroBiasStep`: ``value`` (rad/s) added to the ``axis`` channel from ``at`` on.

A window's ``duration`` ``None`` lasts to the end of the run. Where events overlap, pushes add
up, bias steps add up, and a stuck channel reads the value of the last stuck event listed.
:func:`parse_faults` reads the section into these events, refusing what it does not
understand with a :class:`~.scenario_fields.ScenarioError` naming the field. No pybullet, no
ROS, so a ROS-free loop can use the same schedule.
"""

from dataclasses import dataclass
import math

from duaxel_control.sim.scenario_fields import (check_keys, choice, dotted, number,
                                                ScenarioError, shown, vector3)

#: The ``kind`` of each event in a scenario file.
FAULT_KINDS = ('push', 'sensor_dropout', 'gyro_stuck', 'gyro_bias_step')
#: The topics a :class:`SensorDropout` can silence.
DROPOUT_TOPICS = ('imu', 'joint_states')
#: Gyro channels (body frame axes) by name.
AXES = ('x', 'y', 'z')


@dataclass(frozen=True)
class Push:
    """A force ``force`` (N) and torque ``torque`` (N m) on the body, world frame, in a window."""

    at: float
    duration: float | None = None
    force: tuple = (0.0, 0.0, 0.0)
    torque: tuple = (0.0, 0.0, 0.0)
    kind = 'push'


@dataclass(frozen=True)
class SensorDropout:
    """No message on ``topic`` (``'imu'`` or ``'joint_states'``) from ``at`` for ``duration`` s."""

    at: float
    topic: str
    duration: float | None = None
    kind = 'sensor_dropout'


@dataclass(frozen=True)
class GyroStuck:
    """The gyro channel ``axis`` (``'x'``, ``'y'``, ``'z'``) reads ``value`` (rad/s) in a window."""

    at: float
    axis: str
    value: float
    duration: float | None = None
    kind = 'gyro_stuck'


@dataclass(frozen=True)
class GyroBiasStep:
    """``value`` (rad/s) added to the gyro channel ``axis`` from ``at`` on."""

    at: float
    axis: str
    value: float
    kind = 'gyro_bias_step'


def is_active(fault, t):
    """Whether ``fault`` acts at time ``t`` (s): ``at <= t < at + duration``.

    >>> is_active(Push(at=1.0, duration=0.5, force=(5.0, 0.0, 0.0)), 1.2)
    True
    >>> is_active(Push(at=1.0, duration=0.5, force=(5.0, 0.0, 0.0)), 1.5)
    False
    >>> is_active(GyroBiasStep(at=2.0, axis='z', value=1e-3), 1e6)
    True
    """
    if t < fault.at:
        return False
    duration = getattr(fault, 'duration', None)
    return duration is None or t < fault.at + duration


class FaultSchedule:
    """The events of a scenario, answering which act at a time ``t`` (s after settling).

    >>> schedule = FaultSchedule([GyroStuck(at=1.0, duration=2.0, axis='x', value=0.5),
    ...                           GyroBiasStep(at=2.0, axis='z', value=0.01)])
    >>> schedule.gyro(0.5, (0.1, 0.2, 0.3))
    (0.1, 0.2, 0.3)
    >>> schedule.gyro(2.5, (0.1, 0.2, 0.3))
    (0.5, 0.2, 0.31)
    >>> [type(f).__name__ for f in schedule.active(2.5)]
    ['GyroStuck', 'GyroBiasStep']
    """

    def __init__(self, faults=()):
        """Keep ``faults`` (:class:`Push`, :class:`SensorDropout`, ... instances) in order."""
        self.faults = tuple(faults)
        self._pushes = tuple(f for f in self.faults if isinstance(f, Push))
        self._dropouts = tuple(f for f in self.faults if isinstance(f, SensorDropout))
        self._gyro = tuple(f for f in self.faults if isinstance(f, (GyroStuck, GyroBiasStep)))

    def __bool__(self):
        """True when there is any event at all."""
        return bool(self.faults)

    @property
    def has_pushes(self):
        """Whether any :class:`Push` is scheduled (the plant then checks every physics step)."""
        return bool(self._pushes)

    @property
    def has_gyro_faults(self):
        """Whether any :class:`GyroStuck` or :class:`GyroBiasStep` is scheduled."""
        return bool(self._gyro)

    def active(self, t):
        """The events acting at ``t``, in the scenario's order."""
        return [fault for fault in self.faults if is_active(fault, t)]

    def push(self, t):
        """The summed ``(force, torque)`` (N, N m, world frame) of the pushes at ``t``, or None.

        >>> FaultSchedule([Push(at=0.0, duration=1.0, force=(10.0, 0.0, 0.0)),
        ...                Push(at=0.5, torque=(0.0, 0.0, 2.0))]).push(0.7)
        ((10.0, 0.0, 0.0), (0.0, 0.0, 2.0))
        """
        acting = [fault for fault in self._pushes if is_active(fault, t)]
        if not acting:
            return None
        force = tuple(math.fsum(f.force[i] for f in acting) for i in range(3))
        torque = tuple(math.fsum(f.torque[i] for f in acting) for i in range(3))
        return force, torque

    def dropped(self, topic, t):
        """Whether nothing is published on ``topic`` (``'imu'``, ``'joint_states'``) at ``t``."""
        return any(fault.topic == topic and is_active(fault, t) for fault in self._dropouts)

    def gyro(self, t, rates):
        """The gyro reading ``rates`` (rad/s, body x, y, z) with the gyro faults at ``t``.

        Bias steps add their value; a stuck channel then reads its value alone. Returns a
        tuple of floats (the values of ``rates`` when no gyro fault acts).
        """
        reading = None
        for fault in self._gyro:
            if not is_active(fault, t):
                continue
            if reading is None:
                reading = [float(v) for v in rates]
            i = AXES.index(fault.axis)
            if isinstance(fault, GyroBiasStep):
                reading[i] += fault.value
        if reading is None:
            return tuple(float(v) for v in rates)
        for fault in self._gyro:
            if isinstance(fault, GyroStuck) and is_active(fault, t):
                reading[AXES.index(fault.axis)] = fault.value
        return tuple(reading)


# ----------------------------------------------------------------------------------------------
# The ``faults:`` section of a scenario file.

#: The keys each event ``kind`` takes (``for`` is the window's duration, s).
FAULT_KEYS = {
    'push': {'kind', 'at', 'for', 'force', 'torque'},
    'sensor_dropout': {'kind', 'at', 'for', 'topic'},
    'gyro_stuck': {'kind', 'at', 'for', 'axis', 'value'},
    'gyro_bias_step': {'kind', 'at', 'axis', 'value'},
}


def parse_fault(data, where, duration):
    """One event of ``faults:``; ``duration`` is the drive's (an event must start within it)."""
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: must be a mapping, got {shown(data)}')
    kind = choice(data, 'kind', where, FAULT_KINDS)
    check_keys(data, where, FAULT_KEYS[kind], required=('at',))
    at = number(data, 'at', where, non_negative=True)
    if at >= duration:
        raise ScenarioError(f'{dotted(where, "at")}: {at:g} s is not within the drive '
                            f'(drive.duration {duration:g} s)')
    window = {}
    if 'for' in FAULT_KEYS[kind]:
        window['duration'] = number(data, 'for', where, default=None, positive=True)
    if kind == 'push':
        if 'force' not in data and 'torque' not in data:
            raise ScenarioError(f'{where}: a push needs force [N] or torque [N m] (or both)')
        return Push(at=at, force=vector3(data, 'force', where),
                    torque=vector3(data, 'torque', where), **window)
    if kind == 'sensor_dropout':
        return SensorDropout(at=at, topic=choice(data, 'topic', where, DROPOUT_TOPICS),
                             **window)
    axis = choice(data, 'axis', where, AXES)
    value = number(data, 'value', where)
    if kind == 'gyro_stuck':
        return GyroStuck(at=at, axis=axis, value=value, **window)
    return GyroBiasStep(at=at, axis=axis, value=value)


def parse_faults(data, where, duration):
    """The events of a ``faults:`` section (``None``: none), in the file's order."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise ScenarioError(f'{where}: must be a list of events, got {shown(data)}')
    return tuple(parse_fault(item, f'{where}[{i}]', duration) for i, item in enumerate(data))
