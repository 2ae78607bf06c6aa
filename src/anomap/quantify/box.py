"""Oriented bounding box of a defect in its plane: the minimum-area rectangle of its points
(rotating calipers over the convex hull's edges: the best rectangle has a side on a hull edge,
Freeman & Shapira 1975), Charron et al.'s Table 5/6 "BBox width / length / area"."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.quantify.area import as_uv, convex_hull

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlaneBox:
    """A rectangle in the plane: centre_uv (2,), unit axis of its length (2,), width_m ≤
    length_m (full sides, m)."""

    center_uv: tuple[float, float]
    axis_uv: tuple[float, float]
    width_m: float
    length_m: float

    @property
    def area_m2(self) -> float:
        return self.width_m * self.length_m

    def corners_uv(self) -> FloatArray:
        """(4, 2) corners, counter-clockwise."""
        a = np.asarray(self.axis_uv)
        b = np.array([-a[1], a[0]])
        c = np.asarray(self.center_uv)
        hl, hw = 0.5 * self.length_m, 0.5 * self.width_m
        out: FloatArray = np.array(
            [c - hl * a - hw * b, c + hl * a - hw * b, c + hl * a + hw * b, c - hl * a + hw * b]
        )
        return out


def min_area_box(uv: ArrayLike, *, rim_m: float = 0.0) -> PlaneBox:
    """Minimum-area rectangle of (N, 2) points (m), each side grown by 2·``rim_m`` (the rim
    correction of :mod:`anomap.quantify.area`; 0: the points' own rectangle). One point or a
    collinear set gives a zero-width box along it."""
    a = as_uv(uv)
    _, _, hull = convex_hull(a)
    if hull.shape[0] == 0:
        return PlaneBox((0.0, 0.0), (1.0, 0.0), 2 * rim_m, 2 * rim_m)
    if hull.shape[0] < 3:
        d = hull[-1] - hull[0]
        n = float(np.linalg.norm(d))
        axis = d / n if n > 0 else np.array([1.0, 0.0])
        c = 0.5 * (hull[0] + hull[-1])
        return PlaneBox(
            (float(c[0]), float(c[1])),
            (float(axis[0]), float(axis[1])),
            2 * rim_m,
            n + 2 * rim_m,
        )
    edges = np.roll(hull, -1, axis=0) - hull
    lengths = np.linalg.norm(edges, axis=1)
    keep = lengths > 0
    e = edges[keep] / lengths[keep, None]
    nrm = np.stack([-e[:, 1], e[:, 0]], axis=1)
    s = hull @ e.T  # (H, E) along each edge direction
    t = hull @ nrm.T
    ext_s = s.max(axis=0) - s.min(axis=0)
    ext_t = t.max(axis=0) - t.min(axis=0)
    k = int(np.argmin(ext_s * ext_t))
    cs = 0.5 * (s[:, k].max() + s[:, k].min())
    ct = 0.5 * (t[:, k].max() + t[:, k].min())
    center = cs * e[k] + ct * nrm[k]
    if ext_s[k] >= ext_t[k]:
        axis, length, width = e[k], float(ext_s[k]), float(ext_t[k])
    else:
        axis, length, width = nrm[k], float(ext_t[k]), float(ext_s[k])
    return PlaneBox(
        (float(center[0]), float(center[1])),
        (float(axis[0]), float(axis[1])),
        width + 2 * rim_m,
        length + 2 * rim_m,
    )


def max_extent_m(uv: ArrayLike) -> float:
    """Largest distance between two of (N, 2) points (m), over the hull's vertices: Charron et al.'s
    "crude" crack length ("the largest distance between any two points in the defect cloud")."""
    _, _, hull = convex_hull(as_uv(uv))
    if hull.shape[0] < 2:
        return 0.0
    d = hull[:, None, :] - hull[None, :, :]
    return float(np.sqrt((d**2).sum(axis=2).max()))


__all__ = ["PlaneBox", "max_extent_m", "min_area_box"]
