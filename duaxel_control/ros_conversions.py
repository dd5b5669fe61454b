"""Message fields to the plain values of :mod:`duaxel_control.controller`, with input checks.

Every check returns its outcome as a value: a result and ``None``, or ``None`` and a reason a
person can act on (the node puts it into its ERROR diagnostic). No ROS imports: the functions
take message fields (or anything with the same attributes), so they test without a middleware.

Orientation convention: that of :mod:`duaxel_control.rotations` (``R_WB = Rz(yaw) Ry(pitch)
Rx(roll)``, quaternion ``(x, y, z, w)`` as in ROS messages).
"""

import math
from typing import NamedTuple

from duaxel_control.interface import NS_PER_S
from duaxel_control.rotations import rpy_from_quaternion

#: |norm - 1| above which a quaternion is refused rather than normalised.
UNIT_TOLERANCE = 0.01
#: |roll| above this is an upside-down rover, which the passive-steering law cannot drive, rad.
MAX_ROLL = math.pi / 2


class Tilt(NamedTuple):
    """ZYX Euler angles of the body in the world, rad."""

    roll: float
    pitch: float
    yaw: float


def quaternion_to_rpy(x, y, z, w, *, unit_tolerance=UNIT_TOLERANCE, max_roll=MAX_ROLL):
    """ZYX roll, pitch, yaw of a unit quaternion, or the reason it is unusable.

    A quaternion within ``unit_tolerance`` of unit norm is normalised; a zero, non-finite or
    clearly non-unit one is refused (an IMU driver bug or an uninitialised message), and so is
    ``|roll| > max_roll`` (the rover is upside down).

    Returns:
        ``(Tilt, None)`` or ``(None, reason)``.

    >>> half = 0.1 / 2                                   # a roll of 0.1 rad about x
    >>> tilt, reason = quaternion_to_rpy(math.sin(half), 0.0, 0.0, math.cos(half))
    >>> [round(a, 12) for a in tilt], reason
    ([0.1, 0.0, 0.0], None)
    >>> quaternion_to_rpy(0.0, 0.0, 0.0, 0.0)
    (None, 'orientation quaternion is zero (not filled in by the IMU driver?)')
    >>> quaternion_to_rpy(1.0, 0.0, 0.0, 0.0)[1]         # rolled by pi
    'rover is upside down: roll 3.142 rad (|roll| > 1.571 rad)'
    """
    values = (float(x), float(y), float(z), float(w))
    if not all(math.isfinite(v) for v in values):
        return None, f'orientation quaternion has NaN/inf: {values}'
    norm = math.sqrt(sum(v * v for v in values))
    if norm < 1e-9:
        return None, 'orientation quaternion is zero (not filled in by the IMU driver?)'
    if abs(norm - 1.0) > unit_tolerance:
        return None, (f'orientation quaternion is not unit: norm {norm:.4g} '
                      f'(accepted within {unit_tolerance:g} of 1)')
    roll, pitch, yaw = rpy_from_quaternion(*(v / norm for v in values))
    if abs(roll) > max_roll:
        return None, (f'rover is upside down: roll {roll:.3f} rad '
                      f'(|roll| > {max_roll:.3f} rad)')
    return Tilt(roll, pitch, yaw), None


def imu_tilt(imu):
    """:func:`quaternion_to_rpy` of a ``sensor_msgs/Imu`` (or anything shaped like one).

    An IMU that does not estimate orientation sets ``orientation_covariance[0] = -1``
    (sensor_msgs convention); that is refused too, and so is a message default in every data
    field (identity orientation, zero rates, zero acceleration, all-zero covariances: nothing
    was filled in; :func:`is_default_imu`). A noiseless simulated IMU at rest on level ground
    sends the identity with zero covariances too, but reads gravity: it is taken.

    >>> from types import SimpleNamespace
    >>> level = SimpleNamespace(orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0),
    ...                         orientation_covariance=[0.0] * 9)
    >>> imu_tilt(level)[1]
    'no orientation: every field of the Imu message is at its default (nothing filled in)'
    >>> level.linear_acceleration = SimpleNamespace(x=0.0, y=0.0, z=9.81)
    >>> imu_tilt(level)
    (Tilt(roll=0.0, pitch=0.0, yaw=0.0), None)
    """
    covariance = imu.orientation_covariance
    if len(covariance) and covariance[0] == -1.0:
        return None, 'IMU reports no orientation estimate (orientation_covariance[0] = -1)'
    q = imu.orientation
    if is_default_imu(imu):
        return None, ('no orientation: every field of the Imu message is at its default '
                      '(nothing filled in)')
    return quaternion_to_rpy(q.x, q.y, q.z, q.w)


