from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from anomap.core.transforms import (
    R_to_quat_xyzw,
    T_from_translation_quat,
    interpolate_T,
    invert_T,
    make_T,
    quat_xyzw_to_R,
    rotation_angle_deg,
    transform_points,
    translation_quat_from_T,
)
from anomap.errors import InputError


def random_T(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    R = Rotation.random(n, random_state=seed).as_matrix()
    return make_T(R, rng.normal(scale=5.0, size=(n, 3)))


quats = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: float(np.linalg.norm(q)) > 1e-3
)


@settings(max_examples=50, deadline=None)
@given(quats)
def test_quat_round_trip(q: list[float]) -> None:
    R = quat_xyzw_to_R(q)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    q2 = R_to_quat_xyzw(R)
    qn = np.asarray(q) / np.linalg.norm(q)
    # q and -q are the same rotation; the canonical one has w >= 0.
    assert q2[3] >= 0
    assert abs(float(np.dot(q2, qn))) == pytest.approx(1.0, abs=1e-9)
    assert np.allclose(quat_xyzw_to_R(q2), R, atol=1e-12)


def test_quat_known_rotation_and_normalisation() -> None:
    s = np.sqrt(0.5)
    R = quat_xyzw_to_R([0.0, 0.0, 2 * s, 2 * s])  # 90 deg about z, not normalised
    assert np.allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    batch = quat_xyzw_to_R(np.array([[0, 0, 0, 1.0], [1.0, 0, 0, 0]]))
    assert batch.shape == (2, 3, 3)
    assert np.allclose(batch[1], np.diag([1.0, -1.0, -1.0]))


@pytest.mark.parametrize("q", [[0, 0, 0, 0], [np.nan, 0, 0, 1], [0, 0, 1]])
def test_bad_quaternion_is_input_error(q: list[float]) -> None:
    with pytest.raises(InputError):
        quat_xyzw_to_R(q)


def test_T_from_translation_quat_round_trip_batched() -> None:
    T = random_T(20)
    t, q = translation_quat_from_T(T)
    assert t.shape == (20, 3) and q.shape == (20, 4)
    assert np.allclose(T_from_translation_quat(t, q), T, atol=1e-12)
    t1, q1 = translation_quat_from_T(T[0])
    assert np.allclose(T_from_translation_quat(t1, q1), T[0], atol=1e-12)


def test_invert_T_is_inverse() -> None:
    T = random_T(50, seed=1)
    Ti = invert_T(T)
    assert np.allclose(T @ Ti, np.eye(4), atol=1e-12)
    assert np.allclose(Ti, np.linalg.inv(T), atol=1e-12)
    assert np.allclose(invert_T(T[3]), np.linalg.inv(T[3]), atol=1e-12)
    assert np.array_equal(Ti[:, 3], np.tile([0, 0, 0, 1.0], (50, 1)))


def test_transform_points_matches_homogeneous_product() -> None:
    T = random_T(1, seed=2)[0]
    p = np.random.default_rng(3).normal(size=(100, 3))
    expected = (T @ np.c_[p, np.ones(100)].T).T[:, :3]
    assert np.allclose(transform_points(T, p), expected, atol=1e-12)
    assert np.allclose(transform_points(T, p[0]), expected[0], atol=1e-12)
    # Round trip through the inverse.
    assert np.allclose(transform_points(invert_T(T), transform_points(T, p)), p, atol=1e-12)


def test_transform_points_per_point_batch() -> None:
    T = random_T(10, seed=4)
    p = np.random.default_rng(5).normal(size=(10, 3))
    out = transform_points(T, p)
    for i in range(10):
        assert np.allclose(out[i], transform_points(T[i], p[i]))
    with pytest.raises(InputError):
        transform_points(T, p[:5])
    with pytest.raises(InputError):
        transform_points(np.eye(3), p)


@pytest.mark.parametrize("angle_deg", [0.0, 1e-7, 0.5, 37.0, 90.0, 179.9999, 180.0])
def test_rotation_angle_deg(angle_deg: float) -> None:
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    R = Rotation.from_rotvec(np.radians(angle_deg) * axis).as_matrix()
    got = rotation_angle_deg(R)
    assert isinstance(got, float)
    assert got == pytest.approx(angle_deg, abs=1e-9 + 1e-9 * angle_deg)
    batch = rotation_angle_deg(np.stack([R, np.eye(3)]))
    assert np.allclose(batch, [angle_deg, 0.0], atol=1e-6)


def test_make_T_rejects_shape_mismatch() -> None:
    with pytest.raises(InputError):
        make_T(np.eye(3), np.zeros(2))
    with pytest.raises(InputError):
        make_T(np.stack([np.eye(3)] * 2), np.zeros(3))


def test_interpolate_T_ends_and_midpoint() -> None:
    T0 = make_T(np.eye(3), np.zeros(3))
    T1 = make_T(Rotation.from_euler("z", 90, degrees=True).as_matrix(), np.array([2.0, 0, 0]))
    A = np.stack([T0, T0, T0])
    B = np.stack([T1, T1, T1])
    out = interpolate_T(A, B, np.array([0.0, 0.5, 1.0]))
    assert np.array_equal(out[0], T0)
    assert np.allclose(out[2], T1, atol=1e-12)
    assert rotation_angle_deg(out[1][:3, :3]) == pytest.approx(45.0)
    assert np.allclose(out[1][:3, 3], [1.0, 0, 0])
    assert np.allclose(
        out[1][:3, :3], Rotation.from_euler("z", 45, degrees=True).as_matrix(), atol=1e-12
    )
