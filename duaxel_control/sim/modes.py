"""The experiment's modes and the parameter values of one run, merged in one place.

A run's controller values are the file defaults, then the scenario's ``controller:``
overrides, then the mode's switches (:data:`MODES`), so no scenario can make two modes equal
(:func:`controller_values`); the path follower's are its file's, with what it shares with the
controller taken from the controller's (:func:`follower_values`). Both loops
(:mod:`~duaxel_control.sim.closed_loop`, :mod:`~duaxel_control.sim.library_loop`), the
experiment and the campaigns take their values from here.
"""

from duaxel_control.parameters import (CONTROLLER, controller_parameters, flatten_parameters,
                                       FOLLOWER, node_parameters, SHARED_WITH_CONTROLLER)

#: Controller switches of each experiment mode, applied last (see :func:`controller_values`):
#: the paper's ON and OFF, and each compensation term alone.
MODES = {
    'on': dict(roll_compensation=True, steer_compensation=True, velocity_scaling=True),
    'off': dict(roll_compensation=False),
    'steer-only': dict(roll_compensation=True, steer_compensation=True, velocity_scaling=False),
    'scaling-only': dict(roll_compensation=True, steer_compensation=False,
                         velocity_scaling=True),
    # The path follower on the controller's odom, the compensation ON or OFF.
    'follow-on': dict(roll_compensation=True, steer_compensation=True, velocity_scaling=True),
    'follow-off': dict(roll_compensation=False),
}
#: The modes in which ``duaxel_path_follower`` drives the scenario's waypoints.
FOLLOW_MODES = ('follow-on', 'follow-off')


def controller_values(scenario, mode=None, defaults=None):
    """The controller's parameter values for one run: the one place they are merged.

    In this order, later wins: ``defaults`` (default: ``config/duaxel_controller.yaml`` through
    :func:`~duaxel_control.parameters.controller_parameters`), the scenario's ``controller:``
    overrides, then the switches of ``mode`` (a key of :data:`MODES`; ``None`` = no switches).
    The mode comes last, so no scenario can make two modes equal. Returns flat ROS names.

    >>> from types import SimpleNamespace
    >>> values = controller_values(SimpleNamespace(controller={'kp': 1.0}), 'off')
    >>> values['kp'], values['roll_compensation'], values['control_rate']
    (1.0, False, 50.0)
    """
    if mode is not None and mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}: expected one of {', '.join(MODES)}")
    values = dict(controller_parameters() if defaults is None else flatten_parameters(defaults))
    values.update(flatten_parameters(scenario.controller))
    values.update(MODES[mode] if mode is not None else {})
    return values


def follower_values(controller, path=None):
    """The path follower's parameter values for a run, ``{ROS name: value}``.

    ``config/duaxel_path_follower.yaml`` (or ``path``), then the parameters it shares with the
    controller (:data:`~duaxel_control.parameters.SHARED_WITH_CONTROLLER`) from ``controller``
    (the values of :func:`controller_values`): the follower's turn limit and settling time are
    those of the controller it drives.

    >>> values = follower_values({'kp': 1.0, 'wheelbase': 1.2, 'wheel_separation': 1.0,
    ...                           'max_steer_angle': 0.7})
    >>> values['kp'], values['max_steer_angle'], values['rate'] > 0
    (1.0, 0.7, True)
    """
    from duaxel_control.resources import share_path

    path = share_path('config', 'duaxel_path_follower.yaml') if path is None else path
    values = node_parameters(path, FOLLOWER.node_name)
    controller = flatten_parameters(controller)
    for name in SHARED_WITH_CONTROLLER:
        values[name] = float(controller.get(name, CONTROLLER.by_name[name].default))
    return values


def control_rate_of(values):
    """The control rate (Hz) that ``values`` give the node (the schema default if unset)."""
    return float(values.get('control_rate', CONTROLLER.by_name['control_rate'].default))
