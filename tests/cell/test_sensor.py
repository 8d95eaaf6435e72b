"""The manifold pressure sensor: rate, lag, noise and quantisation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gompst.cell.sensor import PressureSensor


def test_rate_lag_and_quantisation(cell):
    ph = dataclasses.replace(cell.nominal(), sensor_noise_pa=0.0)
    sensor = PressureSensor(ph, np.random.default_rng(0), 70e3)
    dt = ph.timestep_s
    for k in range(1000):
        sensor.update(70e3 if k < 500 else 80e3, k * dt, dt)
    t, p = sensor.readings()
    assert np.allclose(np.diff(t), 1.0 / ph.sensor_rate_hz)
    assert len(t) == pytest.approx(1.0 * ph.sensor_rate_hz, abs=1.5)
    assert np.allclose(np.round(p / ph.sensor_quantum_pa) * ph.sensor_quantum_pa, p)
    # first-order lag: 63 % of the step after one time constant
    after = t > 0.5 + ph.sensor_lag_s
    first = p[after][0]
    t_first = t[after][0]
    expected = 80e3 - 10e3 * np.exp(-(t_first - 0.5 + dt) / ph.sensor_lag_s)
    assert first == pytest.approx(expected, abs=200.0)
    assert np.all(p[t < 0.5] == pytest.approx(70e3))


def test_noise_is_seeded_and_of_the_configured_size(cell):
    ph = cell.nominal()
    readings = []
    for seed in (1, 1, 2):
        sensor = PressureSensor(ph, np.random.default_rng(seed), 75e3)
        for k in range(3000):
            sensor.update(75e3, k * ph.timestep_s, ph.timestep_s)
        readings.append(sensor.readings()[1])
    assert np.array_equal(readings[0], readings[1])
    assert not np.array_equal(readings[0], readings[2])
    assert np.std(readings[2]) == pytest.approx(ph.sensor_noise_pa, rel=0.25)
