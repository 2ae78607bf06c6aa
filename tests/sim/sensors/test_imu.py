"""IMU: finite-difference truth (gravity, centripetal force, yaw rate) and the noise model."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from anomap.core.transforms import quat_xyzw_to_R
from anomap.sim.sensors.imu import BMI085, STANDARD_GRAVITY_M_S2, ImuModel, imu_samples

QUIET = ImuModel("quiet", 0.0, 0.0, 0.0, 0.0)


def _static(t: np.ndarray) -> np.ndarray:
    return np.repeat(np.eye(4)[None], len(t), axis=0)


def _circle(t: np.ndarray, radius: float = 2.0, omega: float = 0.5) -> np.ndarray:
    """Driving counter-clockwise on a circle, x forward along the path (a left turn)."""
    T = np.repeat(np.eye(4)[None], len(t), axis=0)
    phi = omega * t
    T[:, 0, 3] = radius * np.sin(phi)
    T[:, 1, 3] = radius * (1 - np.cos(phi))
    T[:, 2, 3] = 0.3
    T[:, :3, :3] = Rotation.from_euler("z", phi[:, None]).as_matrix()
    return T


def test_level_at_rest_reads_gravity_up() -> None:
    s = imu_samples(_static, np.arange(5) * 0.01, QUIET, np.random.default_rng(0))
    np.testing.assert_allclose(s.accel, [[0, 0, STANDARD_GRAVITY_M_S2]] * 5, atol=1e-9)
    np.testing.assert_allclose(s.gyro, 0.0, atol=1e-12)
    np.testing.assert_allclose(s.orientation_xyzw, [[0, 0, 0, 1]] * 5)


def test_circle_rate_and_centripetal_force() -> None:
    t = np.linspace(0.0, 10.0, 101)
    gyro, accel, q = imu_samples(_circle, t, QUIET, np.random.default_rng(0))[:3]
    np.testing.assert_allclose(gyro, [[0, 0, 0.5]] * 101, atol=1e-9)
    # centripetal ω² r to the left (+y body), gravity up
    np.testing.assert_allclose(accel, [[0, 0.25 * 2.0, STANDARD_GRAVITY_M_S2]] * 101, atol=1e-5)
    np.testing.assert_allclose(quat_xyzw_to_R(q), _circle(t)[:, :3, :3], atol=1e-12)


def test_noise_densities_and_bias() -> None:
    rate = 200.0
    t = np.arange(20000) / rate
    s = imu_samples(_static, t, BMI085, np.random.default_rng(3))
    white_g = s.gyro - s.gyro_true - s.gyro_bias
    np.testing.assert_allclose(
        white_g.std(axis=0), BMI085.gyro_noise_density * np.sqrt(rate), rtol=0.05
    )
    white_a = s.accel - s.accel_true - s.accel_bias
    np.testing.assert_allclose(
        white_a.std(axis=0), BMI085.accel_noise_density * np.sqrt(rate), rtol=0.05
    )
    np.testing.assert_allclose(s.gyro_bias[0], BMI085.gyro_bias_rad_s)
    # the bias walks: after 100 s its spread is rw · √100 (loosely, one realisation per axis)
    drift = np.abs(s.gyro_bias[-1] - s.gyro_bias[0])
    assert np.all(drift < 5 * BMI085.gyro_bias_random_walk * 10.0)
    # a stream continues from the last bias
    more = imu_samples(
        _static,
        t[-1] + (1 + np.arange(3)) / rate,
        BMI085,
        np.random.default_rng(4),
        bias0=(s.gyro_bias[-1], s.accel_bias[-1]),
    )
    np.testing.assert_allclose(more.gyro_bias[0], s.gyro_bias[-1])


def test_same_seed_same_samples() -> None:
    t = np.arange(100) * 0.005
    a = imu_samples(_circle, t, BMI085, np.random.default_rng(9))
    b = imu_samples(_circle, t, BMI085, np.random.default_rng(9))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
