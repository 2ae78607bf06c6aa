"""Ambient temperature and humidity sensors: first-order lag, noise, bias, quantisation, range.

A capacitive humidity or thermistor element follows the air with a first-order lag of time
constant τ: ``dy/dt = (x − y) / τ``, discretised exactly for an input held between samples,
``y_k = y_{k−1} + (1 − exp(−Δt/τ)) (x_k − y_{k−1})``. The reading adds a constant bias and
Gaussian noise, is rounded to the sensor's resolution and clipped to its range.
Humidity is relative humidity as a fraction 0..1 (sensor_msgs/RelativeHumidity).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AmbientModel:
    """One ambient sensor channel.

    quantity: "temperature_c" (°C) or "relative_humidity" (0..1); noise_sigma, bias,
    resolution and range_min/max in that unit; time_constant_s: τ of the lag (0: none).
    """

    name: str
    quantity: Literal["temperature_c", "relative_humidity"]
    noise_sigma: float
    resolution: float
    time_constant_s: float
    range_min: float
    range_max: float
    bias: float = 0.0
    rate_hz: float = 1.0


#: DHT11 (Aosong datasheet; STF-Inspector Table 1): 0–50 °C, resolution 1 °C, ±2 °C accuracy
#: (read as 1σ ≈ 0.7 °C noise, bias 0), response τ ≈ 10 s (datasheet 6–30 s), 1 Hz.
DHT11_TEMPERATURE = AmbientModel("DHT11 temperature", "temperature_c", 0.7, 1.0, 10.0, 0.0, 50.0)
#: DHT11 humidity: 20–90 % RH, resolution 1 %, ±5 % accuracy (σ ≈ 2 %), τ ≈ 6 s.
DHT11_HUMIDITY = AmbientModel("DHT11 humidity", "relative_humidity", 0.02, 0.01, 6.0, 0.2, 0.9)
#: Sensirion SHT31 (datasheet): ±0.2 °C typ. (σ ≈ 0.1 °C), 0.01 °C resolution, τ63 > 2 s,
#: −40–125 °C.
SHT31_TEMPERATURE = AmbientModel("SHT31 temperature", "temperature_c", 0.1, 0.01, 2.0, -40.0, 125.0)
#: SHT31 humidity: ±2 % RH typ. (σ ≈ 1 %), 0.01 % resolution, τ63 = 8 s, 0–100 %.
SHT31_HUMIDITY = AmbientModel("SHT31 humidity", "relative_humidity", 0.01, 1e-4, 8.0, 0.0, 1.0)


class AmbientSamples(NamedTuple):
    """value: (N,) what the sensor reports; lagged: (N,) the element's noise-free state."""

    value: FloatArray
    lagged: FloatArray


def ambient_samples(
    truth: ArrayLike,
    stamps_s: ArrayLike,
    model: AmbientModel,
    rng: np.random.Generator,
    *,
    state0: float | None = None,
) -> AmbientSamples:
    """Readings of ``model`` at ``stamps_s`` (N,) increasing, of the true air values ``truth``
    (N,) there (or a scalar for constant air).

    state0: the element's state before the first stamp (None: settled at ``truth[0]``); pass
    the last ``lagged`` to continue a stream. rng: the noise.
    """
    t = np.asarray(stamps_s, dtype=np.float64).reshape(-1)
    x = np.broadcast_to(np.asarray(truth, dtype=np.float64), t.shape).astype(np.float64)
    n = t.size
    if n and np.any(np.diff(t) <= 0):
        msg = "ambient stamps must be strictly increasing"
        raise InputError(msg)
    y = np.empty(n)
    state = float(x[0]) if (state0 is None and n) else float(state0 or 0.0)
    if model.time_constant_s > 0 and n:
        dt = np.diff(t, prepend=t[0] - 1.0 / model.rate_hz)
        alpha = 1.0 - np.exp(-dt / model.time_constant_s)
        # A first-order IIR with per-sample coefficients: scipy.signal.lfilter needs constant
        # ones, and N is small (1 Hz sensors), so a plain recurrence is clearest.
        for k in range(n):
            state += float(alpha[k]) * (float(x[k]) - state)
            y[k] = state
    else:
        y[:] = x
    noisy = y + model.bias + model.noise_sigma * rng.standard_normal(n)
    if model.resolution > 0:
        noisy = np.rint(noisy / model.resolution) * model.resolution
    value = np.clip(noisy, model.range_min, model.range_max)
    return AmbientSamples(value, y)
