"""Kinematic model: the DH chains against a direct composition of rotations (Eqs. 1, 5-8)."""

import numpy as np
import pytest

from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import (axel_chain, contact_heights, contact_point_steer_derivatives,
                                       contact_points, contact_points_dh, rotation_zyx)

GEOMETRY = Geometry(wheelbase=1.2, wheel_separation=1.0, wheel_radius=0.25, axle_drop=0.15)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def direct_contact_points(g, roll, pitch, yaw, steer_rear, steer_front, front_roll):
    """The mechanism (docs/model.md) by hand: joint, roll (front only), steer, drop to contact."""
    world = _rz(yaw) @ _ry(pitch) @ _rx(roll)
    points = []
    for x_joint, axel in ((-g.wheelbase / 2, _rz(steer_rear)),
                          (g.wheelbase / 2, _rx(front_roll) @ _rz(steer_front))):
        for side in (1.0, -1.0):
            local = np.array([0.0, side * g.wheel_separation / 2, -(g.axle_drop + g.wheel_radius)])
            points.append(world @ (np.array([x_joint, 0.0, 0.0]) + axel @ local))
    return np.array(points)


@pytest.fixture
def random_states():
    rng = np.random.default_rng(7)
    return rng.uniform(-0.8, 0.8, size=(200, 6))


def test_dh_chains_give_the_contact_points_of_the_direct_composition(random_states):
    for state in random_states:
        np.testing.assert_allclose(contact_points_dh(GEOMETRY, *state),
                                   direct_contact_points(GEOMETRY, *state), atol=1e-12)


def test_closed_form_contact_points_equal_the_dh_products_on_a_batch(random_states):
    batch = contact_points(GEOMETRY, *random_states.T)
    assert batch.shape == (200, 4, 3)
    np.testing.assert_allclose(batch, contact_points_dh(GEOMETRY, *random_states.T), atol=1e-12)


def test_batch_contact_points_equal_a_loop_over_single_states(random_states):
    batch = contact_points(GEOMETRY, *random_states.T)
    for state, points in zip(random_states, batch):
        np.testing.assert_array_equal(contact_points(GEOMETRY, *state), points)


def test_scalar_contact_heights_equal_the_z_of_the_contact_points(random_states):
    for roll, pitch, yaw, steer_rear, steer_front, front_roll in random_states:
        expected = contact_points(GEOMETRY, roll, pitch, yaw, steer_rear, steer_front,
                                  front_roll)[:, 2]
        heights = contact_heights(GEOMETRY, roll, pitch, steer_rear, steer_front, front_roll)
        np.testing.assert_allclose(heights, expected, atol=1e-14)


def test_level_straight_rover_touches_down_at_the_corners_of_its_wheelbase_and_track():
    # Hand-derived: (+-L/2, +-d/2, -(b + r)) = (+-0.6, +-0.5, -0.4).
    expected = [[-0.6, 0.5, -0.4], [-0.6, -0.5, -0.4], [0.6, 0.5, -0.4], [0.6, -0.5, -0.4]]
    np.testing.assert_allclose(contact_points(GEOMETRY, 0, 0, 0, 0, 0, 0), expected, atol=1e-15)


def test_front_roll_shifts_the_front_contacts_sideways_by_the_drop_times_sin_roll():
    # Rx(Phi) about the joint: both front contacts move by (b + r) sin(Phi) along y.
    roll = -0.2
    points = contact_points(GEOMETRY, 0, 0, 0, 0, 0, roll)
    shift = GEOMETRY.contact_drop * np.sin(roll)
    np.testing.assert_allclose(points[2:, 1], np.array([0.5, -0.5]) * np.cos(roll) + shift)
    assert points[3, 2] > points[2, 2]  # negative roll lifts the right side


def test_axel_chain_places_the_axle_midpoint_b_below_the_joint_for_any_steer():
    for steer in np.linspace(-1, 1, 9):
        origin = axel_chain(0.0, steer, 0.15)[:3, 3]
        np.testing.assert_allclose(origin, [0.0, -0.15, 0.0], atol=1e-15)


def test_steer_derivatives_match_central_finite_differences(random_states):
    h = 1e-6
    for state in random_states[:50]:
        analytic = contact_point_steer_derivatives(GEOMETRY, *state)
        for steer_index, wheels in ((3, slice(0, 2)), (4, slice(2, 4))):
            up, down = state.copy(), state.copy()
            up[steer_index] += h
            down[steer_index] -= h
            numeric = (contact_points(GEOMETRY, *up) - contact_points(GEOMETRY, *down)) / (2 * h)
            np.testing.assert_allclose(analytic[wheels], numeric[wheels], atol=1e-8)


def test_rotation_zyx_is_yaw_then_pitch_then_roll():
    np.testing.assert_allclose(rotation_zyx(0.1, 0.2, 0.3), _rz(0.3) @ _ry(0.2) @ _rx(0.1))


@pytest.mark.parametrize('name', ['roll', 'pitch', 'yaw', 'steer_rear', 'steer_front',
                                  'front_roll'])
def test_non_finite_input_is_rejected_with_its_name(name):
    args = dict(roll=0.0, pitch=0.0, yaw=0.0, steer_rear=0.0, steer_front=0.0, front_roll=0.0)
    args[name] = np.nan
    with pytest.raises(ValueError, match=name):
        contact_points(GEOMETRY, **args)


@pytest.mark.parametrize('name, value', [
    ('axle_drop', -0.01), ('axle_drop', 1.5), ('wheelbase', float('nan')), ('wheelbase', 0.1),
    ('wheel_separation', 1e-300), ('wheel_separation', 6.0), ('wheel_radius', 0.02),
    ('wheel_radius', float('inf')), ('wheel_radius', True)])
def test_geometry_rejects_lengths_outside_the_plausible_bounds(name, value):
    lengths = dict(wheelbase=1.2, wheel_separation=1.0, wheel_radius=0.25, axle_drop=0.15)
    with pytest.raises(ValueError, match=f'{name} must be (in|a double)'):
        Geometry(**{**lengths, name: value})


def test_geometry_accepts_the_bounds_themselves_and_a_zero_axle_drop():
    Geometry(0.2, 0.2, 0.05, 0.0)
    Geometry(5.0, 5.0, 1.0, 1.0)
