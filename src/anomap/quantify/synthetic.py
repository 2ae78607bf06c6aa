"""Simulated labelled maps with defects of known size, for the tests and bench/bench_quantify.py.

A plane patch is sampled like a voxel-filtered LiDAR map: a square lattice of ``spacing_m`` at
a random angle and offset, each point jittered in the plane (``jitter_m``, Gaussian) and along
the normal (``noise_m``), the whole patch at a random pose in space. Points inside a defect's
outline get its class (a crack: points within half its width plus half a spacing of its centre
line, i.e. those whose sampling cell touches it); a spall also moves its points behind the
surface by a flat-bottomed profile with a linear rim (as the soffit scene's spalls).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class SyntheticMap:
    """points (N, 3) m; class_id (N,) (0 intact); uv (N, 2) true in-plane positions;
    R (3, 3) rows u, v, normal of the patch in the map frame; origin (3,)."""

    points: FloatArray
    class_id: IntArray
    uv: FloatArray
    R: FloatArray
    origin: FloatArray

    def to_map(self, uv: FloatArray, w: FloatArray | None = None) -> FloatArray:
        """(K, 3) map points of (K, 2) plane coordinates at heights w (K,) along the normal."""
        h = np.zeros(len(uv)) if w is None else w
        out: FloatArray = self.origin + uv[:, :1] * self.R[0] + uv[:, 1:] * self.R[1]
        result: FloatArray = out + h[:, None] * self.R[2]
        return result


def random_rotation(rng: np.random.Generator) -> FloatArray:
    """A uniformly random rotation (rows: u, v, normal)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 2] = -q[:, 2]
    out: FloatArray = q.T
    return out


def lattice(
    rng: np.random.Generator, lo: FloatArray, hi: FloatArray, *, spacing_m: float, jitter_m: float
) -> FloatArray:
    """(N, 2) points of a square lattice at a random angle and offset covering [lo, hi]."""
    c = 0.5 * (lo + hi)
    r = 0.5 * float(np.linalg.norm(hi - lo)) + spacing_m
    g = np.arange(-r, r + spacing_m, spacing_m)
    a, b = np.meshgrid(g, g, indexing="ij")
    p = np.stack([a.ravel(), b.ravel()], axis=1) + rng.uniform(0, spacing_m, 2)
    th = rng.uniform(0, math.pi / 2)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    p = p @ rot.T + c
    p = p[np.all((p >= lo) & (p <= hi), axis=1)]
    if jitter_m > 0:
        p = p + rng.normal(0.0, jitter_m, p.shape)
    out: FloatArray = p
    return out


def polyline_distance(p: FloatArray, line: FloatArray) -> FloatArray:
    """(N,) distance of (N, 2) points to a (K, 2) polyline."""
    out = np.full(p.shape[0], np.inf)
    for a, b in itertools.pairwise(line):
        ab = b - a
        t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        out = np.minimum(out, np.linalg.norm(p - a - t[:, None] * ab, axis=1))
    return out


def smooth_crack(rng: np.random.Generator, length_m: float, *, n: int = 400) -> FloatArray:
    """(n, 2) a curved crack of exactly ``length_m``: heading drifting smoothly (total turn up
    to ±1.5 rad, bends no tighter than a fifth of the length)."""
    t = np.linspace(0.0, 1.0, n)
    k1, k2 = rng.uniform(-1.5, 1.5, 2)
    heading = k1 * t + k2 * np.sin(np.pi * t) * 0.5
    step = length_m / (n - 1)
    d = np.stack([np.cos(heading[:-1]), np.sin(heading[:-1])], axis=1) * step
    out: FloatArray = np.concatenate([[[0.0, 0.0]], np.cumsum(d, axis=0)])
    result: FloatArray = out - out.mean(axis=0)
    return result


def jagged_crack(
    rng: np.random.Generator,
    length_m: float,
    *,
    segment_m: float = 0.04,
    wiggle_rad: float = 0.25,
    drift_rad: float = 0.05,
) -> FloatArray:
    """A crack like the soffit scene's (``_place_crack``): straight segments of ``segment_m``
    with a slowly drifting heading and a jagged turn at each vertex; exactly ``length_m``."""
    n = max(3, math.ceil(length_m / segment_m))
    turns = np.cumsum(rng.normal(0.0, drift_rad, n)) + rng.normal(0.0, wiggle_rad, n)
    steps = (length_m / n) * np.stack([np.cos(turns), np.sin(turns)], axis=1)
    out: FloatArray = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
    result: FloatArray = out - out.mean(axis=0)
    return result


