"""Floods and parameter storms: the controller's command rate, largest gap and exit under them.

``scripts/run.sh bench flood [--seconds 10] [--publishers 3] [--attacks cmd_vel,joint_states,
imu,parameters] [--set-rate 400]``; ``--flood SECONDS [--kind KIND]`` makes the script one
flooding process (the node tests start it so).

For each attack, ``python -m duaxel_control.controller_node`` runs as a fresh process of its
own on the wall clock with the shipped parameters (no real sensors: every step publishes a
command, 50 Hz). This script records its wheel commands for ``--seconds``, first alone (the
baseline of the same run), then while the attack runs:

- ``cmd_vel``, ``joint_states``, ``imu``: ``--publishers`` processes each publish valid
  messages of that topic as fast as they can (sensor messages stamped now, so the controller
  reads and judges every one it takes);
- ``parameters``: processes of 200 sets per second each send ``--set-rate`` parameter sets
  per second in all through the parameter services (what ``ros2 param set`` uses), in a
  fixed cycle of valid values, out-of-range values, wrong types, read-only parameters,
  undeclared names and atomic sets mixing a valid and an invalid value, each answer counted
  (accepted, refused with a reason).

Printed per attack: the command rate, the largest gap between two commands and the controller's
CPU time (share of one core), alone and under the attack, the ratio of the rates, the attack's
rate, and the time the controller took to exit after a SIGINT sent while the attack still
runs; the last line on stdout is one JSON object. Run it through ``scripts/run.sh`` (a private
DDS domain).
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

ATTACKS = ('cmd_vel', 'joint_states', 'imu', 'parameters')
JOINTS = ('rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint')
#: Seconds the flooders keep going after the recording, so the SIGINT meets the attack.
OVERLAP_S = 5.0
#: Parameter sets per second one storm process sends (the storm is split among processes).
STORM_CLIENT_RATE = 200.0


def _message(kind):
    """``(type, fill(msg))``: a valid message of ``kind`` and how to stamp it now."""
    if kind == 'cmd_vel':
        from geometry_msgs.msg import Twist
        msg = Twist()
        msg.linear.x = 0.3
        return msg, None
    if kind == 'joint_states':
        from sensor_msgs.msg import JointState
        msg = JointState(name=list(JOINTS), position=[0.0] * 7, velocity=[0.0] * 7)
        return msg, msg.header
    from sensor_msgs.msg import Imu
    msg = Imu()
    msg.orientation.w = 1.0
    msg.orientation_covariance[0::4] = [1e-6] * 3
    msg.linear_acceleration.z = 9.80665
    return msg, msg.header


def flood(seconds, kind='cmd_vel'):
    """Publish ``kind`` as fast as possible for ``seconds`` or until SIGINT.

    Prints ``flooding`` once a subscriber matched, then the number of messages sent.
    """
    rclpy.init()
    node = rclpy.create_node(f'{kind}_flood')
    msg, header = _message(kind)
    publisher = node.create_publisher(type(msg), kind, 10)
    clock = node.get_clock()
    while publisher.get_subscription_count() == 0:
        rclpy.spin_once(node, timeout_sec=0.01)
    print('flooding', flush=True)
    end = time.monotonic() + seconds
    sent = 0
    try:
        while time.monotonic() < end:
            if header is not None:
                header.stamp = clock.now().to_msg()
            publisher.publish(msg)
            sent += 1
    except BaseException:  # noqa: BLE001 - SIGINT ends the flood: report what was sent
        pass
    print(sent, flush=True)


def parameter_sets():
    """The storm's cycle: ``(atomic, [(name, value), ...])``, valid and invalid mixed."""
    return [
        (False, [('kp', 0.2)]),                                 # valid
        (False, [('kp', 100.0)]),                               # out of range
        (False, [('kp', 'fast')]),                              # wrong type
        (False, [('wheel_joints', ['a', 'b', 'c', 'd'])]),      # read-only
        (False, [('no_such_parameter', 1.0)]),                  # undeclared
        (True, [('kp', 0.3), ('wheelbase', -1.0)]),             # atomic, one invalid
        (False, [('max_tilt', 0.7), ('fault_hold_time', 0.0)]),  # one valid, one not
        (True, [('kp', 1.0), ('max_tilt', 0.8)]),               # atomic, valid: the defaults
    ]


def storm(seconds, rate):
    """Send ``rate`` parameter sets per second for ``seconds`` or until SIGINT.

    Prints ``storming`` once the services are there, then one JSON line: sets sent, answers,
    parameters accepted and refused, refusals without a reason.
    """
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    rclpy.init()
    node = rclpy.create_node('parameter_storm')
    client = AsyncParameterClient(node, 'duaxel_controller')
    while not client.services_are_ready():
        rclpy.spin_once(node, timeout_sec=0.05)
    print('storming', flush=True)
    cycle = [(atomic, [Parameter(n, value=v) for n, v in pairs])
             for atomic, pairs in parameter_sets()]
    counts = {'sent': 0, 'answers': 0, 'accepted': 0, 'refused': 0, 'no_reason': 0}

    def answered(future):
        counts['answers'] += 1
        response = future.result()
        results = getattr(response, 'results', None)
        results = [response.result] if results is None else results
        for result in results:
            counts['accepted' if result.successful else 'refused'] += 1
            counts['no_reason'] += not result.successful and not result.reason

    end = time.monotonic() + seconds
    next_at = time.monotonic()
    try:
        while time.monotonic() < end:
            atomic, parameters = cycle[counts['sent'] % len(cycle)]
            send = client.set_parameters_atomically if atomic else client.set_parameters
            send(parameters).add_done_callback(answered)
            counts['sent'] += 1
            next_at += 1.0 / rate
            while time.monotonic() < next_at:
                rclpy.spin_once(node, timeout_sec=max(0.0, next_at - time.monotonic()))
    except BaseException:  # noqa: BLE001 - SIGINT ends the storm: report what was sent
        pass
    print(json.dumps(counts), flush=True)


