"""Readings checked over time: joints faster than they can move, a near-zero twist, two clocks.

Through the ROS-free runtime (test_controller_runtime.Loop), each case with its figure.
"""

import pytest

from duaxel_control.controller_runtime import ERROR, OK, WARN
from test_controller_runtime import joint_state, Loop, PERIOD_NS

STOPPED = (0.0,) * 4


def joints_at(loop, positions):
    return joint_state(loop.t + PERIOD_NS, positions=positions,
                       velocities=(0.0, 0.0, 0.0, *loop.wheels))


@pytest.mark.parametrize('joint, angle, parameter', [
    (0, 0.9, 'steer_rate_limit'), (1, -0.9, 'steer_rate_limit'), (2, 0.45, 'roll_rate_limit')])
def test_a_hung_driver_interleaving_a_frozen_angle_is_refused_every_time(joint, angle,
                                                                         parameter):
    # A second driver repeats a frozen angle with fresh stamps between the real readings
    # (0): a jump of 0.9 rad in 20 ms, 45 rad/s, where the joint can do 10. Every frozen
    # reading is refused, the stop holds throughout (at most the one step before the first
    # frozen reading drives), and no command exceeds the straight drive's 1.6 rad/s (it
    # reached 5.35 rad/s).
    loop = Loop()
    loop.run(100)
    frozen = [0.0] * 7
    frozen[joint] = angle
    outputs = [loop.period(joints=joints_at(loop, frozen if k % 2 else (0.0,) * 7))
               for k in range(100)]
    assert sum(out.command != STOPPED for out in outputs) <= 1
    assert max(max(abs(v) for v in out.command) for out in outputs) <= 1.6 + 1e-9
    assert outputs[-1].level == ERROR and parameter in outputs[-1].message
    # The real readings alone again: driving within fault_hold_time (0.5 s) + a period.
    after = loop.run(40)
    first = next(k for k, out in enumerate(after, 1) if out.level == OK)
    assert first * PERIOD_NS / 1e9 <= 0.5 + 0.02


def test_a_steer_at_the_joints_full_speed_is_accepted():
    # 8 rad/s of steering (within the URDF's 10 rad/s) from 0 to 0.8 rad and back.
    loop = Loop()
    loop.run(50)
    outputs = []
    for k in range(100):
        phase = k % 10
        angle = 0.16 * (phase if phase <= 5 else 10 - phase)
        outputs.append(loop.period(joints=joints_at(loop, (angle, -angle, 0.0, 0, 0, 0, 0))))
    assert not any('rate_limit' in out.message for out in outputs)
    assert outputs[-1].command != STOPPED


def test_a_joint_reading_with_the_same_stamp_and_another_angle_is_refused():
    loop = Loop()
    loop.run(20)
    runtime = loop.runtime
    stamp = loop.t + PERIOD_NS
    assert runtime.receive_joint_state(loop.t, joint_state(stamp)) is None
    text = runtime.receive_joint_state(loop.t, joint_state(stamp, positions=(0.3,) + (0.0,) * 6))
    assert "joint 'rear_steer_joint' moved 0.30 rad in 0.000 s beyond steer_rate_limit" in text


def test_a_twist_all_but_zero_is_zero_and_spins_no_wheel():
    # 1e-300 m/s with 1e-300 rad/s was a 1 m radius turn: +-2.16 rad/s on the wheels.
    loop = Loop()
    outputs = loop.run(50, twist=(1e-300, 1e-300))
    assert all(out.command == STOPPED for out in outputs)
    assert loop.runtime.last_twist == (0.0, 0.0)
    # Below the deadband on one axis only: that axis is zero (a straight drive here).
    loop.run(50, twist=(0.4, 1e-7))
    assert loop.runtime.last_twist == (0.4, 0.0)
    left, right = loop.runtime.last_command[0], loop.runtime.last_command[1]
    assert left == right > 1.0


def two_clocks(loop, periods, lag_ns=300_000_000):
    """Steps as a node hearing two /clock publishers ``lag_ns`` apart, each at 50 Hz."""
    outputs = []
    for _ in range(periods):
        outputs.append(loop.period())
        outputs.append(loop.runtime.step(loop.t - lag_ns))
    return outputs


def test_a_second_clock_publisher_is_a_warning_naming_it_within_three_jumps():
    # Two /clock publishers 0.3 s apart: the clock jumps back every period. One jump is a
    # simulation reset (logged only); from the third within 5 s the status says why.
    loop = Loop()
    loop.run(50)
    first_jump = loop.runtime.step(loop.t - 300_000_000)
    assert 'another /clock publisher' not in first_jump.message
    loop.run(300)                                                 # 6 s: the window is over
    outputs = two_clocks(loop, 3)
    assert 'clock jumped back 3 times in 5 s: another /clock publisher' in outputs[-1].message
    assert outputs[-1].level in (WARN, ERROR)
    assert any('another /clock publisher' in text for _, text in outputs[-1].log)
    outputs = two_clocks(loop, 50)
    assert all('another /clock publisher' in out.message for out in outputs)
    # One clock again: the warning stays 5 s after the last jump, then the rover drives OK.
    after = loop.run(300)
    assert 'another /clock publisher' in after[200].message
    assert after[-1].level == OK
