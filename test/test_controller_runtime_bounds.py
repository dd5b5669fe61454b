"""Accepted parameters keep every safety behaviour: braking, the fault hold, Alg. 1's worst case.

The ROS-free runtime (test_controller_runtime.Loop) at the edge of each accepted range, with
the figure the behaviour must still meet; the value beyond the edge is refused with a reason.
"""

import math

import pytest

from duaxel_control.parameters import CONTROLLER
from duaxel_control.speed_limiter import MAX_STOP_TIME, TwistLimits
from test_controller_runtime import imu, joint_state, Loop, PERIOD_NS

STOPPED = (0.0,) * 4


def refused(**changes):
    candidate, reason = CONTROLLER.validate_change(CONTROLLER.defaults(), changes)
    return candidate is None and reason


@pytest.mark.parametrize('changes', [
    {'linear.x.max_deceleration': 0.5},                                    # 1 m/s / 0.5 = 2 s
    {'linear.x.max_deceleration': 0.8, 'linear.x.max_jerk': 2.0},          # 1.25 + 0.4 s
    {'angular.z.max_deceleration': 0.5},
])
def test_the_slowest_accepted_braking_stops_from_max_velocity_within_the_stated_time(changes):
    # The teleop dies at full speed: after cmd_vel_timeout (0.5 s) the limiters brake; at the
    # slowest deceleration accepted the wheels are at rest MAX_STOP_TIME (2 s) later.
    loop = Loop(**changes)
    twist = (1.0, 0.0) if any(k.startswith('linear') for k in changes) else (0.0, 1.0)
    loop.run(150, twist=twist)
    assert loop.runtime.last_twist == pytest.approx(twist)
    lost = []
    for _ in range(200):
        received, loop.t = loop.t, loop.t + PERIOD_NS
        loop.runtime.receive_joint_state(received, joint_state(
            loop.t, velocities=(0.0, 0.0, 0.0, *loop.wheels)))
        loop.runtime.receive_imu(received, loop.level_imu(loop.t, loop.wheels))
        output = loop.runtime.step(loop.t)
        loop.wheels = output.command
        lost.append(loop.runtime.last_twist)
    rest = next(k for k, twist in enumerate(lost, 1) if twist == (0.0, 0.0)) * PERIOD_NS / 1e9
    assert rest <= 0.5 + MAX_STOP_TIME + 0.02


@pytest.mark.parametrize('changes, words', [
    ({'linear.x.max_deceleration': 1e-9}, 'linear.x: braking from max_velocity takes 1e+09 s'),
    ({'linear.x.max_deceleration': 0.4}, 'more than 2 s: a lost teleop would drive on'),
    ({'angular.z.max_jerk': 1e-9}, 'angular.z.max_deceleration / max_jerk'),
    ({'fault_hold_time': 0.0}, 'fault_hold_time must be in [0.1, 10] s'),
    ({'newton_tolerance': 5e-324}, 'newton_tolerance must be in [1e-14, 0.01] rad'),
    ({'newton_max_iterations': 1000}, 'newton_max_iterations must be in [1, 50]'),
])
def test_a_value_that_removes_a_safety_behaviour_is_refused_with_the_reason(changes, words):
    assert words in refused(**changes)


def test_the_stop_time_rule_holds_for_the_defaults():
    limits = TwistLimits()
    assert limits.linear_max_velocity / limits.linear_max_deceleration <= MAX_STOP_TIME
    assert limits.angular_max_velocity / limits.angular_max_deceleration <= MAX_STOP_TIME


def test_alg1_at_the_tightest_accepted_tolerance_converges_on_a_rolled_body():
    # newton_tolerance 1e-14 is reachable in double precision: on a 0.3 rad roll with a
    # turning command, Alg. 1 converges every step, in at most 6 iterations (the cap, 50,
    # bounds the solve that never converges).
    loop = Loop(newton_tolerance=1e-14, newton_max_iterations=50)
    q = (math.sin(0.15), 0.0, 0.0, math.cos(0.15))
    force = (0.0, 9.80665 * math.sin(0.3), 9.80665 * math.cos(0.3))
    results = []
    for _ in range(200):
        output = loop.period(
            joints=joint_state(loop.t + PERIOD_NS, positions=(0.1, -0.1, 0.2, 0, 0, 0, 0),
                               velocities=(0.0, 0.0, 0.0, *loop.wheels)),
            imu_msg=imu(loop.t + PERIOD_NS, q=q, accel=force), twist=(0.4, 0.3))
        results.append(output.result)
    assert all(r is not None and r.newton_converged and r.newton_iterations <= 6
               for r in results[1:])
    assert output.command != STOPPED
