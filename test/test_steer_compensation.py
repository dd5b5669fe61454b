"""Alg. 1 (Eqs. 9-10): compensated steer by Newton's method with the analytic Jacobian."""

import math

import numpy as np
import pytest

from duaxel_control import steer_kernels
from duaxel_control.geometry import Geometry
from duaxel_control.kinematics import contact_points, tilt_rows
from duaxel_control.steer_compensation import (compensated_steer, compensated_steer_batch,
                                               newton_steer, steer_error_and_jacobian,
                                               steer_error_literal)

GEOMETRY = Geometry(wheelbase=1.2, wheel_separation=1.0, wheel_radius=0.25, axle_drop=0.15)


def random_states(n, seed):
    """Body roll/pitch up to +-0.3, front roll up to +-0.4, steer up to +-0.6 rad."""
    rng = np.random.default_rng(seed)
    roll, pitch = rng.uniform(-0.3, 0.3, (2, n))
    front_roll = rng.uniform(-0.4, 0.4, n)
    steer = rng.uniform(-0.6, 0.6, (n, 2))
    nominal = rng.uniform(-0.6, 0.6, (n, 2))
    return roll, pitch, front_roll, steer, nominal


def test_analytic_jacobian_equals_central_finite_differences():
    roll, pitch, front_roll, steer, nominal = random_states(2000, seed=1)
    _, jacobian, _ = steer_error_and_jacobian(GEOMETRY, roll, pitch, front_roll, steer, nominal)
    h = 1e-6
    numeric = np.zeros_like(jacobian)
    for j in range(2):
        up, down = steer.copy(), steer.copy()
        up[:, j] += h
        down[:, j] -= h
        e_up = steer_error_and_jacobian(GEOMETRY, roll, pitch, front_roll, up, nominal)[0]
        e_down = steer_error_and_jacobian(GEOMETRY, roll, pitch, front_roll, down, nominal)[0]
        numeric[:, :, j] = (e_up - e_down) / (2 * h)
    relative = np.abs(numeric - jacobian).max(axis=(1, 2)) / np.abs(jacobian).max(axis=(1, 2))
    assert relative.max() < 1e-6


def test_error_equals_alg1_written_out_with_the_explicit_heading_rotation():
    roll, pitch, front_roll, steer, nominal = random_states(500, seed=2)
    error, _, offset = steer_error_and_jacobian(GEOMETRY, roll, pitch, front_roll, steer, nominal)
    literal_error, literal_offset = steer_error_literal(GEOMETRY, roll, pitch, front_roll, steer,
                                                        nominal)
    np.testing.assert_allclose(error, literal_error, atol=1e-12)
    np.testing.assert_allclose(offset, literal_offset, atol=1e-12)


def test_newton_converges_within_five_iterations_over_the_operating_range():
    roll, pitch, front_roll, _, nominal = random_states(3000, seed=3)
    corners = np.array(np.meshgrid([-0.3, 0.3], [-0.3, 0.3], [-0.4, 0.4], [-0.6, 0.6],
                                   [-0.6, 0.6])).reshape(5, -1)
    roll, pitch, front_roll = (np.concatenate([a, c]) for a, c in
                               zip((roll, pitch, front_roll), corners[:3]))
    nominal = np.concatenate([nominal, corners[3:].T])
    for i in range(len(roll)):
        result = compensated_steer(GEOMETRY, roll[i], pitch[i], front_roll[i], nominal[i])
        assert result.converged, (roll[i], pitch[i], front_roll[i], nominal[i])
        assert result.iterations <= 5
        assert result.residual < 1e-10


def test_flat_ground_needs_no_compensation():
    for front in np.linspace(-0.6, 0.6, 13):
        result = compensated_steer(GEOMETRY, 0.0, 0.0, 0.0, [-front, front])
        assert result.converged and result.iterations == 0
        np.testing.assert_array_equal(result.steer, [-front, front])
        assert abs(result.heading_offset) < 1e-15


def test_mirrored_state_gives_the_mirrored_compensation():
    # Mirroring left/right (y -> -y) negates roll, front roll, steer and the heading offset.
    roll, pitch, front_roll, _, nominal = random_states(300, seed=4)
    for i in range(len(roll)):
        result = compensated_steer(GEOMETRY, roll[i], pitch[i], front_roll[i], nominal[i])
        mirror = compensated_steer(GEOMETRY, -roll[i], pitch[i], -front_roll[i], -nominal[i])
        np.testing.assert_allclose(mirror.steer, -result.steer, atol=1e-10)
        assert mirror.heading_offset == pytest.approx(-result.heading_offset, abs=1e-10)


