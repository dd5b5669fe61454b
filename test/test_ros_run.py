"""The ``ros2 run duaxel_control duaxel_controller`` path: colcon install, ament index, process.

There is no ``ros2`` CLI here, so the test does what it does: build with colcon into a temporary
prefix, find the executable through ``ament_index_python`` under ``AMENT_PREFIX_PATH``, and start
it with the environment ``install/setup.bash`` would give. This path is necessarily wall-clock;
every wait is on a condition with a generous bound.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import Twist
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

PACKAGE = 'duaxel_control'
JOINTS = ['rear_steer_joint', 'front_steer_joint', 'front_roll_joint', 'rear_left_wheel_joint',
          'rear_right_wheel_joint', 'front_left_wheel_joint', 'front_right_wheel_joint']
WALL_TIMEOUT = 60.0


def executable(name):
    """The file ``ros2 run duaxel_control <name>`` would start."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    prefix = get_package_prefix(PACKAGE)
    path = Path(prefix) / 'lib' / PACKAGE / name
    return path, Path(get_package_share_directory(PACKAGE))


def test_install_space_has_the_ament_index_marker_and_the_data_files(install_prefix):
    share = install_prefix / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()
    for relative in ('package.xml', 'config/duaxel_controller.yaml', 'urdf/duaxel.urdf'):
        assert (share / PACKAGE / relative).is_file(), relative


def test_colcon_prints_what_a_ros_workspace_build_prints(install_prefix):
    # colcon-output (as colcon-common-extensions has it): the package's start and finish, its
    # setup.py output in log/; the venv an underlay colcon accepts (run.sh's local_setup files).
    text = (install_prefix.parents[1] / 'colcon_output.txt').read_text(encoding='utf-8')
    assert 'Starting >>> duaxel_control' in text and 'Finished <<< duaxel_control' in text
    for line in ('running install', 'copying ', 'Installing duaxel_controller script',
                 "doesn't contain any 'local_setup.*' files"):
        assert line not in text, text
    assert (install_prefix.parents[1] / 'log' / 'latest_build' / 'duaxel_control' /
            'stdout.log').is_file()


def test_ros2_run_finds_the_executable_through_the_ament_index(installed_env, install_prefix):
    path, share = executable('duaxel_controller')
    assert path.parent.parent.parent == install_prefix
    assert path.is_file() and os.access(path, os.X_OK)
    assert (share / 'config' / 'duaxel_controller.yaml').is_file()


