"""What a scene's surfaces are at given points: temperature, colour, emissivity, reflectivity.

Pure functions of a :class:`~anomap.sim.scene.Scene` and hit arrays (the ray caster's
``instance_id`` (N,), ``point`` (N, 3), ``normal`` (N, 3), map frame). Everything is
vectorised: per-object properties are looked up by ``searchsorted`` on the sorted instance ids,
textures are evaluated once per texture kind on per-point parameters, and each
:class:`~anomap.sim.scene.SurfacePatch` is one vectorised pass over the points of its object.
Points with ``instance_id`` 0 (misses) or an unknown id get NaN.

Textures are procedural and deterministic from the 3D position (a hashed lattice value noise,
not a random generator), so every camera sees the same pattern at the same place, the way a
real surface looks the same in every frame; that is what feature matching and SfM on the
simulated images rely on.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError
from anomap.sim.scene import Material, Scene, SurfacePatch

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntpArray = NDArray[np.intp]

#: A polygon patch applies to points of its object within this distance of the polygon's
#: plane (plus its soft edge): a flat patch must not show through on the opposite face of a
#: thin wall or box (≥ 2 cm thick here).
POLYGON_PLANE_TOLERANCE_M = 0.01

_TEXTURE_CODES = ("none", "concrete", "metal", "painted", "brick", "tile", "checker", "screen")


# --------------------------------------------------------------------------------------------
# per-object lookups


# Row-wise products by einsum, not ``@``: numpy sends (N, 3) @ (3,) to BLAS, whose threads
# spin for such skinny products and run ~10x slower on a busy machine.
def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """(N,) ``a[i] · b`` for a (N, 3) and b (3,), or ``a[i] · b[i]`` for b (N, 3)."""
    out: FloatArray = np.einsum("ij,j->i" if b.ndim == 1 else "ij,ij->i", a, b)
    return out


def _norm(a: FloatArray) -> FloatArray:
    """(N,) Euclidean norms of the rows of a (N, 3)."""
    out: FloatArray = np.sqrt(np.einsum("ij,ij->i", a, a))
    return out


def _as_ids(instance_id: ArrayLike) -> NDArray[np.int64]:
    ids = np.asarray(instance_id)
    if ids.ndim != 1:
        msg = f"instance_id must be (N,), got shape {ids.shape}"
        raise InputError(msg)
    return ids.astype(np.int64, copy=False)


def _as_points(points: ArrayLike, n: int, name: str = "points") -> FloatArray:
    p = np.asarray(points, dtype=np.float64)
    if p.shape != (n, 3):
        msg = f"{name} must be (N, 3) with N = {n} (one per instance id), got shape {p.shape}"
        raise InputError(msg)
    return p


def object_index(scene: Scene, instance_id: ArrayLike) -> tuple[IntpArray, BoolArray]:
    """Index into ``scene.objects`` of each id, and whether the id is a scene object.

    instance_id: (N,) int. Returns index (N,) intp (0 where unknown) and known (N,) bool.
    """
    ids = _as_ids(instance_id)
    obj_ids = np.array([o.instance_id for o in scene.objects], dtype=np.int64)
    order = np.argsort(obj_ids)
    sorted_ids = obj_ids[order]
    if sorted_ids.size == 0:
        return np.zeros(ids.shape, dtype=np.intp), np.zeros(ids.shape, dtype=bool)
    pos = np.clip(np.searchsorted(sorted_ids, ids), 0, sorted_ids.size - 1)
    known: BoolArray = sorted_ids[pos] == ids
    index: IntpArray = np.where(known, order[pos], 0).astype(np.intp)
    return index, known


def _per_object(scene: Scene, instance_id: ArrayLike, values: list[float]) -> FloatArray:
    index, known = object_index(scene, instance_id)
    table = np.asarray(values, dtype=np.float64)
    out: FloatArray = np.where(known, table[index] if table.size else np.nan, np.nan)
    return out


def emissivity(scene: Scene, instance_id: ArrayLike) -> FloatArray:
    """(N,) long-wave IR emissivity of each hit's material; NaN for a miss."""
    return _per_object(scene, instance_id, [o.material.emissivity for o in scene.objects])


