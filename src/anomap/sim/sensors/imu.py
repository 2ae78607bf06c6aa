"""MEMS IMU: angular rate and specific force from an analytic trajectory, with the noise model
of Kalibr's IMU noise model wiki (white noise densities and bias random walks, continuous-time
parameters discretised at the sample interval).

Truth by central finite differences of ``T_map_imu_at`` (step ``dt_s``): the body-frame rate is
``log(R(t − h)ᵀ R(t + h)) / 2h`` and the specific force ``R(t)ᵀ (p̈(t) − g)``, with
``p̈ ≈ (p(t + h) − 2 p(t) + p(t − h)) / h²`` and ``g = (0, 0, −g₀)`` in the map frame (z up), so a
level IMU at rest reads ``(0, 0, +g₀)``. Both are second-order accurate for a smooth (C²)
trajectory; a piecewise-linear one has kinks the finite differences turn into spikes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from anomap.core.transforms import R_to_quat_xyzw
from anomap.errors import InputError

FloatArray = NDArray[np.float64]

#: Standard gravity (m/s², CGPM 1901).
STANDARD_GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class ImuModel:
    """A 6-axis IMU.

    gyro_noise_density: rad/s/√Hz; accel_noise_density: m/s²/√Hz (white noise: the discrete
        σ is density · √(1/Δt)).
    gyro_bias_random_walk: rad/s²/√Hz; accel_bias_random_walk: m/s³/√Hz (the bias moves by
        N(0, (rw · √Δt)²) per sample).
    gyro_bias_rad_s, accel_bias_m_s2: the constant turn-on bias (3,) at the first sample.
    orientation_noise_rad: 1σ angle of the orientation output's error (0: truth, as a
        ground-truth AHRS); rate_hz: the nominal output rate.
    """

    name: str
    gyro_noise_density: float
    accel_noise_density: float
    gyro_bias_random_walk: float
    accel_bias_random_walk: float
    gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation_noise_rad: float = 0.0
    rate_hz: float = 200.0


#: Bosch BMI085 (datasheet BST-BMI085-DS001): gyro noise 0.014 °/s/√Hz, accel 160 µg/√Hz;
#: bias random walks are not in the datasheet: Kalibr's wiki example values for a MEMS IMU
#: (gyro 1.9e-5 rad/s²/√Hz, accel 3e-3 m/s³/√Hz). Constant biases: a small typical residual
#: after factory trim (0.1 °/s, 20 mg would be the datasheet's worst case; here 0.05 °/s, 5 mg).
BMI085 = ImuModel(
    name="Bosch BMI085",
    gyro_noise_density=np.radians(0.014),
    accel_noise_density=160e-6 * STANDARD_GRAVITY_M_S2,
    gyro_bias_random_walk=1.9393e-5,
    accel_bias_random_walk=3.0e-3,
    gyro_bias_rad_s=(float(np.radians(0.05)), float(-np.radians(0.03)), float(np.radians(0.02))),
    accel_bias_m_s2=(0.05, -0.03, 0.04),
    rate_hz=200.0,
)
#: The InvenSense ICM-20948 inside the Ouster OS1 (Ouster manual: 100 Hz IMU): gyro
#: 0.015 °/s/√Hz, accel 230 µg/√Hz (ICM-20948 datasheet), Kalibr-example random walks.
OS1_IMU = ImuModel(
    name="Ouster OS1 internal IMU (ICM-20948)",
    gyro_noise_density=np.radians(0.015),
    accel_noise_density=230e-6 * STANDARD_GRAVITY_M_S2,
    gyro_bias_random_walk=1.9393e-5,
    accel_bias_random_walk=3.0e-3,
    gyro_bias_rad_s=(float(np.radians(0.1)), 0.0, float(-np.radians(0.05))),
    accel_bias_m_s2=(0.08, 0.05, -0.06),
    rate_hz=100.0,
)


class ImuSamples(NamedTuple):
    """IMU output at N stamps (unpacks as ``gyro, accel, orientation_xyzw``).

    gyro: (N, 3) rad/s, accel: (N, 3) m/s² specific force, orientation_xyzw: (N, 4) of
    ``R_map_imu``; the truth beside them: gyro_true, accel_true (N, 3) and the biases
    gyro_bias, accel_bias (N, 3) (pass the last rows as ``bias0`` to continue a stream).
    """

    gyro: FloatArray
    accel: FloatArray
    orientation_xyzw: FloatArray
    gyro_true: FloatArray
    accel_true: FloatArray
    gyro_bias: FloatArray
    accel_bias: FloatArray


def imu_truth(
    T_map_imu_at: Callable[[FloatArray], FloatArray],
    stamps_s: ArrayLike,
    *,
    dt_s: float = 1e-3,
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Noise-free body rate (N, 3) rad/s, specific force (N, 3) m/s² and ``R_map_imu``
    (N, 3, 3) at ``stamps_s`` (N,), by central differences (module docstring)."""
    t = np.asarray(stamps_s, dtype=np.float64).reshape(-1)
    n = t.size
    T_all = np.asarray(T_map_imu_at(np.concatenate([t - dt_s, t, t + dt_s])), dtype=np.float64)
    if T_all.shape != (3 * n, 4, 4):
        msg = f"T_map_imu_at must return ({3 * n}, 4, 4) poses, got {T_all.shape}"
        raise InputError(msg)
    T_m, T_0, T_p = T_all[:n], T_all[n : 2 * n], T_all[2 * n :]
    R_rel = np.swapaxes(T_m[:, :3, :3], 1, 2) @ T_p[:, :3, :3]
    gyro = Rotation.from_matrix(R_rel).as_rotvec() / (2.0 * dt_s)
    accel_map = (T_p[:, :3, 3] - 2.0 * T_0[:, :3, 3] + T_m[:, :3, 3]) / (dt_s * dt_s)
    accel_map[:, 2] += gravity_m_s2
    R0 = T_0[:, :3, :3]
    accel = np.einsum("nji,nj->ni", R0, accel_map)
    return gyro, accel, R0


