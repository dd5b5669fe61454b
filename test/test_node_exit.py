"""The installed executables exit within 2 s of SIGINT/SIGTERM even when their teardown stalls.

The test hook ``DUAXEL_TEST_STALL_TEARDOWN`` (``duaxel_control/node_exit.py``) makes the node
stall just before it destroys itself: ``gil`` blocks in C holding the GIL (as Fast DDS's
participant teardown does), ``sleep`` blocks releasing it. The controller must have sent its
final zero command first. This is a wall-clock property of a process, so the test is timed;
the bound is 2 s; the watchdog fires at 1.4 s (Python) or 1.7 s (C) after the stop.
"""

import signal
import subprocess
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from duaxel_control.node_exit import HARD_EXIT_CODE, HARD_EXIT_MESSAGE, STALL_TEARDOWN_ENV
from test_ros_run import executable, Teleop, WALL_TIMEOUT

EXIT_BOUND_S = 2.0


def stop_and_time(process, signum, spin=None):
    """Send ``signum``; wall seconds until the process is gone (killed past WALL_TIMEOUT)."""
    start = time.monotonic()
    process.send_signal(signum)
    while process.poll() is None:
        if time.monotonic() - start > WALL_TIMEOUT:
            process.kill()
            process.wait()
            pytest.fail('the node did not exit at all')
        if spin is not None:
            spin(0.005)
        else:
            time.sleep(0.005)
    return time.monotonic() - start


def kill_if_running(process):
    if process.poll() is None:
        process.kill()
        process.wait()


def check_hard_exit(mode, process, elapsed, stderr):
    """Gone within the bound, with the watchdog's exit code and its report on ``stderr``.

    The report: the dump of the C-level watchdog (GIL held) or the Python watchdog's log line.
    """
    assert elapsed < EXIT_BOUND_S, (elapsed, stderr)
    assert process.returncode == HARD_EXIT_CODE, stderr
    if mode == 'gil':
        assert 'Timeout (' in stderr and 'most recent call first' in stderr, stderr
        assert 'stall_if_requested' in stderr, stderr
    else:
        assert HARD_EXIT_MESSAGE in stderr, stderr


@pytest.mark.parametrize('signum, mode', [(signal.SIGINT, 'gil'), (signal.SIGTERM, 'sleep')],
                         ids=['SIGINT-gil', 'SIGTERM-sleep'])
def test_controller_sends_its_zero_and_exits_within_2_s_when_teardown_stalls(
        installed_env, tmp_path, context, signum, mode):
    path, share = executable('duaxel_controller')
    env = dict(installed_env, **{STALL_TEARDOWN_ENV: mode})
    log = tmp_path / 'controller.log'
    with open(log, 'w') as stream:
        process = subprocess.Popen([str(path), '--ros-args', '--params-file',
                                    str(share / 'config' / 'duaxel_controller.yaml')],
                                   env=env, stdout=stream, stderr=subprocess.STDOUT)
    teleop = Teleop(context)
    try:
        teleop.wait_for_subscriptions(process)
        teleop.spin_until(lambda: any(any(v != 0.0 for v in c) for c in teleop.commands),
                          process, 'a non-zero wheel command')
        elapsed = stop_and_time(process, signum,
                                lambda t: teleop.executor.spin_once(timeout_sec=t))
        for _ in range(20):                       # anything still in flight
            teleop.executor.spin_once(timeout_sec=0.01)
    finally:
        kill_if_running(process)
        teleop.close()
    check_hard_exit(mode, process, elapsed, log.read_text())
    assert teleop.commands[-1] == [0.0, 0.0, 0.0, 0.0]


@pytest.mark.sim
@pytest.mark.parametrize('signum, mode', [(signal.SIGINT, 'gil'), (signal.SIGTERM, 'sleep')],
                         ids=['SIGINT-gil', 'SIGTERM-sleep'])
def test_sim_exits_within_2_s_when_teardown_stalls(installed_env, tmp_path, context, signum,
                                                   mode):
    path, _ = executable('duaxel_sim')
    env = dict(installed_env, **{STALL_TEARDOWN_ENV: mode})
    log = tmp_path / 'sim.log'
    with open(log, 'w') as stream:
        # Free-run, so /clock shows the node spinning (not merely constructed) before the signal.
        process = subprocess.Popen([str(path), '--ros-args', '-p', 'real_time_factor:=1.0'],
                                   env=env, stdout=stream, stderr=subprocess.STDOUT)
    probe = Node('sim_exit_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(probe)
    clocks = []
    probe.create_subscription(Clock, '/clock', clocks.append, 10)
    try:
        deadline = time.monotonic() + WALL_TIMEOUT
        while not clocks:
            assert process.poll() is None, log.read_text()
            assert time.monotonic() < deadline, 'no /clock from the sim'
            executor.spin_once(timeout_sec=0.05)
        elapsed = stop_and_time(process, signum)
    finally:
        kill_if_running(process)
        executor.shutdown()
        probe.destroy_node()
    check_hard_exit(mode, process, elapsed, log.read_text())
