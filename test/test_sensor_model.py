"""The sensor model alone (numpy, no plant): noise statistics, biases, orientation errors."""

import math

import numpy as np
import pytest

from duaxel_control.sim.sensor_profiles import Sensors
from duaxel_control.sim.sensor_model import SensorModel


def test_biases_are_gauss_markov_with_the_stated_spread_and_correlation_time():
    """A long record of the gyro bias: std gyro_bias, correlation 1/e at a lag of tau.

    The statistics do not depend on how often the bias is read.
    """
    tau, sigma = 0.1, 1e-3
    sensors = Sensors.from_profile('ideal', gyro_bias=sigma, bias_correlation_time=tau)
    for dt in (0.01, 0.05):
        model = SensorModel(sensors, seed=4)
        times = np.arange(0.0, 4000 * tau, dt)
        record = np.array([model.biases(t)['gyro'] for t in times])
        assert record.std(axis=0) == pytest.approx([sigma] * 3, rel=0.1)
        lag = int(round(tau / dt))
        x = record - record.mean(axis=0)
        rho = (x[:-lag] * x[lag:]).mean(axis=0) / x.var(axis=0)
        assert rho == pytest.approx([math.exp(-1.0)] * 3, abs=0.06)
        assert np.all(model.biases(times[-1])['orientation'] == 0.0)  # that figure is 0


def test_orientation_error_is_a_small_body_rotation_of_the_configured_size():
    sensors = Sensors.from_profile('ideal', imu_orientation_noise=0.002)
    model = SensorModel(sensors, seed=5)
    q = np.array([0.0, 0.0, math.sin(0.3), math.cos(0.3)])  # yawed by 0.6 rad
    angles = []
    for k in range(3000):
        measured, _, _ = model.imu(k * 0.02, q, np.zeros(3), np.zeros(3))
        assert np.linalg.norm(measured) == pytest.approx(1.0, abs=1e-12)
        dot = min(1.0, abs(float(np.dot(measured, q))))
        angles.append(2 * math.acos(dot))
    # the angle of a 3-axis rotation of sigma per axis: RMS = sqrt(3) sigma
    assert math.sqrt(np.mean(np.square(angles))) == pytest.approx(math.sqrt(3) * 0.002,
                                                                  rel=0.05)


def test_sensors_reject_negative_figures():
    with pytest.raises(ValueError, match='sensors.gyro_bias'):
        Sensors.from_profile('ideal', gyro_bias=-0.1)
