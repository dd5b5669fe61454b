"""The controller's joint names: which ``JointState`` entry is which joint, checked, no ROS.

The node selects ``(rear_steer, front_steer, front_roll, *wheels)`` out of each ``JointState``
by these names (:class:`JointLayout`, read-only settings: a wrong name makes every
``joint_states`` unusable, an ERROR, until the node is started with the right one).
"""

from dataclasses import dataclass

from duaxel_control.settings import check_fields, setting


def joint_name(value):
    """Check: a non-empty joint name without surrounding blanks.

    >>> joint_name(' ')
    "must be a non-empty joint name, got ' '"
    """
    if not (isinstance(value, str) and value.strip() and value == value.strip()):
        return f'must be a non-empty joint name, got {value!r}'
    return None


def wheel_joint_names(value):
    """Check: four joint names ``[rear_left, rear_right, front_left, front_right]``.

    >>> wheel_joint_names(['a', 'b', 'c'])
    "must list 4 joints [rear_left, rear_right, front_left, front_right], got ['a', 'b', 'c']"
    """
    names = list(value) if isinstance(value, (list, tuple)) else None
    if names is None or len(names) != 4:
        return ('must list 4 joints [rear_left, rear_right, front_left, front_right], '
                f'got {value!r}')
    for name in names:
        reason = joint_name(name)
        if reason:
            return f'entry {reason}'
    return None


_WRONG_NAME = ' Wrong: no joint_states is usable (ERROR). Fixed after start-up.'


@dataclass(frozen=True)
class JointLayout:
    """The controller's joints by their ``JointState`` names, and where each sits in a selection.

    The node selects ``(rear_steer, front_steer, front_roll, *wheels)`` out of each
    ``JointState``; these names say which is which instead of ``positions[0..2]``.

    >>> layout = JointLayout('rs', 'fs', 'fr', ['rl', 'rr', 'fl', 'fr_w'])
    >>> layout.names
    ('rs', 'fs', 'fr', 'rl', 'rr', 'fl', 'fr_w')
    >>> layout.wheel_speeds((0.1, 0.2, 0.3, 1.0, 2.0, 3.0, 4.0))
    (1.0, 2.0, 3.0, 4.0)
    >>> JointLayout(front_roll_joint='rear_steer_joint')  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: joint names must be distinct: 'rear_steer_joint' is used twice (...)
    """

    rear_steer_joint: str = setting(
        'rear_steer_joint', 'JointState name of the rear steering joint (rad, CCW +).'
        + _WRONG_NAME, check=joint_name, read_only=True)
    front_steer_joint: str = setting(
        'front_steer_joint', 'JointState name of the front steering joint (rad, CCW +).'
        + _WRONG_NAME, check=joint_name, read_only=True)
    front_roll_joint: str = setting(
        'front_roll_joint', 'JointState name of the front roll joint (rad, about body x).'
        + _WRONG_NAME, check=joint_name, read_only=True)
    wheel_joints: list = setting(
        ['rear_left_wheel_joint', 'rear_right_wheel_joint', 'front_left_wheel_joint',
         'front_right_wheel_joint'], 'JointState names of the wheels, [rear_left, rear_right, '
        'front_left, front_right] (the command order). Wrong order: Alg. 2 reads the speed of '
        'one wheel for another. Fixed after start-up.', check=wheel_joint_names, read_only=True)

    STEER_REAR, STEER_FRONT, FRONT_ROLL = 0, 1, 2
    WHEELS = slice(3, 7)

    def __post_init__(self):
        check_fields(self)
        names = self.names
        labels = ['rear_steer_joint', 'front_steer_joint', 'front_roll_joint',
                  *(f'wheel_joints[{k}]' for k in range(4))]
        for name in dict.fromkeys(names):
            if names.count(name) > 1:
                where = ', '.join(label for label, n in zip(labels, names) if n == name)
                times = 'twice' if names.count(name) == 2 else f'{names.count(name)} times'
                raise ValueError(f'joint names must be distinct: {name!r} is used {times} '
                                 f'({where})')

    @property
    def names(self):
        """The seven names in selection order: rear steer, front steer, front roll, wheels."""
        return (self.rear_steer_joint, self.front_steer_joint, self.front_roll_joint,
                *self.wheel_joints)

    def steer(self, positions):
        """``(rear, front)`` steer angles Psi, rad."""
        return positions[self.STEER_REAR], positions[self.STEER_FRONT]

    def front_roll(self, positions):
        """Front roll joint angle, rad."""
        return positions[self.FRONT_ROLL]

    def wheel_speeds(self, velocities):
        """Wheel speeds in command order, rad/s."""
        return tuple(velocities[self.WHEELS])
