"""Benchmark: 3-D quantification of labelled defects of known size (docs/quantify.md).

Charron et al. (Sec. 5.5.3, Table 9) measure distinct features in their maps with 2.7 % mean error
(0.9-5.4 %); IR-SfM (Sec. 4.2, Table 1) measures defect areas on a scaled model with
8.3 % mean error. The issue's goal: median area error <= 2 %, crack length error <= 3 %.

Simulated defects (anomap.quantify.synthetic): a plane patch sampled like a voxel-filtered LiDAR
map (square lattice at a random angle, 5-10 mm spacing, in-plane jitter up to 0.3 spacing,
1-2 mm range noise, random pose in space); rectangles and ellipses of 0.05-1 m (log-uniform)
with aspect 0.3-1, curved (smooth) and jagged (soffit-scene-like) cracks of 0.05-1 m and 2 mm
width, elliptical spalls 0.1-1 m, 15-60 mm deep. Each is measured by quantify_defects; beside
ours, the naive measures run in the same process: convex hull area without rim correction
(Charron et al. Sec. 3.3.2) and a crack's largest point-to-point distance (Charron et al. Sec. 5.4).

Soffit (Charron et al.'s garage and bridge as the simulator builds them, src/anomap/sim/scenes/
soffit.py): every soffit defect's neighbourhood is sampled directly (no simulated sensor): a
lattice in plan, heights by ray casting the deck mesh from below (Open3D), range noise; points
inside a spall's or delamination's outline, or within half the width plus half a spacing of a
crack's polyline, are labelled; measured against the scene's Defect truth (area_m2, depth_m,
extra["volume_m3"], length_m). Cracks on vertical faces are left out (the sampling is in plan).

    .venv/bin/python bench/bench_quantify.py [--n 60] [--seed 0] [--soffit-seeds 6]
prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np

from anomap.quantify import QuantifyConfig, quantify_defects
from anomap.quantify.area import convex_area_m2
from anomap.quantify.synthetic import (
    jagged_crack,
    label_crack,
    label_shape,
    label_spall,
    labelled_map,
    smooth_crack,
)

SEEDS = {
    "seed_003_feature_error_mean_pct": 2.7,
    "seed_003_feature_error_range_pct": [0.9, 5.4],
    "seed_002_area_error_mean_pct": 8.3,
    "goal_median_area_error_pct": 2.0,
    "goal_crack_length_error_pct": 3.0,
}


def _sampling(rng: np.random.Generator) -> dict[str, float]:
    s = float(rng.uniform(0.005, 0.010))
    return {
        "spacing_m": s,
        "jitter_m": float(rng.uniform(0.0, 0.3)) * s,
        "noise_m": float(rng.uniform(0.001, 0.002)),
    }


def _size(rng: np.random.Generator, lo: float = 0.05, hi: float = 1.0) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _stats(err: list[float]) -> dict[str, float]:
    a = np.abs(np.asarray(err))
    return {
        "median_abs_pct": round(float(np.median(a)), 3),
        "mean_abs_pct": round(float(np.mean(a)), 3),
        "p90_abs_pct": round(float(np.quantile(a, 0.9)), 3),
        "max_abs_pct": round(float(np.max(a)), 3),
        "median_signed_pct": round(float(np.median(err)), 3),
        "n": len(err),
    }


def _pct(v: float, truth: float) -> float:
    return 100.0 * (v / truth - 1.0)


def _inside(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(N,) bool: points of (N, 2) inside the (K, 2) polygon (even-odd rule)."""
    from skimage.measure import points_in_poly

    return np.asarray(points_in_poly(xy, poly), dtype=bool)


def _one(measured: list[Any], cls: str) -> Any:
    same = [m for m in measured if m.class_name == cls]
    return max(same, key=lambda m: m.n_points) if same else None


