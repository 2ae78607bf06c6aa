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

import functools
from collections.abc import Callable
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError
from anomap.sim import _parallel, _vec
from anomap.sim.scene import Material, Scene, SurfacePatch

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntpArray = NDArray[np.intp]
_T = TypeVar("_T")

#: A polygon patch applies to points of its object within this distance of the polygon's
#: plane (plus its soft edge): a flat patch must not show through on the opposite face of a
#: thin wall or box (≥ 2 cm thick here).
POLYGON_PLANE_TOLERANCE_M = 0.01

#: Points per block of the per-point work of textures: a block's ~30 temporaries (≤ 256 kB
#: each) stay in the CPU caches instead of streaming 16 MB arrays of a whole 1080p frame
#: through memory once per operation (~1.5x faster), and blocks run on all cores
#: (sim/_parallel.py); each point's arithmetic is the same.
_BLOCK_POINTS = 1 << 15

#: Fewest points for which :func:`_lattice_hash01` builds a table of the cells in view.
_HASH_TABLE_MIN_POINTS = 4096

#: Largest instance id :func:`object_index` resolves through a dense table (8 MB of intp).
_MAX_DENSE_ID = 1 << 20

_TEXTURE_CODES = ("none", "concrete", "metal", "painted", "brick", "tile", "checker", "screen")


# --------------------------------------------------------------------------------------------
# per-object lookups


# Row-wise products column by column (sim/_vec.py), not ``@``: numpy sends (N, 3) @ (3,) to
# BLAS, whose threads spin for such skinny products and run ~10x slower on a busy machine.
def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """(N,) ``a[i] · b`` for a (N, 3) and b (3,), or ``a[i] · b[i]`` for b (N, 3)."""
    if a.shape[-1] != 3:  # the 2D points of a polygon's plane
        out: FloatArray = np.einsum("ij,j->i" if b.ndim == 1 else "ij,ij->i", a, b)
        return out
    return _vec.dot_vec(a, b) if b.ndim == 1 else _vec.dot_rows(a, b)


def _norm(a: FloatArray) -> FloatArray:
    """(N,) Euclidean norms of the rows of a (N, 3) (or (N, 2))."""
    if a.shape[-1] != 3:
        out: FloatArray = np.sqrt(np.einsum("ij,ij->i", a, a))
        return out
    return _vec.norm_rows(a)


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
    if obj_ids.size == 0:
        return np.zeros(ids.shape, dtype=np.intp), np.zeros(ids.shape, dtype=bool)
    top = int(obj_ids.max())
    if ids.size and top <= _MAX_DENSE_ID:
        # Instance ids are small positive integers: one gather from a dense table (-1: not an
        # object) instead of a binary search per point (~20x faster on a 1080p frame).
        table = np.full(top + 2, -1, dtype=np.intp)
        table[obj_ids] = np.arange(obj_ids.size)
        # An id outside 0..top + 1 clips to 0 or top + 1, both -1 (ids are > 0 in a Scene).
        pos = np.take(table, ids, mode="clip")
        known: BoolArray = pos >= 0
        index: IntpArray = np.maximum(pos, 0)
        return index, known
    order = np.argsort(obj_ids)
    sorted_ids = obj_ids[order]
    spos = np.clip(np.searchsorted(sorted_ids, ids), 0, sorted_ids.size - 1)
    known = sorted_ids[spos] == ids
    index = np.where(known, order[spos], 0).astype(np.intp)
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


_PolygonGeometry = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, float]


def _per_patch_cache(fn: Callable[[SurfacePatch], _T]) -> Callable[[SurfacePatch], _T]:
    """``fn`` memoised per patch: patches are frozen and evaluated again every frame. A patch
    whose fields are not hashable (a list for a tuple) is computed every time."""
    cached = functools.lru_cache(maxsize=1024)(fn)

    def wrapper(patch: SurfacePatch) -> _T:
        try:
            hash(patch)
        except TypeError:
            return fn(patch)
        return cached(patch)

    return functools.wraps(fn)(wrapper)


