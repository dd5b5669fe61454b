"""Rotations of the body in the world: ZYX Euler angles, unit quaternions, rotation vectors.

numpy and math only, no ROS: the functions take and return plain floats, tuples and arrays.

******************
The conventions
******************

Every function here follows the same three, those of ``docs/conventions.md``:

* **Frames.** A rotation ``R`` is the body-to-world rotation ``R_WB``: a vector ``v`` given in
  the body frame (``base_link``) is ``R v`` in the world frame. World and body are REP-103
  frames (x forward, y left, z up, right-handed); angles in radians, positive counter-clockwise
  about their axis.
* **Euler angles** ``(roll, pitch, yaw)`` are ZYX Tait-Bryan angles:
  ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (the paper's Eq. 7 ``T_ZYX``,
  :func:`duaxel_control.kinematics.rotation_zyx`; the same as pybullet's
  ``getQuaternionFromEuler``/``getEulerFromQuaternion`` and tf2's ``setRPY``). Read on rotating
  axes: yaw about z, then pitch about the new y, then roll about the newest x; or, the same
  rotation on fixed axes: roll about the world x, then pitch about the world y, then yaw about
  the world z. Pitch is in ``[-pi/2, pi/2]``, roll and yaw in ``[-pi, pi]``.
* **Quaternions** are ``(x, y, z, w)``, scalar last, as in ROS messages and pybullet, and of
  unit norm (the caller checks that: :func:`duaxel_control.ros_conversions.quaternion_to_rpy`
  refuses what is not). ``q`` and ``-q`` are the same rotation. The product ``q1 q2`` is the
  rotation ``R(q1) R(q2)``: ``q2`` about the axes of the frame ``q1`` leads to.
* **Rotation vectors** are axis times angle (rad), ``exp(v)`` the rotation by ``|v|`` about
  ``v / |v|``; a small rotation "in the body frame" composes on the right: ``q exp(v)``.

*************
The functions
*************

* :func:`quaternion_from_rpy`, :func:`rpy_from_quaternion`: Euler angles to a quaternion and
  back.
* :func:`quaternion_matrix`: the rotation matrix ``R`` of a quaternion.
* :func:`compose_rotation_vector` (``q exp(v)``) and :func:`rotation_between`
  (``log(q1^-1 q2)``), each the other's inverse.
"""

import math

import numpy as np


def quaternion_from_rpy(roll, pitch, yaw):
    """Quaternion ``(x, y, z, w)`` of ZYX Euler angles: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    The product of the three half-angle quaternions ``q_z(yaw) q_y(pitch) q_x(roll)``.

    >>> [round(q, 6) for q in quaternion_from_rpy(0.0, 0.0, math.pi / 2)]
    [0.0, 0.0, 0.707107, 0.707107]
    >>> [round(q, 6) for q in quaternion_from_rpy(0.1, 0.0, 0.0)]     # sin(0.05), cos(0.05)
    [0.049979, 0.0, 0.0, 0.99875]
    """
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def rpy_from_quaternion(x, y, z, w):
    """ZYX Euler angles ``(roll, pitch, yaw)`` of a unit quaternion ``(x, y, z, w)``, rad.

    ``roll = atan2(2 (w x + y z), 1 - 2 (x^2 + y^2))``, ``pitch = asin(2 (w y - z x))`` (its
    argument clamped to [-1, 1] against rounding), ``yaw = atan2(2 (w z + x y),
    1 - 2 (y^2 + z^2))``. At pitch +-pi/2 (gimbal lock) roll and yaw share one degree of freedom;
    the formulas still return finite angles.

    >>> [round(a, 12) for a in rpy_from_quaternion(*quaternion_from_rpy(0.1, -0.2, 3.0))]
    [0.1, -0.2, 3.0]
    """
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quaternion_matrix(q_xyzw):
    """Rotation matrix ``R`` (3, 3) of a unit quaternion ``[x, y, z, w]`` (body to world).

    >>> np.round(quaternion_matrix([0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)]), 9)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    x, y, z, w = (float(v) for v in q_xyzw)
    return np.array([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    ]).reshape(3, 3)


def compose_rotation_vector(q_xyzw, rotation_vector):
    """``q exp(v)``: the unit quaternion ``q`` followed by the rotation ``v`` in its body frame.

    ``exp(v) = (sin(|v| / 2) v / |v|, cos(|v| / 2))``; the product is normalised against
    rounding. Returns an array ``[x, y, z, w]``; ``v = 0`` returns a copy of ``q``.

    >>> compose_rotation_vector(np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)).tolist()
    [0.0, 0.0, 0.0, 1.0]
    >>> q = quaternion_from_rpy(0.0, 0.0, 0.2)
    >>> [round(float(v), 12) for v in compose_rotation_vector(q, [0.0, 0.0, 0.1])] == [
    ...     round(v, 12) for v in quaternion_from_rpy(0.0, 0.0, 0.3)]
    True
    """
    rx, ry, rz = (float(v) for v in rotation_vector)
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-15:
        return np.asarray(q_xyzw, dtype=float).copy()
    scale = math.sin(angle / 2) / angle
    x2, y2, z2, w2 = rx * scale, ry * scale, rz * scale, math.cos(angle / 2)
    x1, y1, z1, w1 = (float(v) for v in q_xyzw)
    q = (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
         w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
         w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
         w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)
    norm = math.sqrt(sum(v * v for v in q))
    return np.array([v / norm for v in q])


def rotation_between(q_from, q_to):
    """Rotation vector ``log(q_from^-1 q_to)`` between unit quaternions ``[x, y, z, w]``, rad.

    Axis times angle, in the ``q_from`` body frame: ``q_to = q_from exp(v)``
    (:func:`compose_rotation_vector`), the angle in ``[0, pi]`` (the shorter way round).

    >>> half = 0.1 / 2
    >>> [round(float(v), 12) for v in rotation_between([0, 0, 0, 1], [0, 0, math.sin(half),
    ...                                                               math.cos(half)])]
    [0.0, 0.0, 0.1]
    >>> q = quaternion_from_rpy(0.3, -0.2, 1.0)
    >>> [round(float(v), 12) for v in rotation_between(q, compose_rotation_vector(
    ...     q, [0.01, -0.02, 0.03]))]
    [0.01, -0.02, 0.03]
    """
    x1, y1, z1, w1 = (float(v) for v in q_from)
    x2, y2, z2, w2 = (float(v) for v in q_to)
    # q_from conjugate times q_to
    x = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
    y = w1 * y2 + x1 * z2 - y1 * w2 - z1 * x2
    z = w1 * z2 - x1 * y2 + y1 * x2 - z1 * w2
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    if w < 0.0:                      # the shorter way round
        x, y, z, w = -x, -y, -z, -w
    norm = math.sqrt(x * x + y * y + z * z)
    if norm < 1e-15:
        return np.array([2.0 * x, 2.0 * y, 2.0 * z])
    angle = 2.0 * math.atan2(norm, w)
    return np.array([x, y, z]) * (angle / norm)
