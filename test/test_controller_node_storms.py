"""A parameter storm at the running controller: every answer has its reason, every set is whole.

A client setting parameters hundreds of times per second (valid values, out of range, wrong
types, read-only and undeclared names, atomic sets mixing a valid and an invalid value) between
the control steps of the lockstep rig. The sets go through ``set_parameters`` /
``set_parameters_atomically``, what the parameter services call; the wall-clock window of the
storm guard (``ros_parameters.PARAMETER_CHANGES_PER_S``) runs on a fake clock that advances
1/400 s per set, so the storm is 400 sets per second whatever this machine's speed. Judged:
no exception, a reason for every refusal, the node's values exactly the accepted sets applied
in order (a model kept beside it), the runtime's configuration built from those values after
every set, a finite command at every step, and driving again after the storm. The command
rate under a storm from another process is ``benchmarks/bench_flood.py``'s (not a timed test).
"""

import math

import numpy as np
import pytest
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.parameter import Parameter

from controller_rig import ControllerRig, rig_factory_fixture
from duaxel_control import ros_parameters
from duaxel_control.parameters import CONTROLLER

rig_factory = rig_factory_fixture(ControllerRig)
SETS_PER_S = 400

#: (atomic, [(name, value), ...]) of the storm's cycle: what each one must give.
CYCLE = [
    (False, [('kp', 0.2)]),                                  # valid
    (False, [('kp', 100.0)]),                                # out of range
    (False, [('kp', 'fast')]),                               # wrong type
    (False, [('wheel_joints', ['a', 'b', 'c', 'd'])]),       # read-only
    (False, [('max_tilt', 0.7), ('fault_hold_time', 0.0)]),  # one valid, one not
    (True, [('kp', 0.3), ('wheelbase', -1.0)]),              # atomic, one invalid: neither
    (True, [('kp', 0.5), ('max_tilt', 0.75)]),               # atomic, valid: both
    (False, [('sensor_timeout', math.nan)]),                 # NaN
    (False, [('no_such_parameter', 1.0)]),                   # undeclared
    (False, [('linear.x.max_deceleration', 1e-9)]),          # a value removing a safety stop
    (False, [('roll_compensation', False)]),                 # valid, a bool
    (False, [('roll_compensation', True)]),
]


class FakeWall:
    """The storm guard's wall clock: 1 / SETS_PER_S seconds per set."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def assert_consistent(rig, model):
    """The node's values are the model's, its runtime built from them, rclpy's agree."""
    node = rig.controller
    assert node.values == model
    for name, value in model.items():
        got = node.get_parameter(name).value
        assert (list(got) if isinstance(got, (list, tuple)) else got) == value, name
    settings = CONTROLLER.build(model)
    runtime = node.runtime
    assert runtime.settings == settings
    assert runtime.controller.config == settings.control
    assert runtime.supervisor.config == settings.supervision
    assert runtime.tilt_check.max_tilt == settings.supervision.max_tilt
    for axis in ('linear.x', 'angular.z'):
        wanted = settings.limits.limiter(axis)
        limiter = runtime.limiters[axis]
        assert (limiter.max_velocity, limiter.max_acceleration, limiter.max_deceleration) == (
            wanted.max_velocity, wanted.max_acceleration, wanted.max_deceleration)


def send(node, atomic, pairs):
    """The results of one set, one per parameter (an atomic set's answer for each)."""
    parameters = [Parameter(name, value=value) for name, value in pairs]
    try:
        if atomic:
            return [node.set_parameters_atomically(parameters)] * len(pairs)
        return node.set_parameters(parameters)
    except ParameterNotDeclaredException as error:     # what the parameter service answers
        return [type('Refused', (), {'successful': False, 'reason': str(error)})()]


def test_a_parameter_storm_between_steps_applies_every_accepted_set_whole(rig_factory,
                                                                         monkeypatch):
    wall = FakeWall()
    monkeypatch.setattr(ros_parameters, 'wall_clock', wall)
    rig = rig_factory()
    node = rig.controller
    model = node.values
    rig.run(5, cmd=(0.3, 0.1))
    storm_refusals = accepted = refused = 0
    commands = []
    for k in range(2 * SETS_PER_S):                     # two seconds of storm
        atomic, pairs = CYCLE[k % len(CYCLE)]
        results = send(node, atomic, pairs)
        wall.now += 1.0 / SETS_PER_S
        if atomic and results[0].successful:
            model.update(dict(pairs))
        for (name, value), result in zip(pairs, results):
            if result.successful:
                accepted += 1
                if not atomic:
                    model[name] = value
            else:
                refused += 1
                assert result.reason, (name, value)
                storm_refusals += 'parameter storm' in result.reason
        assert_consistent(rig, model)
        if k % 8 == 7:                                   # 50 steps per second of storm
            commands.append(rig.run(1, cmd=(0.3, 0.1))[-1])
    commands = np.array(commands)
    assert np.all(np.isfinite(commands))
    print(f'storm: {accepted} accepted, {refused} refused ({storm_refusals} by the storm '
          'guard)')
    # What the checks refuse is refused whatever the guard does; the guard refused the sets
    # beyond PARAMETER_CHANGES_PER_S in each second and nothing that would have been accepted
    # got in without the checks.
    assert storm_refusals > 0 and accepted > 0
    assert node.values['linear.x.max_deceleration'] != 1e-9
    assert node.values['fault_hold_time'] >= 0.1
    assert not any(isinstance(v, float) and math.isnan(v) for v in node.values.values())
    # The storm over: a valid set is taken, and the rover drives on it.
    wall.now += 1.0
    assert node.set_parameters([Parameter('kp', value=1.0)])[0].successful
    model['kp'] = 1.0
    assert_consistent(rig, model)
    assert np.all(np.abs(rig.run(3, cmd=(0.3, 0.0))[-1]) > 0.0)


@pytest.mark.parametrize('atomic', [False, True])
def test_a_set_that_fails_to_apply_is_refused_and_leaves_the_old_settings(rig_factory,
                                                                         monkeypatch, atomic):
    # A value the checks let through but applying it raises (here forced in the terrain
    # publisher, the last part configured): refused with the reason, the runtime back on the
    # old settings, not half of the new ones.
    rig = rig_factory()
    node = rig.controller
    before, settings = node.values, node.runtime.settings
    real = node._terrain.configure
    calls = []

    def failing(config):
        calls.append(config)
        if len(calls) == 1:
            raise RuntimeError('forced')
        real(config)
    monkeypatch.setattr(node._terrain, 'configure', failing)
    pairs = [Parameter('kp', value=0.4), Parameter('max_tilt', value=0.7)]
    results = ([node.set_parameters_atomically(pairs)] if atomic
               else node.set_parameters(pairs[:1]))
    assert not results[0].successful and 'RuntimeError: forced' in results[0].reason
    assert node.values == before and node.runtime.settings == settings
    assert node.get_parameter('kp').value == before['kp']
    assert np.all(np.isfinite(rig.run(2, cmd=(0.3, 0.0))))
