"""Every experiment run records a standard ROS 2 bag (MCAP) that a ROS tool can read back."""

from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
import yaml

from duaxel_control.resources import scenario_path
from duaxel_control.sim.experiment import main
from duaxel_control.sim.record import BAG_VERSION
from duaxel_control.sim.run import run_scenario

pytestmark = pytest.mark.sim

PERIODS = 100                       # 2 s at 50 Hz
#: What the run publishes, with its standard type (the 2 Hz /diagnostics: 4 in 2 s).
EXPECTED = {
    '/clock': ('rosgraph_msgs/msg/Clock', PERIODS),
    '/cmd_vel': ('geometry_msgs/msg/Twist', PERIODS),
    '/joint_states': ('sensor_msgs/msg/JointState', PERIODS),
    '/imu': ('sensor_msgs/msg/Imu', PERIODS),
    '/odom': ('nav_msgs/msg/Odometry', PERIODS),
    '/heading_offset': ('std_msgs/msg/Float64', PERIODS),
    '/wheel_velocity_controller/commands': ('std_msgs/msg/Float64MultiArray', PERIODS),
    '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', None),
}


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    bag = tmp_path_factory.mktemp('bag') / 'flat_on'
    record = run_scenario(scenario_path('flat'), 'on', duration=PERIODS / 50.0, bag=bag)
    return record, bag


def test_bag_is_a_rosbag2_directory_with_mcap_storage(recorded):
    _, bag = recorded
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['storage_identifier'] == 'mcap'
    assert metadata['version'] == BAG_VERSION
    files = metadata['relative_file_paths']
    assert len(files) == 1 and files[0].endswith('.mcap') and (bag / files[0]).is_file()
    assert (bag / files[0]).read_bytes()[:8] == b'\x89MCAP0\r\n'        # the MCAP magic


def test_bag_has_every_topic_with_its_type_and_count(recorded):
    record, bag = recorded
    with Reader(bag) as reader:
        topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    for topic, (msgtype, count) in EXPECTED.items():
        assert topic in topics, topic
        assert topics[topic][0] == msgtype, topic
        if count is not None:
            assert topics[topic][1] == count, topic
    # Nothing recorded that the run did not receive, and the same number of each.
    assert {t: n for t, (_, n) in topics.items()} == record['message_counts']
    assert topics['/diagnostics'][1] == len(record['diagnostics']) >= 3


def test_bag_messages_are_the_runs_messages_on_the_simulated_clock(recorded):
    record, bag = recorded
    with Reader(bag) as reader:
        joints = [c for c in reader.connections if c.topic == '/joint_states']
        messages = list(reader.messages(connections=joints))
        assert len(messages) == PERIODS
        stamps = sorted(record['joint_states'])
        for (_, timestamp, raw), stamp in zip(messages, stamps):
            message = deserialize_message(raw, JointState)
            # Logged when received, on the simulated clock: the stamp of the period.
            assert timestamp == stamp
            assert list(message.position) == list(record['joint_states'][stamp].position)
        times = [t for _, t, _ in reader.messages()]
        assert times == sorted(times)
        assert reader.duration <= (PERIODS / 50.0) * 1e9


def test_a_followed_run_has_its_plan_in_the_bag(tmp_path):
    # The plan is sent while the loop is built, before the bag writer listens: the bag still
    # has it, once, at the start, and every message the run counted (as a rosbag of the
    # follower's session would have it).
    bag = tmp_path / 'rough_course_follow_on'
    record = run_scenario(scenario_path('rough_course'), 'follow-on', duration=0.2, bag=bag)
    with Reader(bag) as reader:
        topics = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        first = next(iter(reader.messages()))
    assert topics['/plan'] == ('nav_msgs/msg/Path', 1)
    assert {t: n for t, (_, n) in topics.items()} == record['message_counts']
    assert first[0].topic == '/plan' and first[1] == 0


def test_experiment_command_prints_where_the_bags_went(tmp_path, capsys):
    assert main(['--scenario', 'flat', '--output', str(tmp_path), '--quiet', '--no-plots',
                 '--modes', 'on', '--duration', '1']) == 0
    out = capsys.readouterr().out
    bag = Path(tmp_path) / 'bags' / 'flat_on'
    assert f'bag: {bag}' in out
    assert (bag / 'metadata.yaml').is_file()
    # A second run into the same folder replaces the bag instead of failing.
    assert main(['--scenario', 'flat', '--output', str(tmp_path), '--quiet', '--no-plots',
                 '--modes', 'on', '--duration', '1']) == 0


def test_bag_type_hashes_are_those_of_the_installed_interfaces(recorded):
    import json

    from ament_index_python.packages import get_package_share_directory

    _, bag = recorded
    with Reader(bag) as reader:
        connections = list(reader.connections)
    for connection in connections:
        package, _, name = connection.msgtype.split('/')
        description = Path(get_package_share_directory(package)) / 'msg' / f'{name}.json'
        hashes = {h['type_name']: h['hash_string']
                  for h in json.loads(description.read_text())['type_hashes']}
        assert connection.digest == hashes[connection.msgtype], connection.topic
