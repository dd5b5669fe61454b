"""Latency and CPU of the duaxel_controller node (a script, not a test).

Run with ``scripts/run.sh bench controller`` (sets the loopback-only ROS environment).

1. Latency, ping-pong: this process publishes one ``joint_states`` (after a fresh ``imu`` and
   ``cmd_vel``) and waits for the command it causes, for a bare rclpy relay node
   (``joint_states`` in -> ``Float64MultiArray`` out, started from this file with ``--relay``)
   and for the controller with ``control_trigger:=joint_states``, in alternating blocks in the
   same run. The difference of the round trips is what the controller adds (parsing, checks,
   limiter, the 3D law with Alg. 1 and Alg. 2, the message).
2. CPU: the controller with its timer at 50 Hz and at 500 Hz while this process feeds it
   ``joint_states``/``imu``/``cmd_vel`` at 100 Hz; CPU time of the controller process from
   ``/proc/<pid>/stat`` over a fixed wall window, and the command rate actually received. The
   baseline in the same run: a minimal rclpy node (started from this file with ``--minimal``)
   with the controller's subscriptions and publications, publishing constant messages at the
   same rates, fed the same way.

The controller is measured as it runs on a rover: the probe first feeds it still wheels and a
resting IMU through its start-up gyro calibration (about 10 s; it holds the wheels meanwhile),
and only once it commands the wheels drives them and starts the measurement (a held controller
skips the control law and would measure less than a driving one).

The goals (``bench_goals``): added latency <= 1.2x the relay's round trip, 500 of 500 steps a
second (within 0.5 %), CPU at 50 Hz <= 1.5x the minimal node's.

The last line of output is one JSON object with the figures.
"""

import argparse
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import time

from bench_goals import Goal, judge, print_verdicts

GOALS = [
    Goal('latency_ratio_median', '<=', 1.2, 'joint_states -> command, vs a bare relay', 'x'),
    Goal('rate_500_hz_fraction', '>=', 0.995, 'control steps at 500 Hz, of 500'),
    Goal('cpu_ratio_50_hz', '<=', 1.5, 'CPU at 50 Hz vs a minimal node, same topics', 'x'),
]

#: The wheels' speed while the probe drives (rad/s): 0.1 m/s on the default 0.25 m radius.
WHEEL_SPEED = 0.4
JOINTS = ['rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint']


def spin_until_interrupted(node):
    """Spin ``node`` until SIGINT (the benchmark stops its helper processes so), then close."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def relay_main():
    """Bare relay: joint_states -> Float64MultiArray of the first four positions."""
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    node = rclpy.create_node('bench_relay')
    pub = node.create_publisher(Float64MultiArray, 'commands', 10)
    node.create_subscription(
        JointState, 'joint_states',
        lambda m: pub.publish(Float64MultiArray(data=list(m.position[:4]))), 10)
    spin_until_interrupted(node)


def minimal_main(rate):
    """A minimal node with the controller's topics: constant messages at its rates."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState, PointCloud2
    from std_msgs.msg import Float64, Float64MultiArray
    from visualization_msgs.msg import MarkerArray
    rclpy.init()
    node = rclpy.create_node('bench_minimal')
    latest = {}
    for msg_type, topic in ((JointState, 'joint_states'), (Imu, 'imu'), (Twist, 'cmd_vel')):
        node.create_subscription(msg_type, topic, lambda m, t=topic: latest.update({t: m}), 10)
    command = node.create_publisher(Float64MultiArray, 'wheel_velocity_controller/commands', 10)
    odom = node.create_publisher(Odometry, 'odom', 10)
    offset = node.create_publisher(Float64, 'heading_offset', 10)
    diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    points = node.create_publisher(PointCloud2, 'terrain/contact_points', 1)
    surface = node.create_publisher(MarkerArray, 'terrain/surface', 1)
    messages = {'command': Float64MultiArray(data=[0.0] * 4), 'odom': Odometry(),
                'offset': Float64()}
    published = [0]

    def step():
        command.publish(messages['command'])
        published[0] += 1
        odom.publish(messages['odom'])
        offset.publish(messages['offset'])

    def diagnose():
        status = DiagnosticStatus(name='bench_minimal', values=[
            KeyValue(key='commands_published', value=str(published[0]))])
        diagnostics.publish(DiagnosticArray(status=[status]))

    def terrain():
        points.publish(PointCloud2())
        surface.publish(MarkerArray())
    node.create_timer(1.0 / rate, step)
    node.create_timer(0.5, diagnose)                  # diagnostics_rate 2 Hz
    node.create_timer(0.5, terrain)                   # terrain_publish_rate 2 Hz
    spin_until_interrupted(node)


