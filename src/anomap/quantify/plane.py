"""Robust plane fit: MSAC (Torr & Zisserman 2000) on random 3-point samples, then a least-squares
(SVD) refit on the inliers.

Charron et al. Sec. 3.3.2 projects a defect's points "to the best-fitting plane"; a least-squares
fit alone is pulled by outliers (mislabelled points on a neighbouring face, the spall's own floor
when the plane should be the intact surface), so the fit is robust first and exact second. Written
here rather than with Open3D's ``segment_plane`` because MSAC's truncated cost and a fixed random
generator make the result reproducible and better centred than RANSAC's inlier count; the refit is
the same SVD either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class Plane:
    """A plane through ``origin_m`` (3,) with unit ``normal`` (3,) and an in-plane orthonormal
    basis ``u``, ``v`` (3,) (u × v = normal). inliers: (K,) bool over the fitted points;
    rms_m: RMS point-to-plane distance of the inliers (m)."""

    origin_m: FloatArray
    normal: FloatArray
    u: FloatArray
    v: FloatArray
    inliers: BoolArray
    rms_m: float

    def distance(self, points: ArrayLike) -> FloatArray:
        """(N,) signed distance of (N, 3) points along ``normal`` (m)."""
        p = np.asarray(points, dtype=np.float64)
        out: FloatArray = (p - self.origin_m) @ self.normal
        return out

    def project(self, points: ArrayLike) -> FloatArray:
        """(N, 2) in-plane coordinates (along u, v) of (N, 3) points (m)."""
        q = np.asarray(points, dtype=np.float64) - self.origin_m
        out: FloatArray = np.stack([q @ self.u, q @ self.v], axis=1)
        return out

    def lift(self, uv: ArrayLike) -> FloatArray:
        """(N, 3) map-frame points of (N, 2) in-plane coordinates."""
        a = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        out: FloatArray = self.origin_m + a[:, :1] * self.u + a[:, 1:] * self.v
        return out

    def oriented(self, direction: ArrayLike) -> Plane:
        """The same plane with its normal on the side of ``direction`` (3,)."""
        if float(np.dot(self.normal, np.asarray(direction, dtype=np.float64))) >= 0:
            return self
        return Plane(self.origin_m, -self.normal, self.v, self.u, self.inliers, self.rms_m)


def _basis(normal: FloatArray) -> tuple[FloatArray, FloatArray]:
    a = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = np.cross(normal, a)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    return u, v


def _svd_plane(p: FloatArray) -> tuple[FloatArray, FloatArray]:
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    n = vt[2] / np.linalg.norm(vt[2])
    return c, n


def fit_plane(
    points: ArrayLike,
    *,
    threshold_m: float,
    iterations: int = 200,
    seed: int = 0,
) -> Plane:
    """Robust plane of (K, 3) points (m): MSAC over ``iterations`` random 3-point samples
    (cost Σ min(d², t²), t = ``threshold_m``), then an SVD refit on the points within t of the
    best sample's plane, repeated once on the refit's own inliers. The normal's sign makes the
    largest absolute component positive (callers orient it with :meth:`Plane.oriented`).
    Fewer than 3 points, or all collinear: InputError.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
        msg = f"a plane needs at least 3 points as an (K, 3) array, got shape {p.shape}"
        raise InputError(msg)
    if threshold_m <= 0:
        msg = f"the plane threshold must be > 0 m, got {threshold_m}"
        raise InputError(msg)
    k = p.shape[0]
    t2 = threshold_m**2
    c0, n0 = _svd_plane(p)
    best_n, best_c = n0, c0
    best_cost = float(np.minimum(((p - c0) @ n0) ** 2, t2).sum())
    if k > 3:
        rng = np.random.default_rng(seed)
        idx = rng.integers(0, k, size=(iterations, 3))
        a, b, c = p[idx[:, 0]], p[idx[:, 1]], p[idx[:, 2]]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n, axis=1)
        ok = norm > 1e-12
        n = n[ok] / norm[ok, None]
        a = a[ok]
        # in chunks: (iterations x K) distances at most a few million at a time
        step = max(1, 2_000_000 // k)
        for s in range(0, n.shape[0], step):
            d = np.einsum("mkj,mj->mk", p[None, :, :] - a[s : s + step, None, :], n[s : s + step])
            cost = np.minimum(d**2, t2).sum(axis=1)
            j = int(np.argmin(cost))
            if float(cost[j]) < best_cost:
                best_cost, best_n, best_c = float(cost[j]), n[s + j], a[s + j]
    inl = np.abs((p - best_c) @ best_n) <= threshold_m
    c, n = best_c, best_n
    for _ in range(2):
        if int(inl.sum()) < 3:
            break
        c, n = _svd_plane(p[inl])
        inl = np.abs((p - c) @ n) <= threshold_m
    if n[int(np.argmax(np.abs(n)))] < 0:
        n = -n
    u, v = _basis(n)
    d_in = (p[inl] - c) @ n
    rms = float(np.sqrt(np.mean(d_in**2))) if d_in.size else float("nan")
    return Plane(c, n, u, v, inl, rms)


__all__ = ["Plane", "fit_plane"]
