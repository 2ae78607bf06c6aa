"""Test against baseline: global alignment and object identity (STF-Inspector Sec. 2.3.1-2.3.2).

- :func:`global_transform`: ``T_base_test`` between the global clouds of two inspections with
  anomap.mapping.align (DBSCAN outlier removal, FPFH + RANSAC, point-to-plane ICP), started
  from the robot's poses or not at all (``AssociationConfig.global_alignment``);
- :func:`vote_identities`: the seed tracks each test mask S_j into the baseline image with AOT
  (S~_ij); here each test object's points, moved by ``T_base_test``, are projected into the
  baseline's depth frames and vote for the instance they land on. A point votes 'absent' when
  the baseline saw a surface well behind it (the baseline saw through where the object is
  now: a foreign object), nothing when it is hidden or out of view;
- the missing masks m_i of Eq. 4 are the test objects without a baseline match.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from anomap.change.capture import Capture
from anomap.change.config import AssociationConfig
from anomap.change.features import subsample
from anomap.core.pointcloud import PointCloud
from anomap.core.transforms import transform_points
from anomap.errors import AlignmentError
from anomap.mapping.align import (
    align_clouds,
    dbscan_inliers,
    estimate_normals,
    icp_point_to_plane,
    overlap_metrics,
    voxel_downsample,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GlobalAlignment:
    """``p_base = T_base_test @ p_test``; ok: the registration was trusted (else the poses)."""

    T_base_test: FloatArray
    ok: bool
    rmse_m: float
    method: str
    message: str = ""


@dataclass(frozen=True, slots=True)
class GlobalCloud:
    """An inspection's global cloud, ready to register: points (N, 3) map frame after DBSCAN
    outlier removal (STF-Inspector Sec. 2.3.2), unit normals (N, 3)."""

    points: FloatArray
    normals: FloatArray


def global_cloud(points: FloatArray, config: AssociationConfig) -> GlobalCloud:
    """Thin ``points`` (N, 3) to ``config.global_voxel_m``, drop DBSCAN noise, add normals
    (anomap.mapping.align kernels; once per inspection, so a baseline serves every sample)."""
    v = config.global_voxel_m
    thin = voxel_downsample(points, voxel_m=v) if points.shape[0] else points
    if thin.shape[0] >= config.dbscan_min_points:
        keep = dbscan_inliers(
            thin,
            eps_m=config.dbscan_eps_factor * v,
            min_points=config.dbscan_min_points,
            min_cluster_fraction=0.001,
        )
        thin = thin[keep]
    normals = (
        estimate_normals(thin, radius_m=2.5 * v, max_nn=30) if thin.shape[0] else np.zeros((0, 3))
    )
    return GlobalCloud(thin, normals)


def global_transform(
    test: GlobalCloud, base: GlobalCloud, config: AssociationConfig
) -> GlobalAlignment:
    """``T_base_test`` between the global clouds of a test inspection and a baseline.

    ``fpfh_ransac_icp``: anomap.mapping.align.align_clouds (DBSCAN, FPFH + RANSAC, multi-scale
    point-to-plane ICP; the seed's Sec. 2.3.2). ``icp_from_poses``: two rounds of robust
    point-to-plane ICP (anomap.mapping.align.icp_point_to_plane) from the identity, i.e. from
    the poses the robot recorded. ``poses``: the identity. Either registration falls back to
    the poses, with ``ok`` False and the reason, when its result is not trustworthy (too little
    of the clouds agree after it).
    """
    if config.global_alignment == "poses":
        return GlobalAlignment(np.eye(4), True, 0.0, "poses")
    if min(test.points.shape[0], base.points.shape[0]) < 30:
        return GlobalAlignment(np.eye(4), False, float("nan"), "poses", "too few points")
    if config.global_alignment == "fpfh_ransac_icp":
        try:
            result = align_clouds(
                PointCloud(test.points), PointCloud(base.points), config=config.align
            )
        except AlignmentError as err:
            return GlobalAlignment(np.eye(4), False, float("nan"), "poses", str(err))
        return GlobalAlignment(
            result.T_target_source, True, result.inlier_rmse_m, "fpfh_ransac_icp"
        )
    src = subsample(test.points, max_points=config.icp_max_points)
    T = np.eye(4)
    for dist in (config.icp_max_distance_m, config.icp_fine_distance_m):
        T = icp_point_to_plane(
            src,
            base.points,
            base.normals,
            T_target_source_init=T,
            max_distance_m=dist,
            max_iterations=30,
            kernel="tukey",
            kernel_k_m=dist / 2,
        ).T_target_source
    fit = overlap_metrics(
        src,
        base.points,
        T,
        max_distance_m=config.icp_fine_distance_m,
        overlap_radius_m=3 * config.icp_fine_distance_m,
    )
    if fit.agreement < config.min_agreement:
        msg = (
            f"only {fit.agreement:.0%} of the overlapping points agree after ICP (need "
            f"{config.min_agreement:.0%}); the poses are used as they are"
        )
        return GlobalAlignment(np.eye(4), False, float("nan"), "poses", msg)
    return GlobalAlignment(T, True, fit.inlier_rmse_m, "icp_from_poses")


def vote_identities(
    object_points: list[FloatArray],
    T_base_test: FloatArray,
    baseline: list[Capture],
    *,
    depth_tolerance_m: float,
    min_vote_fraction: float,
) -> list[int | None]:
    """The baseline instance id of each test object, or None (see :func:`vote_evidence`)."""
    ids, _ = vote_evidence(
        object_points,
        T_base_test,
        baseline,
        depth_tolerance_m=depth_tolerance_m,
        min_vote_fraction=min_vote_fraction,
    )
    return ids


def vote_evidence(
    object_points: list[FloatArray],
    T_base_test: FloatArray,
    baseline: list[Capture],
    *,
    depth_tolerance_m: float,
    min_vote_fraction: float,
    masks_without_depth: bool = False,
) -> tuple[list[int | None], list[int]]:
    """The baseline instance id of each test object, or None where it is missing (Eq. 4).

    object_points: per test object, (K, 3) points in the test's map frame (a subset will do).
    baseline: the baseline's captures with instance masks. Each point is projected into each
    baseline depth frame: it votes for the mask id there when the baseline's depth agrees
    within ``depth_tolerance_m``, 'absent' when the baseline's surface lies farther (it saw
    through), and not at all when hidden (nearer surface) or out of view. An object is
    matched when its best id gets at least ``min_vote_fraction`` of its votes. Returns the ids
    (None: unmatched) and each object's number of votes (0: the baseline never saw its place,
    which is no evidence that it is missing).

    masks_without_depth: also count, in the evidence (not the votes), points that fall on a
    baseline mask pixel without a depth return. For labellers whose masks come from colour
    (the seed's SAM3, the simulator's truth) the camera saw *some* object there: a steel bar
    on a ceiling tile seen at 80 degrees from the tile's normal has depth where the tile
    returns none, and the baselines' masks show the bare tile there (ours; the seed's η is a
    2D mask comparison and needs no depth at all).
    """
    n_obj = len(object_points)
    if n_obj == 0:
        return [], []
    owner = np.concatenate(
        [np.full(p.shape[0], i, dtype=np.intp) for i, p in enumerate(object_points)]
    )
    pts = np.concatenate(object_points, axis=0) if n_obj else np.zeros((0, 3))
    pts = transform_points(T_base_test, pts)
    votes: dict[tuple[int, int], int] = {}
    absent = np.zeros(n_obj, dtype=np.int64)
    total = np.zeros(n_obj, dtype=np.int64)
    blind = np.zeros(n_obj, dtype=np.int64)
    for cap in baseline:
        if cap.instance_mask is None:
            continue
        T_cam_map = np.asarray(np.linalg.inv(cap.T_map_cam), dtype=np.float64)
        pc = transform_points(T_cam_map, pts)
        front = pc[:, 2] > 0.05
        idx = np.flatnonzero(front)
        uv, ok = cap.depth_camera.project(pc[idx])
        idx = idx[ok]
        if idx.size == 0:
            continue
        u = np.clip((uv[ok, 0] + 0.5).astype(np.intp), 0, cap.shape[1] - 1)
        v = np.clip((uv[ok, 1] + 0.5).astype(np.intp), 0, cap.shape[0] - 1)
        z = pc[idx, 2]
        d = cap.depth_m[v, u].astype(np.float64)
        seen = np.isfinite(d)
        agree = seen & (np.abs(z - d) <= depth_tolerance_m)
        through = seen & (d > z + depth_tolerance_m)
        ids = cap.instance_mask[v, u]
        o = owner[idx]
        if masks_without_depth:
            np.add.at(blind, o[~seen & (ids > 0)], 1)
        np.add.at(absent, o[through], 1)
        np.add.at(total, o[through], 1)
        np.add.at(total, o[agree], 1)
        keys = o[agree & (ids > 0)] * (1 << 32) + ids[agree & (ids > 0)].astype(np.int64)
        uniq, counts = np.unique(keys, return_counts=True)
        for key, c in zip(uniq.tolist(), counts.tolist(), strict=True):
            k = (int(key) >> 32, int(key) & 0xFFFFFFFF)
            votes[k] = votes.get(k, 0) + int(c)
    best: list[tuple[int, int]] = [(0, 0)] * n_obj
    for (obj, inst), c in votes.items():
        if c > best[obj][1]:
            best[obj] = (inst, c)
    out: list[int | None] = []
    for j in range(n_obj):
        inst, c = best[j]
        ok_match = total[j] > 0 and inst > 0 and c >= min_vote_fraction * total[j]
        out.append(inst if ok_match else None)
    return out, [int(t) for t in total + blind]


def match_by_id(test_ids: list[int], baseline_ids: set[int]) -> list[int | None]:
    """Identity by label: the same instance id in the baseline, or None (``identity:
    instance_id``, for labellers whose ids are the same in every inspection)."""
    return [i if i in baseline_ids else None for i in test_ids]
