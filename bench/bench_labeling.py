"""Benchmark: labelling a map from one image, fast z-buffer vs the exact reference.

Charron et al. (Table 8) label a 539 k point cropped map from one 2048 x 1536 image of their SLAM
camera (a double sphere fisheye) in 4.7 s with all their speed-ups, 1819 s without. The issue's goal
for anomap: <= 0.5 s on one core for the same sizes, aim 0.1 s.

- big: 539 k points of Charron et al.'s garage (the simulator's soffit scene, ray-cast from the
  camera and three other places, so that a share of the points is hidden) cropped to the frustum of
  the parking-garage dataset's own double sphere camera (F1.json: 2048 x 1536), labelled with
  ``mode="zbuffer"``, single-threaded (OMP / OpenBLAS / OpenCV threads = 1), best of --repeat; the
  camera's pixel rays are computed once per model (reported apart, cached after).
- small: 20 k points of the same map x the camera at 1/8 (256 x 192): the exact reference
  (``mode="exact"``: every pixel ray's first hit by KD-tree search) and the fast one, their
  agreement; the exact time extrapolated to the big case as pixels x points grow (how a per-ray
  search of the whole map scales, like the seed's "no speed-ups" column).
- garage (when ../shared/data is there): the real map crop (54 k points), mask and pose.

    .venv/bin/python bench/bench_labeling.py [--repeat 5] [--exact-big]
prints one JSON object.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GARAGE = (ROOT / ".." / "shared" / "data" / "labeling" / "beam_parking_garage").resolve()
# F1.json of the parking-garage dataset (Kalibr double sphere), in case the data is absent
F1 = (
    2048,
    1536,
    647.9899412130828,
    647.3781180802865,
    1021.3308023687384,
    790.6490602733973,
    -0.1645046092972157,
    0.5898738639140997,
)
SEED_003 = {"points": 539_000, "image": [2048, 1536], "optimised_s": 4.7, "naive_s": 1819.0}


def _timed(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t, time.process_time() - c, out


def _best(fn: Callable[[], Any], repeat: int) -> tuple[float, float, Any]:
    runs = [_timed(fn) for _ in range(repeat)]
    wall = min(r[0] for r in runs)
    cpu = min(r[1] for r in runs)
    return wall, cpu, runs[-1][2]


def _look_at(eye: Any, target: Any) -> np.ndarray:
    e = np.asarray(eye, dtype=float)
    f = np.asarray(target, dtype=float) - e
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = r, np.cross(f, r), f, e
    return T


def _garage_map(camera: Any, T_cam_map: np.ndarray, n_points: int) -> np.ndarray:
    """n_points of the sim garage that project into the camera's image."""
    from anomap.sim.raycast import SceneRaycaster
    from anomap.sim.scenes import get_scene

    scene = get_scene("soffit").build(seed=0)
    caster = SceneRaycaster(scene, nthreads=1)
    rng = np.random.default_rng(0)
    eyes = [(0.0, 3.0, 1.1), (3.0, 3.7, 1.2), (7.0, 3.6, 1.2), (-1.0, 5.0, 1.5)]
    chunks: list[np.ndarray] = []
    have = 0
    while have < n_points:
        for eye in eyes:
            d = rng.normal(size=(400_000, 3))
            hits = caster.cast(np.asarray(eye), d)
            p = hits.point[hits.hit & (hits.range_m < 25.0)]
            p = p + rng.normal(scale=0.003, size=p.shape)
            q = p @ T_cam_map[:3, :3].T + T_cam_map[:3, 3]
            _, inside = camera.project(q)
            chunks.append(p[inside])
            have += int(inside.sum())
    pts = np.concatenate(chunks)
    pts = pts[rng.permutation(pts.shape[0])[:n_points]]
    # stored in voxel order, as a voxel-filtered map is (PCL's VoxelGrid, Charron et al.'s maps):
    # neighbours in the map are neighbours in the image, which the memory caches feel
    v = np.floor(pts / 0.1).astype(np.int64)
    v -= v.min(axis=0)
    key = (v[:, 0] * (v[:, 1].max() + 1) + v[:, 1]) * (v[:, 2].max() + 1) + v[:, 2]
    return pts[np.argsort(key, kind="stable")]


