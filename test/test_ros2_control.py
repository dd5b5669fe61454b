"""ros2_control wiring: the URDF's <ros2_control> block, ros2_control.yaml and the controller agree.

urdf/duaxel.urdf, config/ros2_control.yaml and the controller's own parameters
(config/duaxel_controller.yaml) describe the same joints in the same order, and the command topic
the controller publishes is the one the velocity controller reads. No controller_manager runs here
(it is C++ and not on PyPI): the checks are on the files it would load, read with the same
parameter rules as ROS (``parameter_dict_from_yaml_file``).
"""

import copy
import xml.etree.ElementTree as ET

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import parameter_dict_from_yaml_file
import yaml

from duaxel_control.interface import COMMAND_TOPIC, WHEELS
from duaxel_control.parameters import controller_parameters as shipped_controller_parameters
from duaxel_control.resources import share_path, urdf_path

SYSTEM = 'DuAxelSystem'
WHEEL_CONTROLLER = 'wheel_velocity_controller'
BROADCASTER = 'joint_state_broadcaster'
CONTROLLER_TYPES = {
    BROADCASTER: 'joint_state_broadcaster/JointStateBroadcaster',
    WHEEL_CONTROLLER: 'velocity_controllers/JointGroupVelocityController',
}
PASSIVE = ('rear_steer_joint', 'front_steer_joint', 'front_roll_joint')
STATE_INTERFACES = ['position', 'velocity']


def load_yaml(*parts):
    with open(share_path(*parts), encoding='utf-8') as f:
        return yaml.safe_load(f)


@pytest.fixture(scope='module')
def urdf():
    return ET.parse(str(urdf_path())).getroot()


@pytest.fixture(scope='module')
def ros2_control_yaml():
    return load_yaml('config', 'ros2_control.yaml')


@pytest.fixture(scope='module')
def controller_parameters():
    return shipped_controller_parameters()


def system_block(urdf_root):
    """The ``<ros2_control name="DuAxelSystem">`` element (exactly one)."""
    blocks = [b for b in urdf_root.findall('ros2_control') if b.get('name') == SYSTEM]
    assert len(blocks) == 1, f'{len(blocks)} <ros2_control name="{SYSTEM}"> blocks'
    return blocks[0]


def interfaces(block):
    """``{joint: (command interface names, state interface names)}`` of a ros2_control block."""
    return {j.get('name'): ([c.get('name') for c in j.findall('command_interface')],
                            [s.get('name') for s in j.findall('state_interface')])
            for j in block.findall('joint')}


def wheel_controller_joints(config):
    return config[WHEEL_CONTROLLER]['ros__parameters']['joints']


def wiring_problems(urdf_root, config, controller):
    """Every mismatch between the URDF, ros2_control.yaml and duaxel_controller.yaml, as text.

    ``config`` is the ros2_control.yaml tree, ``controller`` duaxel_controller's
    ``ros__parameters``. An empty list means the three agree.
    """
    problems = []
    urdf_joints = {j.get('name'): j.get('type') for j in urdf_root.findall('joint')}
    declared = interfaces(system_block(urdf_root))
    wheels = list(controller['wheel_joints'])
    commanded = wheel_controller_joints(config)
    if commanded != wheels:
        problems.append(f'{WHEEL_CONTROLLER} joints {commanded} != wheel_joints {wheels}')
    for joint in commanded:
        if urdf_joints.get(joint) != 'continuous':
            problems.append(f'{joint}: URDF type {urdf_joints.get(joint)}, not continuous')
        if declared.get(joint) != (['velocity'], STATE_INTERFACES):
            problems.append(f'{joint}: interfaces {declared.get(joint)}, want velocity command, '
                            'position/velocity state')
    for key in PASSIVE:
        joint = controller[key]
        if urdf_joints.get(joint) != 'revolute':
            problems.append(f'{joint}: URDF type {urdf_joints.get(joint)}, not revolute')
        if declared.get(joint) != ([], STATE_INTERFACES):
            problems.append(f'{joint}: interfaces {declared.get(joint)}, want no command, '
                            'position/velocity state')
    for joint in sorted(set(declared) - set(urdf_joints)):
        problems.append(f'{joint}: in <ros2_control> but not a URDF joint')
    return problems


