"""Triangle-mesh primitives for scene builders: boxes, cylinders, I-beams, quads, extrusions.

Pure numpy: a mesh is ``(vertices (V, 3) float64, triangles (F, 3) int32)`` with outward normals
(counter-clockwise seen from outside), so the ray caster's normals and the thermal model's
obliquity are right. Open3D's ``create_box``/``create_cylinder`` would do, but these keep the
exact dimensions and orientation that ground truth is measured against in plain arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Mesh = tuple[NDArray[np.float64], NDArray[np.int32]]


def _place(
    vertices: NDArray[np.float64], R: NDArray[np.float64] | None, center: NDArray[np.float64]
) -> NDArray[np.float64]:
    if R is not None:
        vertices = vertices @ np.asarray(R, dtype=np.float64).T
    return vertices + np.asarray(center, dtype=np.float64)


def box(center: ArrayLike3, size: ArrayLike3, *, R: NDArray[np.float64] | None = None) -> Mesh:
    """An axis-aligned (then rotated by ``R``) box of ``size`` (sx, sy, sz) at ``center``."""
    sx, sy, sz = (float(s) / 2 for s in size)
    v = np.array(
        [
            [-sx, -sy, -sz],
            [sx, -sy, -sz],
            [sx, sy, -sz],
            [-sx, sy, -sz],
            [-sx, -sy, sz],
            [sx, -sy, sz],
            [sx, sy, sz],
            [-sx, sy, sz],
        ],
        dtype=np.float64,
    )
    f = np.array(
        [
            [0, 2, 1],
            [0, 3, 2],  # -z
            [4, 5, 6],
            [4, 6, 7],  # +z
            [0, 1, 5],
            [0, 5, 4],  # -y
            [2, 3, 7],
            [2, 7, 6],  # +y
            [1, 2, 6],
            [1, 6, 5],  # +x
            [3, 0, 4],
            [3, 4, 7],
        ],  # -x
        dtype=np.int32,
    )
    return _place(v, R, np.asarray(center, dtype=np.float64)), f


def quad(
    corner: ArrayLike3, edge_u: ArrayLike3, edge_v: ArrayLike3, *, subdivisions: int = 1
) -> Mesh:
    """A flat rectangle ``corner + a·edge_u + b·edge_v`` (a, b in [0, 1]); its normal is
    ``edge_u × edge_v``. ``subdivisions`` splits it into a grid (for patches that need many
    vertices, e.g. a spall's depression)."""
    n = max(int(subdivisions), 1)
    a, b = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    c = np.asarray(corner, np.float64)
    u = np.asarray(edge_u, np.float64)
    w = np.asarray(edge_v, np.float64)
    v = c + a.reshape(-1, 1) * u + b.reshape(-1, 1) * w
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    p00, p10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    p01, p11 = idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    f = np.concatenate([np.stack([p00, p10, p11], 1), np.stack([p00, p11, p01], 1)])
    return v, f.astype(np.int32)


def cylinder(
    p0: ArrayLike3, p1: ArrayLike3, radius: float, *, segments: int = 24, capped: bool = True
) -> Mesh:
    """A cylinder (pipe, column, hanger rod) from ``p0`` to ``p1``."""
    p0 = np.asarray(p0, np.float64)
    p1 = np.asarray(p1, np.float64)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    if length <= 0:
        raise ValueError("cylinder needs two distinct end points")
    z = axis / length
    helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    ang = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.cos(ang)[:, None] * x + np.sin(ang)[:, None] * y
    v = np.concatenate([p0 + radius * ring, p1 + radius * ring])
    i = np.arange(segments)
    j = (i + 1) % segments
    side = np.concatenate(
        [np.stack([i, j, j + segments], 1), np.stack([i, j + segments, i + segments], 1)]
    )
    faces = [side]
    if capped:
        c0, c1 = len(v), len(v) + 1
        v = np.concatenate([v, p0[None], p1[None]])
        faces.append(np.stack([np.full(segments, c0), j, i], 1))
        faces.append(np.stack([np.full(segments, c1), i + segments, j + segments], 1))
    return v, np.concatenate(faces).astype(np.int32)


def i_beam(
    p0: ArrayLike3,
    p1: ArrayLike3,
    *,
    depth_m: float,
    flange_width_m: float,
    flange_thickness_m: float,
    web_thickness_m: float,
    up: ArrayLike3 = (0.0, 0.0, 1.0),
) -> Mesh:
    """A steel I-beam from ``p0`` to ``p1`` (centre line of the web), web along ``up``."""
    p0 = np.asarray(p0, np.float64)
    p1 = np.asarray(p1, np.float64)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    x = axis / length
    z = np.asarray(up, np.float64)
    z = z - x * (z @ x)
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    mid = (p0 + p1) / 2
    half = depth_m / 2 - flange_thickness_m / 2
    parts = [
        box(mid + R @ [0, 0, half], (length, flange_width_m, flange_thickness_m), R=R),
        box(mid - R @ [0, 0, half], (length, flange_width_m, flange_thickness_m), R=R),
        box(mid, (length, web_thickness_m, depth_m - 2 * flange_thickness_m), R=R),
    ]
    return merge(parts)


def merge(meshes: list[Mesh]) -> Mesh:
    """One mesh from several (for one object made of parts)."""
    vs, fs, offset = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + offset)
        offset += len(v)
    return np.concatenate(vs), np.concatenate(fs).astype(np.int32)


def flip(mesh: Mesh) -> Mesh:
    """The same surface with normals reversed (a room's walls seen from inside)."""
    v, f = mesh
    return v, f[:, ::-1].copy()


def rotation_z(angle_rad: float) -> NDArray[np.float64]:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


ArrayLike3 = tuple[float, float, float] | list[float] | NDArray[np.float64]