def labelled_map(
    rng: np.random.Generator,
    *,
    half_extent_m: float,
    spacing_m: float,
    jitter_m: float,
    noise_m: float,
) -> SyntheticMap:
    """An intact patch [-half, half]² (class 0) at a random pose."""
    lo, hi = np.full(2, -half_extent_m), np.full(2, half_extent_m)
    uv = lattice(rng, lo, hi, spacing_m=spacing_m, jitter_m=jitter_m)
    R = random_rotation(rng)
    origin = rng.uniform(-20, 20, 3)
    cid = np.zeros(uv.shape[0], dtype=np.int64)
    m = SyntheticMap(np.zeros((uv.shape[0], 3)), cid, uv, R, origin)
    pts = m.to_map(uv, np.asarray(rng.normal(0.0, noise_m, uv.shape[0]), dtype=np.float64))
    return SyntheticMap(pts, cid, uv, R, origin)


def label_shape(
    m: SyntheticMap,
    *,
    kind: str,
    size_m: tuple[float, float],
    angle_rad: float,
    center_uv: tuple[float, float] = (0.0, 0.0),
    class_value: int = 1,
) -> float:
    """Label the points inside a rectangle (``kind`` "rect", sides size_m) or ellipse
    ("ellipse", axes size_m) with ``class_value``; returns its true area (m²)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    d = m.uv - np.asarray(center_uv)
    x, y = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    a, b = size_m
    if kind == "rect":
        inside = (np.abs(x) <= a / 2) & (np.abs(y) <= b / 2)
        area = a * b
    else:
        inside = (x / (a / 2)) ** 2 + (y / (b / 2)) ** 2 <= 1.0
        area = math.pi * a * b / 4
    m.class_id[inside] = class_value
    return area


def label_crack(
    m: SyntheticMap,
    line_uv: FloatArray,
    *,
    width_m: float,
    spacing_m: float,
    class_value: int = 1,
) -> float:
    """Label the points within width/2 + spacing/2 of a crack's centre line; returns its
    length (m)."""
    near = polyline_distance(m.uv, line_uv) <= 0.5 * width_m + 0.5 * spacing_m
    m.class_id[near] = class_value
    return float(np.linalg.norm(np.diff(line_uv, axis=0), axis=1).sum())


def label_spall(
    m: SyntheticMap,
    rng: np.random.Generator,
    *,
    axes_m: tuple[float, float],
    depth_m: float,
    edge_fraction: float,
    angle_rad: float,
    noise_m: float,
    class_value: int = 2,
) -> tuple[float, float]:
    """An elliptical spall: points inside the outline move ``depth_m`` behind the surface on a
    flat bottom, linearly back to 0 over the outer ``edge_fraction`` of every ray; returns its
    (area m², volume m³). The points keep their place in the plane (a map samples the surface
    seen from the front)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    x = c * m.uv[:, 0] + s * m.uv[:, 1]
    y = -s * m.uv[:, 0] + c * m.uv[:, 1]
    rho = np.sqrt((x / (axes_m[0] / 2)) ** 2 + (y / (axes_m[1] / 2)) ** 2)
    inside = rho <= 1.0
    e = edge_fraction
    f = np.where(rho <= 1 - e, 1.0, np.clip((1 - rho) / e, 0.0, 1.0))
    w = -depth_m * f * inside + rng.normal(0.0, noise_m, rho.shape)
    m.points[:] = m.to_map(m.uv, np.asarray(w, dtype=np.float64))
    m.class_id[inside] = class_value
    area = math.pi * axes_m[0] * axes_m[1] / 4
    volume = 2.0 * area * depth_m * ((1 - e) ** 2 / 2 + e / 2 - e**2 / 3)
    return area, volume


__all__ = [
    "SyntheticMap",
    "jagged_crack",
    "label_crack",
    "label_shape",
    "label_spall",
    "labelled_map",
    "lattice",
    "polyline_distance",
    "random_rotation",
    "smooth_crack",
]