@_per_patch_cache
def _polygon_geometry(patch: SurfacePatch) -> _PolygonGeometry:
    """Centre, unit normal, in-plane axes, the vertices in plane coordinates (K, 2) and the
    vertices' largest distance from the plane, of a polygon patch."""
    poly = np.asarray(patch.polygon, dtype=np.float64)
    if poly.ndim != 2 or poly.shape[0] < 3 or poly.shape[1] != 3:
        msg = f"polygon patch {patch.label!r} needs (K >= 3, 3) vertices, got {poly.shape}"
        raise InputError(msg)
    centre, normal, e1, e2 = _polygon_frame(poly)
    q_poly = np.stack([(poly - centre) @ e1, (poly - centre) @ e2], axis=1)
    off_plane = float(np.max(np.abs((poly - centre) @ normal)))
    for arr in (centre, normal, e1, e2, q_poly):
        arr.flags.writeable = False
    return centre, normal, e1, e2, q_poly, off_plane


def _polygon_weight(patch: SurfacePatch, points: FloatArray) -> FloatArray:
    centre, normal, e1, e2, q_poly, _ = _polygon_geometry(patch)
    out = np.zeros(points.shape[0])
    rel = points - centre
    height = _dot(rel, normal)
    # Only points near the plane can have weight (the others get 0, as do NaN points).
    near = np.flatnonzero(np.abs(height) <= POLYGON_PLANE_TOLERANCE_M + patch.edge_m)
    if near.size == 0:
        return out
    rel = rel[near]
    qx, qy = _dot(rel, e1), _dot(rel, e2)
    q = np.stack([qx, qy], axis=1)
    inside = np.zeros(near.size, dtype=bool)
    dist = np.full(near.size, np.inf)
    # The weight only needs the boundary distance where it is below edge_m / 2 (beyond, the
    # soft edge is saturated at 0 or 1), so each edge measures only the points in its box
    # widened by that much; the others keep a larger distance (or inf), with the same weight.
    reach = max(patch.edge_m, 0.0) / 2.0 + _margin_m(q_poly)
    k_n = q_poly.shape[0]
    # Each edge only concerns the points whose qy lies within its y-range widened by reach:
    # those it may cross (qy between its ends) or be close to. The points are bucketed by qy
    # once, so an edge runs its exact tests on the buckets it spans instead of every point
    # (a spall filling the view: 600 k points, 28 edges). The tests and their order per point
    # are unchanged (XOR and min are order-free), so the weights are bit for bit the same.
    rows = _QyBuckets(qy, q_poly[:, 1], reach)
    # Crossing-number test and boundary distance, one vectorised pass per edge (K is small).
    for k in range(k_n):
        a, b = q_poly[k], q_poly[(k + 1) % k_n]
        cand = rows.between(min(a[1], b[1]) - reach, max(a[1], b[1]) + reach)
        if cand.size == 0:
            continue
        cy = qy[cand]
        crosses = cand[(a[1] > cy) != (b[1] > cy)]
        if crosses.size:
            with np.errstate(divide="ignore", invalid="ignore"):
                x_at = a[0] + (qy[crosses] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            inside[crosses] ^= qx[crosses] < x_at
        lo, hi = np.minimum(a, b) - reach, np.maximum(a, b) + reach
        cx = qx[cand]
        close = cand[(cx >= lo[0]) & (cx <= hi[0]) & (cy >= lo[1]) & (cy <= hi[1])]
        if close.size:
            dist[close] = np.minimum(dist[close], _segment_distance(q[close], a, b))
    out[near] = _soft_inside(np.where(inside, dist, -dist), patch.edge_m)
    return out


#: Buckets of :class:`_QyBuckets` over a polygon's y-range.
_QY_BUCKETS = 64


class _QyBuckets:
    """Indices of points grouped by their in-plane y into equal buckets over the polygon's
    y-range (``ys`` widened by ``reach``), for ranges of y (:meth:`between`). Points outside
    that range (or NaN) can neither cross an edge nor be within reach of one: left out."""

    __slots__ = ("_order", "_scale", "_starts", "_y0")

    def __init__(self, qy: FloatArray, ys: FloatArray, reach: float) -> None:
        self._y0 = float(np.min(ys)) - reach
        span = float(np.max(ys)) + reach - self._y0
        self._scale = _QY_BUCKETS / span if span > 0 else 0.0
        with np.errstate(invalid="ignore"):
            f = np.floor((qy - self._y0) * self._scale)
            # out of range (and NaN, which compares False) to the bucket past the end
            f[~((f >= 0) & (f < _QY_BUCKETS))] = _QY_BUCKETS
        bucket = f.astype(np.int16)
        self._order = np.argsort(bucket, kind="stable")
        self._starts = np.searchsorted(bucket[self._order], np.arange(_QY_BUCKETS + 1))

    def between(self, y_lo: float, y_hi: float) -> IntpArray:
        """Indices (a superset, bucket-sorted) of the points with ``y_lo <= qy <= y_hi``."""
        k0 = max(int(np.floor((y_lo - self._y0) * self._scale)) - 1, 0)
        k1 = min(int(np.floor((y_hi - self._y0) * self._scale)) + 1, _QY_BUCKETS - 1)
        if k1 < k0:
            return self._order[:0]
        out: IntpArray = self._order[self._starts[k0] : self._starts[k1 + 1]]
        return out


def _polyline_vertices(patch: SurfacePatch) -> FloatArray:
    line = np.asarray(patch.polygon, dtype=np.float64)
    if line.ndim != 2 or line.shape[0] < 2 or line.shape[1] != 3:
        msg = f"polyline patch {patch.label!r} needs (K >= 2, 3) vertices, got {line.shape}"
        raise InputError(msg)
    return line


def _polyline_weight(patch: SurfacePatch, p: FloatArray) -> FloatArray:
    line = _polyline_vertices(patch)
    d = np.full(p.shape[0], np.inf)
    # Each segment measures only the points in its box widened by the patch's reach (beyond
    # it the weight is exactly 0 whatever the distance); a crack's segments are short.
    reach = _support_radius(patch) + _margin_m(line)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    for k in range(line.shape[0] - 1):
        a, b = line[k], line[k + 1]
        lo, hi = np.minimum(a, b) - reach, np.maximum(a, b) + reach
        box = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1])
        box &= (z >= lo[2]) & (z <= hi[2])
        close = np.flatnonzero(box)
        if close.size:
            d[close] = np.minimum(d[close], _segment_distance(p[close], a, b))
    # Non-finite points fail every box; measure them against every segment, as in general.
    bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
    for k in range(line.shape[0] - 1) if bad.size else ():
        d[bad] = np.minimum(d[bad], _segment_distance(p[bad], line[k], line[k + 1]))
    if patch.profile == "gaussian":
        sigma = max(patch.width_m / 4.0, 1e-9)
        return np.asarray(np.exp(-0.5 * (d / sigma) ** 2))
    return _soft_inside(patch.width_m / 2.0 - d, patch.edge_m)


