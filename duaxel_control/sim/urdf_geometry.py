"""The rover's dimensions as the URDF states them (XML only: no pybullet)."""

import xml.etree.ElementTree as ET

import numpy as np

from duaxel_control.geometry import Geometry
from duaxel_control.resources import urdf_path


def urdf_geometry(path=None):
    """Read the rover :class:`~duaxel_control.geometry.Geometry` from the URDF.

    L = distance between the steering joints along x, d = distance between the left and right
    wheel joints, b = the wheel joints' drop below the steering joint, r = the rear left wheel's
    visual cylinder radius (its collision shape is a sphere of the same radius).

    >>> g = urdf_geometry()
    >>> (g.wheelbase, g.wheel_separation, g.wheel_radius, g.axle_drop)
    (1.2, 1.0, 0.25, 0.15)
    """
    root = ET.parse(str(path or urdf_path())).getroot()
    joints = {j.get('name'): j for j in root.findall('joint')}  # not <ros2_control>'s

    def origin(name):
        xyz = joints[name].find('origin').get('xyz').split()
        return np.array([float(v) for v in xyz])

    wheel = next(link for link in root.iter('link') if link.get('name') == 'rear_left_wheel')
    cylinder = wheel.find('visual/geometry/cylinder')
    left, right = origin('rear_left_wheel_joint'), origin('rear_right_wheel_joint')
    return Geometry(
        wheelbase=round(float(origin('front_roll_joint')[0] - origin('rear_steer_joint')[0]), 9),
        wheel_separation=round(float(left[1] - right[1]), 9),
        wheel_radius=float(cylinder.get('radius')),
        axle_drop=round(float(-left[2]), 9),
    )