def test_wheel_controller_joints_are_the_controller_wheel_order(ros2_control_yaml,
                                                                 controller_parameters):
    joints = wheel_controller_joints(ros2_control_yaml)
    assert joints == controller_parameters['wheel_joints']
    assert joints == [f'{wheel}_wheel_joint' for wheel in WHEELS]


def test_urdf_yaml_and_controller_parameters_agree(urdf, ros2_control_yaml,
                                                   controller_parameters):
    assert wiring_problems(urdf, ros2_control_yaml, controller_parameters) == []


def test_system_block_declares_every_moving_joint_once_with_a_placeholder_plugin(urdf):
    block = system_block(urdf)
    assert block.get('type') == 'system'
    assert block.find('hardware/plugin').text.strip() == 'mock_components/GenericSystem'
    names = [j.get('name') for j in block.findall('joint')]
    assert len(names) == len(set(names))
    moving = {j.get('name') for j in urdf.findall('joint') if j.get('type') != 'fixed'}
    assert set(names) == moving
    commanded = {name for name, (command, _) in interfaces(block).items() if command}
    assert commanded == {f'{wheel}_wheel_joint' for wheel in WHEELS}


def test_passive_joints_have_no_command_interface(urdf, controller_parameters):
    declared = interfaces(system_block(urdf))
    for key in PASSIVE:
        command, state = declared[controller_parameters[key]]
        assert command == [] and state == STATE_INTERFACES, key


def test_controller_manager_loads_the_two_controllers_at_an_integer_rate(controller_parameters):
    path = str(share_path('config', 'ros2_control.yaml'))
    manager = parameter_dict_from_yaml_file(path, target_nodes=['controller_manager'])
    # controller_manager declares update_rate as an integer: 100.0 would be refused at start-up.
    assert manager['update_rate'].value.type == ParameterType.PARAMETER_INTEGER
    rate = manager['update_rate'].value.integer_value
    assert rate >= controller_parameters['control_rate']     # no command is dropped
    types = {name[:-len('.type')]: p.value.string_value
             for name, p in manager.items() if name.endswith('.type')}
    assert types == CONTROLLER_TYPES
    wheel = parameter_dict_from_yaml_file(path, target_nodes=[WHEEL_CONTROLLER])
    assert wheel['joints'].value.type == ParameterType.PARAMETER_STRING_ARRAY


def test_command_topic_is_the_velocity_controllers_commands_topic():
    assert COMMAND_TOPIC == f'{WHEEL_CONTROLLER}/commands'


# The checks can fail: each of these edits is one a hand-edited file could make.

def test_swapped_wheel_order_is_reported(urdf, ros2_control_yaml, controller_parameters):
    config = copy.deepcopy(ros2_control_yaml)
    joints = wheel_controller_joints(config)
    joints[2], joints[3] = joints[3], joints[2]
    problems = wiring_problems(urdf, config, controller_parameters)
    assert len(problems) == 1 and 'front_right_wheel_joint' in problems[0]


def test_command_interface_on_a_passive_joint_is_reported(urdf, ros2_control_yaml,
                                                          controller_parameters):
    edited = copy.deepcopy(urdf)
    steer = next(j for j in system_block(edited).findall('joint')
                 if j.get('name') == 'front_steer_joint')
    steer.insert(0, ET.Element('command_interface', name='position'))
    assert wiring_problems(edited, ros2_control_yaml, controller_parameters) == [
        "front_steer_joint: interfaces (['position'], ['position', 'velocity']), want no "
        'command, position/velocity state']


def test_misspelt_joint_and_missing_state_interface_are_reported(urdf, ros2_control_yaml,
                                                                  controller_parameters):
    edited = copy.deepcopy(urdf)
    block = system_block(edited)
    wheel = next(j for j in block.findall('joint') if j.get('name') == 'rear_left_wheel_joint')
    wheel.remove(wheel.findall('state_interface')[0])
    roll = next(j for j in block.findall('joint') if j.get('name') == 'front_roll_joint')
    roll.set('name', 'front_rol_joint')
    problems = wiring_problems(edited, ros2_control_yaml, controller_parameters)
    assert [p.split(':')[0] for p in problems] == [
        'rear_left_wheel_joint', 'front_roll_joint', 'front_rol_joint']
