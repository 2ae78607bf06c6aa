"""Whole-site change maps between two aligned point clouds: C2C and M3C2.

STF-Inspector (Sec. 1) names the two point-cloud comparisons that structural change analysis uses
once two clouds are aligned by ICP (Jafari et al. [38], Graves et al. [39]): Cloud-to-Cloud
(C2C) and the Multiscale Model to Model Cloud Comparison (M3C2, Lague, Brodu & Leroux 2013,
ISPRS J. 82:10–26). The seed itself compares object point clouds (Eq. 8, the other helper's
``change`` features); these maps are the site-wide view: every point of the new inspection with
how far it is from the baseline.

- **C2C** (as CloudCompare's C2C without a local model): for each compared point, the distance
  to its nearest reference point (scipy ``cKDTree``). Unsigned; it sees new and removed objects
  (a foreign object is far from everything of the baseline) but also reads point spacing and
  noise as change, and it underestimates a displacement along a surface.
- **M3C2** (py4dgeo's implementation of Lague et al. 2013): at each core point, a normal from the
  reference cloud fitted at the *normal scale* D (the most planar of the given scales, Lague
  Sec. 3.1); both clouds' points inside a cylinder of diameter d (the *projection scale*) along
  that normal, up to ``max_depth_m`` either side, are projected on it; the distance is the
  difference of their mean positions, signed along the normal (oriented toward
  ``orientation``), and the 95 % *level of detection* is
  ``LoD95 = 1.96 (sqrt(σ1²/n1 + σ2²/n2) + reg)`` (Lague Eq. 1), with σ the spreads of the
  projected positions, n their counts and ``reg`` the registration error. A change is
  *significant* where ``|d| > LoD95``. Where either cloud has no points in the cylinder (a new
  object, a hole) M3C2 is NaN and C2C is what tells.

Lague's scales D and d are diameters (as in CloudCompare's dialog); py4dgeo takes radii, so the
halves are passed.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.pointcloud import PointCloud
from anomap.errors import InputError
from anomap.io.pointcloud import write_point_cloud

FloatArray = NDArray[np.float64]

#: Lague et al. 2013 Eq. 1: 95 % confidence, normal approximation.
LOD95_Z = 1.96


@dataclass(frozen=True, slots=True)
class M3C2Result:
    """M3C2 at K core points (Lague et al. 2013).

    distance_m: (K,) signed distance along the normal, NaN where a cylinder was empty;
    lod_m: (K,) 95 % level of detection; significant: (K,) bool, |distance| > lod;
    normals: (K, 3) unit normals used; spread1_m, spread2_m: (K,) standard deviations of the
    projected positions; n1, n2: (K,) points of each cloud in the cylinder.
    """

    distance_m: FloatArray
    lod_m: FloatArray
    significant: NDArray[np.bool_]
    normals: FloatArray
    spread1_m: FloatArray
    spread2_m: FloatArray
    n1: NDArray[np.int64]
    n2: NDArray[np.int64]


def _xyz(points: ArrayLike, name: str) -> FloatArray:
    arr = np.ascontiguousarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        msg = f"{name} must be an (N, 3) array of points, got shape {arr.shape}"
        raise InputError(msg)
    if len(arr) == 0:
        msg = f"{name} has no points; a change map needs both clouds"
        raise InputError(msg)
    if not np.isfinite(arr).all():
        msg = f"{name} has NaN or infinite coordinates; drop them before comparing"
        raise InputError(msg)
    return arr


def c2c_distances(
    reference: ArrayLike,
    compared: ArrayLike,
    *,
    max_distance_m: float = np.inf,
    workers: int = 1,
) -> FloatArray:
    """Cloud-to-cloud distance (CloudCompare C2C, no local model).

    reference: (N, 3) float64, m; compared: (M, 3) float64, m, the same frame.
    Returns (M,) float64: each compared point's distance to its nearest reference point, m;
    ``inf`` beyond ``max_distance_m`` (a bound that makes the search faster).
    """
    from scipy.spatial import cKDTree

    ref = _xyz(reference, "the reference cloud")
    cmp_ = _xyz(compared, "the compared cloud")
    tree = cKDTree(ref)
    dist, _ = tree.query(cmp_, k=1, distance_upper_bound=max_distance_m, workers=workers)
    return np.asarray(dist, dtype=np.float64)


def m3c2_distances(
    reference: ArrayLike,
    compared: ArrayLike,
    corepoints: ArrayLike,
    *,
    normal_scales_m: Sequence[float],
    projection_scale_m: float,
    max_depth_m: float,
    registration_error_m: float = 0.0,
    orientation: Sequence[float] = (0.0, 0.0, 1.0),
) -> M3C2Result:
    """M3C2 distances at ``corepoints`` from ``reference`` (epoch 1) to ``compared`` (epoch 2).

    reference: (N, 3), compared: (M, 3), corepoints: (K, 3) float64, m, one frame (aligned).
    normal_scales_m: normal scale(s) D, diameters, m; with several, each core point takes the
        most planar (Lague Sec. 3.1; Lague suggests D ≥ 20–25 × the roughness).
    projection_scale_m: cylinder diameter d, m (enough points on each side: n ≥ 5 or so).
    max_depth_m: cylinder half length along the normal, m (larger than any change sought).
    registration_error_m: the alignment's error, added to the LoD (Lague Eq. 1).
    orientation: normals are flipped to point toward this direction (the sign of distances).
    """
    import py4dgeo

    ref = _xyz(reference, "the reference cloud")
    cmp_ = _xyz(compared, "the compared cloud")
    core = _xyz(corepoints, "the core points")
    scales = [float(s) for s in normal_scales_m]
    if not scales or min(scales) <= 0 or projection_scale_m <= 0 or max_depth_m <= 0:
        msg = (
            f"M3C2 scales must be > 0 (normal scales {scales}, projection scale "
            f"{projection_scale_m}, max depth {max_depth_m}); see docs/change-data.md"
        )
        raise InputError(msg)
    # py4dgeo logs every tree it builds at INFO; library code stays quiet
    logger = logging.getLogger("py4dgeo")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        epoch1, epoch2 = py4dgeo.Epoch(ref), py4dgeo.Epoch(cmp_)
        algorithm = py4dgeo.M3C2(
            epochs=(epoch1, epoch2),
            corepoints=core,
            normal_radii=[s / 2.0 for s in scales],
            cyl_radius=projection_scale_m / 2.0,
            max_distance=float(max_depth_m),
            registration_error=float(registration_error_m),
            orientation_vector=np.asarray(orientation, dtype=np.float64),
        )
        distances, uncertainties = algorithm.run()
        normals = np.asarray(algorithm.directions(), dtype=np.float64)
    finally:
        logger.setLevel(level)
    d = np.asarray(distances, dtype=np.float64)
    lod = np.asarray(uncertainties["lodetection"], dtype=np.float64)
    significant = np.isfinite(d) & np.isfinite(lod) & (np.abs(d) > lod)
    if normals.shape[0] == 1 and len(core) > 1:
        normals = np.repeat(normals, len(core), axis=0)
    return M3C2Result(
        d,
        lod,
        significant,
        normals,
        np.asarray(uncertainties["spread1"], dtype=np.float64),
        np.asarray(uncertainties["spread2"], dtype=np.float64),
        np.asarray(uncertainties["num_samples1"], dtype=np.int64),
        np.asarray(uncertainties["num_samples2"], dtype=np.int64),
    )


def voxel_corepoints(points: ArrayLike, *, spacing_m: float) -> FloatArray:
    """(K, 3): the point nearest each occupied voxel's mean, one per ``spacing_m`` voxel — core
    points at an even spacing (Lague Sec. 3: M3C2 needs no computation at every point)."""
    pts = _xyz(points, "the cloud")
    if spacing_m <= 0:
        return pts
    keys = np.floor(pts / spacing_m).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    sums = np.zeros((len(first), 3))
    np.add.at(sums, inverse, pts)
    means = sums / np.bincount(inverse)[:, None]
    # the real point closest to its voxel's mean (a core point on the surface)
    d2 = np.sum((pts - means[inverse]) ** 2, axis=1)
    order = np.lexsort((d2, inverse))
    starts = np.searchsorted(inverse[order], np.arange(len(first)))
    return np.asarray(pts[order[starts]])


def site_change_map(
    reference: PointCloud,
    compared: PointCloud,
    *,
    normal_scales_m: Sequence[float] = (0.10, 0.20, 0.40),
    projection_scale_m: float = 0.10,
    max_depth_m: float = 0.25,
    registration_error_m: float = 0.0,
    core_spacing_m: float = 0.0,
    orientation: Sequence[float] = (0.0, 0.0, 1.0),
    workers: int = 1,
) -> PointCloud:
    """The change map of ``compared`` against ``reference`` (both aligned, map frame).

    Returns a PointCloud at the core points (every compared point, or one per
    ``core_spacing_m`` voxel) with the compared cloud's positions and fields
    ``c2c_m`` (float64, m), ``m3c2_m`` (float64, m, NaN where undefined), ``m3c2_lod_m``
    (float64, m), ``significant`` (uint8 0/1), ``m3c2_n1``/``m3c2_n2`` (int32) and
    ``normal`` (N, 3 float32). Defaults suit an indoor RGB-D/LiDAR map with ~1 cm points
    and millimetre-to-centimetre noise: D 10–40 cm, d 10 cm, ±25 cm search.
    """
    core = voxel_corepoints(compared.positions, spacing_m=core_spacing_m)
    c2c = c2c_distances(reference.positions, core, workers=workers)
    m3c2 = m3c2_distances(
        reference.positions,
        compared.positions,
        core,
        normal_scales_m=normal_scales_m,
        projection_scale_m=projection_scale_m,
        max_depth_m=max_depth_m,
        registration_error_m=registration_error_m,
        orientation=orientation,
    )
    return PointCloud(
        core,
        {
            "c2c_m": c2c,
            "m3c2_m": m3c2.distance_m,
            "m3c2_lod_m": m3c2.lod_m,
            "significant": m3c2.significant.astype(np.uint8),
            "m3c2_n1": m3c2.n1.astype(np.int32),
            "m3c2_n2": m3c2.n2.astype(np.int32),
            "normal": m3c2.normals.astype(np.float32),
        },
    )


def change_map_summary(cloud: PointCloud) -> dict[str, Any]:
    """Counts and robust statistics of a change map (what a report prints)."""
    m3c2 = np.asarray(cloud.fields["m3c2_m"], dtype=np.float64)
    sig = np.asarray(cloud.fields["significant"]).astype(bool)
    c2c = np.asarray(cloud.fields["c2c_m"], dtype=np.float64)
    finite = np.isfinite(m3c2)
    return {
        "points": len(cloud),
        "m3c2_defined": int(finite.sum()),
        "significant": int(sig.sum()),
        "significant_fraction": float(sig.sum() / max(int(finite.sum()), 1)),
        "m3c2_median_abs_m": float(np.median(np.abs(m3c2[finite]))) if finite.any() else None,
        "c2c_p95_m": float(np.percentile(c2c[np.isfinite(c2c)], 95)) if len(c2c) else None,
    }


def write_change_map(path: Path | str, cloud: PointCloud) -> Path:
    """Write a change map as binary PLY (scalar fields CloudCompare shows as scalar fields)."""
    return write_point_cloud(path, cloud)


__all__ = [
    "M3C2Result",
    "c2c_distances",
    "change_map_summary",
    "m3c2_distances",
    "site_change_map",
    "voxel_corepoints",
    "write_change_map",
]
