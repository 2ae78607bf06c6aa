"""The IMU rotation prior and gravity, and the Scan Context descriptor."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.mapping.imu import (
    ImuSeries,
    gravity_levelling,
    relative_rotation,
    rotation_between,
)
from anomap.mapping.scan_context import ring_key, scan_context, scan_context_distance

S = 1_000_000_000


def constant_turn(rate_rad_s: np.ndarray, *, hz: float = 200.0, seconds: float = 1.0) -> ImuSeries:
    stamps = np.arange(0, int(seconds * S), int(S / hz), dtype=np.int64)
    t = stamps / S
    R = Rotation.from_rotvec(t[:, None] * rate_rad_s[None, :])
    gyro = np.tile(rate_rad_s, (stamps.size, 1))
    accel = R.inv().apply(np.array([0.0, 0.0, 9.81]))  # at rest, only gravity
    return ImuSeries(stamps, gyro, accel, R.as_quat())


def test_gyro_and_orientation_give_the_same_rotation() -> None:
    rate = np.array([0.1, -0.2, 0.8])
    imu = constant_turn(rate)
    t0, t1 = int(0.2 * S), int(0.33 * S)
    expected = Rotation.from_rotvec(rate * 0.13).as_matrix()
    for mode in ("gyro", "orientation"):
        R = relative_rotation(imu, t0, t1, mode=mode)  # type: ignore[arg-type]
        assert R is not None
        assert np.allclose(R, expected, atol=1e-9)


def test_no_rotation_where_the_imu_does_not_cover_or_has_a_gap() -> None:
    imu = constant_turn(np.array([0.0, 0.0, 0.5]))
    assert relative_rotation(imu, int(0.9 * S), int(1.2 * S)) is None  # past the end
    keep = (imu.stamps_ns < int(0.4 * S)) | (imu.stamps_ns > int(0.5 * S))
    gappy = ImuSeries(imu.stamps_ns[keep], imu.gyro_rad_s[keep], imu.accel_m_s2[keep], None)
    assert relative_rotation(gappy, int(0.3 * S), int(0.6 * S)) is None
    assert relative_rotation(gappy, int(0.1 * S), int(0.3 * S)) is not None
    assert relative_rotation(gappy, 0, int(0.3 * S), mode="orientation") is None


def test_gravity_levelling_from_forces_and_from_the_quaternion() -> None:
    tilt = Rotation.from_euler("xy", [4.0, -3.0], degrees=True)
    stamps = np.arange(0, S, S // 100, dtype=np.int64)
    accel = np.tile(tilt.inv().apply([0.0, 0.0, 9.81]), (stamps.size, 1))
    q = np.tile(tilt.as_quat(), (stamps.size, 1))
    for series in (
        ImuSeries(stamps, np.zeros_like(accel), accel, None),
        ImuSeries(stamps, np.zeros_like(accel), accel, q),
    ):
        R = gravity_levelling(series, 0)
        assert R is not None
        assert np.allclose(R @ tilt.inv().apply([0.0, 0.0, 1.0]), [0.0, 0.0, 1.0], atol=1e-9)
    assert np.allclose(
        rotation_between(np.array([0, 0, -1.0]), np.array([0, 0, 1.0])) @ [0, 0, -1], [0, 0, 1]
    )


def _room(rng: np.random.Generator) -> np.ndarray:
    """An asymmetric room seen from its middle: walls, a pillar, a shelf."""
    return np.concatenate(
        [
            np.column_stack(
                [rng.uniform(-5, 5, 4000), np.full(4000, -3.5), rng.uniform(-1, 2, 4000)]
            ),
            np.column_stack(
                [rng.uniform(-5, 5, 4000), np.full(4000, 3.5), rng.uniform(-1, 2, 4000)]
            ),
            np.column_stack(
                [np.full(3000, 5.0), rng.uniform(-3.5, 3.5, 3000), rng.uniform(-1, 2, 3000)]
            ),
            np.column_stack(
                [np.full(3000, -5.0), rng.uniform(-3.5, 3.5, 3000), rng.uniform(-1, 0.5, 3000)]
            ),
            np.column_stack(
                [rng.uniform(1.5, 2.0, 2000), rng.uniform(1.0, 1.5, 2000), rng.uniform(-1, 2, 2000)]
            ),
        ]
    )


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -90.0, 174.0])
def test_scan_context_finds_the_place_and_its_yaw(yaw_deg: float) -> None:
    rng = np.random.default_rng(1)
    room = _room(rng)
    # the same place seen by a sensor turned by yaw: its points turn by -yaw
    turned = Rotation.from_euler("z", -yaw_deg, degrees=True).apply(room)
    a = scan_context(turned, max_radius_m=8.0)
    b = scan_context(room, max_radius_m=8.0)
    dist, shift = scan_context_distance(a, b)
    assert dist < 0.05
    found = (-shift * 360.0 / a.shape[1]) % 360.0
    assert min(abs(found - yaw_deg % 360.0), 360 - abs(found - yaw_deg % 360.0)) <= 6.0
    assert np.allclose(ring_key(a), ring_key(b), atol=0.05)
    # another place is far in descriptor space
    elsewhere = room + np.array([3.0, 2.0, 0.0])
    assert scan_context_distance(scan_context(elsewhere, max_radius_m=8.0), b)[0] > dist + 0.1