def attacker(kind, seconds, rate=None):
    """A flooding process (:func:`flood` or :func:`storm`), once its attack has begun."""
    command = [sys.executable, __file__, '--flood', str(seconds), '--kind', kind]
    if rate is not None:
        command += ['--set-rate', str(rate)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() in ('flooding', 'storming')
    return process


def cpu_seconds(pid):
    """User + system CPU seconds of a process so far (``/proc/<pid>/stat``)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def record(node, arrivals, seconds, pid=None):
    """Spin ``seconds`` wall seconds: ``(command rate Hz, largest gap s, CPU share)``.

    The CPU share is of one core, used by process ``pid`` meanwhile (None without a pid).
    """
    arrivals.clear()
    start, cpu = time.monotonic(), None if pid is None else cpu_seconds(pid)
    while time.monotonic() - start < seconds:
        rclpy.spin_once(node, timeout_sec=0.01)
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
    share = None if pid is None else (cpu_seconds(pid) - cpu) / (time.monotonic() - start)
    return len(arrivals) / seconds, max(gaps, default=float('inf')), share


def run_attack(node, arrivals, kind, args):
    """One attack on a fresh controller: the figures alone and under it, and the exit."""
    controller = subprocess.Popen([sys.executable, '-m', 'duaxel_control.controller_node'])
    attackers = []
    try:
        record(node, arrivals, 3.0)                                   # start-up
        alone_rate, alone_gap, alone_cpu = record(node, arrivals, args.seconds, controller.pid)
        lasting = args.seconds + OVERLAP_S
        if kind == 'parameters':
            # One Python client sends some 250 sets per second at most.
            clients = max(1, round(args.set_rate / STORM_CLIENT_RATE))
            attackers = [attacker(kind, lasting, args.set_rate / clients)
                         for _ in range(clients)]
        else:
            attackers = [attacker(kind, lasting) for _ in range(args.publishers)]
        attack_rate, attack_gap, attack_cpu = record(node, arrivals, args.seconds,
                                                     controller.pid)
    finally:
        start = time.monotonic()
        controller.send_signal(signal.SIGINT)
        code = controller.wait(timeout=30)
        exit_s = time.monotonic() - start
        outputs = []
        for process in attackers:
            process.send_signal(signal.SIGINT)
            outputs.append(process.communicate(timeout=30)[0].strip())
    result = {'alone': {'command_rate_hz': round(alone_rate, 2),
                        'max_gap_s': round(alone_gap, 4), 'controller_cpu': round(alone_cpu, 3)},
              'attack': {'command_rate_hz': round(attack_rate, 2),
                         'max_gap_s': round(attack_gap, 4),
                         'controller_cpu': round(attack_cpu, 3)},
              'rate_ratio': round(attack_rate / alone_rate, 3) if alone_rate else None,
              'exit_s': round(exit_s, 3), 'exit_code': code}
    # The attack's rate over its whole life (the recording plus the overlap, roughly).
    if kind == 'parameters':
        counts = {}
        for text in outputs:
            for key, value in (json.loads(text) if text else {}).items():
                counts[key] = counts.get(key, 0) + value
        result['parameters'] = counts
        result['attack']['sets_per_s'] = round(counts.get('sent', 0) / lasting)
    else:
        sent = sum(int(text or 0) for text in outputs)
        result['attack'].update(publishers=args.publishers,
                                messages_per_s=round(sent / lasting))
    return result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--publishers', type=int, default=3)
    parser.add_argument('--attacks', default=','.join(ATTACKS),
                        help=f'comma-separated subset of {",".join(ATTACKS)}')
    parser.add_argument('--set-rate', type=float, default=400.0,
                        help='parameter sets per second of the storm')
    parser.add_argument('--flood', type=float, metavar='SECONDS',
                        help='be one attacking process for SECONDS instead')
    parser.add_argument('--kind', default='cmd_vel', choices=ATTACKS,
                        help='with --flood: what to attack')
    args = parser.parse_args()
    if args.flood is not None:
        if args.kind == 'parameters':
            storm(args.flood, args.set_rate)
        else:
            flood(args.flood, args.kind)
        return
    attacks = [a for a in args.attacks.split(',') if a]
    unknown = sorted(set(attacks) - set(ATTACKS))
    if unknown:
        parser.error(f'unknown attacks {unknown}')
    rclpy.init()
    node = Node('flood_recorder')
    arrivals = []
    node.create_subscription(Float64MultiArray, 'wheel_velocity_controller/commands',
                             lambda msg: arrivals.append(time.monotonic()), 10)
    results = {}
    try:
        for kind in attacks:
            results[kind] = run_attack(node, arrivals, kind, args)
            r = results[kind]
            what = (f"{r['attack'].get('sets_per_s')} sets/s" if kind == 'parameters'
                    else f"{r['attack']['messages_per_s']} msg/s")
            alone = r['alone']
            print(f"{kind}: alone {alone['command_rate_hz']:.1f} Hz, max gap "
                  f"{alone['max_gap_s'] * 1e3:.0f} ms, CPU {alone['controller_cpu']:.0%}; "
                  f"under {what}: {r['attack']['command_rate_hz']:.1f} Hz, max gap "
                  f"{r['attack']['max_gap_s'] * 1e3:.0f} ms, CPU "
                  f"{r['attack']['controller_cpu']:.0%}; exit {r['exit_s']:.2f} s",
                  file=sys.stderr)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps(results))


if __name__ == '__main__':
    main()
