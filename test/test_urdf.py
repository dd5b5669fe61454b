"""urdf/duaxel.urdf: one source of truth for the geometry, the joints, and sane inertias.

The geometry must match the controller's parameters (config/duaxel_controller.yaml):
L (wheelbase) between the steering joints, d (wheel_separation) between an Axel's wheels,
r (wheel_radius), b (axle_drop) from the steering joint down to the wheel axis.
"""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest

from duaxel_control.sim.urdf_geometry import urdf_geometry
from duaxel_control.sim.sensor_model import JOINT_NAMES
from duaxel_control.parameters import controller_parameters
from duaxel_control.resources import urdf_path

ROOT = ET.parse(str(urdf_path())).getroot()
JOINTS = {j.get('name'): j for j in ROOT.findall('joint')}  # not <ros2_control>'s
LINKS = {link.get('name'): link for link in ROOT.iter('link')}
WHEEL_LINKS = ['rear_left_wheel', 'rear_right_wheel', 'front_left_wheel', 'front_right_wheel']


def vector(element, attribute, default='0 0 0'):
    if element is None:
        return np.array([float(v) for v in default.split()])
    return np.array([float(v) for v in element.get(attribute, default).split()])


def origin(joint_name):
    return vector(JOINTS[joint_name].find('origin'), 'xyz')


@pytest.fixture(scope='module')
def controller_geometry():
    return controller_parameters()


def test_geometry_matches_the_controller_parameters(controller_geometry):
    L = controller_geometry['wheelbase']
    d = controller_geometry['wheel_separation']
    r = controller_geometry['wheel_radius']
    b = controller_geometry['axle_drop']
    assert origin('rear_steer_joint') == pytest.approx([-L / 2, 0, 0])
    assert origin('front_roll_joint') == pytest.approx([L / 2, 0, 0])
    assert origin('front_steer_joint') == pytest.approx([0, 0, 0])
    for axel in ('rear', 'front'):
        assert origin(f'{axel}_left_wheel_joint') == pytest.approx([0, d / 2, -b])
        assert origin(f'{axel}_right_wheel_joint') == pytest.approx([0, -d / 2, -b])
    for wheel in WHEEL_LINKS:
        visual = LINKS[wheel].find('visual/geometry/cylinder')
        assert float(visual.get('radius')) == pytest.approx(r)
        assert float(LINKS[wheel].find('collision/geometry/sphere').get('radius')) == \
            pytest.approx(r)
    g = urdf_geometry()
    assert (g.wheelbase, g.wheel_separation, g.wheel_radius, g.axle_drop) == \
        pytest.approx((L, d, r, b))


@pytest.mark.parametrize('name, kind, parent, child, axis, limits', [
    ('rear_steer_joint', 'revolute', 'base_link', 'rear_axel', [0, 0, 1], (-1.0, 1.0)),
    ('front_roll_joint', 'revolute', 'base_link', 'front_roll_link', [1, 0, 0], (-0.5, 0.5)),
    ('front_steer_joint', 'revolute', 'front_roll_link', 'front_axel', [0, 0, 1], (-1.0, 1.0)),
    ('rear_left_wheel_joint', 'continuous', 'rear_axel', 'rear_left_wheel', [0, 1, 0], None),
    ('rear_right_wheel_joint', 'continuous', 'rear_axel', 'rear_right_wheel', [0, 1, 0], None),
    ('front_left_wheel_joint', 'continuous', 'front_axel', 'front_left_wheel', [0, 1, 0], None),
    ('front_right_wheel_joint', 'continuous', 'front_axel', 'front_right_wheel', [0, 1, 0],
     None),
])
def test_joint(name, kind, parent, child, axis, limits):
    joint = JOINTS[name]
    assert joint.get('type') == kind
    assert joint.find('parent').get('link') == parent
    assert joint.find('child').get('link') == child
    assert vector(joint.find('axis'), 'xyz') == pytest.approx(axis)
    assert vector(joint.find('origin'), 'rpy') == pytest.approx([0, 0, 0])
    if limits is not None:
        limit = joint.find('limit')
        assert (float(limit.get('lower')), float(limit.get('upper'))) == limits