def _margin_m(vertices: FloatArray) -> float:
    """Slack added to the boxes that bound where a patch has weight: far above the rounding
    of the coordinates (~1e-16 relative), far below any patch size."""
    return 1e-6 * (1.0 + float(np.max(np.abs(vertices), initial=0.0)))


def _support_radius(patch: SurfacePatch) -> float:
    """Distance from a disk's centre or a polyline beyond which ``patch_weight`` is exactly 0:
    the rim plus half the soft edge, or for "gaussian" 40 σ (exp(-800) underflows to 0)."""
    edge = max(patch.edge_m, 0.0)
    if patch.shape == "disk":
        if patch.profile == "gaussian":
            return 40.0 * max(patch.radius_m / 2.0, 1e-9)
        return patch.radius_m + edge / 2.0
    if patch.profile == "gaussian":
        return 40.0 * max(patch.width_m / 4.0, 1e-9)
    return patch.width_m / 2.0 + edge / 2.0


@_per_patch_cache
def _patch_bounds(patch: SurfacePatch) -> tuple[FloatArray, FloatArray] | None:
    """Axis-aligned box (lo, hi), map frame, outside which ``patch_weight`` is exactly 0, or
    None for a malformed patch (``patch_weight`` then raises on any point, as it should)."""
    try:
        if patch.shape == "disk":
            centre = np.asarray(patch.center, dtype=np.float64).reshape(3)
            r = _support_radius(patch) + _margin_m(centre)
            lo, hi = centre - r, centre + r
        elif patch.shape == "polygon":
            verts = np.asarray(patch.polygon, dtype=np.float64)
            *_, off_plane = _polygon_geometry(patch)
            # the polygon in its plane lies within its vertices' box widened by their
            # distance from the plane; weight reaches edge/2 beyond its outline and
            # tolerance + edge off the plane
            edge = max(patch.edge_m, 0.0)
            r = off_plane + edge / 2.0 + POLYGON_PLANE_TOLERANCE_M + edge + _margin_m(verts)
            lo, hi = verts.min(axis=0) - r, verts.max(axis=0) + r
        elif patch.shape == "polyline":
            verts = _polyline_vertices(patch)
            r = _support_radius(patch) + _margin_m(verts)
            lo, hi = verts.min(axis=0) - r, verts.max(axis=0) + r
        else:
            return None
    except (InputError, ValueError):
        return None
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return None
    lo.flags.writeable = False
    hi.flags.writeable = False
    return lo, hi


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
        return _polyline_weight(patch, p)
    msg = f"unknown patch shape {patch.shape!r}; use 'disk', 'polygon' or 'polyline'"
    raise InputError(msg)