def is_default_imu(imu):
    """True for an ``Imu`` whose every data field is its default (the header aside).

    Fields an object lacks count as default (a stand-in with the orientation alone).
    """
    q = imu.orientation
    if (q.x, q.y, q.z, q.w) != (0.0, 0.0, 0.0, 1.0):
        return False
    for name in ('angular_velocity', 'linear_acceleration'):
        vector = getattr(imu, name, None)
        if vector is not None and (vector.x, vector.y, vector.z) != (0.0, 0.0, 0.0):
            return False
    for name in ('orientation_covariance', 'angular_velocity_covariance',
                 'linear_acceleration_covariance'):
        if any(getattr(imu, name, ())):
            return False
    return True


def imu_rates(imu):
    """Body angular rates ``(x, y, z)`` (rad/s) of a ``sensor_msgs/Imu``, or ``None``.

    ``None`` when the IMU says it has no rates (``angular_velocity_covariance[0] = -1``) or a
    rate is not finite.

    >>> from types import SimpleNamespace
    >>> imu_rates(SimpleNamespace(angular_velocity=SimpleNamespace(x=0.0, y=0.0, z=0.1),
    ...                           angular_velocity_covariance=[0.0] * 9))
    (0.0, 0.0, 0.1)
    """
    return _reported_vector(imu.angular_velocity, imu.angular_velocity_covariance)


def imu_specific_force(imu):
    """Accelerometer reading ``(x, y, z)`` (m/s^2, body frame) of an ``Imu``, or ``None``.

    ``None`` when the IMU says it has none (``linear_acceleration_covariance[0] = -1``), a
    component is not finite, or all three are exactly zero (a field nobody filled in: a real
    accelerometer always reads gravity).

    >>> from types import SimpleNamespace
    >>> imu_specific_force(SimpleNamespace(
    ...     linear_acceleration=SimpleNamespace(x=0.0, y=0.0, z=9.8),
    ...     linear_acceleration_covariance=[0.0] * 9))
    (0.0, 0.0, 9.8)
    """
    force = _reported_vector(imu.linear_acceleration, imu.linear_acceleration_covariance)
    return None if force == (0.0, 0.0, 0.0) else force


class ImuSample(NamedTuple):
    """What the controller reads from one ``Imu``: orientation tilt, rates, specific force."""

    orientation: Tilt                 #: ZYX Euler angles of the IMU's own orientation, rad
    angular_velocity: tuple | None    #: body rates (x, y, z), rad/s; None if not reported
    specific_force: tuple | None      #: accelerometer (x, y, z), m/s^2; None if not reported


