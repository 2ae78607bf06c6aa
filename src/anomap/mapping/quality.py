"""Map quality without ground truth: surface thickness of the largest planes and surface density.

Charron et al.'s SLAM-centric inspection (Sec. 5.5.1, Table 7) measures a map by two numbers:

- *Point-to-plane* ("surface thickness", proposed there): "extracts the top horizontal and
  vertical planes using geometric and clustering constraints, filters outliers, and then
  computes the average distance of inlier points to their respective planes"; noise and drift
  make surfaces thick, so lower is better (3.6-6.2 cm in Table 7).
- *Density* (CloudCompare's): "iterating over all points and calculating the number of
  neighbors found within a fixed search radius and dividing by the area", in points per cm^2;
  higher is better (0.30-0.54 pt/cm^2 in Table 7).

The seed gives no parameter values (how many planes, thresholds, radius); the defaults below are
ours and say so. How each step is made concrete:

1. planes: Open3D ``segment_plane`` (RANSAC) on the points not yet taken (a random subset of
   at most 20000 of them), largest first; a plane is refitted by least squares and takes every
   point within ``band_m`` of it (the "points near the plane": the band is wide so that a
   blurred surface is measured, not clipped);
2. geometric constraint: keep the plane only when it is horizontal or vertical (normal within
   ``orientation_tolerance_deg`` of ``up`` or of the horizontal);
3. clustering constraint: keep the largest connected patch of the band (8-connected cells of
   ``cluster_cell_m`` on the plane; written here, a 2D image labelling, because DBSCAN on a
   million-point floor costs minutes and the plane is already known);
4. outlier filter: drop points further than ``outlier_sigmas`` robust standard deviations
   (1.4826 x MAD) from the refitted plane, refit, repeat;
5. thickness: the mean of |point-to-plane distance| over the inliers of all kept planes (the
   seed's number), with RMS and percentiles beside it, and per plane.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from anomap.errors import InputError

FloatArray = NDArray[np.float64]

PlaneOrientation = Literal["horizontal", "vertical", "oblique"]

RANSAC_MAX_POINTS = 20_000
"""The RANSAC plane search runs on a random subset of at most this many of the remaining
points: it only has to find the plane, the least-squares refit and the band use them all."""


class QualityConfig(BaseModel):
    """Settings of :func:`map_quality` (Charron et al., Sec. 5.5.1; the paper gives no values, all
    defaults here are ours)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    planes: Annotated[int, Field(ge=1)] = 6
    """How many of the largest accepted planes to measure ("the top horizontal and vertical
    planes"; the seed's Fig. 20 shows floor, soffit and walls of a garage)."""
    orientations: Literal["horizontal_vertical", "any"] = "horizontal_vertical"
    """Geometric constraint: accept only horizontal and vertical planes (Charron et al.), or any."""
    orientation_tolerance_deg: Annotated[float, Field(gt=0, lt=45)] = 10.0
    """How far a normal may lean from ``up`` (horizontal plane) or from the horizontal
    (vertical plane)."""
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """The map's up direction (REP 103: +z)."""
    ransac_distance_m: Annotated[float, Field(gt=0)] = 0.05
    """Inlier distance of the RANSAC plane search (only finds the plane; the band measures it)."""
    ransac_iterations: Annotated[int, Field(ge=10)] = 1000
    """RANSAC iterations per plane."""
    band_m: Annotated[float, Field(gt=0)] = 0.15
    """Points within this distance of a plane are its surface; wide enough that a surface
    blurred by drift (Table 7: 4-6 cm mean distance) is measured rather than clipped."""
    cluster_cell_m: Annotated[float, Field(gt=0)] = 0.1
    """Cell of the connectivity grid on the plane: gaps wider than this split patches."""
    outlier_sigmas: Annotated[float, Field(gt=0)] = 3.0
    """Points beyond this many robust standard deviations (1.4826 MAD) from the plane are
    outliers (objects on the surface, a wall meeting the floor)."""
    min_plane_points: Annotated[int, Field(ge=3)] = 500
    """A plane needs at least this many inliers to be measured."""
    max_attempts: Annotated[int, Field(ge=1)] = 30
    """Most RANSAC planes tried (rejected ones included) before stopping."""
    max_points: Annotated[int, Field(ge=1000)] = 1_000_000
    """Larger maps are measured on a random subset of this many points (a random subset has
    the same distance distribution)."""
    density_radius_m: Annotated[float, Field(gt=0)] = 0.05
    """Search radius of the surface density (CloudCompare's "Local radius")."""
    density_max_queries: Annotated[int, Field(ge=1)] = 100_000
    """Density is evaluated at a random subset of this many points (neighbours are counted in
    the whole cloud)."""
    seed: int = 0
    """Random seed of the subsets and of RANSAC."""


