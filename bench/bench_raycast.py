"""Benchmark: rays per second of ``SceneRaycaster.cast`` and the render time of each sensor.

The issue's goal: >= 10 M rays/s on 2 cores for a scene of ~100k triangles. The scene is a
plant room: subdivided floor, ceiling and walls, 300 boxes (cabinets, ducts) and 60 pipes,
~100k triangles. Rays: a 1920 x 1080 camera's pixels (coherent) and a LiDAR-like sphere of
random directions from one point (incoherent), each cast ``--repeat`` times (best kept).
Beside it, in the same run: Open3D's raw ``cast_rays`` on one contiguous float32 tensor (the
ceiling for the wrapper: its float64 set-up, refinement and outputs are the difference), the
wrapper without the float64 refinement, and the naive way, numpy brute-force Möller–Trumbore
over all triangles on ``--naive-rays`` rays, extrapolated. Then one render of each sensor
model in the same scene, and what Open3D's speed depends on (``investigation``: Embree
threads, rays per call, ray order). Rates are best-of-``--repeat`` wall times, interleaved,
on a shared machine: ``machine`` gives the load and the BLAS kernel numpy picked.

    .venv/bin/python bench/bench_raycast.py --rays 2000000 [--quick]
prints one JSON object; per ray set ``wrapper_over_raw`` is the wrapper's best wall time over
raw Open3D's (goal: <= ``goal_wrapper_over_raw``), ``wrapper_over_raw_cpu`` the same in CPU
seconds. ``--quick``: only those casts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

#: The issue's goal for the wrapper: at most this many times raw Open3D's time on the same rays.
GOAL_RATIO = 1.5


def _scene() -> Any:
    from anomap.sim import geometry as g
    from anomap.sim.scene import Material, Scene, SceneObject, SurfacePatch

    rng = np.random.default_rng(0)
    concrete = Material("concrete", texture="concrete", emissivity=0.95)
    metal = Material("metal", (0.7, 0.7, 0.72), texture="metal", emissivity=0.3)
    objs: list[SceneObject] = []

    def add(label: str, mesh: tuple[Any, Any], mat: Material, temp: float) -> None:
        objs.append(SceneObject(len(objs) + 1, f"{label}{len(objs)}", label, *mesh, mat, temp))

    lx, ly, h = 12.0, 9.0, 3.5
    add(
        "floor",
        g.quad((-lx / 2, -ly / 2, 0), (lx, 0, 0), (0, ly, 0), subdivisions=120),
        concrete,
        19.0,
    )
    add(
        "ceiling",
        g.quad((-lx / 2, -ly / 2, h), (0, ly, 0), (lx, 0, 0), subdivisions=120),
        concrete,
        23.0,
    )
    for corner, u in (
        ((-lx / 2, -ly / 2, 0), (0, ly, 0)),
        ((lx / 2, ly / 2, 0), (0, -ly, 0)),
        ((lx / 2, -ly / 2, 0), (-lx, 0, 0)),
        ((-lx / 2, ly / 2, 0), (lx, 0, 0)),
    ):
        add("wall", g.quad(corner, (0, 0, h), u, subdivisions=60), concrete, 21.0)
    for _ in range(300):
        c = rng.uniform((-5.5, -4.0, 0.2), (5.5, 4.0, 3.2))
        add("box", g.box(c, rng.uniform(0.1, 0.6, 3)), metal, float(rng.uniform(20, 40)))
    for _ in range(60):
        p0 = rng.uniform((-5.0, -4.0, 2.6), (5.0, 4.0, 3.3))
        p1 = p0 + np.append(rng.normal(size=2), 0.0) * 1.5
        add("pipe", g.cylinder(p0, p1, float(rng.uniform(0.03, 0.1)), segments=48), metal, 45.0)
    patch = SurfacePatch(3, "disk", center=(-lx / 2, 0.0, 1.5), radius_m=0.3, delta_t_c=12.0)
    return Scene("bench-plant-room", tuple(objs), patches=(patch,))


def _interleaved(
    fns: dict[str, Callable[[], Any]], repeat: int
) -> dict[str, list[tuple[float, float]]]:
    """``repeat`` rounds of every function in turn: (wall, CPU) per call. Interleaving puts the
    variants under the same load on a shared machine."""
    runs: dict[str, list[tuple[float, float]]] = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            runs[k].append(_timed(fn))
    return runs


def _blas_info() -> list[dict[str, Any]]:
    """The BLAS numpy loaded and the kernel it picked (OPENBLAS_CORETYPE decides it)."""
    try:
        from threadpoolctl import threadpool_info  # type: ignore[import-untyped]
    except ImportError:
        return []
    keys = ("internal_api", "architecture", "num_threads", "version")
    env = {k: v for k, v in os.environ.items() if k.startswith("OPENBLAS_")}
    return [{**{k: i.get(k) for k in keys}, "env": env} for i in threadpool_info()]


def _investigate(rc: Any, tensors: dict[str, Any], repeat: int) -> dict[str, Any]:
    """Open3D ``cast_rays`` rates (M rays/s, best of ``repeat``) by Embree threads, rays per
    call, and ray order: row-major pixels, 8 x 8 pixel tiles, shuffled; the sphere's random
    directions as drawn and sorted along a Morton curve of the direction."""
    import open3d as o3d

    cam = tensors["camera_1920x1080_coherent"]
    n = cam.shape[0]
    cam_np = cam.numpy()

    def rate(fn: Callable[[], Any]) -> float:
        return round(n / _best(fn, repeat) / 1e6, 2)

    def chunked(size: int) -> Callable[[], Any]:
        parts = [
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(cam_np[s : s + size]))
            for s in range(0, n, size)
        ]
        return lambda: [rc._o3d_scene.cast_rays(t) for t in parts]

    out: dict[str, Any] = {
        "camera_by_nthreads": {
            str(k): rate(partial(rc._o3d_scene.cast_rays, cam, nthreads=k)) for k in (0, 1, 2)
        },
        "camera_by_rays_per_call": {str(k): rate(chunked(k)) for k in (1 << 16, 1 << 18, n)},
    }
    width, height = 1920, 1080
    grid = np.arange(n).reshape(height, width)
    tiles = grid.reshape(height // 8, 8, width // 8, 8).transpose(0, 2, 1, 3).reshape(-1)
    shuffled = np.random.default_rng(2).permutation(n)
    orders = {"row_major": slice(None), "tiles_8x8": tiles, "shuffled": shuffled}
    out["camera_by_ray_order"] = {
        k: rate(
            partial(
                rc._o3d_scene.cast_rays,
                o3d.core.Tensor.from_numpy(np.ascontiguousarray(cam_np[o])),
            )
        )
        for k, o in orders.items()
    }
    sph = tensors["sphere_incoherent"]
    sph_np = sph.numpy()
    q = np.floor((sph_np[:, 3:].astype(np.float64) + 1.0) * 511.0).astype(np.int64)
    key = np.zeros(len(q), dtype=np.int64)
    for b in range(10):
        for k in range(3):
            key |= ((q[:, k] >> b) & 1) << (3 * b + k)
    morton = o3d.core.Tensor.from_numpy(np.ascontiguousarray(sph_np[np.argsort(key)]))
    m = sph.shape[0]
    out["sphere_by_ray_order"] = {
        "as_drawn": round(m / _best(partial(rc._o3d_scene.cast_rays, sph), repeat) / 1e6, 2),
        "morton_sorted": round(
            m / _best(partial(rc._o3d_scene.cast_rays, morton), repeat) / 1e6, 2
        ),
    }
    return out


def _best(fn: Callable[[], Any], repeat: int) -> float:
    """Best wall time of ``repeat`` calls."""
    return min(_timed(fn)[0] for _ in range(repeat))


def _timed(fn: Callable[[], Any]) -> tuple[float, float]:
    """(wall s, process CPU s over all threads) of one call. On a shared machine the CPU time
    says what the work costs, the wall time what this run happened to get."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def _camera_rays(width: int, height: int) -> np.ndarray:
    """Pixel rays of a 70 deg x 43 deg camera looking along map +x (x forward)."""
    from anomap.core.camera import PinholeCamera

    cam = PinholeCamera.from_fov(width, height, hfov_deg=70.0, vfov_deg=43.0)
    u, v = np.meshgrid(np.arange(float(width)), np.arange(float(height)))
    rays, _ = cam.unproject(np.stack([u.ravel(), v.ravel()], 1))
    from anomap.sim._vec import rotate_rows

    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    return rotate_rows(rays, R)  # not rays @ R.T: BLAS (see sim/_vec.py)