def imu_sample(imu, *, gyro_range=math.inf, accelerometer_range=math.inf):
    """The :class:`ImuSample` of a ``sensor_msgs/Imu``, or ``None`` and the reason it is refused.

    Besides :func:`imu_tilt`'s checks, a rate or acceleration component beyond the sensor's
    full scale (``gyro_range`` rad/s, ``accelerometer_range`` m/s^2, per axis as datasheets
    state them) is refused: the sensor cannot have measured it, so the whole message is
    garbage.

    >>> from types import SimpleNamespace as S
    >>> msg = S(orientation=S(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=[1e-6] * 9,
    ...         angular_velocity=S(x=1e300, y=0.0, z=0.0), angular_velocity_covariance=[0.0] * 9,
    ...         linear_acceleration=S(x=0.0, y=0.0, z=9.8),
    ...         linear_acceleration_covariance=[0.0] * 9)
    >>> imu_sample(msg, gyro_range=35.0)[1]
    'angular_velocity (1e+300, 0, 0) rad/s beyond gyro_range 35 rad/s: not a gyro reading'
    >>> imu_sample(msg)[0].specific_force
    (0.0, 0.0, 9.8)
    """
    tilt, reason = imu_tilt(imu)
    if reason is not None:
        return None, reason
    rates = imu_rates(imu)
    if rates is not None and max(abs(rates[0]), abs(rates[1]), abs(rates[2])) > gyro_range:
        return None, (f'angular_velocity ({_shown(rates)}) rad/s beyond gyro_range '
                      f'{gyro_range:g} rad/s: not a gyro reading')
    force = imu_specific_force(imu)
    if force is not None and max(abs(force[0]), abs(force[1]),
                                 abs(force[2])) > accelerometer_range:
        return None, (f'linear_acceleration ({_shown(force)}) m/s^2 beyond '
                      f'accelerometer_range {accelerometer_range:g} m/s^2: not an '
                      'accelerometer reading')
    return ImuSample(tilt, rates, force), None


def _shown(values):
    return ', '.join(f'{v:.4g}' for v in values)


def _reported_vector(vector, covariance):
    """``(x, y, z)`` of a message's vector, or ``None`` if not reported or not finite.

    Not reported: ``covariance[0] = -1``, the sensor_msgs convention.
    """
    if len(covariance) and covariance[0] == -1.0:
        return None
    values = (float(vector.x), float(vector.y), float(vector.z))
    return values if all(math.isfinite(v) for v in values) else None


class JointSelection(NamedTuple):
    """The configured joints picked out of a JointState, in the configured order."""

    positions: tuple      #: rad (rad or m for prismatic joints), one per wanted joint
    velocities: tuple     #: rad/s per wanted joint, or None when the message has none


def select_joints(names, positions, velocities, wanted, *, velocities_needed=(), limits=None,
                  velocity_limits=None):
    """Positions (and velocities, if sent) of the ``wanted`` joints from JointState fields.

    The message may hold other joints, in any order, but each wanted joint once: a joint
    listed twice is refused (which copy is real cannot be known). Velocities are optional in a
    JointState (an empty list); when sent they must match ``names`` in length, and those of the
    joints in ``velocities_needed`` (a subset of ``wanted``) must be finite. ``limits`` and
    ``velocity_limits`` map a wanted joint's name to ``(largest plausible |value|, the
    parameter that sets it)`` (rad and rad/s); a reading beyond it is refused, naming that
    parameter.

    Returns:
        ``(JointSelection, None)`` or ``(None, reason)``.

    >>> select_joints(['b', 'x', 'a'], [2.0, 9.0, 1.0], [], ['a', 'b'])
    (JointSelection(positions=(1.0, 2.0), velocities=None), None)
    >>> select_joints(['b'], [2.0], [], ['a', 'b'])
    (None, "joint 'a' missing from joint_states (it has: 'b')")
    >>> select_joints(['a', 'b'], [1.0], [], ['a'])
    (None, 'joint_states has 2 names but 1 positions')
    >>> select_joints(['a'], [float('nan')], [], ['a'])
    (None, "joint 'a' position is nan")
    >>> select_joints(['a', 'a'], [0.1, 0.9], [], ['a'])[1]
    "joint 'a' is listed 2 times in joint_states (positions 0.1, 0.9): which one is real?"
    >>> select_joints(['a'], [30.0], [], ['a'], limits={'a': (1.1, 'steer_joint_limit')})[1]
    "joint 'a' position 30 rad outside the plausible range +-1.1 rad (steer_joint_limit: \
encoder fault, degrees published as radians, or a wrong joint?)"
    >>> select_joints(['w'], [0.0], [1e160], ['w'],
    ...               velocity_limits={'w': (30.0, 'wheel_velocity_limit')})[1]
    "joint 'w' velocity 1e+160 rad/s beyond the plausible +-30 rad/s (wheel_velocity_limit: \
faster than the drive can turn: encoder fault or garbage?)"
    """
    names = list(names)
    if len(positions) != len(names):
        return None, f'joint_states has {len(names)} names but {len(positions)} positions'
    if len(velocities) not in (0, len(names)):
        return None, (f'joint_states has {len(names)} names but {len(velocities)} velocities '
                      '(must be 0 or equal)')
    index = {}
    for k, name in enumerate(names):
        index.setdefault(name, k)
    picked = []
    for name in wanted:
        k = index.get(name)
        if k is None:
            have = ', '.join(repr(n) for n in names) or 'no joints'
            return None, f'joint {name!r} missing from joint_states (it has: {have})'
        if len(index) < len(names) and names.count(name) > 1:
            copies = ', '.join(f'{float(positions[j]):.4g}'
                               for j, other in enumerate(names) if other == name)
            return None, (f'joint {name!r} is listed {names.count(name)} times in '
                          f'joint_states (positions {copies}): which one is real?')
        value = float(positions[k])
        if not math.isfinite(value):
            return None, f'joint {name!r} position is {value}'
        limit = limits.get(name) if limits else None
        if limit is not None and abs(value) > limit[0]:
            return None, (f'joint {name!r} position {value:.4g} rad outside the plausible '
                          f'range +-{limit[0]:g} rad ({limit[1]}: encoder fault, degrees '
                          'published as radians, or a wrong joint?)')
        picked.append(k)
    if not len(velocities):
        return JointSelection(tuple(float(positions[k]) for k in picked), None), None
    selected_velocities = tuple(float(velocities[k]) for k in picked)
    for name, value in zip(wanted, selected_velocities):
        if name in velocities_needed and not math.isfinite(value):
            return None, f'joint {name!r} velocity is {value}'
        limit = velocity_limits.get(name) if velocity_limits else None
        if limit is not None and abs(value) > limit[0]:
            return None, (f'joint {name!r} velocity {value:.4g} rad/s beyond the plausible '
                          f'+-{limit[0]:g} rad/s ({limit[1]}: faster than the drive can turn: '
                          'encoder fault or garbage?)')
    return JointSelection(tuple(float(positions[k]) for k in picked), selected_velocities), None


