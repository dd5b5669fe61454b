"""The contact constraints of the 3D odometry (step 1 of :mod:`~duaxel_control.odometry`), no ROS.

Each wheel rolls without slip on ground tangent to its Axel's x-y plane; the six rows of one
Axel combine into five (rolling mean and difference, lateral, two normal rows), linear in the
body twist and the joint rates. :func:`constraint_system` builds them as ``[A | y]`` (the
reference form); :func:`_contact_entries` writes the entries that change from step to step in
plain floats, for :class:`~duaxel_control.odometry.Odometry3D`'s per-step path. The derivation
is in ``docs/odometry.md``.
"""

import math

import numpy as np

from duaxel_control.geometry import finite_float, finite_floats, Geometry  # noqa: F401 (doctest)
from duaxel_control.kinematics import rot_x, rot_z


def constraint_system(geometry, wheel_rates, steer_rear, steer_front, front_roll):
    """The 10 reduced contact-constraint rows of step 1 beside their targets: ``[A | y]``.

    Returns a ``(10, 10)`` array. Row order: rear ``[rolling mean, rolling difference,
    lateral, normal u_z, normal Omega_x]``, then the same for the front Axel. Columns of ``A``:
    ``v (3), omega (3), dPsi_r, dPsi_f, dPhi_f`` (body frame, m/s and rad/s); ``y = [V_r, W_r,
    0, 0, 0, V_f, W_f, 0, 0, 0]`` with ``V_a = r (omega_l + omega_r) / 2`` and ``W_a =
    r (omega_r - omega_l) / d`` (``wheel_rates`` in rad/s, order ``[RL, RR, FL, FR]``). An Axel
    with axes ``m_x, m_y, m_z`` (columns of ``R_a`` in the body frame) and joint at
    ``p = [p_x, 0, 0]`` has::

        rolling mean:   v . m_x + omega . (p x m_x - h m_y) - h a_y qdot_a
        rolling diff.:  omega . m_z + a_z qdot_a
        lateral:        v . m_y + omega . (p x m_y + h m_x) + h a_x qdot_a
        normal u_z:     v . m_z + omega . (p x m_z)
        normal Omega_x: omega . m_x + a_x qdot_a

    where ``a`` is a joint's axis in the Axel frame: ``e_z`` for a steer, ``(cos Psi_f,
    -sin Psi_f, 0)`` for the front roll. This is the reference form;
    :class:`~duaxel_control.odometry.Odometry3D` writes the same entries in place
    (:func:`_contact_entries`).

    >>> g = Geometry(1.2, 1.0, 0.25, 0.15)
    >>> (constraint_system(g, (4.0,) * 4, 0, 0, 0)[0] + 0.0).tolist()   # v_x - h omega_y = V_r
    [1.0, 0.0, 0.0, 0.0, -0.4, 0.0, 0.0, 0.0, 0.0, 1.0]
    """
    rl, rr, fl, fr = finite_floats('wheel_rates', wheel_rates)
    steer_rear = finite_float('steer_rear', steer_rear)
    steer_front = finite_float('steer_front', steer_front)
    front_roll = finite_float('front_roll', front_roll)
    h, r, d = geometry.contact_drop, geometry.wheel_radius, geometry.wheel_separation
    half_base = geometry.wheelbase / 2
    rear_axes = rot_z(steer_rear)
    front_axes = rot_x(front_roll) @ rot_z(steer_front)
    # Joint axes in each Axel's frame, one column per joint (dPsi_r, dPsi_f, dPhi_f).
    rear_joints = np.zeros((3, 3))
    rear_joints[2, 0] = 1.0
    front_joints = np.zeros((3, 3))
    front_joints[2, 1] = 1.0
    front_joints[:, 2] = (math.cos(steer_front), -math.sin(steer_front), 0.0)
    rows = np.vstack([_axel_rows(rear_axes, -half_base, h, rear_joints),
                      _axel_rows(front_axes, half_base, h, front_joints)])
    targets = np.array([r * (rl + rr) / 2, r * (rr - rl) / d, 0.0, 0.0, 0.0,
                        r * (fl + fr) / 2, r * (fr - fl) / d, 0.0, 0.0, 0.0])
    return np.column_stack([rows, targets])


def _axel_rows(axes, joint_x, h, joint_axes):
    """The five reduced rows of one Axel (:func:`constraint_system`), ``(5, 9)``.

    ``axes``: ``R_a`` (columns ``m_x, m_y, m_z``); ``joint_x``: ``p_x`` of its steering joint;
    ``joint_axes``: ``(3, 3)``, column ``j`` the axis of joint ``j`` in the Axel frame.
    """
    m_x, m_y, m_z = axes.T
    p = np.array([joint_x, 0.0, 0.0])
    a_x, a_y, a_z = joint_axes
    zero = np.zeros(3)
    return np.array([
        np.concatenate([m_x, np.cross(p, m_x) - h * m_y, -h * a_y]),    # rolling mean
        np.concatenate([zero, m_z, a_z]),                               # rolling difference
        np.concatenate([m_y, np.cross(p, m_y) + h * m_x, h * a_x]),     # lateral
        np.concatenate([m_z, np.cross(p, m_z), zero]),                  # normal u_z
        np.concatenate([zero, m_x, a_x]),                               # normal Omega_x
    ])


