"""cmd_vel flood: the controller's command rate and largest gap with and without a flood.

``scripts/run.sh bench flood [--seconds 10] [--publishers 3]``; ``--flood SECONDS`` makes the
script one flooding publisher (the node test starts it so).

``python -m duaxel_control.controller_node`` runs as its own process on the wall clock with the
shipped parameters (no sensors: every step publishes a zero command, 50 Hz). This script
records its wheel commands for ``--seconds``, first alone (the baseline of the same run), then
while ``--publishers`` processes each publish ``cmd_vel`` as fast as they can. Printed: the
command rate and the largest gap between two commands of both phases, the flood's total rate,
the ratio of the rates, and the time the controller took to exit after SIGINT; the last line
on stdout is one JSON object. Run it through ``scripts/run.sh`` (a private DDS domain).
"""

import argparse
import json
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

def flood(seconds):
    """Publish ``cmd_vel`` (0.3 m/s) as fast as possible for ``seconds`` or until SIGINT.

    Prints ``flooding`` once a subscriber matched, then the number of messages sent.
    """
    from geometry_msgs.msg import Twist
    rclpy.init()
    node = rclpy.create_node('cmd_vel_flood')
    publisher = node.create_publisher(Twist, 'cmd_vel', 10)
    msg = Twist()
    msg.linear.x = 0.3
    while publisher.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.01)
    print('flooding', flush=True)
    end = time.monotonic() + seconds
    sent = 0
    try:
        while time.monotonic() < end:
            publisher.publish(msg)
            sent += 1
    except BaseException:  # noqa: BLE001 - SIGINT ends the flood: report what was sent
        pass
    print(sent, flush=True)


def flooder(seconds):
    """A flooding process (:func:`flood`); its first stdout line is ``flooding``."""
    process = subprocess.Popen([sys.executable, __file__, '--flood', str(seconds)],
                               stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == 'flooding'
    return process


def record(node, arrivals, seconds):
    """Spin ``seconds`` wall seconds; the command rate (Hz) and the largest gap (s)."""
    arrivals.clear()
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        rclpy.spin_once(node, timeout_sec=0.01)
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
    return len(arrivals) / seconds, max(gaps, default=float('inf'))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--publishers', type=int, default=3)
    parser.add_argument('--flood', type=float, metavar='SECONDS',
                        help='be one flooding publisher for SECONDS instead')
    args = parser.parse_args()
    if args.flood is not None:
        flood(args.flood)
        return
    controller = subprocess.Popen([sys.executable, '-m', 'duaxel_control.controller_node'])
    rclpy.init()
    node = Node('flood_recorder')
    arrivals = []
    node.create_subscription(Float64MultiArray, 'wheel_velocity_controller/commands',
                             lambda msg: arrivals.append(time.monotonic()), 10)
    try:
        record(node, arrivals, 3.0)                                   # start-up
        alone_rate, alone_gap = record(node, arrivals, args.seconds)
        floods = [flooder(args.seconds) for _ in range(args.publishers)]
        flood_rate, flood_gap = record(node, arrivals, args.seconds)
        sent = sum(int(f.communicate()[0].strip() or 0) for f in floods)
    finally:
        start = time.monotonic()
        controller.send_signal(signal.SIGINT)
        code = controller.wait(timeout=30)
        exit_s = time.monotonic() - start
        node.destroy_node()
        rclpy.try_shutdown()
    result = {
        'alone': {'command_rate_hz': round(alone_rate, 2), 'max_gap_s': round(alone_gap, 4)},
        'flood': {'command_rate_hz': round(flood_rate, 2), 'max_gap_s': round(flood_gap, 4),
                  'publishers': args.publishers,
                  'cmd_vel_rate_hz': round(sent / args.seconds)},
        'rate_ratio': round(flood_rate / alone_rate, 3) if alone_rate else None,
        'exit_s': round(exit_s, 3), 'exit_code': code,
    }
    print(f"alone: {alone_rate:.1f} Hz, max gap {alone_gap * 1e3:.0f} ms; flood of "
          f"{result['flood']['cmd_vel_rate_hz']} Hz: {flood_rate:.1f} Hz, max gap "
          f"{flood_gap * 1e3:.0f} ms; exit {exit_s:.2f} s", file=sys.stderr)
    print(json.dumps(result))


if __name__ == '__main__':
    main()