def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    either = a | b
    return float((a == b)[either].mean()) if either.any() else 1.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--points", type=int, default=SEED_003["points"])
    ap.add_argument("--small-points", type=int, default=20_000)
    ap.add_argument("--exact-big", action="store_true", help="also run the exact reference on big")
    args = ap.parse_args()

    import cv2

    cv2.setNumThreads(1)
    from anomap.core.camera import DoubleSphereCamera
    from anomap.core.transforms import invert_T
    from anomap.labeling.project import camera_geometry, project_image_to_points

    cam = DoubleSphereCamera(*F1)
    T_cam_map = invert_T(_look_at((0.0, 3.0, 1.1), (10.0, 4.5, 1.5)))
    t_map, _, pts = _timed(lambda: _garage_map(cam, T_cam_map, args.points))
    t_geom, _, _ = _timed(lambda: camera_geometry(cam))
    from scipy.spatial import cKDTree

    nn, _ = cKDTree(pts).query(pts[:: max(1, pts.shape[0] // 5000)], k=2)
    rho = np.linalg.norm(pts @ T_cam_map[:3, :3].T + T_cam_map[:3, 3], axis=1)
    out: dict[str, Any] = {
        "threads": 1,
        "seed_003": SEED_003,
        "map_synthesis_s": round(t_map, 2),
        "map_median_spacing_m": round(float(np.median(nn[:, 1])), 4),
        "map_range_m_p5_p50_p95": [round(float(r), 2) for r in np.percentile(rho, [5, 50, 95])],
    }

    wall, cpu, proj = _best(lambda: project_image_to_points(pts, cam, T_cam_map), args.repeat)
    big: dict[str, Any] = {
        "points": int(pts.shape[0]),
        "image": [cam.width, cam.height],
        "camera": "double_sphere (F1.json)",
        "fast_s": round(wall, 4),
        "fast_cpu_s": round(cpu, 4),
        "labelled": len(proj),
        "camera_rays_once_s": round(t_geom, 3),
        "speedup_vs_seed_optimised": round(SEED_003["optimised_s"] / wall, 1),
    }
    if args.exact_big:
        t_ex, _, ref = _timed(lambda: project_image_to_points(pts, cam, T_cam_map, mode="exact"))
        big["exact_s"] = round(t_ex, 2)
        big["agreement"] = _agreement(proj.labelled, ref.labelled)
    out["big"] = big

    small_cam = cam.scaled(0.125)
    rng = np.random.default_rng(1)
    sp = pts[rng.choice(pts.shape[0], size=args.small_points, replace=False)]
    camera_geometry(small_cam)
    t_ex, _, ref = _timed(lambda: project_image_to_points(sp, small_cam, T_cam_map, mode="exact"))
    t_fa, _, fast = _best(lambda: project_image_to_points(sp, small_cam, T_cam_map), args.repeat)
    scale = (pts.shape[0] * cam.width * cam.height) / (
        sp.shape[0] * small_cam.width * small_cam.height
    )
    out["small"] = {
        "points": int(sp.shape[0]),
        "image": [small_cam.width, small_cam.height],
        "exact_s": round(t_ex, 3),
        "fast_s": round(t_fa, 4),
        "labelled_exact": len(ref),
        "labelled_fast": len(fast),
        "agreement": _agreement(fast.labelled, ref.labelled),
    }
    out["extrapolated"] = {
        "exact_big_s": round(t_ex * scale, 1),
        "ratio_exact_to_fast": round(t_ex * scale / big["fast_s"], 1),
        "how": "exact (small) x (points x pixels big / small)",
    }
    if GARAGE.is_dir():
        out["garage"] = _garage(args.repeat)
    print(json.dumps(out, indent=2))


def _garage(repeat: int) -> dict[str, Any]:
    import cv2

    from anomap.core.trajectory import Trajectory, interpolate_poses
    from anomap.core.transforms import invert_T
    from anomap.io.pointcloud import read_point_cloud
    from anomap.labeling.project import camera_geometry, project_image_to_points, sample_image
    from anomap.rig.intrinsics import load_intrinsics_file

    cam = load_intrinsics_file(GARAGE / "calibration" / "intrinsics" / "F1.json")
    extr = json.loads((GARAGE / "calibration" / "extrinsics" / "extrinsics.json").read_text())
    T_lidar_cam = next(
        np.asarray(c["transform"], dtype=float).reshape(4, 4)
        for c in extr["calibrations"]
        if c["to_frame"] == "lidar_h_link" and c["from_frame"] == "F1_link"
    )
    poses = json.loads((GARAGE / "poses.json").read_text())["poses"]
    traj = Trajectory(
        np.array([p["time_stamp_sec"] * 10**9 + p["time_stamp_nsec"] for p in poses]),
        np.stack([np.asarray(p["transform"], dtype=float).reshape(4, 4) for p in poses]),
    )
    image_dir = GARAGE / "images" / "ImageBridge1"
    stamp = int(json.loads((image_dir / "ImageInfo.json").read_text())["time_stamp"])
    T, _ = interpolate_poses(traj, [stamp])
    T_cam_map = invert_T(T[0] @ T_lidar_cam)
    pts = read_point_cloud(GARAGE / "column_occlusion.pcd").positions
    mask = cv2.imread(str(image_dir / "BGRMask.jpg"), cv2.IMREAD_GRAYSCALE) > 0
    camera_geometry(cam)
    wall, cpu, proj = _best(lambda: project_image_to_points(pts, cam, T_cam_map), repeat)
    t_ex, _, ref = _timed(lambda: project_image_to_points(pts, cam, T_cam_map, mode="exact"))
    crack = sample_image(proj, mask)
    return {
        "points": int(pts.shape[0]),
        "image": [cam.width, cam.height],
        "fast_s": round(wall, 4),
        "fast_cpu_s": round(cpu, 4),
        "exact_s": round(t_ex, 2),
        "labelled": len(proj),
        "labelled_libbeam_expects": 30041,
        "crack_points": int(crack.sum()),
        "agreement": _agreement(proj.labelled, ref.labelled),
    }


if __name__ == "__main__":
    main()
