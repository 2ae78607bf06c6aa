"""Offline refinement: loop candidates, verification by registration, the pose graph, and the
high-rate trajectory corrected between keyframes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.core.transforms import invert_T, make_T
from anomap.mapping.config import LoopClosureConfig, PoseGraphConfig
from anomap.mapping.keyframes import Keyframe, voxel_downsample
from anomap.mapping.loop_closure import (
    LoopCandidate,
    distance_candidates,
    to_open3d,
    verify_candidate,
)
from anomap.mapping.pose_graph import apply_keyframe_corrections
from anomap.mapping.refinement import refine_keyframes

S = 1_000_000_000


def room_points(rng: np.random.Generator, n: int = 30000) -> np.ndarray:
    """An asymmetric box room with a pillar, 10 x 7 x 3 m, as surface samples."""
    faces = []
    for axis, value in ((0, -5.0), (0, 5.0), (1, -3.5), (1, 3.5), (2, 0.0), (2, 3.0)):
        p = np.column_stack(
            [rng.uniform(-5, 5, n // 6), rng.uniform(-3.5, 3.5, n // 6), rng.uniform(0, 3, n // 6)]
        )
        p[:, axis] = value
        faces.append(p)
    pillar = np.column_stack(
        [rng.uniform(1.0, 1.4, 3000), rng.uniform(-2.0, -1.6, 3000), rng.uniform(0, 3, 3000)]
    )
    pillar[:1500, 0] = 1.0
    pillar[1500:, 1] = -2.0
    box = np.column_stack([rng.uniform(-3, -2, 2000), rng.uniform(1, 2, 2000), np.full(2000, 0.8)])
    return np.concatenate([*faces, pillar, box])


def keyframes_on_a_loop(
    rng: np.random.Generator, drift_m_per_kf: float
) -> tuple[list[Keyframe], np.ndarray, np.ndarray]:
    """Keyframes around a 2 m radius circle (two laps), each seeing the room from its pose,
    with odometry that drifts sideways. Returns keyframes (odometry poses), truth poses."""
    room = room_points(rng)
    truth, odometry, kfs = [], [], []
    n = 24
    drift = np.zeros(3)
    travel = 0.0
    for k in range(n):
        a = 2 * np.pi * k / 12
        T = make_T(
            Rotation.from_euler("z", a + np.pi / 2).as_matrix(), [2 * np.cos(a), 2 * np.sin(a), 1.0]
        )
        if k:
            drift = drift + np.array([drift_m_per_kf, 0.5 * drift_m_per_kf, 0.0])
            travel += float(np.linalg.norm(T[:3, 3] - truth[-1][:3, 3]))
        T_odom = T.copy()
        T_odom[:3, 3] += drift
        truth.append(T)
        odometry.append(T_odom)
        local = voxel_downsample((room - T[:3, 3]) @ T[:3, :3], 0.15)
        kfs.append(Keyframe(k, k * 10, k * S, T_odom, local.astype(np.float32), travel))
    return kfs, np.stack(odometry), np.stack(truth)


def test_distance_candidates_are_revisits_only() -> None:
    positions = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0], [0.1, 0, 0]], dtype=float)
    travel = np.array([0.0, 1.0, 2.0, 3.4, 4.8])
    pairs = distance_candidates(
        positions,
        travel,
        min_travel_m=3.0,
        search_radius_m=0.5,
        drift_fraction=0.0,
        max_candidates=3,
        spacing=0,
    )
    assert [(i, j) for i, j, _ in pairs] == [(4, 0)]


def test_registration_verifies_a_true_revisit_and_rejects_a_false_one() -> None:
    rng = np.random.default_rng(0)
    room = room_points(rng)
    T_true = make_T(Rotation.from_euler("z", 0.3).as_matrix(), [0.5, -0.3, 0.05])
    source = (room[::2] - T_true[:3, 3]) @ T_true[:3, :3]  # the room seen from T_true
    target = to_open3d(room[1::2], normals_radius_m=0.3)
    guess = T_true.copy()
    guess[:3, 3] += [0.25, -0.2, 0.0]  # drift
    config = LoopClosureConfig(max_correspondence_m=0.2)
    closure = verify_candidate(
        LoopCandidate(5, 0, guess, "distance", 0.3), to_open3d(source), target, config=config
    )
    assert closure is not None
    assert np.allclose(closure.T_match_query[:3, 3], T_true[:3, 3], atol=0.01)
    assert closure.fitness > 0.9
    # a different room: no loop
    other = room_points(np.random.default_rng(5))
    other = other * [0.7, 1.3, 1.0]
    wrong = verify_candidate(
        LoopCandidate(5, 0, guess, "distance", 0.3), to_open3d(other), target, config=config
    )
    assert wrong is None


def test_refinement_removes_the_drift_of_a_loop() -> None:
    rng = np.random.default_rng(2)
    keyframes, T_odom, T_truth = keyframes_on_a_loop(rng, drift_m_per_kf=0.02)
    config = LoopClosureConfig(
        min_travel_m=5.0, search_radius_m=1.0, max_correspondence_m=0.3, scan_context=False
    )
    result = refine_keyframes(
        keyframes,
        T_odom,
        np.eye(3),
        loop_config=config,
        graph_config=PoseGraphConfig(),
        submap_voxel_m=0.15,
    )
    assert len(result.closures) >= 6
    # relative to the first node (fixed), the last lap lies on the first again
    err_before = np.linalg.norm(T_odom[:, :3, 3] - T_truth[:, :3, 3], axis=1)
    err_after = np.linalg.norm(result.T_world_kf[:, :3, 3] - T_truth[:, :3, 3], axis=1)
    assert err_before.max() > 0.4
    assert err_after.max() < 0.1


def test_corrections_are_interpolated_between_keyframes() -> None:
    stamps = np.arange(0, 11, dtype=np.int64) * S // 10
    T = np.tile(np.eye(4), (11, 1, 1))
    T[:, 0, 3] = np.linspace(0, 1, 11)
    kf_stamps = np.array([0, S], dtype=np.int64)
    before = T[[0, 10]]
    after = before.copy()
    after[1, 1, 3] += 0.2  # the second keyframe moved 0.2 m sideways
    out = apply_keyframe_corrections(stamps, T, kf_stamps, before, after)
    assert np.allclose(out[:, 1, 3], np.linspace(0, 0.2, 11))
    assert np.allclose(out[:, 0, 3], T[:, 0, 3])
    assert np.allclose(out[0], T[0])
    assert invert_T(out[5]) @ out[5] == pytest.approx(np.eye(4))