def test_front_axel_rolled_right_side_up_steers_both_axels_right():
    # Phi_f < 0 lifts the right wheels and swings both front contacts right by (b+r) sin|Phi|,
    # so the flat left side's rear-to-front line points right of the body x axis (offset < 0);
    # to drive along it, both Axels must steer right (negative) by about that angle.
    result = compensated_steer(GEOMETRY, 0.0, 0.0, -0.15, [0.0, 0.0])
    expected = np.arctan2(GEOMETRY.contact_drop * np.sin(-0.15), GEOMETRY.wheelbase)
    assert result.heading_offset < 0
    assert np.all(result.steer < 0)
    np.testing.assert_allclose(result.steer, expected, rtol=0.1)


@pytest.mark.parametrize('pitch, front_roll', [(0.02, 0.02), (0.02, -0.02), (-0.04, 0.03)])
def test_a_pitched_body_with_a_rolled_front_axel_turns_the_front_heading_by_their_product(
        pitch, front_roll):
    # Eq. 10 projects the front axle Rx(Phi_f) onto the level plane through the body's pitch:
    # its heading turns by about -theta Phi_f, the rear's does not, so Alg. 1 steers the two
    # Axels apart by theta Phi_f (a turn of curvature 2 (theta Phi_f / 2) / L) on top of the
    # common Eq. 9 offset. A front wheel on a rise pitches the body and rolls the Axel at once:
    # on rough ground this product has a mean (docs/model.md, "A steady term").
    tilted = compensated_steer(GEOMETRY, 0.0, pitch, front_roll, [0.0, 0.0]).steer
    level = compensated_steer(GEOMETRY, 0.0, 0.0, front_roll, [0.0, 0.0]).steer
    assert (tilted[1] - tilted[0]) / 2 == pytest.approx(pitch * front_roll / 2, rel=0.02)
    assert abs(level[1] - level[0]) < 0.01 * abs(pitch * front_roll)
    # Either factor alone leaves the Axels' differential as it is.
    alone = compensated_steer(GEOMETRY, 0.0, pitch, 0.0, [0.0, 0.0]).steer
    np.testing.assert_allclose(alone, [0.0, 0.0], atol=1e-12)


def test_batch_solution_equals_a_loop_over_single_states():
    roll, pitch, front_roll, _, nominal = random_states(400, seed=5)
    batch = compensated_steer_batch(GEOMETRY, roll, pitch, front_roll, nominal)
    assert batch.steer.shape == (400, 2) and batch.converged.all()
    for i in range(len(roll)):
        single = compensated_steer(GEOMETRY, roll[i], pitch[i], front_roll[i], nominal[i])
        np.testing.assert_allclose(batch.steer[i], single.steer, atol=1e-12)
        assert batch.iterations[i] == single.iterations


def test_not_converging_falls_back_to_the_given_solution_and_says_so():
    fallback = np.array([0.01, 0.02])
    result = compensated_steer(GEOMETRY, 0.3, -0.3, 0.4, [0.6, -0.6], max_iterations=1,
                               fallback=fallback)
    assert not result.converged and result.iterations == 1
    np.testing.assert_array_equal(result.steer, fallback)
    batch = compensated_steer_batch(GEOMETRY, [0.3], [-0.3], [0.4], [[0.6, -0.6]],
                                    max_iterations=1)
    assert not batch.converged[0]
    np.testing.assert_array_equal(batch.steer[0], [0.6, -0.6])


def test_warm_start_reaches_the_same_solution_in_fewer_iterations():
    cold = compensated_steer(GEOMETRY, -0.1, 0.05, -0.3, [0.2, -0.2])
    warm = compensated_steer(GEOMETRY, -0.1, 0.05, -0.3, [0.2, -0.2],
                             initial=cold.steer + 1e-4)
    np.testing.assert_allclose(warm.steer, cold.steer, atol=1e-12)
    assert warm.iterations < cold.iterations


@pytest.mark.parametrize('name', ['roll', 'pitch', 'front_roll', 'steer_nominal'])
def test_non_finite_input_is_rejected_with_its_name(name):
    args = dict(roll=0.0, pitch=0.0, front_roll=0.0, steer_nominal=[0.0, 0.0])
    args[name] = [np.inf, 0.0] if name == 'steer_nominal' else np.nan
    with pytest.raises(ValueError, match=name):
        compensated_steer(GEOMETRY, **args)
    batch_args = {k: (np.atleast_1d(v) if k != 'steer_nominal' else np.atleast_2d(v))
                  for k, v in args.items()}
    with pytest.raises(ValueError, match=name):
        compensated_steer_batch(GEOMETRY, **batch_args)


# A regression: the state where Newton stalled on the kink of |dz| (residual 0.40 after 100
# iterations); a root exists near (-0.82, 0.31).
KINK_STATE = dict(roll=-0.3545, pitch=0.1318, front_roll=-0.4804)


@pytest.mark.parametrize('nominal', [[-0.688, 0.688], [0.688, -0.688]])
def test_newton_converges_from_the_state_that_stalled_on_the_kink(nominal):
    result = compensated_steer(GEOMETRY, **KINK_STATE, steer_nominal=nominal)
    assert result.converged and result.iterations <= 10 and result.residual < 1e-10
    batch = compensated_steer_batch(GEOMETRY, [KINK_STATE['roll']], [KINK_STATE['pitch']],
                                    [KINK_STATE['front_roll']], [nominal])
    np.testing.assert_allclose(batch.steer[0], result.steer, atol=1e-12)
    assert batch.iterations[0] == result.iterations


