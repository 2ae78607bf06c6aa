"""Keyframes by motion (Charron et al. Sec. 3.2.1) on synthetic trajectories."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.core.trajectory import Trajectory
from anomap.errors import InputError
from anomap.labeling.keyframes import (
    AUTHORS_EXAMPLE,
    keyframe_stamps,
    rotation_rates_deg_s,
    select_keyframes,
    select_keyframes_config,
)

NS = 1_000_000_000


def _poses(positions: np.ndarray, yaw_deg: np.ndarray) -> np.ndarray:
    T = np.tile(np.eye(4), (positions.shape[0], 1, 1))
    T[:, :3, :3] = Rotation.from_euler(
        "z", np.asarray(yaw_deg, float)[:, None], degrees=True
    ).as_matrix()
    T[:, :3, 3] = positions
    return T


def _line(n: int, speed_m_s: float, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / rate_hz
    stamps = (1_700_000_000 * NS + np.round(t * NS)).astype(np.int64)
    pos = np.zeros((n, 3))
    pos[:, 0] = speed_m_s * t
    return stamps, _poses(pos, np.zeros(n))


def test_straight_line_at_known_speed_gives_the_expected_spacing() -> None:
    # 0.5 m/s at 10 Hz: 5 cm per frame, so 1 m is every 20th frame
    stamps, T = _line(201, 0.5, 10.0)
    keep = select_keyframes(stamps, T, min_translation_m=1.0, min_rotation_deg=30.0)
    assert keep.tolist() == list(range(0, 201, 20))
    # 0.3 m is 6 frames exactly (rounding must not push it to 7)
    keep = select_keyframes(stamps, T, min_translation_m=0.3, min_rotation_deg=None)
    assert np.all(np.diff(keep) == 6)


def test_first_frame_is_kept_and_a_still_camera_gives_one_frame() -> None:
    stamps = np.arange(50, dtype=np.int64) * NS // 30
    T = np.tile(np.eye(4), (50, 1, 1))
    assert select_keyframes(stamps, T).tolist() == [0]


def test_rotation_alone_selects() -> None:
    # turning in place at 3 deg/s (under the 5 deg/s limit), 1 Hz: 30 degrees every 10 frames
    n = 61
    stamps = np.arange(n, dtype=np.int64) * NS
    T = _poses(np.zeros((n, 3)), 3.0 * np.arange(n))
    keep = select_keyframes(stamps, T, min_translation_m=1.0, min_rotation_deg=30.0)
    assert keep.tolist() == [0, 10, 20, 30, 40, 50, 60]


def test_a_fast_spin_is_skipped() -> None:
    # 1 m/s at 10 Hz along x; between 3.0 s and 4.0 s the camera spins at 90 deg/s
    n = 101
    t = np.arange(n) / 10.0
    stamps = np.round(t * NS).astype(np.int64)
    yaw = np.clip(t - 3.0, 0.0, 1.0) * 90.0
    pos = np.stack([t, np.zeros(n), np.zeros(n)], axis=1)
    T = _poses(pos, yaw)
    rates = rotation_rates_deg_s(stamps, T)
    spinning = (t >= 3.0 - 1e-9) & (t <= 4.0 + 1e-9)
    assert np.allclose(rates[spinning], 90.0)
    assert np.allclose(rates[~spinning], 0.0)
    keep = select_keyframes(
        stamps, T, min_translation_m=0.5, min_rotation_deg=30.0, max_rotation_rate_deg_s=5.0
    )
    assert not np.any(spinning[keep])
    # the first frame after the spin is taken at once: it is 1.5 m and 90 degrees from the last
    assert keep.tolist() == [0, 5, 10, 15, 20, 25, 41, 46, 51, 56, 61, 66, 71, 76, 81, 86, 91, 96]
    # without the limit the spin's 30-degree steps are taken
    loose = select_keyframes(
        stamps, T, min_translation_m=0.5, min_rotation_deg=30.0, max_rotation_rate_deg_s=None
    )
    assert np.any(spinning[loose])


def test_first_frame_blurred_means_the_first_sharp_one() -> None:
    n = 20
    stamps = np.arange(n, dtype=np.int64) * NS // 10
    yaw = np.where(np.arange(n) < 3, 20.0 * np.arange(n), 40.0)
    T = _poses(np.zeros((n, 3)), yaw)
    keep = select_keyframes(stamps, T, max_rotation_rate_deg_s=5.0)
    assert keep.tolist() == [3]


def test_invariant_to_a_global_rigid_transform() -> None:
    rng = np.random.default_rng(3)
    n = 300
    stamps = np.cumsum(rng.integers(30_000_000, 40_000_000, n)).astype(np.int64)
    steps = rng.normal(0.0, 0.03, (n, 3))
    rots = Rotation.from_rotvec(rng.normal(0.0, 0.01, (n, 3)))
    T = np.tile(np.eye(4), (n, 1, 1))
    R = Rotation.identity()
    p = np.zeros(3)
    for i in range(n):
        R, p = R * rots[i], p + steps[i]
        T[i, :3, :3], T[i, :3, 3] = R.as_matrix(), p
    G = np.eye(4)
    G[:3, :3] = Rotation.from_euler("xyz", [30, -50, 120], degrees=True).as_matrix()
    G[:3, 3] = [100.0, -250.0, 7.0]
    kw = {"min_translation_m": 0.2, "min_rotation_deg": 5.0, "max_rotation_rate_deg_s": 60.0}
    a = select_keyframes(stamps, T, **kw)
    b = select_keyframes(stamps, G @ T, **kw)
    assert 5 < a.size < n
    assert np.array_equal(a, b)


def test_config_defaults_and_empty_input() -> None:
    cfg = AUTHORS_EXAMPLE
    assert (cfg.min_translation_m, cfg.min_rotation_deg, cfg.max_rotation_rate_deg_s) == (
        1.0,
        30.0,
        5.0,
    )
    stamps, T = _line(41, 1.0, 10.0)
    assert select_keyframes_config(stamps, T, cfg).tolist() == [0, 10, 20, 30, 40]
    assert select_keyframes(np.zeros(0, np.int64), np.zeros((0, 4, 4))).size == 0
    every = select_keyframes(stamps, T, min_translation_m=None, min_rotation_deg=None)
    assert every.tolist() == list(range(41))


def test_bad_input_raises_input_error() -> None:
    stamps, T = _line(5, 1.0, 10.0)
    with pytest.raises(InputError, match="increase strictly"):
        select_keyframes(stamps[::-1], T)
    with pytest.raises(InputError, match="T_map_cam must be"):
        select_keyframes(stamps, T[:3])
    with pytest.raises(InputError, match="integer nanoseconds"):
        select_keyframes(stamps.astype(float), T)
    with pytest.raises(InputError, match="min_translation_m"):
        select_keyframes(stamps, T, min_translation_m=0.0)


def test_keyframe_stamps_from_a_trajectory_and_extrinsics() -> None:
    # the base drives 1 m/s along x, poses at 10 Hz; the camera looks sideways, 0.5 m up
    stamps, T = _line(101, 1.0, 10.0)
    traj = Trajectory(stamps, T)
    T_base_cam = np.eye(4)
    T_base_cam[:3, :3] = Rotation.from_euler("z", [90.0], degrees=True).as_matrix()[0]
    T_base_cam[2, 3] = 0.5
    # images at 40 Hz, from before the trajectory's start to after its end
    images = stamps[0] + np.arange(-15, 420, dtype=np.int64) * (NS // 40)
    got = keyframe_stamps(
        images, traj, T_base_cam, AUTHORS_EXAMPLE.model_copy(update={"min_translation_m": 2.0})
    )
    inside = images[(images >= stamps[0]) & (images <= stamps[-1])]
    assert got[0] == inside[0]
    assert np.all(np.isin(got, inside))
    # 2 m at 1 m/s: every 80th image at 40 Hz
    assert got.size == 6
    assert np.all(np.diff(got) == 80 * (NS // 40))