# The entries of [A | y] (constraint_system) that change with the inputs, in the order
# _contact_entries returns them, as (row, column); every other entry is a constant (0, 1,
# +-L/2, h) that Odometry3D writes once. test_odometry.py checks the two agree.
_CONTACT_CELLS = (
    # rear: rolling mean, rolling difference, lateral, normal Omega_x (normal u_z is constant)
    (0, 0), (0, 1), (0, 3), (0, 4), (0, 5), (0, 9), (1, 9),
    (2, 0), (2, 1), (2, 3), (2, 4), (2, 5), (4, 3), (4, 4),
    # front: rolling mean, rolling difference, lateral, normal u_z, normal Omega_x
    (5, 0), (5, 1), (5, 2), (5, 3), (5, 4), (5, 5), (5, 8), (5, 9),
    (6, 4), (6, 5), (6, 9),
    (7, 0), (7, 1), (7, 2), (7, 3), (7, 4), (7, 5), (7, 8),
    (8, 1), (8, 2), (8, 4), (8, 5),
    (9, 3), (9, 4), (9, 5), (9, 8))


def _trig(steer_rear, steer_front, front_roll):
    """``(cos, sin)`` of the three joint angles, flat."""
    return (math.cos(steer_rear), math.sin(steer_rear), math.cos(steer_front),
            math.sin(steer_front), math.cos(front_roll), math.sin(front_roll))


def _contact_lengths(geometry):
    """``(h, -h, L/2, -L/2, r, d)``, the lengths :func:`_contact_entries` takes."""
    h, half_base = geometry.contact_drop, geometry.wheelbase / 2
    return (h, -h, half_base, -half_base, geometry.wheel_radius, geometry.wheel_separation)


def _contact_entries(lengths, wheel_rates, trig):
    """The entries of :func:`constraint_system` at :data:`_CONTACT_CELLS`, a list.

    The optimised form of the per-step path: the products written out in plain floats, with
    ``lengths`` from :func:`_contact_lengths` and ``trig`` from :func:`_trig`. The rear Axel has
    ``m_x = (c, s, 0)``, ``m_y = (-s, c, 0)``, ``m_z = e_z``; the front ``m_x = (c_f, c_r s_f,
    s_r s_f)``, ``m_y = (-s_f, c_r c_f, s_r c_f)``, ``m_z = (0, -s_r, c_r)``.
    """
    h, neg_h, half_base, neg_half_base, r, d = lengths
    rl, rr, fl, fr = wheel_rates
    c, s, cf, sf, cr, sr = trig
    mx0, mx1, mx2 = cf, cr * sf, sr * sf
    my0, my1, my2 = -sf, cr * cf, sr * cf
    return [
        # rear (p = -L/2)
        c, s, h * s, neg_h * c, neg_half_base * s, r * (rl + rr) / 2,
        r * (rr - rl) / d,
        -s, c, h * c, h * s, neg_half_base * c,
        c, s,
        # front (p = L/2)
        mx0, mx1, mx2, neg_h * my0, neg_half_base * mx2 - h * my1, half_base * mx1 - h * my2,
        h * sf, r * (fl + fr) / 2,
        -sr, cr, r * (fr - fl) / d,
        my0, my1, my2, h * mx0, neg_half_base * my2 + h * mx1, half_base * my1 + h * mx2,
        h * cf,
        -sr, cr, neg_half_base * cr, neg_half_base * sr,
        mx0, mx1, mx2, cf,
    ]


def _row_weights(geometry, config):
    """Weights of the reduced rows (per-wheel weight times the row combination's norm^2)."""
    half_d2 = geometry.wheel_separation ** 2 / 2
    roll, lateral, normal = (1 / config.wheel_speed_noise ** 2, 1 / config.lateral_noise ** 2,
                             1 / config.normal_noise ** 2)
    axel = [2 * roll, half_d2 * roll, 2 * lateral, 2 * normal, half_d2 * normal]
    return np.array(axel + axel)


def _residual_scales(geometry):
    """Per reduced row, the factor that turns its misfit squared into per-wheel m^2/s^2."""
    half_d2 = geometry.wheel_separation ** 2 / 2
    axel = [2.0, half_d2, 2.0, 2.0, half_d2]
    return np.array(axel + axel)