def _stats(distances: FloatArray) -> dict[str, float]:
    a = np.abs(distances)
    return {
        "mean_m": float(a.mean()),
        "rms_m": float(np.sqrt(np.mean(a**2))),
        "p50_m": float(np.percentile(a, 50)),
        "p90_m": float(np.percentile(a, 90)),
        "p95_m": float(np.percentile(a, 95)),
    }


@dataclass(frozen=True, slots=True)
class PlaneThickness:
    """One measured plane: ``normal . p + offset_m = 0`` (unit normal) and the distribution of
    |point-to-plane distance| of its inliers (``mean_m`` is Charron et al.'s surface thickness)."""

    normal: tuple[float, float, float]
    offset_m: float
    orientation: PlaneOrientation
    points: int
    mean_m: float
    rms_m: float
    p50_m: float
    p90_m: float
    p95_m: float

    def to_json(self) -> dict[str, Any]:
        return {
            "normal": list(self.normal),
            "offset_m": self.offset_m,
            "orientation": self.orientation,
            "points": self.points,
            "mean_m": self.mean_m,
            "rms_m": self.rms_m,
            "p50_m": self.p50_m,
            "p90_m": self.p90_m,
            "p95_m": self.p95_m,
        }


@dataclass(frozen=True, slots=True)
class SurfaceThickness:
    """Surface thickness over the inliers of all measured planes together (Charron et al.,
    Sec. 5.5.1: "the average distance of inlier points to their respective planes" is
    ``mean_m``)."""

    mean_m: float
    rms_m: float
    p50_m: float
    p90_m: float
    p95_m: float
    points: int
    planes: tuple[PlaneThickness, ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "mean_m": self.mean_m,
            "mean_cm": self.mean_m * 100,
            "rms_m": self.rms_m,
            "p50_m": self.p50_m,
            "p90_m": self.p90_m,
            "p95_m": self.p95_m,
            "points": self.points,
            "planes": [p.to_json() for p in self.planes],
        }


@dataclass(frozen=True, slots=True)
class SurfaceDensity:
    """CloudCompare's surface density: neighbours within ``radius_m`` (the point included)
    divided by pi r^2, per query point, in points per cm^2 (Charron et al., Table 7)."""

    mean_pt_cm2: float
    median_pt_cm2: float
    p05_pt_cm2: float
    p95_pt_cm2: float
    radius_m: float
    queries: int

    def to_json(self) -> dict[str, Any]:
        return {
            "mean_pt_cm2": self.mean_pt_cm2,
            "median_pt_cm2": self.median_pt_cm2,
            "p05_pt_cm2": self.p05_pt_cm2,
            "p95_pt_cm2": self.p95_pt_cm2,
            "radius_m": self.radius_m,
            "queries": self.queries,
        }


@dataclass(frozen=True, slots=True)
class MapQuality:
    """Charron et al.'s two map-quality numbers: thinner surfaces and denser points are better."""

    thickness: SurfaceThickness
    density: SurfaceDensity
    points: int

    def to_json(self) -> dict[str, Any]:
        return {
            "points": self.points,
            "surface_thickness": self.thickness.to_json(),
            "surface_density": self.density.to_json(),
        }


# --- kernels -------------------------------------------------------------------------------------


def _check_points(points: FloatArray, name: str = "points") -> FloatArray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        msg = f"{name} must have shape (N, 3), got {p.shape}"
        raise InputError(msg)
    out: FloatArray = p[np.isfinite(p).all(axis=1)]
    return out


