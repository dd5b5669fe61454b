"""The rotation helpers against the project's rotation matrices and against each other."""

import math

import numpy as np
import pytest

from duaxel_control.kinematics import rotation_zyx
from duaxel_control.rotations import (compose_rotation_vector, quaternion_from_rpy,
                                      quaternion_matrix, rotation_between, rpy_from_quaternion)

RNG = np.random.default_rng(11)
ANGLES = [tuple(RNG.uniform([-math.pi, -1.5, -math.pi], [math.pi, 1.5, math.pi]))
          for _ in range(50)]


@pytest.mark.parametrize('roll, pitch, yaw', ANGLES)
def test_the_quaternion_of_zyx_angles_is_the_rotation_of_eq_7(roll, pitch, yaw):
    q = quaternion_from_rpy(roll, pitch, yaw)
    assert math.fsum(v * v for v in q) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(quaternion_matrix(q), rotation_zyx(roll, pitch, yaw), atol=1e-12)
    assert rpy_from_quaternion(*q) == pytest.approx((roll, pitch, yaw), abs=1e-9)


def test_a_quaternion_and_its_negative_give_the_same_angles_and_matrix():
    q = np.array(quaternion_from_rpy(0.3, -0.4, 2.0))
    assert rpy_from_quaternion(*-q) == pytest.approx(rpy_from_quaternion(*q), abs=1e-12)
    np.testing.assert_allclose(quaternion_matrix(-q), quaternion_matrix(q), atol=1e-15)


@pytest.mark.parametrize('roll, pitch, yaw', ANGLES[:20])
def test_a_body_rotation_vector_composes_on_the_right_and_is_recovered(roll, pitch, yaw):
    q = quaternion_from_rpy(roll, pitch, yaw)
    v = RNG.normal(scale=0.3, size=3)
    moved = compose_rotation_vector(q, v)
    # q exp(v): R(q) times the rotation by |v| about v / |v| (Rodrigues), body frame.
    angle = np.linalg.norm(v)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / angle
    body = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    np.testing.assert_allclose(quaternion_matrix(moved), quaternion_matrix(q) @ body, atol=1e-12)
    np.testing.assert_allclose(rotation_between(q, moved), v, atol=1e-12)


def test_the_rotation_between_takes_the_shorter_way_round():
    q = quaternion_from_rpy(0.0, 0.0, 0.0)
    # 350 deg about z one way is 10 deg the other
    far = quaternion_from_rpy(0.0, 0.0, math.radians(350.0))
    np.testing.assert_allclose(rotation_between(q, far), [0.0, 0.0, -math.radians(10.0)],
                               atol=1e-12)
