"""Points as (N, 3) arrays, and DBSCAN / single-linkage clustering of them on scipy's KD-tree
(fusion's alarm clusters and warnings, quantify's defect clusters; pure array kernels)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def as_points(points: ArrayLike, name: str = "points") -> FloatArray:
    """``points`` as (N, 3) float64, or an InputError that says what shape is expected."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        msg = f"{name} must be an (N, 3) array of map-frame positions in metres, got {p.shape}"
        raise InputError(msg)
    return p


def cluster_points(
    points: ArrayLike, *, distance_m: float, min_points: int = 1, max_points: int = 200_000
) -> IntArray:
    """(N,) int64 cluster label per point, -1 for noise; labels 0..K-1 by first appearance.

    DBSCAN (Ester et al. 1996) with ``eps = distance_m`` and ``min_samples = min_points``: a
    point with at least ``min_points`` points (itself included) within ``distance_m`` is a core
    point; core points within ``distance_m`` of each other are one cluster; other points join
    the cluster of their lowest-index core neighbour, or are noise. ``min_points = 1`` is
    single-linkage Euclidean clustering. Written on scipy's KD-tree and connected components
    (the same result as scikit-learn's DBSCAN, without its import time); memory grows with the
    number of pairs closer than ``distance_m``. Above ``max_points`` points (a whole warm
    room on a 1 cm map) single-linkage runs on the centroids of ``distance_m / 2`` voxels and
    each point takes its voxel's label (links are then exact to within a voxel).
    points: (N, 3) float64.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    p = as_points(points)
    n = p.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if distance_m <= 0:
        msg = f"cluster distance must be > 0 m, got {distance_m}"
        raise InputError(msg)
    if min_points <= 1 and n > max_points:
        ijk = np.floor(p / (0.5 * distance_m)).astype(np.int64)
        _, inverse, counts = np.unique(ijk, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        centroids = np.zeros((counts.size, 3))
        np.add.at(centroids, inverse, p)
        centroids /= counts[:, None]
        coarse = cluster_points(
            centroids, distance_m=distance_m, min_points=1, max_points=max(n, counts.size)
        )
        return _first_appearance(coarse[inverse])
    pairs = cKDTree(p).query_pairs(distance_m, output_type="ndarray").astype(np.int64)
    degree = 1 + np.bincount(pairs.reshape(-1), minlength=n)
    core = degree >= max(int(min_points), 1)
    both = core[pairs[:, 0]] & core[pairs[:, 1]] if pairs.size else np.zeros(0, dtype=bool)
    edges = pairs[both]
    graph = coo_matrix(
        (np.ones(len(edges), dtype=np.int8), (edges[:, 0], edges[:, 1])), shape=(n, n)
    )
    _, raw = connected_components(graph, directed=False)
    labels = np.where(core, np.asarray(raw, dtype=np.int64), -1)
    if not core.all() and pairs.size:
        # border points: the lowest-index core neighbour's cluster
        a, b = pairs[:, 0], pairs[:, 1]
        border_a = ~core[a] & core[b]
        border_b = core[a] & ~core[b]
        pt = np.concatenate([a[border_a], b[border_b]])
        nb = np.concatenate([b[border_a], a[border_b]])
        order = np.lexsort((nb, pt))
        pt, nb = pt[order], nb[order]
        first = np.unique(pt, return_index=True)[1]
        labels[pt[first]] = labels[nb[first]]
    return _first_appearance(labels)


def _first_appearance(labels: IntArray) -> IntArray:
    """Labels renumbered 0, 1, ... by first appearance (-1 stays), so they do not depend on the
    graph's order."""
    out = np.full(labels.shape[0], -1, dtype=np.int64)
    keep = labels >= 0
    if keep.any():
        _, first_seen, inverse = np.unique(labels[keep], return_index=True, return_inverse=True)
        order = np.argsort(np.argsort(first_seen))
        out[keep] = order[inverse.reshape(-1)]
    return out


__all__ = ["as_points", "cluster_points"]
