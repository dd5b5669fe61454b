"""The rover nodes' shared entry-point loop: spin until a stop, a final zero, a bounded exit.

``duaxel_controller`` and ``duaxel_path_follower`` stop the same way: SIGINT/SIGTERM only set a
flag (rclpy's own handlers would shut the context down before the final zero could be sent),
the spin loop sees it within 0.1 s, and everything after the stop runs under a
:class:`~duaxel_control.node_exit.TeardownWatchdog`, so the process is gone within 2 s even if
DDS teardown stalls.
"""

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from duaxel_control.node_exit import stall_if_requested, TeardownWatchdog

#: Seconds of the teardown budget kept for the teardown itself after the final zero's wait.
TEARDOWN_RESERVE_S = 0.3


def run_until_stopped(name, start, *, final_zero, refusals=(), args=None):
    """Init ROS, run ``start()``'s node until stopped, send its final zero; the exit code.

    Args:
        name: the node's name, for the messages on stderr.
        start: builds the node; returns ``(node, spin_once)``, ``spin_once(timeout_sec)`` one
            spin of its executor.
        final_zero: ``final_zero(node, timeout_sec)`` publishes the node's final zero and waits
            up to ``timeout_sec`` for it to be acknowledged.
        refusals: exception types of a refused configuration: the message on stderr, exit 1.
        args: ROS command-line arguments (``rclpy.init``'s).

    Returns 0 after a stop, 1 on a refused configuration or when ROS cannot start; a teardown
    that overruns exits the process hard (``node_exit.HARD_EXIT_CODE``).
    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # noqa: BLE001 - rclpy raises RCLError & co. for a bad file
        print(f'{name}: cannot start ROS: {error}', file=sys.stderr)
        return 1
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)        # checked between spins: no exception inside rclpy's calls

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    watchdog = TeardownWatchdog(name)
    try:
        node, spin_once = start()
        # A timeout, so a signal is handled even when nothing arrives (sim time stopped).
        while not stop and rclpy.ok():
            spin_once(0.1)
    except refusals as error:
        watchdog.arm()  # leaving this clause frees the half-built node: teardown starts here
        print(f'{name}: {error}', file=sys.stderr)
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        watchdog.arm()
    finally:
        with watchdog:
            if node is not None:
                try:
                    final_zero(node, max(0.0, watchdog.remaining() - TEARDOWN_RESERVE_S))
                except Exception as error:  # noqa: BLE001 - the context may already be gone
                    print(f'{name}: could not publish the final zero command: {error}',
                          file=sys.stderr)
                stall_if_requested()
                node.destroy_node()
            rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