def imu_samples(
    T_map_imu_at: Callable[[FloatArray], FloatArray],
    stamps_s: ArrayLike,
    model: ImuModel,
    rng: np.random.Generator,
    *,
    bias0: tuple[ArrayLike, ArrayLike] | None = None,
    dt_s: float = 1e-3,
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
) -> ImuSamples:
    """IMU samples of ``model`` at ``stamps_s`` (N,) increasing, from ``T_map_imu_at``
    (``times_s (M,) -> (M, 4, 4)``, smooth).

    The sample interval Δt is the spacing of the stamps (1 / rate_hz for a single sample).
    bias0: (gyro (3,), accel (3,)) bias at the first stamp; None: the model's constant bias.
    rng: all randomness; the same state gives identical samples.
    """
    t = np.asarray(stamps_s, dtype=np.float64).reshape(-1)
    n = t.size
    if n and np.any(np.diff(t) <= 0):
        msg = "IMU stamps must be strictly increasing"
        raise InputError(msg)
    gyro_true, accel_true, R = imu_truth(T_map_imu_at, t, dt_s=dt_s, gravity_m_s2=gravity_m_s2)
    dt = np.diff(t, prepend=t[0] - 1.0 / model.rate_hz) if n else np.zeros(0)
    # Draw order is fixed: white gyro, white accel, gyro walk, accel walk, orientation.
    w_g = rng.standard_normal((n, 3))
    w_a = rng.standard_normal((n, 3))
    rw_g = rng.standard_normal((n, 3))
    rw_a = rng.standard_normal((n, 3))
    w_q = rng.standard_normal((n, 3))
    b_g0, b_a0 = (
        (np.asarray(model.gyro_bias_rad_s), np.asarray(model.accel_bias_m_s2))
        if bias0 is None
        else (np.asarray(bias0[0], dtype=np.float64), np.asarray(bias0[1], dtype=np.float64))
    )
    sqrt_dt = np.sqrt(dt)[:, None]
    # The first sample carries bias0; the walk starts from there.
    steps_g = model.gyro_bias_random_walk * sqrt_dt * rw_g
    steps_a = model.accel_bias_random_walk * sqrt_dt * rw_a
    if n:
        steps_g[0] = 0.0
        steps_a[0] = 0.0
    b_g = b_g0 + np.cumsum(steps_g, axis=0)
    b_a = b_a0 + np.cumsum(steps_a, axis=0)
    inv_sqrt_dt = 1.0 / sqrt_dt
    gyro = gyro_true + b_g + model.gyro_noise_density * inv_sqrt_dt * w_g
    accel = accel_true + b_a + model.accel_noise_density * inv_sqrt_dt * w_a
    if model.orientation_noise_rad > 0:
        R = R @ Rotation.from_rotvec(model.orientation_noise_rad * w_q).as_matrix()
    q = np.asarray(R_to_quat_xyzw(R)) if n else np.zeros((0, 4))
    return ImuSamples(gyro, accel, q, gyro_true, accel_true, b_g, b_a)