def fit_plane(points: FloatArray) -> tuple[FloatArray, float]:
    """Least-squares plane of (N, 3) points, N >= 3: unit normal (3,) and offset with
    ``normal . p + offset = 0`` (the smallest singular vector of the centred points)."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    normal = vt[-1]
    return normal, float(-normal @ centroid)


def plane_orientation(
    normal: FloatArray, *, up: FloatArray, tolerance_deg: float
) -> PlaneOrientation:
    """``horizontal`` when the normal is within ``tolerance_deg`` of ``up`` (either sign),
    ``vertical`` when it is within ``tolerance_deg`` of the horizontal, else ``oblique``."""
    u = np.asarray(up, dtype=np.float64)
    cos_up = abs(float(normal @ u)) / float(np.linalg.norm(u) * np.linalg.norm(normal))
    tilt_deg = float(np.degrees(np.arccos(min(cos_up, 1.0))))
    if tilt_deg <= tolerance_deg:
        return "horizontal"
    if tilt_deg >= 90.0 - tolerance_deg:
        return "vertical"
    return "oblique"


def largest_patch(points: FloatArray, normal: FloatArray, *, cell_m: float) -> NDArray[np.bool_]:
    """The points of the largest connected patch of a plane's band: (N, 3) -> (N,) bool.

    Points are projected onto the plane, binned into cells of ``cell_m`` and the occupied
    cells labelled 8-connected (scipy.ndimage.label); the component holding most points wins.
    """
    from scipy import ndimage

    if points.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    # an orthonormal basis (e1, e2) of the plane
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    uv = np.stack([points @ e1, points @ e2], axis=1)
    cells = np.floor((uv - uv.min(axis=0)) / cell_m).astype(np.int64)
    shape = tuple(int(s) for s in cells.max(axis=0) + 1)
    occupied = np.zeros(shape, dtype=bool)
    occupied[cells[:, 0], cells[:, 1]] = True
    labels, count = ndimage.label(occupied, structure=np.ones((3, 3), dtype=bool))
    point_labels = labels[cells[:, 0], cells[:, 1]]
    if count <= 1:
        return np.ones(points.shape[0], dtype=bool)
    best = int(np.argmax(np.bincount(point_labels)[1:])) + 1
    return np.asarray(point_labels == best)


def robust_plane_inliers(
    points: FloatArray, *, sigmas: float = 3.0, rounds: int = 3
) -> tuple[NDArray[np.bool_], FloatArray, float]:
    """Refit a plane while dropping points beyond ``sigmas`` robust standard deviations.

    points: (N, 3), N >= 3. Each round fits by least squares, takes the signed distances d,
    and keeps ``|d - median(d)| <= sigmas * 1.4826 * MAD(d)``. Returns the inlier mask (N,),
    the unit normal (3,) and the offset of the final fit.
    """
    keep = np.ones(points.shape[0], dtype=bool)
    normal, offset = fit_plane(points)
    for _ in range(rounds):
        d = points @ normal + offset
        med = float(np.median(d[keep]))
        mad = float(np.median(np.abs(d[keep] - med)))
        new_keep = np.abs(d - med) <= sigmas * 1.4826 * mad if mad > 0 else keep
        if int(new_keep.sum()) < 3 or bool(np.array_equal(new_keep, keep)):
            break
        keep = new_keep
        normal, offset = fit_plane(points[keep])
    return keep, normal, offset


def surface_thickness(
    points: FloatArray,
    *,
    planes: int = 6,
    orientations: Literal["horizontal_vertical", "any"] = "horizontal_vertical",
    orientation_tolerance_deg: float = 10.0,
    up: tuple[float, float, float] = (0.0, 0.0, 1.0),
    ransac_distance_m: float = 0.05,
    ransac_iterations: int = 1000,
    band_m: float = 0.15,
    cluster_cell_m: float = 0.1,
    outlier_sigmas: float = 3.0,
    min_plane_points: int = 500,
    max_attempts: int = 30,
    seed: int = 0,
) -> SurfaceThickness:
    """Charron et al.'s point-to-plane map-quality metric (Sec. 5.5.1) on ``points: (N, 3)``,
    map frame.

    Finds up to ``planes`` of the largest horizontal/vertical planes (see the module docstring
    for the steps) and returns the distribution of |point-to-plane distance| of their inliers.
    Raises InputError when no plane of ``min_plane_points`` is found.
    """
    import open3d as o3d

    p = _check_points(points)
    up_v = np.asarray(up, dtype=np.float64)
    remaining = np.arange(p.shape[0])
    measured: list[tuple[PlaneThickness, FloatArray]] = []
    rng = np.random.default_rng(seed)
    o3d.utility.random.seed(seed)
    for _ in range(max_attempts):
        if len(measured) >= planes or remaining.size < max(min_plane_points, 3):
            break
        search = remaining
        if search.size > RANSAC_MAX_POINTS:
            search = rng.choice(remaining, RANSAC_MAX_POINTS, replace=False)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p[search]))
        _, ransac_idx = cloud.segment_plane(
            distance_threshold=ransac_distance_m, ransac_n=3, num_iterations=ransac_iterations
        )
        if len(ransac_idx) < 3:
            break
        # refit on the RANSAC inliers, then take the band of points near the plane
        normal, offset = fit_plane(p[search[np.asarray(ransac_idx)]])
        in_band = np.abs(p[remaining] @ normal + offset) <= band_m
        band = remaining[in_band]
        remaining = remaining[~in_band]
        kind = plane_orientation(normal, up=up_v, tolerance_deg=orientation_tolerance_deg)
        if orientations == "horizontal_vertical" and kind == "oblique":
            continue
        if band.size < min_plane_points:
            continue
        # clustering constraint: the largest connected patch; then the robust outlier filter
        patch = band[largest_patch(p[band], normal, cell_m=cluster_cell_m)]
        if patch.size < min_plane_points:
            continue
        keep, normal, offset = robust_plane_inliers(p[patch], sigmas=outlier_sigmas)
        if int(keep.sum()) < min_plane_points:
            continue
        d = p[patch[keep]] @ normal + offset
        kind = plane_orientation(normal, up=up_v, tolerance_deg=orientation_tolerance_deg)
        stats = _stats(d)
        plane = PlaneThickness(
            normal=(float(normal[0]), float(normal[1]), float(normal[2])),
            offset_m=offset,
            orientation=kind,
            points=int(d.size),
            **stats,
        )
        measured.append((plane, d))
    if not measured:
        msg = (
            f"no horizontal or vertical plane of at least {min_plane_points} points found in "
            f"{p.shape[0]} points; the map has no large planar surfaces to measure, or lower "
            "min_plane_points / set orientations: any"
        )
        raise InputError(msg)
    pooled = np.concatenate([d for _, d in measured])
    return SurfaceThickness(
        points=int(pooled.size), planes=tuple(pl for pl, _ in measured), **_stats(pooled)
    )


def surface_density(
    points: FloatArray, *, radius_m: float = 0.05, max_queries: int = 100_000, seed: int = 0
) -> SurfaceDensity:
    """CloudCompare's "surface density" on ``points: (N, 3)`` (Charron et al., Table 7).

    Per query point: the number of points within ``radius_m`` (the point itself included, as
    CloudCompare's octree search counts it) divided by pi r^2, with r in cm: points per cm^2.
    Queries are a random subset of at most ``max_queries`` points; neighbours come from all.
    """
    from scipy.spatial import cKDTree

    p = _check_points(points)
    if p.shape[0] == 0:
        msg = "surface density needs at least one finite point; the map is empty"
        raise InputError(msg)
    rng = np.random.default_rng(seed)
    queries = p if p.shape[0] <= max_queries else p[rng.choice(p.shape[0], max_queries, False)]
    counts = np.asarray(cKDTree(p).query_ball_point(queries, r=radius_m, return_length=True))
    density = counts / (np.pi * (radius_m * 100.0) ** 2)
    return SurfaceDensity(
        mean_pt_cm2=float(density.mean()),
        median_pt_cm2=float(np.median(density)),
        p05_pt_cm2=float(np.percentile(density, 5)),
        p95_pt_cm2=float(np.percentile(density, 95)),
        radius_m=radius_m,
        queries=int(queries.shape[0]),
    )


# --- orchestration -------------------------------------------------------------------------------


def map_quality(points: FloatArray, *, config: QualityConfig = QualityConfig()) -> MapQuality:
    """Charron et al.'s map quality of ``points: (N, 3)`` float64 (map frame, metres), no
    ground truth.

    Returns surface thickness (lower is better) and surface density (higher is better).
    """
    p = _check_points(points)
    # a random subset keeps large maps tractable without changing the distance distribution
    if p.shape[0] > config.max_points:
        rng = np.random.default_rng(config.seed)
        sample = p[rng.choice(p.shape[0], config.max_points, replace=False)]
    else:
        sample = p
    # 1. surface thickness of the largest horizontal and vertical planes
    thickness = surface_thickness(
        sample,
        planes=config.planes,
        orientations=config.orientations,
        orientation_tolerance_deg=config.orientation_tolerance_deg,
        up=config.up,
        ransac_distance_m=config.ransac_distance_m,
        ransac_iterations=config.ransac_iterations,
        band_m=config.band_m,
        cluster_cell_m=config.cluster_cell_m,
        outlier_sigmas=config.outlier_sigmas,
        min_plane_points=config.min_plane_points,
        max_attempts=config.max_attempts,
        seed=config.seed,
    )
    # 2. surface density of the whole map (CloudCompare's definition)
    density = surface_density(
        p,
        radius_m=config.density_radius_m,
        max_queries=config.density_max_queries,
        seed=config.seed,
    )
    return MapQuality(thickness=thickness, density=density, points=int(p.shape[0]))
