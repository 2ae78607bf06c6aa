"""Loop closures: revisits found by Euclidean distance and Scan Context, verified by registration.

Charron et al. (Sec. 3.1): "loop closure constraints are added for each scan that revisits a similar
location by registering against N previous scans ... For loop closure detection, we use
Euclidean distance and ScanContext and aggregate many neighbouring scans to get a dense map for
comparisons." Here a revisit of keyframe ``i`` is proposed by

- distance: an earlier keyframe ``j`` (at least ``min_travel_m`` of travel behind) whose
  estimated position lies within ``search_radius_m`` plus the drift the odometry may have
  gathered in between (``drift_fraction`` of that travel);
- Scan Context: an earlier keyframe whose descriptor is within ``scan_context_threshold``,
  whatever the estimated distance (the descriptor's best column shift gives the yaw);

and accepted when Open3D's point-to-plane ICP of ``i``'s submap against ``j``'s submap plus its
``neighbours`` on each side converges with enough overlap (``min_fitness``), a small residual
(``max_rmse_ratio``), and a correction of the estimated relative pose that drift can explain
(``max_correction_m``). Each accepted closure is an uncertain edge of the pose graph with the
information matrix of its correspondences.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.transforms import invert_T
from anomap.mapping.config import LoopClosureConfig
from anomap.mapping.keyframes import Keyframe, voxel_downsample
from anomap.mapping.scan_context import ring_key, scan_context, scan_context_distance

if TYPE_CHECKING:
    import open3d

FloatArray = NDArray[np.float64]
CandidateSource = Literal["distance", "scan_context"]

#: Ring-key nearest neighbours whose full Scan Context distance is computed (Kim & Kim: 10).
_RING_KEY_CANDIDATES = 10


@dataclass(frozen=True, slots=True)
class LoopCandidate:
    """A proposed revisit: keyframe ``query`` at ``match``; T_match_query_guess: (4, 4)."""

    query: int
    match: int
    T_match_query_guess: FloatArray
    source: CandidateSource
    score: float  # distance (m) or Scan Context distance


@dataclass(frozen=True, slots=True)
class LoopClosure:
    """A verified revisit: ``p_match = T_match_query @ p_query``.

    information: (6, 6) of the ICP correspondences (Open3D's order: rotation, translation).
    fitness: fraction of the query submap with a correspondence; rmse_m: their RMS distance.
    """

    query: int
    match: int
    T_match_query: FloatArray
    information: FloatArray
    fitness: float
    rmse_m: float
    source: CandidateSource

    def to_json(self) -> dict[str, Any]:
        return {
            "query": self.query,
            "match": self.match,
            "source": self.source,
            "fitness": round(self.fitness, 4),
            "rmse_m": round(self.rmse_m, 5),
        }


def resolve_loop_config(
    config: LoopClosureConfig,
    *,
    keyframe_distance_m: float,
    submap_voxel_m: float,
    max_range_m: float,
) -> LoopClosureConfig:
    """``config`` with its ``None`` sizes set from the keyframe spacing and the site's range."""
    return config.model_copy(
        update={
            "min_travel_m": config.min_travel_m or round(10.0 * keyframe_distance_m, 3),
            "search_radius_m": config.search_radius_m or round(4.0 * keyframe_distance_m, 3),
            "scan_context_max_radius_m": config.scan_context_max_radius_m
            or round(max_range_m / 1.5, 2),
            "max_correspondence_m": config.max_correspondence_m or round(3.0 * submap_voxel_m, 3),
        }
    )


# --------------------------------------------------------------------------------------------
# candidates


def distance_candidates(
    positions: FloatArray,
    travel_m: FloatArray,
    *,
    min_travel_m: float,
    search_radius_m: float,
    drift_fraction: float,
    max_candidates: int,
    spacing: int,
) -> list[tuple[int, int, float]]:
    """(query, match, distance) pairs: earlier keyframes near each one in estimated position.

    positions: (K, 3); travel_m: (K,) path length at each keyframe. Per query at most
    ``max_candidates``, nearest first, at least ``spacing`` keyframes apart from each other.
    """
    from scipy.spatial import cKDTree

    out: list[tuple[int, int, float]] = []
    if positions.shape[0] < 2:
        return out
    tree = cKDTree(positions)
    reach = search_radius_m + drift_fraction * float(travel_m[-1] - travel_m[0])
    for i in range(positions.shape[0]):
        near = tree.query_ball_point(positions[i], reach)
        options = []
        for j in near:
            gap = float(travel_m[i] - travel_m[j])
            if j >= i or gap < min_travel_m:
                continue
            d = float(np.linalg.norm(positions[i] - positions[j]))
            if d <= search_radius_m + drift_fraction * gap:
                options.append((d, j))
        chosen: list[int] = []
        for d, j in sorted(options):
            if all(abs(j - c) > spacing for c in chosen):
                chosen.append(j)
                out.append((i, j, d))
            if len(chosen) >= max_candidates:
                break
    return out


def scan_context_candidates(
    descriptors: Sequence[NDArray[np.float32]],
    travel_m: FloatArray,
    *,
    min_travel_m: float,
    threshold: float,
    max_candidates: int,
) -> list[tuple[int, int, float, int]]:
    """(query, match, distance, shift) pairs from Scan Context, best first per query."""
    from scipy.spatial import cKDTree

    out: list[tuple[int, int, float, int]] = []
    keys = np.stack([ring_key(d) for d in descriptors]) if descriptors else np.zeros((0, 1))
    for i in range(len(descriptors)):
        older = np.flatnonzero(travel_m[i] - travel_m[:i] >= min_travel_m)
        if older.size == 0:
            continue
        k = min(_RING_KEY_CANDIDATES, older.size)
        _, idx = cKDTree(keys[older]).query(keys[i], k=k)
        scored = []
        for j in np.atleast_1d(older[idx]).tolist():
            dist, shift = scan_context_distance(descriptors[i], descriptors[j])
            if dist <= threshold:
                scored.append((dist, j, shift))
        for dist, j, shift in sorted(scored)[:max_candidates]:
            out.append((i, j, dist, shift))
    return out


def levelled_descriptor(
    keyframe: Keyframe, R_level_world: FloatArray, T_world_kf: FloatArray, config: LoopClosureConfig
) -> NDArray[np.float32]:
    """Scan Context of a keyframe's submap, turned to the levelled world orientation."""
    A = R_level_world @ T_world_kf[:3, :3]
    pts = keyframe.points.astype(np.float64) @ A.T
    return scan_context(
        pts,
        rings=config.scan_context_rings,
        sectors=config.scan_context_sectors,
        max_radius_m=float(config.scan_context_max_radius_m or 80.0),
    )


def find_candidates(
    keyframes: Sequence[Keyframe],
    T_world_kf: FloatArray,
    R_level_world: FloatArray,
    *,
    config: LoopClosureConfig,
    descriptors: Sequence[NDArray[np.float32]] | None = None,
    exclude: set[tuple[int, int]] | None = None,
) -> list[LoopCandidate]:
    """Candidates by distance and (if descriptors are given) Scan Context, deduplicated."""
    from scipy.spatial.transform import Rotation

    exclude = exclude or set()
    travel = np.array([kf.travel_m for kf in keyframes])
    positions = T_world_kf[:, :3, 3]
    found: dict[tuple[int, int], LoopCandidate] = {}
    for i, j, d in distance_candidates(
        positions,
        travel,
        min_travel_m=float(config.min_travel_m or 5.0),
        search_radius_m=float(config.search_radius_m or 2.0),
        drift_fraction=config.drift_fraction,
        max_candidates=config.max_candidates,
        spacing=2 * config.neighbours,
    ):
        if (i, j) not in exclude:
            guess = invert_T(T_world_kf[j]) @ T_world_kf[i]
            found[(i, j)] = LoopCandidate(i, j, guess, "distance", d)
    if descriptors is not None:
        for i, j, d, shift in scan_context_candidates(
            descriptors,
            travel,
            min_travel_m=float(config.min_travel_m or 5.0),
            threshold=config.scan_context_threshold,
            max_candidates=config.max_candidates,
        ):
            if (i, j) in found or (i, j) in exclude:
                continue
            # both descriptors are in the levelled world orientation: the shift is the yaw drift
            yaw = -2.0 * np.pi * shift / config.scan_context_sectors
            Rz = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
            A_i = R_level_world @ T_world_kf[i, :3, :3]
            A_j = R_level_world @ T_world_kf[j, :3, :3]
            guess = np.eye(4)
            guess[:3, :3] = A_j.T @ Rz @ A_i  # sensor origins together: the same place
            found[(i, j)] = LoopCandidate(i, j, guess, "scan_context", d)
    return sorted(found.values(), key=lambda c: (c.query, c.score))


# --------------------------------------------------------------------------------------------
# verification


def to_open3d(
    points: NDArray[np.floating[Any]], *, normals_radius_m: float | None = None
) -> open3d.geometry.PointCloud:
    """An Open3D cloud of ``points: (N, 3)``, with normals estimated when a radius is given."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    if normals_radius_m is not None:
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(normals_radius_m, 30))
    return cloud


def register_icp(
    source: open3d.geometry.PointCloud,
    target: open3d.geometry.PointCloud,
    T_guess: FloatArray,
    *,
    max_correspondence_m: float,
    coarse_factors: Sequence[float] = (4.0, 2.0, 1.0),
    max_iterations: int = 30,
) -> tuple[FloatArray, float, float]:
    """Point-to-plane ICP (Open3D), coarse to fine: ``(T_target_source, fitness, rmse_m)``.

    The target needs normals. Fitness and RMSE are those of the finest level.
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    T = np.asarray(T_guess, dtype=np.float64)
    result = None
    for factor in coarse_factors:
        result = reg.registration_icp(
            source,
            target,
            max_correspondence_m * factor,
            T,
            reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(max_iteration=max_iterations),
        )
        T = np.asarray(result.transformation)
    assert result is not None
    return T, float(result.fitness), float(result.inlier_rmse)


def information_matrix(
    source: open3d.geometry.PointCloud,
    target: open3d.geometry.PointCloud,
    T_target_source: FloatArray,
    *,
    max_correspondence_m: float,
) -> FloatArray:
    """Open3D's (6, 6) information matrix of the correspondences of an aligned pair."""
    import open3d as o3d

    info = o3d.pipelines.registration.get_information_matrix_from_point_clouds(
        source, target, max_correspondence_m, T_target_source
    )
    out: FloatArray = np.asarray(info, dtype=np.float64)
    return out


def verify_candidate(
    candidate: LoopCandidate,
    source: open3d.geometry.PointCloud,
    target: open3d.geometry.PointCloud,
    *,
    config: LoopClosureConfig,
) -> LoopClosure | None:
    """The closure if ICP from the candidate's guess passes the checks of the module doc."""
    d = float(config.max_correspondence_m or 0.3)
    # distance candidates start near (drift is small); Scan Context ones only know the yaw
    factors = (8.0, 4.0, 2.0, 1.0) if candidate.source == "scan_context" else (2.0, 1.0)
    T, fitness, rmse = register_icp(
        source,
        target,
        candidate.T_match_query_guess,
        max_correspondence_m=d,
        coarse_factors=factors,
    )
    if not np.isfinite(T).all() or fitness < config.min_fitness or rmse > config.max_rmse_ratio * d:
        return None
    return LoopClosure(
        candidate.query,
        candidate.match,
        T,
        information_matrix(source, target, T, max_correspondence_m=d),
        fitness,
        rmse,
        candidate.source,
    )


def neighbourhood_points(
    keyframes: Sequence[Keyframe], T_world_kf: FloatArray, center: int, neighbours: int
) -> FloatArray:
    """Submaps of keyframes ``center ± neighbours`` in the frame of ``center`` (M, 3)."""
    lo, hi = max(center - neighbours, 0), min(center + neighbours, len(keyframes) - 1)
    T_c_w = invert_T(T_world_kf[center])
    parts = []
    for k in range(lo, hi + 1):
        T = T_c_w @ T_world_kf[k]
        parts.append(keyframes[k].points.astype(np.float64) @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(parts)


def detect_loops(
    keyframes: Sequence[Keyframe],
    T_world_kf: FloatArray,
    R_level_world: FloatArray,
    *,
    config: LoopClosureConfig,
    submap_voxel_m: float,
    exclude: set[tuple[int, int]] | None = None,
    use_scan_context: bool = True,
    progress: Callable[[int, int | None], None] | None = None,
) -> tuple[list[LoopClosure], set[tuple[int, int]]]:
    """Verified loop closures among ``keyframes`` at poses ``T_world_kf: (K, 4, 4)``, and the
    (query, match) pairs tried. ``exclude``: pairs tried before."""
    descriptors = None
    if config.scan_context and use_scan_context:
        descriptors = [
            levelled_descriptor(kf, R_level_world, T_world_kf[k], config)
            for k, kf in enumerate(keyframes)
        ]
    candidates = find_candidates(
        keyframes,
        T_world_kf,
        R_level_world,
        config=config,
        descriptors=descriptors,
        exclude=exclude,
    )
    sources: dict[int, open3d.geometry.PointCloud] = {}
    targets: dict[int, open3d.geometry.PointCloud] = {}
    closures: list[LoopClosure] = []
    for n, candidate in enumerate(candidates):
        if progress is not None:
            progress(n, len(candidates))
        if candidate.query not in sources:
            sources[candidate.query] = to_open3d(keyframes[candidate.query].points)
        if candidate.match not in targets:
            points = neighbourhood_points(keyframes, T_world_kf, candidate.match, config.neighbours)
            targets[candidate.match] = to_open3d(
                voxel_downsample(points, submap_voxel_m), normals_radius_m=3.0 * submap_voxel_m
            )
        closure = verify_candidate(
            candidate, sources[candidate.query], targets[candidate.match], config=config
        )
        if closure is None:
            continue
        # the correction must be one drift can explain
        guess = invert_T(T_world_kf[candidate.match]) @ T_world_kf[candidate.query]
        if float(np.linalg.norm(closure.T_match_query[:3, 3] - guess[:3, 3])) > (
            config.max_correction_m
        ):
            continue
        closures.append(closure)
    return closures, {(c.query, c.match) for c in candidates}