def _moller_trumbore(
    o: np.ndarray, d: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray
) -> float:
    """Nearest hit distance of one ray over all triangles (numpy over the triangles)."""
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - v0
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        w = np.einsum("ij,j->i", q, d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 1e-9)
    return float(t[ok].min()) if ok.any() else float("inf")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rays", type=int, default=2_000_000, help="incoherent rays per cast")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--naive-rays", type=int, default=100)
    parser.add_argument("--nthreads", type=int, default=0, help="Embree threads (0: all)")
    parser.add_argument(
        "--quick", action="store_true", help="only the casts: no investigation, naive, renders"
    )
    args = parser.parse_args()

    import open3d as o3d

    from anomap.sim.raycast import SceneRaycaster
    from anomap.sim.scene import AcousticSource
    from anomap.sim.sensors import (
        A70,
        L515,
        L515_RGB,
        SORAMA_L642,
        VLP16,
        render_acoustic,
        render_depth,
        render_rgb,
        render_sweep,
        render_thermal,
    )

    scene = _scene()
    n_tri = sum(len(o.triangles) for o in scene.objects)
    t = time.perf_counter()
    rc = SceneRaycaster(scene, nthreads=args.nthreads)
    rc.cast(np.zeros(3), np.array([[1.0, 0.0, 0.0]]))  # Embree builds its BVH on first use
    build_s = time.perf_counter() - t
    origin = np.array([0.0, 0.0, 1.5])
    rng = np.random.default_rng(1)
    sphere = rng.normal(size=(args.rays, 3))
    cam = _camera_rays(1920, 1080)
    out: dict[str, Any] = {
        "machine": {
            "cpus": os.cpu_count(),
            "loadavg_1min_at_start": os.getloadavg()[0],
            "blas": _blas_info(),
        },
        "scene_triangles": n_tri,
        "scene_objects": len(scene.objects),
        "build_s": round(build_s, 3),
    }
    unrefined = SceneRaycaster(scene, nthreads=args.nthreads, refine=False)
    unrefined.cast(origin, sphere[:10])
    cast: dict[str, Any] = {}
    tensors: dict[str, Any] = {}
    for name, dirs in (("camera_1920x1080_coherent", cam), ("sphere_incoherent", sphere)):
        unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        rays32 = np.hstack([np.broadcast_to(origin - rc._offset, unit.shape), unit])
        tensor = o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays32, dtype=np.float32))
        tensors[name] = tensor
        fns: dict[str, Callable[[], Any]] = {
            "wrapper": partial(rc.cast, origin, dirs),
            "refine_off": partial(unrefined.cast, origin, dirs),
            "raw": partial(rc._o3d_scene.cast_rays, tensor, nthreads=args.nthreads),
            # what the colour camera casts (sensors/rgb.py): unit rays, no refinement
            "rgb_path": partial(rc.cast, origin, unit, unit=True, refine=False),
        }
        runs = _interleaved(fns, args.repeat)
        wall = {k: min(w for w, _ in v) for k, v in runs.items()}
        cast[name] = {
            "rays": len(dirs),
            "rays_per_s": round(len(dirs) / wall["wrapper"]),
            "rays_per_cpu_s": round(len(dirs) / min(c for _, c in runs["wrapper"])),
            "rays_per_s_refine_off": round(len(dirs) / wall["refine_off"]),
            "open3d_cast_rays_per_s": round(len(dirs) / wall["raw"]),
            "open3d_rays_per_cpu_s": round(len(dirs) / min(c for _, c in runs["raw"])),
            # the goal: the wrapper within 1.5x of raw Open3D on the same rays, same run
            "wrapper_over_raw": round(wall["wrapper"] / wall["raw"], 2),
            "wrapper_over_raw_cpu": round(
                min(c for _, c in runs["wrapper"]) / min(c for _, c in runs["raw"]), 2
            ),
            "goal_wrapper_over_raw": GOAL_RATIO,
            "rgb_path_rays_per_s": round(len(dirs) / wall["rgb_path"]),
            "rgb_path_over_raw": round(wall["rgb_path"] / wall["raw"], 2),
            "rgb_path_over_raw_cpu": round(
                min(c for _, c in runs["rgb_path"]) / min(c for _, c in runs["raw"]), 2
            ),
            "wrapper_overhead_ms": round(1e3 * (wall["wrapper"] - wall["raw"]), 1),
            "refine_cost_ms": round(1e3 * (wall["wrapper"] - wall["refine_off"]), 1),
        }
    out["cast"] = cast
    if args.quick:
        out["machine"]["loadavg_1min_at_end"] = os.getloadavg()[0]
        print(json.dumps(out, indent=2))
        return
    out["investigation"] = _investigate(rc, tensors, args.repeat)

    # The naive way: brute-force Möller–Trumbore in numpy over every triangle, one ray at a time.
    V = np.concatenate([o.vertices[o.triangles] for o in scene.objects])
    v0, e1, e2 = V[:, 0], V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]
    dirs = sphere[: args.naive_rays] / np.linalg.norm(
        sphere[: args.naive_rays], axis=1, keepdims=True
    )
    t = time.perf_counter()
    naive = np.array([_moller_trumbore(origin, d, v0, e1, e2) for d in dirs])
    naive_s = time.perf_counter() - t
    check = rc.cast(origin, dirs).range_m
    out["naive_numpy_moller_trumbore"] = {
        "rays": len(dirs),
        "rays_per_s": round(len(dirs) / naive_s, 1),
        "max_range_difference_m": float(np.max(np.abs(naive - check))),
        "speedup_of_cast": round(cast["sphere_incoherent"]["rays_per_s"] / (len(dirs) / naive_s)),
    }

    # One render of each sensor in the same scene (first call includes nothing extra: the BVH
    # is built above).
    scene = dataclasses.replace(scene, sources=(AcousticSource((5.0, 1.0, 1.2), 80.0),))
    T_cam = np.eye(4)
    T_cam[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    T_cam[:3, 3] = origin
    T_lidar = np.eye(4)
    T_lidar[:3, 3] = origin

    def lidar_pose(times: np.ndarray) -> np.ndarray:
        T = np.repeat(T_lidar[None], len(times), axis=0)
        T[:, 0, 3] += 1.0 * times
        return T

    renders: dict[str, Callable[[], Any]] = {
        "vlp16_sweep": lambda: render_sweep(
            rc, scene, VLP16, lidar_pose, 0.0, np.random.default_rng(0)
        ),
        "thermal_a70_640x480": lambda: render_thermal(
            rc, scene, A70.camera(), T_cam, A70, np.random.default_rng(0)
        ),
        "depth_l515_640x480": lambda: render_depth(
            rc, scene, L515.camera(), T_cam, L515, np.random.default_rng(0)
        ),
        "rgb_1920x1080": lambda: render_rgb(
            rc, scene, L515_RGB.camera(), T_cam, L515_RGB, np.random.default_rng(0)
        ),
        "acoustic_64x48": lambda: render_acoustic(
            rc, scene, SORAMA_L642.camera(), T_cam, SORAMA_L642, np.random.default_rng(0)
        ),
    }
    out["render_s"] = {name: round(_best(fn, args.repeat), 4) for name, fn in renders.items()}
    out["machine"]["loadavg_1min_at_end"] = os.getloadavg()[0]
    out["note"] = (
        "rays_per_s: best wall time on this machine as it was (see loadavg: other jobs share "
        "the cores); rays_per_cpu_s: rays per CPU-second, so 2 free cores give about twice it"
    )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