def run(n: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    cfg = QuantifyConfig()
    names = {1: "patch", 2: "spall", 3: "crack"}
    err: dict[str, list[float]] = {
        k: []
        for k in (
            "area",
            "area_raster",
            "area_naive_convex",
            "area_convex_corrected",
            "area_convex_half_spacing",
            "box_width",
            "box_length",
            "crack_length",
            "crack_length_smooth",
            "crack_length_jagged",
            "crack_naive_end_to_end",
            "spall_area",
            "spall_depth",
            "spall_volume",
        )
    }
    size: dict[str, list[float]] = {"area": [], "crack_length": []}
    raster_cfg = cfg.model_copy(update={"concave_method": "raster"})
    t0 = time.perf_counter()
    for k in range(n):
        # areas: rectangles and ellipses
        smp = _sampling(rng)
        a = _size(rng)
        b = a * float(rng.uniform(0.3, 1.0))
        m = labelled_map(rng, half_extent_m=0.6 * a + 0.15, **smp)
        kind = "rect" if k % 2 == 0 else "ellipse"
        ang = float(rng.uniform(0, math.pi))
        truth = label_shape(m, kind=kind, size_m=(a, b), angle_rad=ang)
        for c, key in ((cfg, "area"), (raster_cfg, "area_raster")):
            got = _one(quantify_defects(m.points, m.class_id, class_names=names, config=c), "patch")
            err[key].append(_pct(got.area_m2, truth) if got else -100.0)
        size["area"].append(a)
        if got is not None:
            uv = m.uv[m.class_id == 1]
            err["area_naive_convex"].append(_pct(convex_area_m2(uv), truth))
            err["area_convex_corrected"].append(_pct(got.convex_area_m2, truth))
            half = convex_area_m2(got_uv := m.uv[m.class_id == 1], rim_m=0.5 * got.spacing_m)
            err["area_convex_half_spacing"].append(_pct(half, truth) if got_uv.size else -100.0)
            if kind == "rect":
                err["box_width"].append(_pct(got.box_width_m, min(a, b)))
                err["box_length"].append(_pct(got.box_length_m, max(a, b)))

        # cracks: smooth and jagged, 2 mm wide
        smp = _sampling(rng)
        length = _size(rng)
        line = smooth_crack(rng, length) if k % 2 == 0 else jagged_crack(rng, length)
        lo, hi = line.min(axis=0), line.max(axis=0)
        half = float(np.max(np.abs(np.concatenate([lo, hi])))) + 0.1
        m = labelled_map(rng, half_extent_m=half, **smp)
        truth = label_crack(m, line, width_m=0.002, spacing_m=smp["spacing_m"], class_value=3)
        got = _one(quantify_defects(m.points, m.class_id, class_names=names, config=cfg), "crack")
        e = _pct(got.length_m, truth) if got and got.length_m else -100.0
        err["crack_length"].append(e)
        size["crack_length"].append(length)
        err["crack_length_smooth" if k % 2 == 0 else "crack_length_jagged"].append(e)
        err["crack_naive_end_to_end"].append(_pct(got.max_extent_m, truth) if got else -100.0)

        # spalls
        smp = _sampling(rng)
        a = _size(rng, 0.1, 1.0)
        b = a * float(rng.uniform(0.5, 1.0))
        depth = float(rng.uniform(0.015, 0.06))
        m = labelled_map(rng, half_extent_m=0.6 * a + 0.2, **smp)
        area, volume = label_spall(
            m,
            rng,
            axes_m=(a, b),
            depth_m=depth,
            edge_fraction=0.3,
            angle_rad=float(rng.uniform(0, math.pi)),
            noise_m=smp["noise_m"],
        )
        got = _one(quantify_defects(m.points, m.class_id, class_names=names, config=cfg), "spall")
        err["spall_area"].append(_pct(got.area_m2, area) if got else -100.0)
        err["spall_depth"].append(_pct(got.depth_m or 0.0, depth) if got else -100.0)
        err["spall_volume"].append(_pct(got.volume_m3 or 0.0, volume) if got else -100.0)
    wall = time.perf_counter() - t0
    return {
        "benchmark": "quantify",
        "n_per_kind": n,
        "seed": seed,
        "ours": {
            "area_concave_count": _stats(err["area"]),
            "crack_length_skeleton": _stats(err["crack_length"]),
            "crack_length_smooth": _stats(err["crack_length_smooth"]),
            "crack_length_jagged": _stats(err["crack_length_jagged"]),
            "convex_area_rim_corrected": _stats(err["area_convex_corrected"]),
            "convex_area_grown_half_spacing": _stats(err["area_convex_half_spacing"]),
            "concave_area_raster_rim_corrected": _stats(err["area_raster"]),
            "box_width_rect": _stats(err["box_width"]),
            "box_length_rect": _stats(err["box_length"]),
            "spall_area": _stats(err["spall_area"]),
            "spall_depth": _stats(err["spall_depth"]),
            "spall_volume": _stats(err["spall_volume"]),
        },
        "by_size": {
            key: {
                label: _stats([e for e, z in zip(err[key], size[key], strict=True) if pick(z)])
                for label, pick in (
                    ("under_0.15m", lambda z: z < 0.15),
                    ("0.15m_and_over", lambda z: z >= 0.15),
                )
            }
            for key in size
        },
        "naive": {
            "area_convex_hull_uncorrected": _stats(err["area_naive_convex"]),
            "crack_end_to_end": _stats(err["crack_naive_end_to_end"]),
        },
        "seeds": SEEDS,
        "wall_s": round(wall, 2),
    }


def _soffit(n_seeds: int, seed: int) -> dict[str, Any]:
    import open3d as o3d

    from anomap.quantify.synthetic import lattice, polyline_distance
    from anomap.sim.scenes import soffit

    rng = np.random.default_rng([seed, 3])
    cfg = QuantifyConfig()
    names = {1: "spall", 2: "delamination", 3: "crack"}
    err: dict[str, list[float]] = {
        k: []
        for k in (
            "spall_area",
            "spall_depth",
            "spall_volume",
            "delamination_area",
            "crack_length",
            "crack_naive_end_to_end",
            "area_naive_convex",
        )
    }
    for k in range(n_seeds):
        for structure in ("garage", "bridge"):
            scene = soffit.build(seed=k, params={"structure": structure})
            deck = next(o for o in scene.objects if o.name == "deck")
            rc = o3d.t.geometry.RaycastingScene()
            rc.add_triangles(
                o3d.core.Tensor(deck.vertices.astype(np.float32)),
                o3d.core.Tensor(deck.triangles.astype(np.uint32)),
            )
            for d in scene.defects:
                if d.extra.get("surface") != "soffit":
                    continue
                smp = _sampling(rng)
                sp = smp["spacing_m"]
                outline = np.asarray(d.outline)
                H = (
                    float(np.median(outline[:, 2]))
                    if d.kind == "crack"
                    else float(d.extra["center_m"][2])
                )
                lo, hi = outline[:, :2].min(axis=0) - 0.15, outline[:, :2].max(axis=0) + 0.15
                xy = lattice(rng, lo, hi, spacing_m=sp, jitter_m=smp["jitter_m"])
                rays = np.concatenate(
                    [xy, np.full((len(xy), 1), H - 1.0), np.tile([0.0, 0.0, 1.0], (len(xy), 1))],
                    axis=1,
                ).astype(np.float32)
                t = rc.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
                ok = np.isfinite(t)
                xy, z = xy[ok], H - 1.0 + t[ok] + rng.normal(0.0, smp["noise_m"], int(ok.sum()))
                pts = np.concatenate([xy, z[:, None]], axis=1)
                cid = np.zeros(len(pts), dtype=np.int64)
                if d.kind == "crack":
                    near = polyline_distance(xy, outline[:, :2]) <= 0.5 * (d.width_m or 0) + sp / 2
                    cid[near] = 3
                else:
                    cid[_inside(xy, outline[:, :2])] = 1 if d.kind == "spall" else 2
                got = quantify_defects(pts, cid, class_names=names, config=cfg)
                m = max(got, key=lambda g: g.n_points) if got else None
                if d.kind == "crack":
                    truth = float(d.length_m or 0.0)
                    err["crack_length"].append(_pct(m.length_m or 0.0, truth) if m else -100.0)
                    err["crack_naive_end_to_end"].append(
                        _pct(m.max_extent_m, truth) if m else -100.0
                    )
                    continue
                area = float(d.area_m2 or 0.0)
                err[f"{d.kind}_area"].append(_pct(m.area_m2, area) if m else -100.0)
                err["area_naive_convex"].append(
                    _pct(convex_area_m2(xy[cid > 0]), area) if m else -100.0
                )
                if d.kind == "spall":
                    depth = (m.depth_m or 0.0) if m else 0.0
                    volume = (m.volume_m3 or 0.0) if m else 0.0
                    err["spall_depth"].append(_pct(depth, float(d.depth_m or 0)))
                    err["spall_volume"].append(_pct(volume, float(d.extra["volume_m3"])))
    return {k: _stats(v) for k, v in err.items() if v}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=60, help="defects of each kind")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--soffit-seeds", type=int, default=6, help="soffit scenes per structure")
    args = ap.parse_args()
    out = run(args.n, args.seed)
    if args.soffit_seeds > 0:
        t0 = time.perf_counter()
        out["soffit_scene"] = _soffit(args.soffit_seeds, args.seed)
        out["soffit_scene"]["wall_s"] = round(time.perf_counter() - t0, 2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