#: Points per block of :class:`_PatchLookup` (consecutive points: a run of pixels of one image
#: row, or of one LiDAR firing sequence, is compact in space).
_BLOCK = 128


class _PatchLookup:
    """Which points each patch can apply to, without testing every point against every patch.

    A frame has ~2 M hits and a scene dozens of patches (the soffit's cracks), each covering a
    few hundred points. The points are cut into blocks of :data:`_BLOCK` consecutive ones with
    their bounding boxes, once; a patch then tests its box (:func:`_patch_bounds`) against the
    blocks, and only the points of the overlapping blocks. Points outside a patch's box have
    weight exactly 0, so skipping them changes no result.
    """

    __slots__ = ("_blocks", "_ids", "_points")

    def __init__(self, ids: NDArray[np.int64], points: FloatArray) -> None:
        self._ids = ids
        self._points = points
        self._blocks: tuple[FloatArray, FloatArray, NDArray[np.int64], NDArray[np.int64]] | None
        self._blocks = None

    def _block_bounds(self) -> tuple[FloatArray, FloatArray, NDArray[np.int64], NDArray[np.int64]]:
        """Per block: lower and upper corners (3, B) (column-wise: numpy's ``all(axis=1)``
        over 3 columns is ~30x slower than three comparisons), lowest and highest id."""
        if self._blocks is None:
            starts = np.arange(0, self._ids.size, _BLOCK)
            b_lo = np.ascontiguousarray(np.minimum.reduceat(self._points, starts, axis=0).T)
            b_hi = np.ascontiguousarray(np.maximum.reduceat(self._points, starts, axis=0).T)
            # A NaN in a block makes its bounds NaN: open them up to keep the block.
            nan = np.isnan(b_lo) | np.isnan(b_hi)
            b_lo[nan] = -np.inf
            b_hi[nan] = np.inf
            id_lo = np.minimum.reduceat(self._ids, starts)
            id_hi = np.maximum.reduceat(self._ids, starts)
            self._blocks = (b_lo, b_hi, id_lo, id_hi)
        return self._blocks

    def select(self, patch: SurfacePatch) -> IntpArray:
        """Sorted indices of the points of the patch's object inside its box (and any
        non-finite point of that object, for which ``patch_weight`` decides)."""
        ids, p = self._ids, self._points
        bounds = _patch_bounds(patch)
        n = ids.size
        oid = patch.object_id
        if bounds is None or n < 4 * _BLOCK:
            return np.flatnonzero(ids == oid)
        lo, hi = bounds
        b_lo, b_hi, id_lo, id_hi = self._block_bounds()
        overlap = (id_lo <= oid) & (id_hi >= oid)
        for k in range(3):
            overlap &= (b_lo[k] <= hi[k]) & (b_hi[k] >= lo[k])
        blocks = np.flatnonzero(overlap)
        if blocks.size == 0:
            return blocks
        cand = (blocks[:, None] * _BLOCK + np.arange(_BLOCK)).reshape(-1)
        cand = cand[cand < n]
        cand = cand[ids[cand] == oid]
        pc = np.take(p, cand, axis=0)
        keep = np.ones(cand.size, dtype=bool)
        for k in range(3):
            col = pc[:, k]
            keep &= (col >= lo[k]) & (col <= hi[k])
        if not keep.all():
            keep |= ~np.isfinite(pc).all(axis=1)
        out: IntpArray = cand[keep]
        return out


