"""ATE and RPE against hand-computed cases, with evo's definitions."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from anomap.core.trajectory import Trajectory
from anomap.core.transforms import make_T
from anomap.errors import InputError
from anomap.mapping.metrics import ate, error_stats, rpe, rpe_pairs, umeyama

T0 = 1_700_000_000_000_000_000
DT = 100_000_000  # 10 Hz


def _trajectory(n: int = 50, *, seed: int = 0) -> Trajectory:
    """A curvy 3D path with rotating body: (n,) stamps, (n, 4, 4) poses."""
    s = np.linspace(0, 2 * np.pi, n)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, 3] = np.stack([3 * np.cos(s), 2 * np.sin(s), 0.3 * np.sin(3 * s)], axis=1)
    T[:, :3, :3] = Rotation.from_euler(
        "zyx", np.stack([s, 0.1 * np.sin(s), 0.05 * s], 1)
    ).as_matrix()
    return Trajectory(T0 + DT * np.arange(n), T)


def _moved(traj: Trajectory, T_new_old: np.ndarray, *, scale: float = 1.0) -> Trajectory:
    T = traj.T_ref_body.copy()
    T[:, :3, 3] *= scale
    return Trajectory(traj.stamps_ns, T_new_old @ T)


def test_constant_offset_is_zero_after_alignment_and_the_offset_without() -> None:
    ref = _trajectory()
    offset = np.array([0.3, -0.4, 1.2])  # |offset| = 1.3
    est = _moved(ref, make_T(np.eye(3), offset))
    assert ate(est, ref, align="none").translation.rmse == pytest.approx(1.3)
    assert ate(est, ref, align="none").translation.std == pytest.approx(0.0, abs=1e-12)
    aligned = ate(est, ref, align="se3")
    assert aligned.translation.rmse == pytest.approx(0.0, abs=1e-9)
    assert aligned.T_ref_est[:3, 3] == pytest.approx(-offset)
    # a rigid motion of the whole estimate (rotation too) is removed by the SE(3) alignment
    rigid = make_T(Rotation.from_euler("xyz", [10, -20, 35], degrees=True).as_matrix(), offset)
    result = ate(_moved(ref, rigid), ref, align="se3")
    assert result.translation.max == pytest.approx(0.0, abs=1e-9)
    assert result.rotation.max == pytest.approx(0.0, abs=1e-5)


def test_sim3_alignment_recovers_scale() -> None:
    ref = _trajectory()
    rigid = make_T(Rotation.from_euler("z", 30, degrees=True).as_matrix(), [1.0, 2.0, 0.0])
    est = _moved(ref, rigid, scale=0.5)  # monocular-style: half the true size
    assert ate(est, ref, align="se3").translation.rmse > 0.5
    result = ate(est, ref, align="sim3")
    assert result.scale == pytest.approx(2.0)
    assert result.translation.rmse == pytest.approx(0.0, abs=1e-9)


def test_hand_computed_errors_and_statistics() -> None:
    n = 4
    T_ref = np.tile(np.eye(4), (n, 1, 1))
    T_ref[:, 0, 3] = np.arange(n)  # 1 m steps along x
    T_est = T_ref.copy()
    T_est[:, 1, 3] = [0.0, 0.1, 0.0, -0.1]
    stamps = T0 + DT * np.arange(n)
    result = ate(Trajectory(stamps, T_est), Trajectory(stamps, T_ref), align="none")
    assert result.errors_m == pytest.approx([0.0, 0.1, 0.0, 0.1])
    s = result.translation
    assert s.rmse == pytest.approx(np.sqrt(0.02 / 4))
    assert (s.mean, s.median, s.max, s.min, s.std) == pytest.approx((0.05, 0.05, 0.1, 0.0, 0.05))
    assert s.sse == pytest.approx(0.02) and s.count == 4


def test_known_noise_gives_its_rmse() -> None:
    ref = _trajectory(400)
    noise = np.random.default_rng(0).normal(scale=0.02, size=(400, 3))
    T = ref.T_ref_body.copy()
    T[:, :3, 3] += noise
    result = ate(Trajectory(ref.stamps_ns, T), ref, align="none")
    assert result.translation.rmse == pytest.approx(np.sqrt(np.mean(np.sum(noise**2, axis=1))))
    # SE(3) alignment can only lower it, and zero-mean noise leaves little to remove
    aligned = ate(Trajectory(ref.stamps_ns, T), ref, align="se3").translation.rmse
    assert aligned <= result.translation.rmse
    assert aligned == pytest.approx(0.02 * np.sqrt(3), rel=0.1)


def test_association_by_stamp_with_tolerance() -> None:
    ref = _trajectory(20)
    # the estimate runs 3 ms late and misses two reference stamps
    keep = np.ones(20, dtype=bool)
    keep[[5, 11]] = False
    est = Trajectory(ref.stamps_ns[keep] + 3_000_000, ref.T_ref_body[keep])
    result = ate(est, ref, align="none")
    assert result.unmatched == 2
    assert result.translation.count == 18
    assert result.translation.max == pytest.approx(0.0, abs=1e-12)
    assert result.stamps_ns.tolist() == ref.stamps_ns[keep].tolist()
    with pytest.raises(InputError, match="same clock"):
        ate(est, ref, max_diff_ns=1_000_000)


def test_rpe_frames_and_metres_by_hand() -> None:
    n = 11
    stamps = T0 + DT * np.arange(n)
    T_ref = np.tile(np.eye(4), (n, 1, 1))
    T_ref[:, 0, 3] = np.arange(n) * 1.0  # 1 m per frame
    T_ref[:, :3, :3] = Rotation.from_euler(
        "z", np.arange(n)[:, None] * 1.0, degrees=True
    ).as_matrix()
    T_est = T_ref.copy()
    T_est[:, 0, 3] = np.arange(n) * 1.1  # 10% too far per frame
    T_est[:, :3, :3] = Rotation.from_euler(
        "z", np.arange(n)[:, None] * 1.1, degrees=True
    ).as_matrix()
    ref, est = Trajectory(stamps, T_ref), Trajectory(stamps, T_est)

    one = rpe(est, ref, delta=1)
    assert one.pairs.tolist() == [[i, i + 1] for i in range(10)]
    assert one.rotation.mean == pytest.approx(0.1)
    assert one.rotation.std == pytest.approx(0.0, abs=1e-9)
    assert one.translation.mean == pytest.approx(0.1, rel=1e-2)
    # E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), by hand for the first pair
    Q = np.linalg.inv(T_ref[0]) @ T_ref[1]
    P = np.linalg.inv(T_est[0]) @ T_est[1]
    assert one.translation_errors_m[0] == pytest.approx(
        np.linalg.norm((np.linalg.inv(Q) @ P)[:3, 3])
    )

    two = rpe(est, ref, delta=2)
    assert two.pairs.tolist() == [[0, 2], [2, 4], [4, 6], [6, 8], [8, 10]]
    assert two.rotation.mean == pytest.approx(0.2)

    # 2 m of the estimate's path: its steps are 1.1 m, so indices 2, 4, 6, ... (evo's rule)
    metres = rpe(est, ref, delta=2.0, delta_unit="m")
    assert metres.pairs.tolist() == [[2, 4], [4, 6], [6, 8], [8, 10]]
    assert rpe(est, ref, delta=2, all_pairs=True).pairs.shape == (9, 2)
    assert json.loads(json.dumps(metres.to_json()))["pairs"] == 4


def test_rpe_ignores_a_rigid_offset_and_rejects_bad_deltas() -> None:
    ref = _trajectory()
    rigid = make_T(Rotation.from_euler("xyz", [5, 10, 40], degrees=True).as_matrix(), [3, 1, 2])
    result = rpe(_moved(ref, rigid), ref, delta=3)
    assert result.translation.max == pytest.approx(0.0, abs=1e-9)
    assert result.rotation.max == pytest.approx(0.0, abs=1e-5)
    with pytest.raises(InputError, match="whole number"):
        rpe(ref, ref, delta=1.5)
    with pytest.raises(InputError, match="smaller delta"):
        rpe(ref, ref, delta=1000.0, delta_unit="m")


def test_umeyama_and_stats_edge_cases() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(30, 3))
    R = Rotation.random(random_state=2).as_matrix()
    R_est, t_est, s_est = umeyama(x, 3.0 * x @ R.T + [1, 2, 3], with_scale=True)
    assert R_est == pytest.approx(R)
    assert t_est == pytest.approx([1, 2, 3])
    assert s_est == pytest.approx(3.0)
    # a reflection is never returned
    mirrored = x * [1, 1, -1]
    assert np.linalg.det(umeyama(x, mirrored)[0]) == pytest.approx(1.0)
    with pytest.raises(InputError, match="no pose pairs"):
        error_stats(np.array([]))
    assert rpe_pairs(np.tile(np.eye(4), (3, 1, 1)), delta=5, delta_unit="frames").shape == (0, 2)