def test_only_the_listed_joints_move():
    movable = sorted(n for n, j in JOINTS.items() if j.get('type') != 'fixed')
    assert movable == sorted(JOINT_NAMES)


@pytest.mark.parametrize('link', sorted(LINKS))
def test_inertia_is_physical(link):
    """Mass > 0; the inertia tensor is positive definite and obeys the triangle inequality."""
    inertial = LINKS[link].find('inertial')
    mass = float(inertial.find('mass').get('value'))
    assert mass > 0
    i = {k: float(v) for k, v in inertial.find('inertia').attrib.items()}
    tensor = np.array([[i['ixx'], i['ixy'], i['ixz']],
                       [i['ixy'], i['iyy'], i['iyz']],
                       [i['ixz'], i['iyz'], i['izz']]])
    principal = np.linalg.eigvalsh(tensor)
    assert principal.min() > 0
    a, b, c = sorted(principal)
    assert a + b >= c * (1 - 1e-9)


def test_masses_are_realistic():
    mass = {n: float(link.find('inertial/mass').get('value')) for n, link in LINKS.items()}
    assert mass['base_link'] == pytest.approx(30, rel=0.2)
    assert mass['rear_axel'] == mass['front_axel'] == pytest.approx(15, rel=0.2)
    assert all(mass[w] == pytest.approx(5, rel=0.2) for w in WHEEL_LINKS)


def test_wheel_inertia_is_a_solid_cylinder_about_its_axle():
    for wheel in WHEEL_LINKS:
        link = LINKS[wheel]
        m = float(link.find('inertial/mass').get('value'))
        cylinder = link.find('visual/geometry/cylinder')
        r, h = float(cylinder.get('radius')), float(cylinder.get('length'))
        inertia = link.find('inertial/inertia')
        assert float(inertia.get('iyy')) == pytest.approx(m * r * r / 2)
        assert float(inertia.get('ixx')) == pytest.approx(m * (3 * r * r + h * h) / 12)
        # the visual cylinder lies along the wheel axis (y): URDF cylinders run along z
        assert vector(link.find('visual/origin'), 'rpy') == pytest.approx([math.pi / 2, 0, 0])


def _lowest_point(collision):
    """Lowest z of a collision primitive in its link frame (cylinders along z or y only)."""
    xyz = vector(collision.find('origin'), 'xyz')
    rpy = vector(collision.find('origin'), 'rpy')
    geometry = collision.find('geometry')[0]
    if geometry.tag == 'box':
        return xyz[2] - float(geometry.get('size').split()[2]) / 2
    if geometry.tag == 'sphere':
        return xyz[2] - float(geometry.get('radius'))
    assert geometry.tag == 'cylinder'
    along_z = np.allclose(rpy, 0)
    assert along_z or np.allclose(rpy, [math.pi / 2, 0, 0])
    half = float(geometry.get('length')) / 2 if along_z else float(geometry.get('radius'))
    return xyz[2] - half


def test_only_the_wheels_reach_down_to_the_ground():
    """At rest on level ground (base_link at b + r) everything but the wheels clears 0.2 m."""
    g = urdf_geometry()
    height = {'base_link': g.axle_drop + g.wheel_radius}
    for name in ('rear_steer_joint', 'front_roll_joint', 'front_steer_joint'):
        joint = JOINTS[name]
        height[joint.find('child').get('link')] = \
            height[joint.find('parent').get('link')] + origin(name)[2]
    for link in ('base_link', 'rear_axel', 'front_axel'):
        lowest = min(_lowest_point(c) for c in LINKS[link].findall('collision'))
        assert height[link] + lowest > 0.2, link
    assert LINKS['front_roll_link'].find('collision') is None


@pytest.mark.sim
def test_pybullet_loads_the_urdf_with_the_same_joints():
    client = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(str(urdf_path()), physicsClientId=client)
        types = {}
        for j in range(p.getNumJoints(robot, physicsClientId=client)):
            info = p.getJointInfo(robot, j, physicsClientId=client)
            types[info[1].decode()] = info[2]
        assert set(types) == set(JOINT_NAMES)
        assert all(t == p.JOINT_REVOLUTE for t in types.values())  # continuous = revolute
    finally:
        p.disconnect(physicsClientId=client)