def in_patch(
    scene: Scene, instance_id: ArrayLike, points: ArrayLike, *, min_weight: float = 1e-3
) -> BoolArray:
    """(N,) True where any patch applies with weight > ``min_weight`` (truth tests exclude
    these points when they compare a pixel with its object's temperature or colour)."""
    ids = _as_ids(instance_id)
    p = _as_points(points, ids.size)
    out = np.zeros(ids.size, dtype=bool)
    lookup = _PatchLookup(ids, p)
    for patch in scene.patches:
        sel = lookup.select(patch)
        if sel.size:
            out[sel] |= patch_weight(patch, np.take(p, sel, axis=0)) > min_weight
    return out


def surface_temperature_c(scene: Scene, instance_id: ArrayLike, points: ArrayLike) -> FloatArray:
    """(N,) true surface temperature, °C: the object's ``temperature_c`` plus, for every patch
    on it, ``delta_t_c × patch_weight``. NaN for a miss.

    instance_id: (N,) int; points: (N, 3) map frame, on the surfaces.
    """
    ids = _as_ids(instance_id)
    p = _as_points(points, ids.size)
    temp = object_temperature_c(scene, ids)
    lookup = _PatchLookup(ids, p)
    for patch in scene.patches:
        if patch.delta_t_c == 0.0:
            continue
        sel = lookup.select(patch)
        if sel.size:
            temp[sel] += patch.delta_t_c * patch_weight(patch, np.take(p, sel, axis=0))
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


def _lattice_hash01(
    i: NDArray[np.int64], j: NDArray[np.int64], offsets: tuple[tuple[int, int], ...]
) -> list[FloatArray]:
    """``_hash01(i + di, j + dj)`` for each ``(di, dj)`` of ``offsets`` (each ≥ 0).

    The points of a frame fall on far fewer lattice cells than there are points, so when
    their cells span a window no larger than the points themselves, the hash is evaluated
    once per lattice point of that window and gathered: the same integers hashed, the same
    values, ~5x faster than hashing every point (the hash is ~20 uint64 passes)."""
    n = i.size
    if n >= _HASH_TABLE_MIN_POINTS:
        i_lo, i_hi, j_lo, j_hi = int(i.min()), int(i.max()), int(j.min()), int(j.max())
        di = max(o[0] for o in offsets)
        dj = max(o[1] for o in offsets)
        rows, cols = i_hi - i_lo + 1 + di, j_hi - j_lo + 1 + dj
        if rows * cols <= n:
            ii = np.arange(i_lo, i_lo + rows, dtype=np.int64)
            jj = np.arange(j_lo, j_lo + cols, dtype=np.int64)
            table = _hash01(*np.meshgrid(ii, jj, indexing="ij")).reshape(-1)
            lin = (i - i_lo) * cols + (j - j_lo)
            return [np.take(table, lin + (a * cols + b)) for a, b in offsets]
    return [_hash01(i + a, j + b) for a, b in offsets]


def value_noise_2d(u: FloatArray, v: FloatArray) -> FloatArray:
    """Smooth value noise in [0, 1) on the unit lattice: hashed corner values, bilinear with a
    smoothstep fade. u, v: (N,) lattice coordinates."""
    iu, iv = np.floor(u), np.floor(v)
    fu, fv = u - iu, v - iv
    su, sv = fu * fu * (3 - 2 * fu), fv * fv * (3 - 2 * fv)
    i0, j0 = iu.astype(np.int64), iv.astype(np.int64)
    c00, c10, c01, c11 = _lattice_hash01(i0, j0, ((0, 0), (1, 0), (0, 1), (1, 1)))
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
    nx, ny = normals[:, 0] / nrm, normals[:, 1] / nrm
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    h = np.sqrt(nx * nx + ny * ny)
    flat = h < 0.3
    # A view of one floor or ceiling is all flat, of one wall none: skip the other branch.
    if flat.all():
        return x.copy(), y.copy()
    nz = normals[:, 2] / nrm
    any_flat = bool(flat.any())
    h_safe = np.where(flat, 1.0, h) if any_flat else h
    sign = np.where(np.abs(ny) >= np.abs(nx), -np.sign(ny), np.sign(nx))
    u = sign * (nx * y - ny * x) / h_safe
    v = (h * h * z - nz * (nx * x + ny * y)) / h_safe
    if any_flat:
        u = np.where(flat, x, u)
        v = np.where(flat, y, v)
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
        (cell,) = _lattice_hash01(row.astype(np.int64), col.astype(np.int64), ((0, 0),))
        tone = 0.5 * (2.0 * cell - 1.0)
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
    return _texture_factor(scene, index, known, p, nrm)


