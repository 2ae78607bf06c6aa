"""The simulator's ray caster: first hits of rays with a scene's triangle meshes.

Built once per :class:`~anomap.sim.scene.Scene` on Open3D's ``o3d.t.geometry.RaycastingScene``
(Intel Embree, a BVH over all triangles, multi-threaded), so every sensor model renders with a
real ray caster rather than a hand-made one. Each scene object is one Embree geometry; its
geometry id maps back to the object's ``instance_id``.

Precision. Embree works in float32: vertices and rays are rounded to ~6e-8 relative, and its
hit distance carries about 1e-6 relative error (a few µm at 10 m). Two things keep that out of
the results: the scene is shifted to its own centre before rounding (so float32 resolves
~1e-7 of the scene's half-size, not of its distance from the map origin), and by default
(``refine=True``) each hit distance is recomputed in float64 from the hit triangle's exact
float64 plane, so ``point`` lies on the labelled triangle's plane to ~1e-12 m. Only *which*
triangle is hit comes from float32: a ray within ~1e-6 m of a triangle edge may be given the
neighbour, whose plane the refined point then lies on, still within ~1e-6 m of the mesh. With
``refine=False`` ranges keep Embree's ~1e-6 relative error, far below any sensor's noise σ
(≥ 1 mm here), so "within 3σ" truth checks hold either way. ``cast(..., refine=False)``
turns it off for one cast (the colour camera's: its shading cannot tell µm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError
from anomap.sim import _parallel, _vec
from anomap.sim.scene import Scene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int32]
BoolArray = NDArray[np.bool_]

#: Rays per call into Open3D: bounds the float32 ray buffer (24 B/ray) and the result tensors
#: (~36 B/ray) to ~60 MB, while staying large enough that the per-call overhead is < 1 %.
DEFAULT_CHUNK_RAYS = 1 << 20

#: Rays per block of the numpy work around each Open3D call: its ~15 temporaries of a block
#: (≤ 1.5 MB each) stay in the L2/L3 cache instead of streaming a 50 MB array through memory
#: per operation, ~2x faster for a 1080p frame, element for element the same arithmetic.
_BLOCK_RAYS = 1 << 15

#: Open3D's ``RaycastingScene.INVALID_ID`` (geometry and primitive id of a miss), 2^32 - 1.
_INVALID = 0xFFFFFFFF


@dataclass(frozen=True, slots=True)
class Hits:
    """First hits of N rays, float64, map frame.

    range_m: (N,) distance along the unit ray to the hit, inf for a miss.
    instance_id: (N,) int32, the hit object's ``instance_id``, 0 for a miss.
    triangle_id: (N,) int32, index of the hit triangle in that object's ``triangles``, -1 for a
        miss.
    normal: (N, 3) unit normal of the hit triangle, turned to face the ray
        (``normal · direction <= 0``), 0 for a miss.
    point: (N, 3) ``origin + range_m * direction``, NaN for a miss.
    """

    range_m: FloatArray
    instance_id: IntArray
    triangle_id: IntArray
    normal: FloatArray
    point: FloatArray

    @property
    def hit(self) -> BoolArray:
        """(N,) True where the ray hit something."""
        out: BoolArray = self.instance_id > 0
        return out

    def __len__(self) -> int:
        return int(self.range_m.shape[0])


def _tensor(a: NDArray[np.float32]) -> Any:
    """A zero-copy Open3D tensor of the contiguous float32 array ``a``."""
    import open3d as o3d

    return o3d.core.Tensor.from_numpy(a)


def _rays(a: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        msg = f"{name} must be (N, 3), got shape {arr.shape}"
        raise InputError(msg)
    return arr


class SceneRaycaster:
    """First-hit ray casting on one scene's meshes (Open3D RaycastingScene, Embree).

    scene: the scene; objects with no triangles are skipped.
    nthreads: Embree threads per cast (0: all cores).
    chunk_rays: rays per Open3D call (bounds memory, see :data:`DEFAULT_CHUNK_RAYS`).
    refine: recompute each hit distance in float64 from the hit triangle's plane (see the
        module docstring); costs ~3–10 % of a cast (bench/bench_raycast.py).

    The instance is immutable after construction and may be shared between sensor renders.
    """

    __slots__ = (
        "__weakref__",
        "_chunk",
        "_geom_instance",
        "_nthreads",
        "_o3d_scene",
        "_offset",
        "_plane_d",
        "_plane_n",
        "_refine",
        "_tri_base",
        "scene",
    )

    def __init__(
        self,
        scene: Scene,
        *,
        nthreads: int = 0,
        chunk_rays: int = DEFAULT_CHUNK_RAYS,
        refine: bool = True,
    ) -> None:
        import open3d as o3d

        if chunk_rays <= 0:
            msg = f"chunk_rays must be > 0, got {chunk_rays}"
            raise InputError(msg)
        self.scene = scene
        self._nthreads = int(nthreads)
        self._chunk = int(chunk_rays)
        self._refine = bool(refine)
        meshes = [o for o in scene.objects if len(o.triangles) > 0]
        if meshes:
            lo = np.min([o.vertices.min(axis=0) for o in meshes], axis=0)
            hi = np.max([o.vertices.max(axis=0) for o in meshes], axis=0)
            self._offset = 0.5 * (lo + hi)
        else:
            self._offset = np.zeros(3)
        rc = o3d.t.geometry.RaycastingScene(nthreads=self._nthreads)
        geom_instance: list[int] = []
        geom_offset: list[int] = []
        normals: list[FloatArray] = []
        plane_d: list[FloatArray] = []
        n_tri = 0
        for obj in meshes:
            v = np.asarray(obj.vertices, dtype=np.float64)
            f = np.asarray(obj.triangles, dtype=np.int64)
            if f.min() < 0 or f.max() >= len(v):
                msg = f"object {obj.name!r}: triangle indices out of range of its vertices"
                raise InputError(msg)
            v32 = np.ascontiguousarray(v - self._offset, dtype=np.float32)
            f32 = np.ascontiguousarray(f, dtype=np.uint32)
            gid = rc.add_triangles(o3d.core.Tensor.from_numpy(v32), o3d.core.Tensor.from_numpy(f32))
            if gid != len(geom_instance):
                msg = "Open3D returned non-sequential geometry ids"  # relied on for the lookup
                raise RuntimeError(msg)
            geom_instance.append(obj.instance_id)
            geom_offset.append(n_tri)
            n_tri += len(f)
            # float64 planes of every triangle (in the shifted frame): exact normals and the
            # refinement of hit distances.
            a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
            n = np.cross(b - a, c - a)
            norm = np.linalg.norm(n, axis=1, keepdims=True)
            n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
            normals.append(n)
            plane_d.append(np.einsum("ij,ij->i", n, a - self._offset))
        self._o3d_scene = rc
        self._geom_instance = np.asarray([0, *geom_instance], dtype=np.int32)
        # Indexed by Open3D's geometry id + 1 (uint32, so a miss's INVALID_ID wraps to 0):
        # the first global triangle index of each geometry, and for a miss the offset that
        # sends its primitive id (also INVALID_ID) to ``n_tri``, a zero plane appended below.
        # Every ray then goes through the same gathers, hit or miss, with no index compaction.
        self._tri_base = np.asarray([n_tri - _INVALID, *geom_offset], dtype=np.int64)
        self._plane_n = np.concatenate([*normals, np.zeros((1, 3))])
        self._plane_d = np.concatenate([*plane_d, np.zeros(1)])

    def cast(
        self,
        origins: ArrayLike,
        directions: ArrayLike,
        *,
        refine: bool | None = None,
        unit: bool = False,
    ) -> Hits:
        """First hits of the rays ``origins + t · directions``, t > 0.

        origins: (N, 3), or (3,) for one origin shared by all rays (a camera; cheaper), map
            frame, m.
        directions: (N, 3); need not be unit: they are normalised in float64 and ``range_m``
            is in metres. A zero direction is a miss.
        refine: the float64 refinement of this cast (None: the raycaster's ``refine``); off,
            ranges keep Embree's ~1e-6 relative error (a colour camera's shading cannot tell).
        unit: the caller's directions are unit vectors already (a camera's rotated pixel
            rays, |d| = 1 to ~1e-16) or zero (no ray): used as they are, not normalised.
        Returns :class:`Hits` (float64).
        """
        do_refine = self._refine if refine is None else bool(refine)
        d = _rays(directions, "directions")
        o = np.asarray(origins, dtype=np.float64)
        if o.shape != (3,):
            o = _rays(o, "origins")
            if o.shape != d.shape:
                msg = f"origins {o.shape} and directions {d.shape} must have the same shape"
                raise InputError(msg)
        n = d.shape[0]
        d_unit = d if unit else np.empty((n, 3))
        good = np.empty(n, dtype=bool)
        hits = Hits(
            np.empty(n),
            np.empty(n, dtype=np.int32),
            np.empty(n, dtype=np.int32),
            np.empty((n, 3)),
            np.empty((n, 3)),
        )
        # With one origin, n·o of every triangle once per cast (the zero plane stays 0).
        num_table = None
        if do_refine and o.ndim == 1:
            num_table = self._plane_d - _vec.dot_vec(self._plane_n, o - self._offset)
        for start in range(0, n, self._chunk):
            stop = min(start + self._chunk, n)
            rays = np.empty((stop - start, 6), dtype=np.float32)

            def prepare(r: slice, start: int = start, rays: NDArray[np.float32] = rays) -> None:
                """Unit directions and Open3D's float32 rays of block ``r`` of the chunk."""
                sl = slice(start + r.start, start + r.stop)
                db = d[sl]
                if unit:
                    # a zero row is no ray; the others are unit already
                    np.not_equal(db[:, 0], 0.0, out=good[sl])
                    good[sl] |= db[:, 1] != 0.0
                    good[sl] |= db[:, 2] != 0.0
                else:
                    norm = _vec.norm_rows(db)
                    np.greater(norm, 0.0, out=good[sl])
                    if not good[sl].all():
                        norm = np.where(good[sl], norm, 1.0)
                    np.divide(db, norm[:, None], out=d_unit[sl])
                rays[r, :3] = (o if o.ndim == 1 else o[sl]) - self._offset
                rays[r, 3:] = d_unit[sl]

            _parallel.for_blocks(prepare, stop - start, _BLOCK_RAYS)
            ans = self._o3d_scene.cast_rays(_tensor(rays), nthreads=self._nthreads)
            answer = (
                ans["geometry_ids"].numpy(),
                ans["t_hit"].numpy(),
                ans["primitive_ids"].numpy(),
            )

            def finish(
                r: slice,
                start: int = start,
                answer: tuple[NDArray[np.uint32], NDArray[np.float32], NDArray[np.uint32]] = answer,
            ) -> None:
                sl = slice(start + r.start, start + r.stop)
                gid, t_hit, prim = answer
                self._finish(
                    o if o.ndim == 1 else o[sl],
                    d_unit[sl],
                    good[sl],
                    gid[r],
                    t_hit[r],
                    prim[r],
                    num_table,
                    hits,
                    sl,
                    do_refine,
                )

            _parallel.for_blocks(finish, stop - start, _BLOCK_RAYS)
        return hits

    def _finish(
        self,
        o: FloatArray,
        d: FloatArray,
        good: BoolArray,
        gid: NDArray[np.uint32],
        t_o3d: NDArray[np.float32],
        prim: NDArray[np.uint32],
        num_table: FloatArray | None,
        hits: Hits,
        sl: slice,
        refine: bool,
    ) -> None:
        """Fill ``hits[sl]`` (every element) from Open3D's answer for the rays from ``o`` (3,)
        or (m, 3) along unit ``d`` (m, 3); ``good``: the rays with a direction."""
        range_out, inst_out, tri_out = hits.range_m[sl], hits.instance_id[sl], hits.triangle_id[sl]
        normal_out, point_out = hits.normal[sl], hits.point[sl]
        # gid + 1 wraps a miss (INVALID_ID) to 0: instance 0, the zero plane (see __init__).
        g1 = gid + np.uint32(1)
        tri = np.take(self._tri_base, g1) + prim
        np.take(self._plane_n, tri, axis=0, out=normal_out)
        cos = _vec.dot_rows(normal_out, d)
        np.copyto(range_out, t_o3d)
        if refine:
            # Exact float64 distance to the hit triangle's plane. A miss has cos = 0 and keeps
            # Embree's inf.
            if num_table is not None:
                num = np.take(num_table, tri)
            else:
                num = np.take(self._plane_d, tri)
                num -= _vec.dot_rows(normal_out, o - self._offset)
            with np.errstate(divide="ignore", invalid="ignore"):
                t_ref = num / cos
                # A ray grazing the plane (|cos| tiny) keeps Embree's distance, which is
                # better conditioned there.
                ok = (np.abs(cos) > 1e-6) & (t_ref > 0) & np.isfinite(t_ref)
            np.copyto(range_out, t_ref, where=ok)
        np.take(self._geom_instance, g1, out=inst_out)
        # INVALID_ID read as int32 is -1, the miss value.
        np.copyto(tri_out, prim.view(np.int32))
        # Facing the ray: a surface seen from its back (an open mesh, a room box not flipped)
        # shades like its front.
        np.negative(normal_out, out=normal_out, where=(cos > 0)[:, None])
        if not good.all():
            bad = ~good
            inst_out[bad] = 0
            tri_out[bad] = -1
            range_out[bad] = np.inf
            normal_out[bad] = 0.0
        # o + d · r (a miss: d · inf, replaced by NaN).
        with np.errstate(invalid="ignore"):
            np.multiply(d, range_out[:, None], out=point_out)
        point_out += o
        miss = inst_out == 0
        if miss.any():
            np.copyto(point_out, np.nan, where=miss[:, None])

    def visible(
        self, origins: ArrayLike, targets: ArrayLike, *, tolerance_m: float = 1e-3
    ) -> BoolArray:
        """(N,) True where the segment from ``origins`` (N, 3)/(3,) to ``targets`` (N, 3) is
        free. Either end may lie on a surface (a sound source on a wall, a reflection point):
        the first and last ``tolerance_m`` of the segment are not tested, so an end point does
        not occlude itself (the cast starts ``tolerance_m`` along the segment)."""
        t = _rays(targets, "targets")
        o = np.asarray(origins, dtype=np.float64)
        o = np.broadcast_to(o, t.shape) if o.shape == (3,) else _rays(o, "origins")
        delta = t - o
        dist = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        unit = delta / np.where(dist > 0, dist, 1.0)[:, None]
        hits = self.cast(o + unit * tolerance_m, unit)
        out: BoolArray = (hits.range_m >= dist - 2.0 * tolerance_m) | (dist <= 2.0 * tolerance_m)
        return out
