"""Ambient sensors: first-order lag, quantisation, range, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np

from anomap.sim.sensors.ambient import (
    DHT11_HUMIDITY,
    DHT11_TEMPERATURE,
    SHT31_TEMPERATURE,
    ambient_samples,
)


def test_step_response_follows_the_time_constant() -> None:
    quiet = dataclasses.replace(SHT31_TEMPERATURE, noise_sigma=0.0, resolution=0.0)
    t = np.arange(0.0, 30.0, 0.5)
    truth = np.where(t >= 10.0, 30.0, 20.0)
    s = ambient_samples(truth, t, quiet, np.random.default_rng(0))
    after = t >= 10.0
    expected = 30.0 - 10.0 * np.exp(-(t[after] - 9.5) / quiet.time_constant_s)
    np.testing.assert_allclose(s.lagged[after], expected, rtol=1e-12)
    np.testing.assert_array_equal(s.lagged[~after], 20.0)
    np.testing.assert_array_equal(s.value, s.lagged)


def test_quantisation_range_and_noise() -> None:
    t = np.arange(200.0)
    s = ambient_samples(21.3, t, DHT11_TEMPERATURE, np.random.default_rng(1))
    np.testing.assert_array_equal(s.value, np.rint(s.value))  # 1 °C steps
    assert abs(s.value.mean() - 21.3) < 0.3
    h = ambient_samples(0.95, t, DHT11_HUMIDITY, np.random.default_rng(1))
    assert h.value.max() <= 0.9  # the DHT11 reads 20-90 % RH only


def test_same_seed_same_readings() -> None:
    t = np.arange(50.0)
    a = ambient_samples(0.45, t, DHT11_HUMIDITY, np.random.default_rng(5))
    b = ambient_samples(0.45, t, DHT11_HUMIDITY, np.random.default_rng(5))
    np.testing.assert_array_equal(a.value, b.value)