def lidar_reflectivity(scene: Scene, instance_id: ArrayLike) -> FloatArray:
    """(N,) LiDAR reflectivity 0..1 of each hit's material; NaN for a miss."""
    return _per_object(scene, instance_id, [o.material.lidar_reflectivity for o in scene.objects])


def depth_dropout(scene: Scene, instance_id: ArrayLike) -> FloatArray:
    """(N,) probability of no depth return at normal incidence; NaN for a miss."""
    return _per_object(scene, instance_id, [o.material.depth_dropout for o in scene.objects])


def object_temperature_c(scene: Scene, instance_id: ArrayLike) -> FloatArray:
    """(N,) the hit object's temperature outside any patch, °C; NaN for a miss."""
    return _per_object(scene, instance_id, [o.temperature_c for o in scene.objects])


# --------------------------------------------------------------------------------------------
# patches


def _segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from ``points`` (N, D) to the segment ``a``-``b`` (D,)."""
    ab = b - a
    denom = float(ab @ ab)
    rel = points - a
    t = np.zeros(points.shape[0]) if denom == 0.0 else np.clip(_dot(rel, ab) / denom, 0, 1)
    return _norm(rel - t[:, None] * ab)


def _soft_inside(signed_inside_m: FloatArray, edge_m: float) -> FloatArray:
    """Weight 0..1 from a signed distance (> 0 inside): a linear ramp of width ``edge_m``
    centred on the boundary, so the half-weight contour is the outline itself."""
    if edge_m <= 0:
        return (signed_inside_m >= 0).astype(np.float64)
    out: FloatArray = np.clip(0.5 + signed_inside_m / edge_m, 0.0, 1.0)
    return out


def _polygon_frame(polygon: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Centroid, unit normal (Newell's method, robust for non-convex polygons) and in-plane
    axes e1, e2 of a planar polygon (K, 3)."""
    nxt = np.roll(polygon, -1, axis=0)
    normal = np.array(
        [
            np.sum((polygon[:, 1] - nxt[:, 1]) * (polygon[:, 2] + nxt[:, 2])),
            np.sum((polygon[:, 2] - nxt[:, 2]) * (polygon[:, 0] + nxt[:, 0])),
            np.sum((polygon[:, 0] - nxt[:, 0]) * (polygon[:, 1] + nxt[:, 1])),
        ]
    )
    norm = float(np.linalg.norm(normal))
    if norm == 0.0:
        msg = "a polygon patch needs at least 3 non-collinear vertices"
        raise InputError(msg)
    normal /= norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return polygon.mean(axis=0), normal, e1, e2


