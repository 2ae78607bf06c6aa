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


__all__ = ["euclidean_clusters"]