def cpu_seconds(pid):
    """utime + stime of a process, s (Linux /proc)."""
    with open(f'/proc/{pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Probe:
    """Publishers to one target namespace and a listener on its command topic.

    It plays a rover: the IMU reads gravity for its tilt, and the wheels stand still (velocity
    0, positions held) until :meth:`drive` turns them at ``WHEEL_SPEED``, their positions
    advancing with the time between two ``joint_states``. A controller is measured driving:
    after its start-up gyro calibration (wheels still), its command no longer zero.
    """

    def __init__(self, node, namespace, command_topic):
        from geometry_msgs.msg import Twist
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64MultiArray
        self.node = node
        self.joints = node.create_publisher(JointState, f'{namespace}/joint_states', 10)
        self.imu = node.create_publisher(Imu, f'{namespace}/imu', 10)
        self.cmd = node.create_publisher(Twist, f'{namespace}/cmd_vel', 10)
        self.received = 0
        self.received_at = []
        self.last_command = ()
        node.create_subscription(Float64MultiArray, f'{namespace}/{command_topic}',
                                 self._on_command, 10)
        self._joint_msg = JointState(name=JOINTS, position=[0.01, -0.01, -0.1, 0, 0, 0, 0],
                                     velocity=[0.0] * 7)
        self._wheel_speed = 0.0
        self._joints_at = None
        self._imu_msg = Imu()
        self._imu_msg.orientation.x, self._imu_msg.orientation.w = -0.025, 0.99968
        roll = 2.0 * math.atan2(-0.025, 0.99968)
        accel = self._imu_msg.linear_acceleration    # at rest: gravity, in the body frame
        accel.y, accel.z = 9.81 * math.sin(roll), 9.81 * math.cos(roll)
        self._twist = Twist()
        self._twist.linear.x = 0.1

    def _on_command(self, msg):
        self.received += 1
        self.received_at.append(time.perf_counter_ns())
        self.last_command = tuple(msg.data)

    def drive(self):
        """From now on the wheels turn (``WHEEL_SPEED``) and their positions advance."""
        self._wheel_speed = WHEEL_SPEED

    def publish_context(self):
        stamp = self.node.get_clock().now().to_msg()
        self._imu_msg.header.stamp = stamp
        self.imu.publish(self._imu_msg)
        self.cmd.publish(self._twist)

    def publish_joints(self):
        now = self.node.get_clock().now()
        msg = self._joint_msg
        if self._joints_at is not None and self._wheel_speed:
            travel = self._wheel_speed * (now.nanoseconds - self._joints_at) / 1e9
            msg.position = list(msg.position[:3]) + [q + travel for q in msg.position[3:]]
        msg.velocity = [0.0, 0.0, 0.0] + [self._wheel_speed] * 4
        self._joints_at = now.nanoseconds
        msg.header.stamp = now.to_msg()
        self.joints.publish(msg)


def start_driving(executor, probe, timeout=60.0):
    """Feed ``probe``'s controller still wheels at 50 Hz until it commands them; then drive.

    The controller holds the wheels (zero command) while it calibrates its gyro on a still
    rover (10 s by default); its first nonzero command says it runs the control law.
    """
    deadline = time.monotonic() + timeout
    next_feed = time.monotonic()
    while not any(probe.last_command):
        if time.monotonic() > deadline:
            raise RuntimeError(f'the controller on {probe.joints.topic_name} never commanded '
                               'the wheels (still calibrating its gyro?)')
        if time.monotonic() >= next_feed:
            probe.publish_context()
            probe.publish_joints()
            next_feed += 0.02
        executor.spin_once(timeout_sec=0.002)
    probe.drive()


def check_driving(probe):
    """Raise unless the controller's latest command still turns the wheels."""
    if not any(probe.last_command):
        raise RuntimeError('the controller stopped commanding the wheels while measured')


def spin_until(executor, condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out waiting for {what}')
        executor.spin_once(timeout_sec=0.01)


def ping(executor, probe, with_context, timeout=2.0, retry_after=None):
    """One joint_states -> command round trip, ns (``retry_after`` s: republish, warm-up)."""
    if with_context:
        probe.publish_context()
        # Let the imu and cmd_vel land first (they cause no command).
        for _ in range(2):
            executor.spin_once(timeout_sec=0)
    before = probe.received
    start = time.perf_counter_ns()
    probe.publish_joints()
    deadline = time.monotonic() + timeout
    retry_at = None if retry_after is None else time.monotonic() + retry_after
    while probe.received == before:
        if time.monotonic() > deadline:
            raise RuntimeError(f'no command came back on {probe.joints.topic_name}')
        if retry_at is not None and time.monotonic() > retry_at:
            # Endpoints still matching: the first answers can be lost.
            probe.publish_context()
            probe.publish_joints()
            retry_at = time.monotonic() + retry_after
        executor.spin_once(timeout_sec=0.001)
    return probe.received_at[-1] - start


def summary(samples_ns):
    samples = sorted(s / 1000.0 for s in samples_ns)
    return {'median_us': round(statistics.median(samples), 1),
            'p99_us': round(samples[int(0.99 * (len(samples) - 1))], 1), 'n': len(samples)}


def start(command):
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def stop(process):
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def controller_command(namespace, *params):
    command = [sys.executable, '-m', 'duaxel_control.controller_node', '--ros-args',
               '-r', f'__ns:={namespace}', '--log-level', 'warn']
    for param in params:
        command += ['-p', param]
    return command


def measure_latency(executor, node, pings, block):
    relay = start([sys.executable, os.path.abspath(__file__), '--relay', '--ros-args',
                   '-r', '__ns:=/bench_relay'])
    controller = start(controller_command('/bench_ctl', 'control_trigger:=joint_states'))
    try:
        probes = {'relay': Probe(node, '/bench_relay', 'commands'),
                  'controller': Probe(node, '/bench_ctl', 'wheel_velocity_controller/commands')}
        spin_until(executor, lambda: probes['controller'].imu.get_subscription_count() > 0 and
                   node.count_subscribers('/bench_ctl/joint_states') > 0 and
                   node.count_publishers('/bench_ctl/wheel_velocity_controller/commands') > 0
                   and node.count_publishers('/bench_relay/commands') > 0, 30, 'discovery')
        samples = {name: [] for name in probes}
        start_driving(executor, probes['controller'])
        probes['relay'].drive()
        for _ in range(50):                                    # warm-up, both matched
            for name, probe in probes.items():
                ping(executor, probe, name == 'controller', timeout=30.0, retry_after=0.2)
        while len(samples['controller']) < pings:
            for name, probe in probes.items():
                for _ in range(block):
                    samples[name].append(ping(executor, probe, name == 'controller'))
        check_driving(probes['controller'])
        return {name: summary(values) for name, values in samples.items()}
    finally:
        stop(relay)
        stop(controller)


def measure_cpu(executor, node, rate, window, minimal=False):
    """CPU and step rate of the controller at ``rate`` (or of the minimal node)."""
    namespace = f'/bench_{"minimal" if minimal else "cpu"}_{int(rate)}'
    controller = start(
        [sys.executable, os.path.abspath(__file__), '--minimal', '--rate', str(rate),
         '--ros-args', '-r', f'__ns:={namespace}'] if minimal else
        controller_command(namespace, f'control_rate:={float(rate)}'))
    try:
        from diagnostic_msgs.msg import DiagnosticArray
        probe = Probe(node, namespace, 'wheel_velocity_controller/commands')
        published = []      # (receipt, commands_published) from the controller's diagnostics

        def on_diagnostics(msg):
            values = {kv.key: kv.value for kv in msg.status[0].values}
            published.append((time.monotonic(), int(values['commands_published'])))
        subscription = node.create_subscription(DiagnosticArray, '/diagnostics',
                                                on_diagnostics, 10)
        spin_until(executor, lambda: probe.joints.get_subscription_count() > 0 and
                   probe.imu.get_subscription_count() > 0 and
                   node.count_publishers(f'{namespace}/wheel_velocity_controller/commands') > 0,
                   30, 'discovery')

        def feed_for(seconds):
            end = time.monotonic() + seconds
            next_feed = time.monotonic()
            while time.monotonic() < end:
                if time.monotonic() >= next_feed:
                    probe.publish_context()
                    probe.publish_joints()
                    next_feed += 0.01                           # 100 Hz sensors
                executor.spin_once(timeout_sec=0.001)
        if not minimal:
            start_driving(executor, probe)
        else:
            probe.drive()
        feed_for(2.0)                                           # warm-up
        cpu0, received0, wall0 = cpu_seconds(controller.pid), probe.received, time.monotonic()
        feed_for(window)
        cpu1, received1, wall1 = cpu_seconds(controller.pid), probe.received, time.monotonic()
        if not minimal:
            check_driving(probe)
        node.destroy_subscription(subscription)
        inside = [p for p in published if wall0 <= p[0] <= wall1]
        steps_per_s = ((inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])
                       if len(inside) >= 2 else float('nan'))
        return {'cpu_fraction_of_one_core': round((cpu1 - cpu0) / (wall1 - wall0), 3),
                'steps_per_s_at_controller': round(steps_per_s, 1),
                'commands_per_s_received': round((received1 - received0) / (wall1 - wall0), 1),
                'window_s': round(wall1 - wall0, 2)}
    finally:
        stop(controller)


def main():
    """Run both measurements and print the figures (the last line is JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--relay', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--minimal', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--rate', type=float, default=50.0, help=argparse.SUPPRESS)
    parser.add_argument('--pings', type=int, default=2000)
    parser.add_argument('--block', type=int, default=100)
    parser.add_argument('--window', type=float, default=5.0, help='CPU window, s')
    args, _ = parser.parse_known_args()
    if args.relay:
        return relay_main()
    if args.minimal:
        return minimal_main(args.rate)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        latency = measure_latency(executor, node, args.pings, args.block)
        latency['added_median_us'] = round(
            latency['controller']['median_us'] - latency['relay']['median_us'], 1)
        latency['ratio_median'] = round(
            latency['controller']['median_us'] / latency['relay']['median_us'], 2)
        print(f"round trip joint_states -> command: relay {latency['relay']}, controller "
              f"{latency['controller']}, ratio {latency['ratio_median']}")
        cpu = {}
        for rate in (50, 500):
            cpu[f'{rate}_hz'] = measure_cpu(executor, node, rate, args.window)
            print(f'timer at {rate} Hz: {cpu[f"{rate}_hz"]}')
        cpu['minimal_50_hz'] = measure_cpu(executor, node, 50, args.window, minimal=True)
        print(f'minimal node, timer at 50 Hz: {cpu["minimal_50_hz"]}')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    figures = {
        'latency_ratio_median': latency['ratio_median'],
        'rate_500_hz_fraction': round(cpu['500_hz']['steps_per_s_at_controller'] / 500, 4),
        'cpu_ratio_50_hz': round(cpu['50_hz']['cpu_fraction_of_one_core']
                                 / max(cpu['minimal_50_hz']['cpu_fraction_of_one_core'], 1e-3),
                                 2),
    }
    verdicts, met = judge(figures, GOALS)
    print_verdicts(verdicts, GOALS)
    print(f"goals {'met' if met else 'NOT met'} (load average {os.getloadavg()[0]:.2f})")
    print(json.dumps({'latency': latency, 'cpu': cpu, **figures, 'goals': verdicts,
                      'goals_met': met, 'load_average_1min': os.getloadavg()[0]}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
