"""The odometry's compiled least squares (steps 2, 3 and 5) against numpy on the same rows."""

import numpy as np
import pytest

from duaxel_control.odometry_solve import propagate_covariance, solve_rows

SEEDS = range(5)


def numpy_solution(system, weights, sums, redundancy, gyro_weight, gyro_white, factor, gain):
    """The same quantities by numpy's inverse and products, the formulas of the module."""
    a, y = system[:, :9], system[:, 9]
    covariance = np.linalg.inv(a.T @ (weights[:, None] * a))
    solution = covariance @ (a.T @ (weights * y))
    misfit = a @ solution - y
    wheel_sum, chi_square = (misfit ** 2) @ sums
    if gain > 0.0:
        kinematic = redundancy - 3.0 + gyro_weight * np.trace(covariance[3:6, 3:6])
        factor += gain * (chi_square / kinematic - factor)
    twist = covariance[:6, :6]
    coupling = twist[:, 3:6]
    twist_covariance = factor * twist + (gyro_white - factor * gyro_weight) * coupling @ coupling.T
    return covariance, solution, misfit, wheel_sum, chi_square, factor, twist_covariance


def random_rows(rng, rows):
    """``[A | y]`` with the odometry's shape, rows of very different weights (as the real ones)."""
    system = rng.standard_normal((rows, 10))
    weights = 10.0 ** rng.uniform(0, 6, rows)
    sums = np.column_stack([rng.uniform(0, 2, rows), weights * (rng.uniform(size=rows) > 0.2)])
    return system, weights, sums


@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('rows', [13, 16])
def test_the_compiled_least_squares_equals_numpys(seed, rows):
    rng = np.random.default_rng(seed)
    system, weights, sums = random_rows(rng, rows)
    covariance, solution = np.empty((9, 9)), np.empty(9)
    misfit, twist_covariance = np.empty(rows), np.empty((6, 6))
    redundancy, gyro_weight, gyro_white, factor, gain = rows - 9, 1e4, 3e-2, 1.3, 0.02
    wheel_sum, chi_square, new_factor = solve_rows(
        system, weights, sums, covariance, solution, misfit, twist_covariance, redundancy,
        gyro_weight, gyro_white, factor, gain)
    expected = numpy_solution(system, weights, sums, redundancy, gyro_weight, gyro_white,
                              factor, gain)
    got = (covariance, solution, misfit, wheel_sum, chi_square, new_factor, twist_covariance)
    # Another order of the same sums: equal to the rounding of rows weighted 1 to 1e6 apart.
    for value, reference in zip(got, expected):
        np.testing.assert_allclose(value, reference, rtol=1e-9,
                                   atol=1e-10 * np.max(np.abs(reference)))
    assert np.array_equal(covariance, covariance.T)


def test_no_step_leaves_the_misfit_factor_as_it_was():
    system, weights, sums = random_rows(np.random.default_rng(7), 16)
    buffers = np.empty((9, 9)), np.empty(9), np.empty(16), np.empty((6, 6))
    *_, factor = solve_rows(system, weights, sums, *buffers, 7.0, 1e4, 3e-2, 1.3, 0.0)
    assert factor == 1.3


def test_rows_that_do_not_fix_the_twist_raise_a_value_error():
    system, weights, sums = random_rows(np.random.default_rng(3), 13)
    system[:, 4] = 0.0                     # nothing constrains the fifth unknown
    buffers = np.empty((9, 9)), np.empty(9), np.empty(13), np.empty((6, 6))
    with pytest.raises(ValueError, match='do not fix the twist'):
        solve_rows(system, weights, sums, *buffers, 4.0, 1e4, 3e-2, 1.0, 0.02)


@pytest.mark.parametrize('standing', [False, True])
def test_the_compiled_covariance_propagation_equals_numpys(standing):
    rng = np.random.default_rng(11)
    jacobian = rng.standard_normal((8, 16))
    factor = rng.standard_normal((8, 8))
    state_covariance = factor @ factor.T
    factor = rng.standard_normal((6, 6))
    twist_covariance = factor @ factor.T
    blocks = np.zeros((16, 16))
    blocks[:8, :8], blocks[8:14, 8:14] = state_covariance, twist_covariance
    blocks[14, 14] = blocks[15, 15] = 4e-6
    if standing:                         # the bias measured afresh: its row and column alone
        blocks[6, :8] = blocks[:8, 6] = 0.0
        blocks[6, 6] = 2e-8
    expected = jacobian @ blocks @ jacobian.T
    expected[6, 6] += 1e-9
    out = np.empty((8, 8))
    propagate_covariance(jacobian, state_covariance, twist_covariance, 4e-6, standing, 2e-8,
                         1e-9, out)
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-14 * np.max(np.abs(expected)))
    assert np.array_equal(out, out.T)
