"""Alarms and warnings over per-point fused values (TA-Mapping Sec. 4.3, 5.3 and 6).

An alarm is a fixed level per modality: a point is in alarm when its fused value is strictly
above the level ("alarm level set above 50 °C", "above 50 dB"). A thermal warning is a cluster
below the alarm that is clearly warmer than its local surroundings (the median temperature of
the map points in a ring around it), for the warm-but-abnormal parts a fixed level misses
(TA-Mapping Sec. 6: "adaptive thresholding could be deployed").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.clustering import as_points, cluster_points
from anomap.errors import InputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def as_values(values: ArrayLike, n: int, name: str) -> FloatArray:
    """A per-point field as (N,) float64 (NaN where the point was not seen)."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if v.shape[0] != n:
        msg = f"per-point field {name!r} has {v.shape[0]} values for {n} map points"
        raise InputError(msg)
    return v


def alarm_mask(values: ArrayLike, *, threshold: float) -> BoolArray:
    """(N,) bool: the fused value is strictly above ``threshold`` (NaN, i.e. unseen, is not).

    values: (N,) float, e.g. ``temperature_c`` max per point (°C) or ``spl_db`` (dB).
    """
    v = np.asarray(values, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        out: BoolArray = np.isfinite(v) & (v > threshold)
    return out


def ring_statistics(
    points: ArrayLike,
    values: ArrayLike,
    cluster: ArrayLike,
    *,
    inner_m: float,
    outer_m: float,
) -> tuple[float, int]:
    """Median of ``values`` over the surroundings of a cluster, and how many points that is.

    The surroundings are the map points with a finite value whose distance to the cluster's
    nearest point lies in (inner_m, outer_m]. points: (N, 3) map; values: (N,); cluster: (K,)
    int indices into points. Returns (median, count); the median is NaN when count is 0.
    """
    from scipy.spatial import cKDTree

    p = as_points(points)
    v = as_values(values, p.shape[0], "values")
    idx = np.asarray(cluster, dtype=np.int64).reshape(-1)
    if idx.size == 0:
        return float("nan"), 0
    members = p[idx]
    lo = members.min(axis=0) - outer_m
    hi = members.max(axis=0) + outer_m
    near = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1) & np.isfinite(v))
    if near.size == 0:
        return float("nan"), 0
    dist, _ = cKDTree(members).query(p[near], distance_upper_bound=outer_m)
    ring = near[(dist > inner_m) & np.isfinite(dist)]
    if ring.size == 0:
        return float("nan"), 0
    return float(np.median(v[ring])), int(ring.size)


@dataclass(frozen=True, slots=True, eq=False)
class WarmCluster:
    """A thermal warning candidate: a cluster below the alarm, warmer than its ring.

    indices: (K,) int64 into the map points; peak_c: its hottest point; surroundings_c: the ring
    median; contrast_c = peak_c − surroundings_c; ring_points: how many points the ring had.
    """

    indices: IntArray
    peak_c: float
    surroundings_c: float
    contrast_c: float
    ring_points: int


def thermal_warnings(
    points: ArrayLike,
    temperature_c: ArrayLike,
    *,
    alarm: ArrayLike,
    min_temperature_c: float,
    min_contrast_c: float,
    ring_inner_m: float,
    ring_outer_m: float,
    min_ring_points: int,
    cluster_distance_m: float,
    exclude_distance_m: float,
) -> tuple[WarmCluster, ...]:
    """Warm clusters that are warnings: at least ``min_temperature_c``, not in thermal alarm,
    farther than ``exclude_distance_m`` from any alarmed point (a hot part's blurred rim belongs
    to its alarm), clustered at ``cluster_distance_m``, whose peak exceeds the median of their
    ring (``ring_statistics``) by at least ``min_contrast_c`` with ``min_ring_points`` in it.

    points: (N, 3) map; temperature_c: (N,) °C (NaN unseen); alarm: (N,) bool thermal alarm.
    Returns the clusters in order of decreasing contrast.
    """
    from scipy.spatial import cKDTree

    p = as_points(points)
    t = as_values(temperature_c, p.shape[0], "temperature_c")
    hot = np.asarray(alarm, dtype=bool).reshape(-1)
    with np.errstate(invalid="ignore"):
        candidate = np.isfinite(t) & (t >= min_temperature_c) & ~hot
    cand = np.flatnonzero(candidate)
    if cand.size == 0:
        return ()
    if hot.any():
        dist, _ = cKDTree(p[hot]).query(p[cand], distance_upper_bound=exclude_distance_m)
        cand = cand[~np.isfinite(dist)]
    if cand.size == 0:
        return ()
    labels = cluster_points(p[cand], distance_m=cluster_distance_m)
    out: list[WarmCluster] = []
    for k in range(int(labels.max()) + 1):
        members = cand[labels == k]
        peak = float(np.max(t[members]))
        median, count = ring_statistics(p, t, members, inner_m=ring_inner_m, outer_m=ring_outer_m)
        if count < min_ring_points or not np.isfinite(median):
            continue
        contrast = peak - median
        if contrast >= min_contrast_c:
            out.append(WarmCluster(members, peak, median, contrast, count))
    out.sort(key=lambda c: -c.contrast_c)
    return tuple(out)


# as_points and cluster_points live in anomap.core.clustering (quantify clusters too); they are
# exported here as well, so ``from anomap.fusion.alarms import cluster_points`` keeps working.
__all__ = [
    "WarmCluster",
    "alarm_mask",
    "as_points",
    "as_values",
    "cluster_points",
    "ring_statistics",
    "thermal_warnings",
]
