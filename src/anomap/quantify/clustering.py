"""Euclidean clustering of the labelled points of one class (Charron et al. Sec. 3.3.2: "points are
separated into groups (or objects) using Euclidean distance segmentation"): single linkage on
scipy's KD-tree (:func:`anomap.core.clustering.cluster_points` with ``min_points = 1``), clusters
smaller than ``min_points`` dropped as label noise."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.clustering import as_points, cluster_points

IntArray = NDArray[np.int64]


def euclidean_clusters(
    points: ArrayLike, *, tolerance_m: float, min_points: int = 1
) -> list[IntArray]:
    """Index arrays (into ``points``, (N, 3) m) of the groups whose points are linked by
    distances ≤ ``tolerance_m``, largest first (ties by first index); groups under
    ``min_points`` are left out."""
    p = as_points(points)
    labels = cluster_points(p, distance_m=tolerance_m, min_points=1)
    if labels.size == 0:
        return []
    order = np.argsort(labels, kind="stable")
    cuts = np.flatnonzero(np.diff(labels[order])) + 1
    groups = [g for g in np.split(order, cuts) if g.size >= min_points]
    groups.sort(key=lambda g: (-g.size, int(g[0])))
    return [np.asarray(g, dtype=np.int64) for g in groups]


def _end_axis(
    p: NDArray[np.float64], toward: NDArray[np.float64], end_m: float
) -> NDArray[np.float64]:
    """Unit direction of the points within ``end_m`` of an end ``toward`` (3,), pointing out."""
    near = p[np.linalg.norm(p - toward, axis=1) <= end_m]
    if near.shape[0] < 2:
        near = p
    c = near.mean(axis=0)
    _, _, vt = np.linalg.svd(near - c, full_matrices=False)
    a: NDArray[np.float64] = vt[0]
    mid = p.mean(axis=0)
    if float(np.dot(toward - mid, a)) < 0:
        a = -a
    return a


def link_collinear(
    points: ArrayLike,
    groups: list[IntArray],
    *,
    gap_m: float,
    max_angle_deg: float,
    end_m: float,
    lateral_m: float,
) -> list[IntArray]:
    """Groups of line-like points (cracks) joined where one continues another across a gap:
    an end of each within ``gap_m`` of an end of the other, the two ends facing each other
    (their directions, the principal axis of the points within ``end_m`` of each end pointing
    out, anti-parallel within ``max_angle_deg``) and the gap along that line (at most
    ``lateral_m`` beside it or back along it). Transitively; largest first (ties by first
    index). points: (N, 3) m; groups: index arrays into it."""
    p = as_points(points)
    k = len(groups)
    if k < 2:
        return list(groups)
    ends: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []  # (point, outward axis)
    owner: list[int] = []
    for i, g in enumerate(groups):
        q = p[g]
        c = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - c, full_matrices=False)
        t = (q - c) @ vt[0]
        for e in (q[int(np.argmin(t))], q[int(np.argmax(t))]):
            ends.append((e, _end_axis(q, e, end_m)))
            owner.append(i)
    parent = list(range(k))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    cos_max = float(np.cos(np.radians(max_angle_deg)))
    pos = np.stack([e for e, _ in ends])
    for a in range(len(ends)):
        for b in range(a + 1, len(ends)):
            if owner[a] == owner[b]:
                continue
            gap = pos[b] - pos[a]
            dist = float(np.linalg.norm(gap))
            if dist > gap_m:
                continue
            ua, ub = ends[a][1], ends[b][1]
            if float(-ua @ ub) < cos_max:
                continue  # the ends do not face each other along one line
            axis = ua - ub
            axis /= float(np.linalg.norm(axis))
            along = float(gap @ axis)
            if along < -lateral_m or float(np.linalg.norm(gap - along * axis)) > lateral_m:
                continue  # beside the line, or back along it
            parent[find(owner[a])] = find(owner[b])
    merged: dict[int, list[IntArray]] = {}
    for i, g in enumerate(groups):
        merged.setdefault(find(i), []).append(g)
    out = [np.sort(np.concatenate(v)).astype(np.int64) for v in merged.values()]
    out.sort(key=lambda g: (-g.size, int(g[0])))
    return out


__all__ = ["euclidean_clusters", "link_collinear"]
