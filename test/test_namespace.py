"""A namespaced rover: the shipped files apply under any namespace; a file that does not, WARNs.

The nodes are started as ``ros2 run ... --ros-args -r __ns:=/rover2 --params-file FILE`` starts
them (those arguments, parsed by rcl), and their values are read back through the parameter
service as ``ros2 param get /rover2/<node> <name>`` does.
"""

from pathlib import Path
import subprocess
import time

import pytest
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile
import yaml

from duaxel_control.parameter_files import node_parameters, section_applies

ROOT = Path(__file__).resolve().parents[1]
NAMESPACE = '/rover2'
WALL_TIMEOUT = 20.0


def shipped(node_name):
    return ROOT / 'config' / f'{node_name}.yaml'


def copy_with(tmp_path, node_name, replace):
    """A copy of the shipped file of ``node_name`` with one line changed (``(old, new)``)."""
    text = shipped(node_name).read_text(encoding='utf-8')
    assert replace[0] in text
    path = tmp_path / f'{node_name}.yaml'
    path.write_text(text.replace(*replace, 1), encoding='utf-8')
    return path


def spin_until(executor, condition, what):
    deadline = time.monotonic() + WALL_TIMEOUT
    while not condition():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        executor.spin_once(timeout_sec=0.02)


def parameter_get(executor, probe, node_name, names):
    """``ros2 param get`` of ``names``: a client of ``<node_name>/get_parameters``."""
    client = AsyncParameterClient(probe, node_name)
    spin_until(executor, client.services_are_ready, f'the parameter services of {node_name}')
    future = client.get_parameters(names)
    spin_until(executor, future.done, 'the get_parameters answer')
    values = [parameter_value_to_python(value) for value in future.result().values]
    return dict(zip(names, values))


def make_controller(context, path):
    from duaxel_control.controller_node import DuAxelControllerNode
    return DuAxelControllerNode(context=context, cli_args=[
        '--ros-args', '-r', f'__ns:={NAMESPACE}', '--params-file', str(path)])


def make_follower(context, path):
    from duaxel_control.path_follower_node import PathFollowerNode
    return PathFollowerNode(context=context, cli_args=[
        '--ros-args', '-r', f'__ns:={NAMESPACE}', '--params-file', str(path)])


def make_sim(context, path):
    from duaxel_control.sim.sim_node import DuAxelSimNode
    return DuAxelSimNode(context=context, cli_args=[
        '--ros-args', '-r', f'__ns:={NAMESPACE}', '--params-file', str(path),
        '-p', 'lockstep:=true'])


CASES = {
    'duaxel_controller': (make_controller, ('kp: 1.0 ', 'kp: 0.7 '), 'kp', 0.7),
    'duaxel_path_follower': (make_follower, ('cruise_speed: 0.3 ', 'cruise_speed: 0.25 '),
                             'cruise_speed', 0.25),
    'duaxel_sim': (make_sim, ('seed: 0 ', 'seed: 7 '), 'seed', 7),
}


@pytest.mark.parametrize('node_name', CASES)
def test_a_namespaced_node_reads_the_shipped_file_and_serves_its_values(context, tmp_path,
                                                                         node_name):
    make, replace, name, value = CASES[node_name]
    path = copy_with(tmp_path, node_name, replace)
    executor = SingleThreadedExecutor(context=context)
    probe = Node('param_probe', context=context, start_parameter_services=False)
    node = make(context, path)
    try:
        assert node.get_fully_qualified_name() == f'{NAMESPACE}/{node_name}'
        for each in (probe, node):
            executor.add_node(each)
        got = parameter_get(executor, probe, f'{NAMESPACE}/{node_name}', [name, 'use_sim_time'])
        assert got == {name: value, 'use_sim_time': False}
    finally:
        executor.shutdown()
        node.destroy_node()
        probe.destroy_node()