def _texture_factor(
    scene: Scene, index: IntpArray, known: BoolArray, p: FloatArray, nrm: FloatArray
) -> FloatArray:
    """:func:`texture_factor` from :func:`object_index`'s ``index`` and ``known``."""
    n = index.size
    mats: list[Material] = [o.material for o in scene.objects]
    if not mats:
        return np.full(n, np.nan)
    tables = (
        np.array([_TEXTURE_CODES.index(m.texture) for m in mats]),
        np.array([max(m.texture_scale_m, 1e-6) for m in mats]),
        np.array([m.texture_contrast for m in mats]),
    )
    out = np.empty(n)

    def block(sl: slice) -> None:
        out[sl] = _texture_block(tables, index[sl], known[sl], p[sl], nrm[sl])

    _parallel.for_blocks(block, n, _BLOCK_POINTS)
    return out


def _texture_block(
    tables: tuple[NDArray[np.int_], FloatArray, FloatArray],
    index: IntpArray,
    known: BoolArray,
    p: FloatArray,
    nrm: FloatArray,
) -> FloatArray:
    """:func:`_texture_factor` of one block of points; ``tables``: each object's texture code,
    scale and contrast."""
    obj_code, obj_scale, obj_contrast = tables
    n = index.size
    code = np.take(obj_code, index)
    scale = np.take(obj_scale, index)
    contrast = np.take(obj_contrast, index)
    all_known = bool(known.all())
    # The texture kinds in view (an unknown point counts as object 0: harmless extra work).
    present = np.unique(obj_code[np.bincount(index, minlength=obj_code.size) > 0])
    out = np.ones(n)
    for k in present.tolist():
        kind = _TEXTURE_CODES[k]
        if kind == "none":
            continue
        if all_known and present.size == 1:
            # One kind everywhere (a view of one wall, floor or ceiling material): no gathers.
            out = _texture_kind(kind, p, nrm, scale, contrast)
            break
        sel = np.flatnonzero(known & (code == k))
        if sel.size:
            out[sel] = _texture_kind(
                kind,
                np.take(p, sel, axis=0),
                np.take(nrm, sel, axis=0),
                np.take(scale, sel),
                np.take(contrast, sel),
            )
    if not all_known:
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
    nrm = _as_points(normals, ids.size, "normals")
    index, known = object_index(scene, ids)
    albedo = np.array([o.material.albedo_rgb for o in scene.objects], dtype=np.float64)
    tex = _texture_factor(scene, index, known, p, nrm)
    if albedo.size == 0:
        rgb = np.clip(np.zeros((ids.size, 3)) * tex[:, None], 0.0, 1.0)
    else:
        rgb = np.empty((ids.size, 3))

        def shade(sl: slice) -> None:
            block = rgb[sl]
            np.take(albedo, index[sl], axis=0, out=block)
            block *= tex[sl, None]
            np.clip(block, 0.0, 1.0, out=block)

        _parallel.for_blocks(shade, ids.size, _BLOCK_POINTS)
    lookup = _PatchLookup(ids, p)
    for patch in scene.patches:
        if patch.rgb is None or patch.rgb_alpha <= 0:
            continue
        sel = lookup.select(patch)
        if sel.size:
            w = (patch.rgb_alpha * patch_weight(patch, np.take(p, sel, axis=0)))[:, None]
            # (1 - w) · rgb + w · colour, in place on one gathered copy (np.take: ~2x faster
            # than fancy indexing for (N, 3) rows); the same operations in the same order.
            blend = np.take(rgb, sel, axis=0)
            blend *= 1.0 - w
            blend += w * np.asarray(patch.rgb, dtype=np.float64)
            rgb[sel] = blend
    if not known.all():
        rgb[~known] = np.nan
    return rgb
