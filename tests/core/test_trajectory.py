from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.core.records import TransformRecord
from anomap.core.trajectory import Trajectory, interpolate_poses, trajectory_from_transforms
from anomap.core.transforms import make_T
from anomap.errors import InputError

T0_NS = 1_700_000_000_000_000_000
V_M_S = np.array([0.8, -0.3, 0.05])
OMEGA_RAD_S = np.array([0.1, -0.2, 0.6])
R0 = Rotation.from_euler("xyz", [10, -20, 30], degrees=True)


def constant_velocity_pose(stamps_ns: np.ndarray) -> np.ndarray:
    """Pose with constant linear velocity and constant angular velocity (body frame)."""
    t_s = (stamps_ns - T0_NS) / 1e9
    R = (R0 * Rotation.from_rotvec(t_s[:, None] * OMEGA_RAD_S)).as_matrix()
    return make_T(R, np.array([1.0, 2.0, 3.0]) + t_s[:, None] * V_M_S)


def make_trajectory(n: int = 11, dt_ns: int = 100_000_000) -> Trajectory:
    stamps = T0_NS + dt_ns * np.arange(n, dtype=np.int64)
    return Trajectory(stamps, constant_velocity_pose(stamps))


def test_interpolation_at_knots_returns_knots() -> None:
    traj = make_trajectory()
    T, ok = interpolate_poses(traj, traj.stamps_ns[::-1])
    assert ok.all()
    assert np.array_equal(T, traj.T_ref_body[::-1])


def test_midpoints_of_constant_velocity_motion_are_exact() -> None:
    traj = make_trajectory()
    rng = np.random.default_rng(0)
    q = rng.integers(traj.stamps_ns[0], traj.stamps_ns[-1], size=200)
    q = np.concatenate([q, traj.stamps_ns[:-1] + 50_000_000])
    T, ok = interpolate_poses(traj, q)
    assert ok.all()
    assert np.allclose(T, constant_velocity_pose(q), atol=1e-12)


def test_outside_range_is_nan_unless_within_extrapolation() -> None:
    traj = make_trajectory()
    q = np.array([traj.stamps_ns[0] - 10, traj.stamps_ns[-1] + 10], dtype=np.int64)
    T, ok = interpolate_poses(traj, q)
    assert not ok.any() and np.isnan(T).all()
    T, ok = interpolate_poses(traj, q, extrapolate_ns=10)
    assert ok.all()
    assert np.array_equal(T[0], traj.T_ref_body[0])
    assert np.array_equal(T[1], traj.T_ref_body[-1])


def test_gap_larger_than_max_gap_is_not_ok() -> None:
    stamps = np.array([0, 10, 1000, 1010], dtype=np.int64) + T0_NS
    traj = Trajectory(stamps, constant_velocity_pose(stamps))
    q = np.array([5, 500, 1000, 1005], dtype=np.int64) + T0_NS
    T, ok = interpolate_poses(traj, q, max_gap_ns=100)
    assert ok.tolist() == [True, False, True, True]
    assert np.isnan(T[1]).all()
    assert interpolate_poses(traj, q)[1].all()


def test_single_pose_and_empty_trajectory() -> None:
    one = Trajectory(np.array([T0_NS]), np.eye(4)[None])
    T, ok = interpolate_poses(one, np.array([T0_NS, T0_NS + 1]))
    assert ok.tolist() == [True, False]
    assert np.array_equal(T[0], np.eye(4))
    empty = Trajectory(np.zeros(0, dtype=np.int64), np.zeros((0, 4, 4)))
    T, ok = interpolate_poses(empty, np.array([T0_NS]))
    assert not ok.any() and T.shape == (1, 4, 4)


def test_trajectory_from_transforms_sorts_and_deduplicates() -> None:
    stamps = np.array([3, 1, 2, 2], dtype=np.int64)
    Ts = constant_velocity_pose(T0_NS + stamps * 10**8)
    records = [
        TransformRecord(int(s), "/odom", "base_link", T) for s, T in zip(stamps, Ts, strict=True)
    ]
    traj = trajectory_from_transforms(records)
    assert traj.frame_id == "odom" and traj.child_frame == "base_link"
    assert traj.stamps_ns.tolist() == [1, 2, 3]
    assert np.array_equal(traj.T_ref_body[1], Ts[3])  # last one read wins
    with pytest.raises(InputError):
        trajectory_from_transforms([])
    with pytest.raises(InputError):
        trajectory_from_transforms([*records, TransformRecord(5, "map", "odom", np.eye(4))])