def test_the_kink_state_root_is_the_one_reported():
    result = compensated_steer(GEOMETRY, **KINK_STATE, steer_nominal=[-0.688, 0.688])
    np.testing.assert_allclose(result.steer, [-0.82, 0.31], atol=0.02)


def test_a_solve_cut_short_falls_back_deterministically():
    runs = [compensated_steer(GEOMETRY, **KINK_STATE, steer_nominal=[-0.688, 0.688],
                              max_iterations=2, fallback=(0.1, -0.1)) for _ in range(3)]
    assert all(not r.converged and tuple(r.steer) == (0.1, -0.1) for r in runs)
    assert len({(r.residual, r.heading_offset, r.iterations) for r in runs}) == 1


@pytest.mark.parametrize('pitch', [np.pi / 2, -np.pi / 2])
def test_pitch_ninety_degrees_is_singular_and_falls_back(pitch):
    # Chaos run, case 1: det J = 0 divided by in the Newton step.
    result = compensated_steer(GEOMETRY, 0.0, pitch, 0.05, [0.1, -0.1], fallback=(0.0, 0.0))
    assert not result.converged and tuple(result.steer) == (0.0, 0.0)
    assert np.isfinite(result.residual) and np.isfinite(result.heading_offset)
    batch = compensated_steer_batch(GEOMETRY, [0.0], [pitch], [0.05], [[0.1, -0.1]])
    assert not batch.converged[0] and np.all(np.isfinite(batch.steer))


def test_heading_offset_is_the_ground_heading_from_the_body_yaw():
    # Front Axel rolled right-side-up: both rear-to-front contact lines point right of the
    # body x axis, i.e. the ground heading alpha is clockwise of psi: heading_offset =
    # alpha - psi < 0, a weighted mean of the two lines' angles (the name the paper gives,
    # psi - alpha, has the other sign).
    result = compensated_steer(GEOMETRY, 0.0, 0.0, -0.15, [0.0, 0.0])
    p = contact_points(GEOMETRY, 0.0, 0.0, 0.0, *result.steer, -0.15)
    angles = [np.arctan2(v[1], v[0]) for v in (p[2] - p[0], p[3] - p[1])]
    assert min(angles) < result.heading_offset < max(angles) < 0


def kernel_state(roll, pitch, front_roll):
    """``steer_kernels``' 14 floats of a state (the tilt's rows, d/2, b + r, L, cos/sin Phi_f)."""
    tilt = tilt_rows(roll, pitch, math.cos, math.sin)
    return (*tilt[0], *tilt[1], *tilt[2], GEOMETRY.wheel_separation / 2, GEOMETRY.contact_drop,
            GEOMETRY.wheelbase, math.cos(front_roll), math.sin(front_roll))


@pytest.mark.parametrize('seed', range(5))
def test_the_compiled_solves_give_the_floats_of_their_python_source(seed):
    # Alg. 1's one-state solves run as machine code (duaxel_control.compiled): the same
    # functions run by the interpreter must give the same floats, to the bit (repr tells -0.0
    # from 0.0), over the envelope: converged, cut short, and held at the steer limit.
    rng = np.random.default_rng(seed)
    solve, bounded = steer_kernels.newton_solve, steer_kernels.bounded_solve
    held = cut_short = 0
    for _ in range(300):
        state = kernel_state(*rng.uniform(-0.6, 0.6, 3).tolist())
        limit = float(rng.choice([0.785, 0.5, math.inf]))
        nominal = rng.uniform(-0.785, 0.785, 2).tolist()
        start = (np.array(nominal) + rng.uniform(-0.2, 0.2, 2)).tolist()
        settings = (1e-10, float(rng.choice([1, 2, 10])), 0.5, 1e-3, limit)
        arguments = (*state, *nominal, *start, *settings)
        result = solve(*arguments)
        assert repr(result) == repr(solve.py_func(*arguments))
        held += result[6]
        cut_short += not result[3]
        # Projected Gauss-Newton from anywhere in and around the box.
        steer = rng.uniform(-1.2, 1.2, 2).tolist()
        arguments = (*state, *steer, *nominal, min(limit, 0.785), 1e-3, 0)
        assert repr(bounded(*arguments)) == repr(bounded.py_func(*arguments))
    assert held > 10 and cut_short > 10


def test_the_compiled_solve_raises_as_math_cos_on_an_infinite_start():
    with pytest.raises(ValueError, match='math domain error'):
        newton_steer(GEOMETRY, tilt_rows(0.0, 0.0, math.cos, math.sin), 0.0, (0.0, 0.0),
                     initial=(math.inf, 0.0))