def _polygon_weight(patch: SurfacePatch, points: FloatArray) -> FloatArray:
    poly = np.asarray(patch.polygon, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[0] < 3 or poly.shape[1] != 3:
        msg = f"polygon patch {patch.label!r} needs (K >= 3, 3) vertices, got {poly.shape}"
        raise InputError(msg)
    centre, normal, e1, e2 = _polygon_frame(poly)
    rel = points - centre
    height = _dot(rel, normal)
    q = np.stack([_dot(rel, e1), _dot(rel, e2)], axis=1)
    q_poly = np.stack([(poly - centre) @ e1, (poly - centre) @ e2], axis=1)
    inside = np.zeros(points.shape[0], dtype=bool)
    dist = np.full(points.shape[0], np.inf)
    # Crossing-number test and boundary distance, one vectorised pass per edge (K is small).
    for k in range(q_poly.shape[0]):
        a, b = q_poly[k], q_poly[(k + 1) % q_poly.shape[0]]
        crosses = (a[1] > q[:, 1]) != (b[1] > q[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[0] + (q[:, 1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
        inside ^= crosses & (q[:, 0] < x_at)
        dist = np.minimum(dist, _segment_distance(q, a, b))
    weight = _soft_inside(np.where(inside, dist, -dist), patch.edge_m)
    near_plane = np.abs(height) <= POLYGON_PLANE_TOLERANCE_M + patch.edge_m
    out: FloatArray = np.where(near_plane, weight, 0.0)
    return out


def patch_weight(patch: SurfacePatch, points: ArrayLike) -> FloatArray:
    """How much of ``patch`` applies at ``points`` (N, 3) of its object: (N,) in 0..1.

    disk: 3D distance d to ``center``; "uniform": 1 inside ``radius_m`` (a linear soft edge of
    ``edge_m`` centred on the rim when > 0); "gaussian": ``exp(-d² / (2 σ²))``, σ = radius / 2
    (not truncated: 13.5 % at the rim, 1.1 % at 1.5 radii).
    polygon: inside the planar polygon (crossing number in its plane, Newell normal), points
    within :data:`POLYGON_PLANE_TOLERANCE_M` + ``edge_m`` of the plane, soft edge ``edge_m``.
    polyline: distance to the segments below ``width_m / 2`` (soft edge ``edge_m``);
    "gaussian": σ = width / 4.
    The caller restricts ``points`` to the patch's object.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if patch.shape == "disk":
        d = _norm(p - np.asarray(patch.center, dtype=np.float64))
        if patch.profile == "gaussian":
            sigma = max(patch.radius_m / 2.0, 1e-9)
            out: FloatArray = np.exp(-0.5 * (d / sigma) ** 2)
            return out
        return _soft_inside(patch.radius_m - d, patch.edge_m)
    if patch.shape == "polygon":
        return _polygon_weight(patch, p)
    if patch.shape == "polyline":
        line = np.asarray(patch.polygon, dtype=np.float64)
        if line.ndim != 2 or line.shape[0] < 2 or line.shape[1] != 3:
            msg = f"polyline patch {patch.label!r} needs (K >= 2, 3) vertices, got {line.shape}"
            raise InputError(msg)
        d = np.full(p.shape[0], np.inf)
        for k in range(line.shape[0] - 1):
            d = np.minimum(d, _segment_distance(p, line[k], line[k + 1]))
        if patch.profile == "gaussian":
            sigma = max(patch.width_m / 4.0, 1e-9)
            return np.asarray(np.exp(-0.5 * (d / sigma) ** 2))
        return _soft_inside(patch.width_m / 2.0 - d, patch.edge_m)
    msg = f"unknown patch shape {patch.shape!r}; use 'disk', 'polygon' or 'polyline'"
    raise InputError(msg)


def in_patch(
    scene: Scene, instance_id: ArrayLike, points: ArrayLike, *, min_weight: float = 1e-3
) -> BoolArray:
    """(N,) True where any patch applies with weight > ``min_weight`` (truth tests exclude
    these points when they compare a pixel with its object's temperature or colour)."""
    ids = _as_ids(instance_id)
    p = _as_points(points, ids.size)
    out = np.zeros(ids.size, dtype=bool)
    for patch in scene.patches:
        sel = np.flatnonzero(ids == patch.object_id)
        if sel.size:
            out[sel] |= patch_weight(patch, p[sel]) > min_weight
    return out


def surface_temperature_c(scene: Scene, instance_id: ArrayLike, points: ArrayLike) -> FloatArray:
    """(N,) true surface temperature, °C: the object's ``temperature_c`` plus, for every patch
    on it, ``delta_t_c × patch_weight``. NaN for a miss.

    instance_id: (N,) int; points: (N, 3) map frame, on the surfaces.
    """
    ids = _as_ids(instance_id)
    p = _as_points(points, ids.size)
    temp = object_temperature_c(scene, ids)
    for patch in scene.patches:
        if patch.delta_t_c == 0.0:
            continue
        sel = np.flatnonzero(ids == patch.object_id)
        if sel.size:
            temp[sel] += patch.delta_t_c * patch_weight(patch, p[sel])
    return temp


# --------------------------------------------------------------------------------------------
# textures


def _hash01(*coords: NDArray[np.int64]) -> FloatArray:
    """Deterministic hash of integer lattice coordinates to [0, 1): large-prime mixing and
    the splitmix64 finaliser (Steele et al. 2014), wrapping uint64 arithmetic."""
    primes = (0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9)
    h = np.zeros(coords[0].shape, dtype=np.uint64)
    for c, prime in zip(coords, primes, strict=False):
        h ^= c.astype(np.uint64) * np.uint64(prime)
        h = (h ^ (h >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    h ^= h >> np.uint64(31)
    out: FloatArray = (h >> np.uint64(11)).astype(np.float64) * (1.0 / (1 << 53))
    return out


def value_noise_2d(u: FloatArray, v: FloatArray) -> FloatArray:
    """Smooth value noise in [0, 1) on the unit lattice: hashed corner values, bilinear with a
    smoothstep fade. u, v: (N,) lattice coordinates."""
    iu, iv = np.floor(u), np.floor(v)
    fu, fv = u - iu, v - iv
    su, sv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)
    i0, j0 = iu.astype(np.int64), iv.astype(np.int64)
    c00, c10 = _hash01(i0, j0), _hash01(i0 + 1, j0)
    c01, c11 = _hash01(i0, j0 + 1), _hash01(i0 + 1, j0 + 1)
    out: FloatArray = (c00 * (1 - su) + c10 * su) * (1 - sv) + (c01 * (1 - su) + c11 * su) * sv
    return out


def _tangent_coords(points: FloatArray, normals: FloatArray) -> tuple[FloatArray, FloatArray]:
    """In-surface coordinates (u, v), m: u along the horizontal tangent ``t1 = z × n / h``
    (h = |z × n| = sqrt(1 − n_z²)) and v up the surface along ``t2 = (z − n n_z) / h`` (= z on
    a wall, the up-slope tangent on a slope); on floors and ceilings (h < 0.3) u = x, v = y.
    t2 is even in n and t1's sign is fixed by its dominant component, so both sides of a
    surface show the same pattern. Written out per component (no (N, 3) temporaries): this
    runs on every pixel of a textured frame."""
    nrm = np.maximum(_norm(normals), 1e-12)
    nx, ny, nz = normals[:, 0] / nrm, normals[:, 1] / nrm, normals[:, 2] / nrm
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    h = np.sqrt(nx * nx + ny * ny)
    flat = h < 0.3
    h_safe = np.where(flat, 1.0, h)
    sign = np.where(np.abs(ny) >= np.abs(nx), -np.sign(ny), np.sign(nx))
    u = np.where(flat, x, sign * (nx * y - ny * x) / h_safe)
    v = np.where(flat, y, (h * h * z - nz * (nx * x + ny * y)) / h_safe)
    return u, v


def _texture_kind(
    kind: str, points: FloatArray, normals: FloatArray, scale: FloatArray, contrast: FloatArray
) -> FloatArray:
    """Brightness factor (N,) ≈ 1 ± contrast for one texture kind (per-point parameters)."""
    if kind == "checker":
        cell = np.floor(points / scale[:, None]).astype(np.int64).sum(axis=1)
        return np.asarray(1.0 + contrast * np.where(cell % 2 == 0, 1.0, -1.0))
    u, v = _tangent_coords(points, normals)
    u, v = u / scale, v / scale
    if kind == "concrete":
        # Aggregate speckle: two octaves, the fine one at a quarter of the feature size.
        n = 0.6 * value_noise_2d(u, v) + 0.4 * value_noise_2d(4.0 * u + 17.0, 4.0 * v + 31.0)
        return np.asarray(1.0 + contrast * (2.0 * n - 1.0))
    if kind == "metal":
        # Brushed metal: noise stretched 25× along u.
        n = value_noise_2d(u / 25.0, 4.0 * v)
        return np.asarray(1.0 + contrast * (2.0 * n - 1.0))
    if kind == "painted":
        n = value_noise_2d(u / 4.0, v / 4.0)
        return np.asarray(1.0 + 0.5 * contrast * (2.0 * n - 1.0))
    if kind == "brick":
        # Courses of height ``scale`` (brick + mortar), bricks 3 courses long (a 215 × 65 mm
        # brick with 10 mm joints), running bond; mortar joints 13 % of a course.
        row = np.floor(v)
        uu = u / 3.0 + 0.5 * (row % 2)
        col = np.floor(uu)
        joint = 0.13
        mortar = ((v - row) < joint) | ((uu - col) * 3.0 < joint)
        tone = 0.5 * (2.0 * _hash01(row.astype(np.int64), col.astype(np.int64)) - 1.0)
        return np.asarray(np.where(mortar, 1.0 - 2.0 * contrast, 1.0 + contrast * tone))
    if kind == "tile":
        # Square tiles of side ``scale`` with 5 % grout lines.
        grout = ((u - np.floor(u)) < 0.05) | ((v - np.floor(v)) < 0.05)
        return np.asarray(np.where(grout, 1.0 - 2.0 * contrast, 1.0))
    if kind == "screen":
        # A display: fine horizontal raster at a tenth of the scale.
        return np.asarray(1.0 + contrast * np.sin(20.0 * np.pi * v))
    return np.ones(points.shape[0])


def texture_factor(
    scene: Scene, instance_id: ArrayLike, points: ArrayLike, normals: ArrayLike
) -> FloatArray:
    """(N,) brightness factor of each hit's procedural texture (≈ 1 ± texture_contrast);
    1 for "none", NaN for a miss. points, normals: (N, 3) map frame."""
    ids = _as_ids(instance_id)
    p = _as_points(points, ids.size)
    nrm = _as_points(normals, ids.size, "normals")
    index, known = object_index(scene, ids)
    mats: list[Material] = [o.material for o in scene.objects]
    if not mats:
        return np.full(ids.size, np.nan)
    code = np.array([_TEXTURE_CODES.index(m.texture) for m in mats])[index]
    scale = np.array([max(m.texture_scale_m, 1e-6) for m in mats])[index]
    contrast = np.array([m.texture_contrast for m in mats])[index]
    out = np.ones(ids.size)
    for k, kind in enumerate(_TEXTURE_CODES):
        sel = np.flatnonzero(known & (code == k))
        if sel.size and kind != "none":
            out[sel] = _texture_kind(kind, p[sel], nrm[sel], scale[sel], contrast[sel])
    out[~known] = np.nan
    return out


def surface_rgb(
    scene: Scene, instance_id: ArrayLike, points: ArrayLike, normals: ArrayLike
) -> FloatArray:
    """(N, 3) diffuse reflectance 0..1 of each hit: ``albedo_rgb × texture_factor``, then
    every patch with an ``rgb`` blended in by ``rgb_alpha × patch_weight``. NaN for a miss.

    instance_id: (N,) int; points, normals: (N, 3) map frame (normals orient the textures).
    """
    ids = _as_ids(instance_id)
    p = _as_points(points, ids.size)
    index, known = object_index(scene, ids)
    albedo = np.array([o.material.albedo_rgb for o in scene.objects], dtype=np.float64)
    rgb = albedo.reshape(-1, 3)[index] if albedo.size else np.zeros((ids.size, 3))
    rgb = np.clip(rgb * texture_factor(scene, ids, p, normals)[:, None], 0.0, 1.0)
    for patch in scene.patches:
        if patch.rgb is None or patch.rgb_alpha <= 0:
            continue
        sel = np.flatnonzero(ids == patch.object_id)
        if sel.size:
            w = (patch.rgb_alpha * patch_weight(patch, p[sel]))[:, None]
            rgb[sel] = (1.0 - w) * rgb[sel] + w * np.asarray(patch.rgb, dtype=np.float64)
    rgb[~known] = np.nan
    return np.asarray(rgb)