class Teleop:
    """What ``ros2 topic pub cmd_vel ...`` plus a plant would publish, and a command listener.

    Its node lives on the session's context (``context`` fixture): no DDS participant of its own.
    """

    def __init__(self, context):
        self.context = context
        self.node = Node('teleop_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.cmd = self.node.create_publisher(Twist, 'cmd_vel', 10)     # ros2 topic pub's QoS
        self.joints = self.node.create_publisher(JointState, 'joint_states', 10)
        self.imu = self.node.create_publisher(Imu, 'imu', 10)
        self.commands = []
        self.node.create_subscription(Float64MultiArray, 'wheel_velocity_controller/commands',
                                      lambda m: self.commands.append(list(m.data)), 10)

    def publish(self):
        twist = Twist()
        twist.linear.x, twist.angular.z = 0.3, 0.1
        self.cmd.publish(twist)
        joints = JointState(name=JOINTS, position=[0.0] * 7)
        joints.header.stamp = self.node.get_clock().now().to_msg()
        self.joints.publish(joints)
        imu = Imu()
        imu.header.stamp = joints.header.stamp
        imu.orientation.w = 1.0
        imu.orientation_covariance[0::4] = [1e-6] * 3    # a default Imu is "no orientation"
        self.imu.publish(imu)

    def spin_until(self, condition, process, what, publish=True):
        deadline = time.monotonic() + WALL_TIMEOUT
        while not condition():
            if process.poll() is not None and not condition():
                pytest.fail(f'controller exited with {process.returncode} while waiting for '
                            f'{what}')
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            if publish:
                self.publish()
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for_subscriptions(self, process):
        """Until the controller has subscribed to cmd_vel, joint_states and imu."""
        self.spin_until(lambda: self.cmd.get_subscription_count() > 0
                        and self.joints.get_subscription_count() > 0
                        and self.imu.get_subscription_count() > 0, process,
                        'the controller to subscribe', publish=False)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_installed_controller_drives_and_stops_cleanly_on_a_signal(installed_env, tmp_path,
                                                                  signum, context):
    path, share = executable('duaxel_controller')
    log = open(tmp_path / 'controller.log', 'w+')  # noqa: SIM115 - closed in finally
    process = subprocess.Popen(
        [str(path), '--ros-args', '--params-file', str(share / 'config' /
                                                       'duaxel_controller.yaml')],
        env=installed_env, stdout=log, stderr=subprocess.STDOUT)
    teleop = Teleop(context)
    try:
        teleop.wait_for_subscriptions(process)

        def driving():
            return any(all(math.isfinite(v) for v in c) and any(v != 0.0 for v in c)
                       for c in teleop.commands)
        teleop.spin_until(driving, process, 'a non-zero wheel command')
        moving = next(c for c in teleop.commands if any(v != 0.0 for v in c))
        # Left turn with the steer joints still at 0: the feedback turns the front Axel CCW
        # (right wheel faster) and the rear Axel CW (left wheel faster).
        assert len(moving) == 4 and moving[3] > moving[2] and moving[0] > moving[1]

        process.send_signal(signum)
        teleop.spin_until(lambda: process.poll() is not None, process, 'the controller to exit',
                          publish=False)
        for _ in range(10):                       # anything still in flight
            teleop.executor.spin_once(timeout_sec=0.01)
        assert process.returncode == 0
        assert teleop.commands[-1] == [0.0, 0.0, 0.0, 0.0]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        teleop.close()
        log.seek(0)
        print(log.read())
        log.close()


def test_invalid_params_file_exits_non_zero_with_a_readable_message(installed_env, tmp_path):
    path, share = executable('duaxel_controller')
    text = (share / 'config' / 'duaxel_controller.yaml').read_text()
    bad = tmp_path / 'bad.yaml'
    bad.write_text(text.replace('wheelbase: 1.2', 'wheelbase: -1.2').replace(
        'control_rate: 50.0', 'control_rate: fast'))
    done = subprocess.run([str(path), '--ros-args', '--params-file', str(bad)],
                          check=False, env=installed_env, capture_output=True, text=True,
                          timeout=WALL_TIMEOUT)
    assert done.returncode == 1
    assert 'wheelbase must be in [0.2, 5] m for a rover of this class, got -1.2' in done.stderr
    assert "control_rate must be a double (e.g. 50.0), got 'fast'" in done.stderr
    assert 'Traceback' not in done.stderr


def test_unreadable_params_file_exits_non_zero(installed_env, tmp_path):
    path, _ = executable('duaxel_controller')
    done = subprocess.run([str(path), '--ros-args', '--params-file',
                           str(tmp_path / 'missing.yaml')], check=False,
                          env=installed_env,
                          capture_output=True, text=True, timeout=WALL_TIMEOUT)
    assert done.returncode != 0
    assert 'Traceback' not in done.stderr


@pytest.mark.parametrize('name, flag, words', [
    ('duaxel_controller', '--help', ('cmd_vel', 'wheel_velocity_controller/commands',
                                     'use_sim_time', 'kp', 'config/duaxel_controller.yaml')),
    ('duaxel_controller', '-h', ('usage: ros2 run duaxel_control duaxel_controller',)),
    ('duaxel_sim', '--help', ('joint_states', '/clock', 'scenario', 'real_time_factor',
                              'config/duaxel_sim.yaml', 'config/scenarios')),
    ('duaxel_sim', '-h', ('usage: ros2 run duaxel_control duaxel_sim',)),
])
def test_help_prints_usage_and_exits_zero_without_starting_a_node(installed_env, name, flag,
                                                                    words):
    path, share = executable(name)
    # A stale node would announce itself: its `ready` line, or a hang until the timeout kills it.
    done = subprocess.run([str(path), flag], check=False, env=installed_env, capture_output=True,
                          text=True, timeout=WALL_TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('usage: ros2 run duaxel_control ')
    for word in ('--ros-args -p', '--params-file') + words:
        assert word in done.stdout, word
    # The shipped config is named where the installed package has it.
    assert str(share / 'config') in done.stdout
    assert 'ready' not in done.stderr and 'Traceback' not in done.stderr
    assert 'pybullet build time' not in done.stdout + done.stderr   # not imported for --help


def test_sim_help_does_not_import_pybullet(installed_env):
    done = subprocess.run(
        [sys.executable, '-c', 'import sys\nfrom duaxel_control.sim.sim_node import main\n'
         'assert main(["duaxel_sim", "--help"]) == 0\nprint(sorted(m for m in sys.modules '
         'if m.startswith("pybullet")))'], check=False, env=installed_env, capture_output=True,
        text=True, timeout=WALL_TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == '[]'


def test_a_normal_start_of_sim_and_controller_logs_no_error(installed_env, tmp_path, context):
    # As a user starts them: the sim first, then the controller on its shipped file and /clock.
    # Their first messages take a moment to match; that wait is a WARN, never an ERROR.
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rosgraph_msgs.msg import Clock
    sim_path, share = executable('duaxel_sim')
    controller_path, _ = executable('duaxel_controller')
    node = Node('log_reader', context=context, enable_rosout=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    lines, statuses = [], []
    node.create_subscription(Log, '/rosout', lines.append, QoSProfile(
        depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))      # rosout's own QoS
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
        s for s in m.status if s.name == 'duaxel_controller: control'), 10)
    clock = []
    node.create_subscription(Clock, '/clock', lambda m: clock.append(m.clock.sec), 10)
    logs = {name: open(tmp_path / f'{name}.log', 'w+') for name in ('sim', 'controller')}  # noqa: SIM115
    processes = {}
    try:
        processes['sim'] = subprocess.Popen([str(sim_path)], env=installed_env,
                                            stdout=logs['sim'], stderr=subprocess.STDOUT)
        spin(executor, lambda: clock and clock[-1] >= 2, processes, 'the sim to run 2 s')
        processes['controller'] = subprocess.Popen(
            [str(controller_path), '--ros-args', '-p', 'use_sim_time:=true', '--params-file',
             str(share / 'config' / 'duaxel_controller.yaml')],
            env=installed_env, stdout=logs['controller'], stderr=subprocess.STDOUT)
        # Running on the sim's data: its start-up gyro calibration (a WARN countdown, the
        # wheels held) or standing still (no cmd_vel), for a second of steps.
        spin(executor, lambda: sum(('standing still' in s.message or 'calibrat' in s.message)
                                   for s in statuses) >= 3,
             processes, 'the controller to run on the sim')
    finally:
        for process in processes.values():
            process.send_signal(signal.SIGINT)
        for process in processes.values():
            try:
                process.wait(timeout=WALL_TIMEOUT)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for _ in range(10):
            executor.spin_once(timeout_sec=0.01)
        executor.shutdown()
        node.destroy_node()
        texts = {}
        for name, log in logs.items():
            log.seek(0)
            texts[name] = log.read()
            log.close()
        print(texts)
    ours = [m for m in lines if m.name in ('duaxel_sim', 'duaxel_controller')]
    assert any(m.name == 'duaxel_controller' for m in ours)
    assert [m.msg for m in ours if m.level >= Log.ERROR] == []
    for name, text in texts.items():
        assert '[ERROR]' not in text and 'Traceback' not in text, (name, text)
        assert 'pybullet build time' not in text, (name, text)


def spin(executor, condition, processes, what):
    """Spin until ``condition()``; fail if a process exits or the wall time runs out."""
    deadline = time.monotonic() + WALL_TIMEOUT
    while not condition():
        for name, process in processes.items():
            if process.poll() is not None:
                pytest.fail(f'{name} exited with {process.returncode} while waiting for {what}')
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        executor.spin_once(timeout_sec=0.05)