def stamp_to_ns(stamp):
    """``builtin_interfaces/Time`` (``sec``, ``nanosec``) as integer nanoseconds.

    >>> from types import SimpleNamespace
    >>> stamp_to_ns(SimpleNamespace(sec=2, nanosec=500))
    2000000500
    """
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def is_zero_stamp(stamp):
    """True for an unset header stamp (0 s, 0 ns), which ``TwistStamped`` users mean as "now".

    >>> from types import SimpleNamespace
    >>> is_zero_stamp(SimpleNamespace(sec=0, nanosec=0)), is_zero_stamp(SimpleNamespace(sec=0,
    ...     nanosec=1))
    (True, False)
    """
    return stamp.sec == 0 and stamp.nanosec == 0


#: |linear.x| (m/s) and |angular.z| (rad/s) below which a commanded axis counts as zero: far
#: below any motion the wheels can make (1 um/s), far above the rounding noise of a twist
#: computed as zero. Without it a twist of 1e-300 m/s and 1e-300 rad/s is a 1 m radius turn
#: (the law's exact-zero rule for a straight or on-the-spot command does not see it).
TWIST_DEADBAND = 1e-6


def finite_twist(linear, angular):
    """``(linear, angular)`` as floats, or ``None`` and the reason if either is NaN/inf.

    An axis below :data:`TWIST_DEADBAND` is zero.

    >>> finite_twist(0.1, float('inf'))
    (None, 'cmd_vel has a non-finite value: linear.x 0.1, angular.z inf')
    >>> finite_twist(1e-300, -1e-300), finite_twist(0.5, 1e-9)
    (((0.0, 0.0), None), ((0.5, 0.0), None))
    """
    linear, angular = float(linear), float(angular)
    if not (math.isfinite(linear) and math.isfinite(angular)):
        return None, f'cmd_vel has a non-finite value: linear.x {linear}, angular.z {angular}'
    return (linear if abs(linear) >= TWIST_DEADBAND else 0.0,
            angular if abs(angular) >= TWIST_DEADBAND else 0.0), None