def rosout_history(context):
    """A node reading ``/rosout`` with the history rclpy keeps (transient local)."""
    reader = Node('rosout_reader', context=context, start_parameter_services=False,
                  enable_rosout=False)
    lines = []
    reader.create_subscription(Log, '/rosout', lines.append, QoSProfile(
        depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    return reader, lines


def test_a_params_file_with_no_section_for_the_node_is_named_in_a_warning(context, tmp_path):
    # The file as it was keyed before: `duaxel_controller:` is /duaxel_controller only.
    bare = tmp_path / 'bare.yaml'
    bare.write_text(shipped('duaxel_controller').read_text(encoding='utf-8').replace(
        '/**/duaxel_controller:', 'duaxel_controller:').replace('kp: 1.0 ', 'kp: 0.7 '))
    reader, lines = rosout_history(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(reader)
    node = make_controller(context, bare)
    try:
        assert node.get_parameter('kp').value == 1.0          # the file did not apply
        spin_until(executor, lambda: any('has no section' in m.msg for m in lines), 'the WARN')
        (line,) = [m for m in lines if 'has no section' in m.msg]
        assert line.level == Log.WARN and line.name == 'rover2.duaxel_controller'
        assert line.msg.startswith(f'--params-file {bare} has no section for '
                                   f'{NAMESPACE}/duaxel_controller (its sections: '
                                   'duaxel_controller)')
        assert 'key the section /**/duaxel_controller:' in line.msg
    finally:
        executor.shutdown()
        node.destroy_node()
        reader.destroy_node()


def test_a_file_that_applies_gives_no_warning(context, tmp_path):
    reader, lines = rosout_history(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(reader)
    node = make_follower(context, shipped('duaxel_path_follower'))
    try:
        spin_until(executor, lambda: any('following plans' in m.msg for m in lines),
                   'the start-up line')
        assert not [m for m in lines if 'has no section' in m.msg]
    finally:
        executor.shutdown()
        node.destroy_node()
        reader.destroy_node()


def test_the_installed_controller_warns_about_its_command_line_params_file(installed_env,
                                                                          tmp_path):
    # The ros2 run path: the file comes through sys.argv, not a node argument.
    from ament_index_python.packages import get_package_prefix
    path = Path(get_package_prefix('duaxel_control')) / 'lib' / 'duaxel_control' / \
        'duaxel_controller'
    bare = tmp_path / 'bare.yaml'
    bare.write_text(yaml.safe_dump({'duaxel_controller': {'ros__parameters': {'kp': 0.7}}}))
    process = subprocess.Popen(
        [str(path), '--ros-args', '-r', '__ns:=/rover2', '--params-file', str(bare)],
        env=installed_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        for line in process.stdout:             # the WARN comes before the start-up INFO
            lines.append(line)
            if 'controlling at' in line:
                break
        text = ''.join(lines)
        assert '[WARN]' in text and f'--params-file {bare} has no section for ' \
            '/rover2/duaxel_controller' in text, text
    finally:
        process.terminate()
        process.wait(timeout=WALL_TIMEOUT)


@pytest.mark.parametrize('key', ['/**', '/**/duaxel_sim', '/*/duaxel_sim', 'duaxel_sim',
                                 '/duaxel_sim', '/rover2/duaxel_sim', '/rover2/*',
                                 '/other/duaxel_sim', '/**/other', '/rover2/**'])
@pytest.mark.parametrize('namespace', ['/', NAMESPACE, '/fleet/rover2'])
def test_sections_apply_as_rclpy_applies_them(context, tmp_path, key, namespace):
    path = tmp_path / 'probe.yaml'
    path.write_text(yaml.safe_dump({key: {'ros__parameters': {'probe_value': 3}}}))
    node = Node('duaxel_sim', context=context, start_parameter_services=False,
                enable_rosout=False, cli_args=[
                    '--ros-args', '-r', f'__ns:={namespace}', '--params-file', str(path)])
    try:
        rcl_applies = 'probe_value' in node._parameter_overrides
        assert section_applies(key, node.get_fully_qualified_name()) == rcl_applies
        if rcl_applies:
            assert node_parameters(path, 'duaxel_sim', namespace) == {'probe_value': 3}
        else:
            with pytest.raises(ValueError, match='no section for'):
                node_parameters(path, 'duaxel_sim', namespace)
    finally:
        node.destroy_node()
