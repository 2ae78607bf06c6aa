"""Crack length along its skeleton (Charron et al. Sec. 3.3.2 measures a crack "crudely ... by
simply taking the largest distance between any two points in the defect cloud"; this follows the
crack instead).

1. The crack's points on their plane are drawn on a raster and dilated by about the point
   spacing (:func:`anomap.quantify.area.region_raster`), holes filled, then thinned to a
   one-cell skeleton (scikit-image ``skeletonize``, Zhang & Suen 1984).
2. The skeleton becomes a graph (8-neighbours, edges 1 or √2 cells); its longest geodesic path
   (two Dijkstra sweeps: the farthest node from any node, then the farthest from that; exact on
   a tree, the usual approximation on a skeleton with loops) orders the crack.
3. A chain of raster cells measures length in 1 and √2 steps, up to 8 % long at 22.5°; so the
   path only orders the points: every point takes the arc length of its nearest path cell,
   points are averaged in bins of ``bin_m`` along it, and the length is that of the polyline
   through the bin means, extended at each end to the farthest point beyond the end bin (along
   the end segment's direction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.quantify.area import Raster, as_uv, region_raster

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Centerline:
    """A crack's centre line in the plane: ``points_uv`` (M, 2) ordered from one end to the
    other (bin means), ``length_m`` (the polyline's length plus both end extensions, m),
    ``skeleton_cells`` (cells of the longest skeleton path) and the raster they are on."""

    points_uv: FloatArray
    length_m: float
    skeleton_cells: int
    raster: Raster


def _longest_path(skel: NDArray[np.bool_]) -> NDArray[np.int64]:
    """(P, 2) cell indices of the longest geodesic path through a skeleton's largest piece."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, dijkstra

    ij = np.argwhere(skel)
    n = ij.shape[0]
    if n <= 1:
        return ij
    index = -np.ones(skel.shape, dtype=np.int64)
    index[ij[:, 0], ij[:, 1]] = np.arange(n)
    rows, cols, w = [], [], []
    h, wd = skel.shape
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        i2, j2 = ij[:, 0] + di, ij[:, 1] + dj
        ok = (i2 >= 0) & (i2 < h) & (j2 >= 0) & (j2 < wd)
        k = np.flatnonzero(ok)
        other = index[i2[k], j2[k]]
        hit = other >= 0
        rows.append(k[hit])
        cols.append(other[hit])
        w.append(np.full(int(hit.sum()), math.sqrt(di * di + dj * dj)))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    g = coo_matrix(
        (np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(n, n)
    ).tocsr()
    _, lab = connected_components(g, directed=False)
    big = int(np.argmax(np.bincount(lab)))
    start = int(np.flatnonzero(lab == big)[0])
    d0 = dijkstra(g, indices=start)
    a = int(np.argmax(np.where(np.isfinite(d0), d0, -1)))
    d1, pred = dijkstra(g, indices=a, return_predecessors=True)
    b = int(np.argmax(np.where(np.isfinite(d1), d1, -1)))
    path = [b]
    while path[-1] != a and pred[path[-1]] >= 0:
        path.append(int(pred[path[-1]]))
    out: NDArray[np.int64] = ij[np.asarray(path[::-1])]
    return out


def crack_centerline(
    uv: ArrayLike,
    *,
    cell_m: float,
    close_m: float,
    bin_m: float,
) -> Centerline:
    """The centre line and length of a crack from its (N, 2) in-plane points (module docstring).

    cell_m: raster cell of the skeleton (m); close_m: the radius the band's points are dilated
    by to join them (about the point spacing: gaps up to 2·close_m are bridged); bin_m: length
    of the bins the points are averaged in (a few spacings; shorter follows sharper bends,
    longer averages more noise).
    Under two bins of points the line is the points' principal axis, end to end.
    """
    from skimage.morphology import skeletonize

    a = as_uv(uv)
    region = region_raster(a, cell_m=cell_m, close_m=close_m, erode_m=0.0)
    if a.shape[0] < 2:
        return Centerline(a.copy(), 0.0, 0, region)
    skel = skeletonize(region.mask)
    path = _longest_path(np.asarray(skel, dtype=bool))
    if path.shape[0] >= 2:
        puv = region.origin_m + (path + 0.5) * region.cell_m
        steps = np.linalg.norm(np.diff(puv, axis=0), axis=1)
        t_path = np.concatenate([[0.0], np.cumsum(steps)])
        from scipy.spatial import cKDTree

        _, near = cKDTree(puv).query(a)
        t = t_path[near]
    else:
        c = a - a.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        t = c @ vt[0]
    t = t - t.min()
    nb = int(t.max() // bin_m) + 1
    if nb < 2:
        c = a - a.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        s = c @ vt[0]
        ends = a.mean(axis=0) + np.outer([s.min(), s.max()], vt[0])
        return Centerline(ends, float(np.ptp(s)), int(path.shape[0]), region)
    # bins of equal length spanning [0, t_max]
    width = t.max() / nb
    k = np.minimum((t / width).astype(np.int64), nb - 1)
    counts = np.bincount(k, minlength=nb)
    sums = np.stack([np.bincount(k, weights=a[:, j], minlength=nb) for j in range(2)], axis=1)
    used = counts > 0
    means = sums[used] / counts[used, None]
    seg = np.linalg.norm(np.diff(means, axis=0), axis=1)
    length = float(seg.sum())
    kb = np.flatnonzero(used)
    ext = 0.0
    for first, second, sel in (
        (means[0], means[1], k <= kb[0]),
        (means[-1], means[-2], k >= kb[-1]),
    ):
        d = first - second
        n = float(np.linalg.norm(d))
        if n > 0:
            ext += max(0.0, float(np.max((a[sel] - first) @ (d / n))))
    return Centerline(means, length + ext, int(path.shape[0]), region)


__all__ = ["Centerline", "crack_centerline"]
