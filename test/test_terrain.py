"""Rough ground alone (numpy, no plant): the height field's statistics, seeding and edges."""

import math

import numpy as np
import pytest

from duaxel_control.sim.terrain import autocorrelation, gaussian_heightfield


def test_generated_field_has_the_rms_and_correlation_length_asked_for():
    """Over a 40 m x 40 m patch (2500 correlation areas) the statistics are as asked.

    RMS exact (it is normalised), the correlation 1/e at the correlation length and exp(-1/4)
    at half of it, within 0.05.
    """
    xs, ys, h = gaussian_heightfield(11, 0.03, 0.8, (0.0, 40.0, 0.0, 40.0), 0.1, blend=0.0)
    assert h.shape == (401, 401)
    assert math.sqrt(float(np.mean(h ** 2))) == pytest.approx(0.03, rel=1e-9)
    assert abs(float(h.mean())) < 1e-12
    for lag in (0.4, 0.8, 1.6):
        assert autocorrelation(h, 0.1, lag) == pytest.approx(math.exp(-lag ** 2 / 0.64),
                                                             abs=0.05), lag
    # heights are Gaussian: about 95.4 % within 2 sigma
    assert np.mean(np.abs(h) < 0.06) == pytest.approx(0.954, abs=0.02)


def test_field_is_deterministic_per_seed_and_fades_to_zero_at_its_edges():
    one = gaussian_heightfield(5, 0.03, 0.8, (1.0, 9.0, -2.0, 2.0), 0.1)[2]
    again = gaussian_heightfield(5, 0.03, 0.8, (1.0, 9.0, -2.0, 2.0), 0.1)[2]
    other = gaussian_heightfield(6, 0.03, 0.8, (1.0, 9.0, -2.0, 2.0), 0.1)[2]
    assert np.array_equal(one, again)
    assert not np.allclose(one, other)
    for edge in (one[0, :], one[-1, :], one[:, 0], one[:, -1]):
        assert np.all(edge == 0.0)
    # one cell in, the raised-cosine taper over 0.8 m leaves (1 - cos(pi / 8)) / 2 = 3.8 %
    assert np.abs(one[1, 10:-10]).max() < 0.04 * np.abs(one).max()
