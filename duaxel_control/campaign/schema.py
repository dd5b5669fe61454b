"""The parameter schemas a campaign validates controller and follower values with.

The one place the campaign asks the nodes' schemas: :func:`parameter_problems` checks a set of
controller overrides (``parameters.CONTROLLER``, what ``duaxel_controller`` accepts at start-up)
and path follower overrides (``parameters.FOLLOWER``) as the run would merge them
(:func:`~duaxel_control.sim.modes.controller_values` and
:func:`~duaxel_control.sim.modes.follower_values`, then the overrides).
"""

from functools import lru_cache
from types import SimpleNamespace

from duaxel_control.parameters import (CONTROLLER, controller_parameters, FOLLOWER,
                                       SHARED_WITH_CONTROLLER)
from duaxel_control.sim.modes import controller_values, follower_values, MODES
from duaxel_control.sim.scenario import CONTROLLER_SWITCHES, FOLLOWER_FIXED

#: Controller parameters a campaign may set (the mode switches are the modes' own).
CONTROLLER_NAMES = tuple(name for name in CONTROLLER.by_name if name not in CONTROLLER_SWITCHES)
#: Path follower parameters a campaign may set (the others come from the drive and controller).
FOLLOWER_NAMES = tuple(name for name in FOLLOWER.by_name if name not in FOLLOWER_FIXED)


@lru_cache(maxsize=1)
def _controller_file():
    return controller_parameters()


@lru_cache(maxsize=64)
def _follower_file(shared):
    return follower_values(dict(shared))


def run_controller_values(overrides, mode=None):
    """The controller values of a run with these scenario overrides (``controller_values``)."""
    return controller_values(SimpleNamespace(controller=dict(overrides)), mode,
                             _controller_file())


def run_follower_values(controller):
    """The follower values of a run driving ``controller`` (``follower_values``)."""
    shared = tuple((name, controller[name]) for name in SHARED_WITH_CONTROLLER
                   if name in controller)
    return dict(_follower_file(shared))


def parameter_problems(scenario_controller, controller=None, follower=None, cruise_speed=None):
    """Reasons the schemas refuse these overrides (empty list = accepted).

    Args:
        scenario_controller: the base scenario's ``controller:`` overrides.
        controller: controller overrides ``{ROS name: value}`` on top (the campaign's).
        follower: path follower overrides ``{ROS name: value}``.
        cruise_speed: the follower's cruise speed (the scenario's ``drive.linear``); default
            the follower file's.

    The controller values are checked in every switch combination the modes use, with the
    rules that span parameters (``kp`` against ``control_rate``, ...).

    >>> parameter_problems({}, {'kp': 0.5}, {'lookahead': 0.6})
    []
    >>> parameter_problems({}, {'kp': -1.0})
    ['kp must be in [0, 10] (m/s)/rad, got -1.0']
    """
    controller = dict(controller or {})
    follower = dict(follower or {})
    reasons = []
    unknown = sorted(set(controller) - set(CONTROLLER_NAMES))
    if unknown:
        return [f"unknown controller parameter(s) {', '.join(unknown)}"]
    unknown = sorted(set(follower) - set(FOLLOWER_NAMES))
    if unknown:
        return [f"unknown path follower parameter(s) {', '.join(unknown)} (settable: "
                f"{', '.join(FOLLOWER_NAMES)})"]
    overrides = {**scenario_controller, **controller}
    for switches in dict.fromkeys(tuple(sorted(m.items())) for m in MODES.values()):
        values = {**run_controller_values(overrides), **dict(switches)}
        values = {name: CONTROLLER.coerce(name, value) for name, value in values.items()}
        for reason in CONTROLLER.check({**CONTROLLER.defaults(), **values}):
            if reason not in reasons:
                reasons.append(reason)
    if reasons:
        return reasons
    values = {**run_follower_values(run_controller_values(overrides)), **follower}
    if cruise_speed is not None:
        values['cruise_speed'] = float(cruise_speed)
    values = {name: FOLLOWER.coerce(name, value) for name, value in values.items()}
    return FOLLOWER.check({**FOLLOWER.defaults(), **values})
