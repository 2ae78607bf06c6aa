"""Time and accuracy of ``align_clouds`` against plain ICP without the coarse step, printed as JSON.

Run: ``.venv/bin/python bench/bench_align.py [--no-real]``. Cases:

- ``room_small_T``: the synthetic room of tests/mapping/test_align.py, a third of it changed,
  3 mm noise, 1% stray points, B moved by 6 deg / 0.45 m (the issue's goal: <= 1 cm, 0.2 deg);
- ``room_large_T``: the same, B moved by 40 deg / 1.5 m;
- ``garage_crop``: the real parking-garage LiDAR crop against a re-noised (2 mm) copy with 30%
  cropped away, moved by 8 deg / 0.5 m;
- ``pcl_pairwise``: the five real depth-camera captures, consecutive pairs (no ground truth:
  fitness, RMSE, agreement, and the loop error of 1->3 against 1->2->3).

Methods: ``ours`` (DBSCAN, FPFH + RANSAC, multi-scale robust point-to-plane ICP), ``no_coarse``
(ours from the identity), ``plain_icp`` (one point-to-plane ICP, least squares, from the identity
on the finest grid, correspondences up to 3 coarse voxels: the naive method).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # the synthetic room lives with the tests

from tests.mapping.test_align import room_inspections  # noqa: E402

from anomap.core.pointcloud import PointCloud  # noqa: E402
from anomap.core.transforms import make_T  # noqa: E402
from anomap.errors import AlignmentError  # noqa: E402
from anomap.io.pointcloud import read_point_cloud  # noqa: E402
from anomap.mapping.align import (  # noqa: E402
    AlignConfig,
    align_clouds,
    alignment_error,
    default_voxel_size,
    estimate_normals,
    icp_point_to_plane,
    overlap_metrics,
    voxel_downsample,
)

DATA = (REPO / ".." / "shared" / "data").resolve()


def _plain_icp(source: np.ndarray, target: np.ndarray) -> dict[str, Any]:
    """The naive method: one point-to-plane ICP from the identity, no coarse step."""
    voxel = default_voxel_size(source, target)
    fine = voxel / 4
    src, tgt = voxel_downsample(source, voxel_m=fine), voxel_downsample(target, voxel_m=fine)
    step = icp_point_to_plane(
        src,
        tgt,
        estimate_normals(tgt, radius_m=2 * fine, max_nn=30),
        T_target_source_init=np.eye(4),
        max_distance_m=3 * voxel,
        max_iterations=100,
        kernel="l2",
    )
    m = overlap_metrics(
        src, tgt, step.T_target_source, max_distance_m=2 * fine, overlap_radius_m=2 * voxel
    )
    return {
        "T": step.T_target_source,
        "fitness": m.source_fitness,
        "inlier_rmse_m": m.inlier_rmse_m,
        "agreement": m.agreement,
        "refused": False,
    }


def _ours(source: np.ndarray, target: np.ndarray, config: AlignConfig) -> dict[str, Any]:
    try:
        r = align_clouds(PointCloud(source), PointCloud(target), config=config)
    except AlignmentError as err:
        return {"T": None, "refused": True, "reason": str(err)}
    return {
        "T": r.T_target_source,
        "fitness": r.fitness,
        "inlier_rmse_m": r.inlier_rmse_m,
        "agreement": r.agreement,
        "refused": False,
    }


METHODS = {
    "ours": lambda s, t: _ours(s, t, AlignConfig()),
    "no_coarse": lambda s, t: _ours(s, t, AlignConfig(coarse="none")),
    "plain_icp": _plain_icp,
}


def _run(method: str, source: np.ndarray, target: np.ndarray) -> dict[str, Any]:
    start = time.perf_counter()
    out = METHODS[method](source, target)
    out["time_s"] = round(time.perf_counter() - start, 3)
    return out


def _with_truth(case: str, source: np.ndarray, target: np.ndarray, T_true: np.ndarray) -> list:
    rows = []
    for method in METHODS:
        r = _run(method, source, target)
        row: dict[str, Any] = {"case": case, "method": method, "time_s": r["time_s"]}
        if r["T"] is None:
            row.update(refused=True, reason=r["reason"])
        else:
            dt, dr = alignment_error(r["T"], T_true)
            row.update(
                error_cm=round(dt * 100, 4),
                error_deg=round(dr, 5),
                within_goal=bool(dt <= 0.01 and dr <= 0.2),
                fitness=round(r["fitness"], 4),
                agreement=round(r["agreement"], 4),
                inlier_rmse_m=round(r["inlier_rmse_m"], 5),
            )
        rows.append(row)
    return rows


def _room(angle_deg: float, shift: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    T_b_a = make_T(Rotation.from_rotvec(np.deg2rad(angle_deg) * axis).as_matrix(), shift)
    pair = room_inspections(outlier_fraction=0.01, T_b_a=T_b_a)
    return pair.b, pair.a, np.linalg.inv(T_b_a)


def _garage() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = read_point_cloud(DATA / "labeling/beam_parking_garage/column_occlusion.pcd").positions
    kept = p[p[:, 0] > np.quantile(p[:, 0], 0.30)]
    kept = kept + np.random.default_rng(0).normal(scale=0.002, size=kept.shape)
    T_b_a = make_T(
        Rotation.from_euler("zyx", [8, 2, -1.5], degrees=True).as_matrix(), [0.4, -0.3, 0.2]
    )
    return kept @ T_b_a[:3, :3].T + T_b_a[:3, 3], p, np.linalg.inv(T_b_a)


def _pcl() -> list[dict[str, Any]]:
    folder = DATA / "pointclouds/pcl_pairwise"
    clouds = [
        read_point_cloud(folder / f"capture000{i}.pcd").finite().positions for i in range(1, 6)
    ]
    rows = []
    for method in METHODS:
        Ts, times = [], []
        for i in range(4):
            r = _run(method, clouds[i + 1], clouds[i])
            times.append(r["time_s"])
            Ts.append(r)
        loops = []
        for i in range(3):
            r = _run(method, clouds[i + 2], clouds[i])
            if r["T"] is None or Ts[i]["T"] is None or Ts[i + 1]["T"] is None:
                loops.append(None)
                continue
            dt, dr = alignment_error(r["T"], Ts[i]["T"] @ Ts[i + 1]["T"])
            loops.append([round(dt * 100, 3), round(dr, 4)])
        rows.append(
            {
                "case": "pcl_pairwise",
                "method": method,
                "time_s_per_pair": round(float(np.mean(times)), 3),
                "pairs": [
                    {"pair": f"{i + 1}->{i + 2}", "refused": True}
                    if r["T"] is None
                    else {
                        "pair": f"{i + 1}->{i + 2}",
                        "fitness": round(r["fitness"], 4),
                        "agreement": round(r["agreement"], 4),
                        "inlier_rmse_m": round(r["inlier_rmse_m"], 5),
                    }
                    for i, r in enumerate(Ts)
                ],
                "loop_error_cm_deg": loops,
            }
        )
    return rows


def main() -> None:
    rows: list[dict[str, Any]] = []
    rows += _with_truth("room_small_T", *_room(6.0, [0.35, -0.25, 0.12]))
    rows += _with_truth("room_large_T", *_room(40.0, [1.2, -0.8, 0.3]))
    if "--no-real" not in sys.argv and DATA.is_dir():
        rows += _with_truth("garage_crop", *_garage())
        rows += _pcl()
    json.dump({"benchmark": "align", "results": rows}, sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
