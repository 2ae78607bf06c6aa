"""Per-view change maps: each test capture against the nearest-pose capture of each baseline.

Ours (STF-Inspector compares objects only, Sec. 2.3; its misses of Sec. 3.1 are small wet patches
and changes an object mean dilutes). The stop-and-capture recording sees the opening from the
same 8 platform angles every inspection, so each test capture has a baseline capture that saw
nearly the same view. The baseline capture's depth and thermal are reprojected into the test
camera through the baseline depth and the relative pose of the global alignment (z-buffered
splatting), and the test is differenced per pixel:

- ``dz``: test depth minus reprojected baseline depth (m): a new (foreign) object or a member
  that moved toward the camera is nearer than *every* baseline, a member that moved away
  leaves pixels farther than every baseline;
- ``dT``: test thermal minus reprojected baseline thermal (°C), made relative per object (its
  median removed: ambient and per-object drift cancel, Fig. 9's idea per pixel), so a wet
  patch of a few centimetres stands out of its own member.

A pixel counts as changed only when it differs from every baseline (each baseline was taken
from a slightly different AGV pose, so reprojection artefacts at occlusion edges rarely agree
over all of them; the baselines' disagreement is the per-pixel noise).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from anomap.change.config import FeatureConfig
from anomap.core.transforms import transform_points
from anomap.mapping.quality import fit_plane

FloatArray = NDArray[np.float64]
K = TypeVar("K")


@dataclass(frozen=True, slots=True)
class ViewGrid:
    """A capture on the stride grid: depth_m (h, w) float64 (NaN: no return), thermal_c
    (h, w) float64 (NaN: rim or unseen), mask (h, w) int64 instance ids, fx_px the focal
    length on this grid, K (3, 3), T_map_cam (4, 4)."""

    depth_m: FloatArray
    thermal_c: FloatArray
    mask: NDArray[np.int64]
    K: FloatArray
    T_map_cam: FloatArray
    points_cam: FloatArray
    """(N, 3) valid points of the grid, camera frame."""
    flat_index: NDArray[np.intp]
    """(N,) their flat index on the grid."""
    filled: NDArray[np.bool_]
    """(N,) points whose depth is borrowed from the nearest return (no return of their own:
    grazing or dark surfaces the thermal camera still sees); they carry thermal only."""
    splat_values: FloatArray
    """(N, 3) what a reprojection carries per point: thermal °C, NaN for a borrowed depth
    (else 0), instance id (made once: a baseline view is reprojected into every sample)."""


def view_grid(
    depth_m: NDArray[np.floating],
    thermal_c: NDArray[np.floating],
    mask: NDArray[np.integer],
    rays_z1: FloatArray,
    K: FloatArray,
    T_map_cam: FloatArray,
    *,
    stride: int,
    thermal_edge_c: float = 4.0,
    thermal_edge_px: int = 1,
    fill_px: int = 12,
    planes_map: Mapping[int, Plane] | None = None,
    max_depth_m: float = 6.0,
) -> ViewGrid:
    """A capture (full-resolution depth (H, W), thermal (H, W), mask (H, W), rays (H*W, 3), K
    of the full frame) subsampled on every ``stride``-th row and column.

    Pixels without a return that the thermal camera sees get a depth (``filled``: they carry
    thermal only): on their instance's plane (``planes_map``, map frame, object_planes) when
    it has one, else the nearest return's within ``fill_px``."""
    h, w = depth_m.shape
    d = np.asarray(depth_m, dtype=np.float64)[::stride, ::stride]
    t = np.asarray(thermal_c, dtype=np.float64)[::stride, ::stride]
    m = np.asarray(mask, dtype=np.int64)[::stride, ::stride]
    if thermal_edge_c > 0 and thermal_edge_px > 0:
        t = _drop_thermal_edges(t, thermal_edge_c, thermal_edge_px)
    r = rays_z1.reshape(h, w, 3)[::stride, ::stride].reshape(-1, 3)
    want = np.isfinite(t)
    d_all = d
    if planes_map:
        planes = planes_in_camera(planes_map, np.asarray(T_map_cam, dtype=np.float64))
        d_all = _fill_planes(d, m, r, want, planes, max_depth_m=max_depth_m)
    d_all = _fill_depth(d_all, want, max_px=fill_px, mask=m)
    flat = np.flatnonzero(np.isfinite(d_all.reshape(-1)))
    pts = r[flat] * d_all.reshape(-1)[flat, None]
    filled = ~np.isfinite(d.reshape(-1)[flat])
    Ks = np.array(K, dtype=np.float64)
    Ks[0, :] /= stride
    Ks[1, :] /= stride
    # pixel centres: full-frame pixel k*stride maps to grid pixel k
    values = np.column_stack(
        [
            t.reshape(-1)[flat],
            np.where(filled, np.nan, 0.0),
            m.reshape(-1)[flat].astype(np.float64),
        ]
    )
    T = np.asarray(T_map_cam, dtype=np.float64)
    return ViewGrid(d, t, m, Ks, T, pts, flat, filled, values)


class Plane(NamedTuple):
    """The plane ``normal . p = offset_m`` (unit normal (3,)) in some frame."""

    normal: FloatArray
    offset_m: float


def object_planes(
    points: Mapping[int, FloatArray],
    labels: Mapping[int, str],
    *,
    min_points: int = 50,
    max_rms_m: float = 0.005,
    max_group_points: int = 20000,
) -> dict[int, Plane]:
    """The plane each instance lies on, where it is flat (map frame): its own points (id ->
    (N, 3)) when it has ``min_points`` of them within ``max_rms_m`` RMS of one plane; else,
    for a labelled instance, the plane of all instances of its class when they lie on one
    (a suspended ceiling's tiles) and its own few points agree with it. Instances of neither
    kind (ducts, pipes, beams, walls of a room) get none.

    Ours, for :func:`view_grid`: the L515 returns almost nothing from a ceiling tile seen
    more than ~78 degrees off its normal (2-5 of ~450 view pixels in the plenum), but the
    thermal camera sees it."""
    out: dict[int, Plane] = {}

    def fit(p: FloatArray) -> Plane | None:
        if p.shape[0] < max(min_points, 3):
            return None
        n, off = fit_plane(p)
        if math.sqrt(float(np.mean((p @ n + off) ** 2))) > max_rms_m:
            return None
        return Plane(n, -off)

    for oid, p in points.items():
        plane = fit(p)
        if plane is not None:
            out[oid] = plane
    groups: dict[str, list[int]] = {}
    for oid, lab in labels.items():
        if lab:
            groups.setdefault(lab, []).append(oid)
    rng = np.random.default_rng(0)
    for members in groups.values():
        todo = [i for i in members if i not in out]
        if not todo:
            continue
        have = [points[i] for i in members if i in points and points[i].shape[0]]
        if not have:
            continue
        p = np.concatenate(have)
        if p.shape[0] > max_group_points:
            p = p[rng.choice(p.shape[0], max_group_points, replace=False)]
        plane = fit(p)
        if plane is None:
            continue
        for oid in todo:
            own = points.get(oid)
            if own is not None and own.shape[0]:
                off = np.abs(own @ plane.normal - plane.offset_m)
                if float(off.max()) > 2.0 * max_rms_m:
                    continue
            out[oid] = plane
    return out


def _fill_planes(
    d: FloatArray,
    mask: NDArray[np.int64],
    rays_z1: FloatArray,
    want: NDArray[np.bool_],
    planes_cam: Mapping[int, Plane],
    *,
    max_depth_m: float,
) -> FloatArray:
    """Depth (h, w) with the holes where ``want`` holds and the pixel's instance has a plane
    (camera frame) filled by the intersection of the pixel's ray (rays_z1 (h*w, 3)) with
    it, where that lies in front of the camera within ``max_depth_m``.

    Ours: a wet patch on a tile the depth camera returns nothing from (see object_planes)
    had only the nearest other surface's depth, which put its 3D patch and its place in the
    baselines' views on the wrong surface."""
    holes = want & ~np.isfinite(d) & (mask > 0)
    if not holes.any() or not planes_cam:
        return d
    out = d.copy()
    ids = mask.reshape(-1)
    hole_idx = np.flatnonzero(holes.reshape(-1))
    hole_ids = ids[hole_idx]
    for oid in np.unique(hole_ids).tolist():
        plane = planes_cam.get(int(oid))
        if plane is None:
            continue
        at = hole_idx[hole_ids == oid]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = plane.offset_m / (rays_z1[at] @ plane.normal)
        ok = np.isfinite(z) & (z > 0) & (z <= max_depth_m)
        out.reshape(-1)[at[ok]] = z[ok]
    return out


def planes_in_camera(planes_map: Mapping[int, Plane], T_map_cam: FloatArray) -> dict[int, Plane]:
    """The planes (map frame) in the camera frame of ``T_map_cam`` (4, 4)."""
    R, t = T_map_cam[:3, :3], T_map_cam[:3, 3]
    return {
        k: Plane(R.T @ p.normal, float(p.offset_m - p.normal @ t)) for k, p in planes_map.items()
    }


def _fill_depth(
    d: FloatArray,
    want: NDArray[np.bool_],
    *,
    max_px: int,
    mask: NDArray[np.int64] | None = None,
) -> FloatArray:
    """Depth (h, w) with the holes where ``want`` holds filled from the nearest return within
    ``max_px`` (how the capture's thermal was sampled there, anomap.change.capture); with
    ``mask`` (h, w instance ids), from the nearest return of the same instance where it has
    one that close.

    Ours: the underside of a beam's flange seen at a grazing angle returns nothing; the
    nearest return of any instance there is often a surface metres behind it, which put the
    flange's pixels (and their 3D patches) far from the flange."""
    from scipy import ndimage

    valid = np.isfinite(d)
    holes = want & ~valid
    if max_px <= 0 or not holes.any() or not valid.any():
        return d
    out = d.copy()
    if mask is not None:
        # compact labels: ids may be large (the geometric segmenter's per-capture strides)
        at = np.flatnonzero((holes & (mask > 0)).reshape(-1))
        uniq, inv = np.unique(mask.reshape(-1)[at], return_inverse=True)
        compact = np.zeros(holes.size, dtype=np.intp)
        compact[at] = inv.reshape(-1) + 1
        for k, sl in enumerate(ndimage.find_objects(compact.reshape(holes.shape)), start=1):
            if sl is None:
                continue
            ys = slice(max(sl[0].start - max_px, 0), sl[0].stop + max_px)
            xs = slice(max(sl[1].start - max_px, 0), sl[1].stop + max_px)
            own = mask[ys, xs] == uniq[k - 1]
            own_valid = valid[ys, xs] & own
            if not own_valid.any():
                continue
            dist, (iy, ix) = ndimage.distance_transform_edt(~own_valid, return_indices=True)
            use = holes[ys, xs] & own & (dist <= max_px)
            box = out[ys, xs]
            box[use] = d[ys, xs][iy[use], ix[use]]
        holes = holes & ~np.isfinite(out)
        if not holes.any():
            return out
    dist, (iy, ix) = ndimage.distance_transform_edt(~valid, return_indices=True)
    use = holes & (dist <= max_px)
    out[use] = d[iy[use], ix[use]]
    return out


def _drop_thermal_edges(t: FloatArray, range_c: float, half_px: int) -> FloatArray:
    """NaN where the thermal values within ``half_px`` span more than ``range_c``: the thermal
    camera sits beside the depth camera, so a hot or cold edge lands on the neighbouring
    surface by parallax, and differently from every pose; a wet patch's gentle gradient stays."""
    import cv2

    k = np.ones((2 * half_px + 1, 2 * half_px + 1), np.uint8)
    ok = np.isfinite(t)
    hi = cv2.dilate(np.where(ok, t, -1e6).astype(np.float32), k)
    lo = cv2.erode(np.where(ok, t, 1e6).astype(np.float32), k)
    out: FloatArray = np.where(ok & (hi - lo <= range_c), t, np.nan)
    return out


def splat(
    points_cam: FloatArray, values: FloatArray, K: FloatArray, shape: tuple[int, int]
) -> tuple[FloatArray, FloatArray]:
    """Z-buffered projection of points (N, 3) in a pinhole camera (K, undistorted) onto an
    (h, w) grid: (depth (h, w), values (h, w, ...)) of the nearest point per pixel (values
    (N,) or (N, k)), NaN where none.
    Each point also fills its right/lower neighbours (2 x 2 footprint) so that a grid of the
    same density leaves no holes."""
    h, w = shape
    # integer indices throughout: boolean masks of (N, k) arrays cost more than the rest
    front = np.flatnonzero(points_cam[:, 2] > 1e-3)
    z = points_cam[front, 2]
    # + 1e-6 px: a point at a pixel centre (the same grid reprojected onto itself) stays in
    # its own pixel despite rounding
    u0 = np.floor(K[0, 0] * points_cam[front, 0] / z + K[0, 2] + 1e-6).astype(np.int64)
    v0 = np.floor(K[1, 1] * points_cam[front, 1] / z + K[1, 2] + 1e-6).astype(np.int64)
    # the nearest point of each pixel: far to near in whole millimetres (a 16-bit key, which
    # numpy sorts by radix), written in that order so that the nearest is written last
    inside = np.flatnonzero((u0 >= -1) & (u0 < w) & (v0 >= -1) & (v0 < h))
    key = (65535 - np.minimum(z[inside] * 1000.0 + 0.5, 65535)).astype(np.uint16)
    order = inside[np.argsort(key, kind="stable")]
    # one pixel border on the left and top so that the footprint of a point just outside
    # the grid still reaches into it
    W = w + 1
    near_flat = np.full((h + 1) * W, -1, dtype=np.int64)
    near_flat[(v0[order] + 1) * W + (u0[order] + 1)] = order
    # the 2 x 2 footprint: the nearest of a pixel's own point and those of its left, upper and
    # upper-left neighbours (the nearest over a union is the nearest of the nearests)
    near = near_flat.reshape(h + 1, W)
    zpad = np.where(near >= 0, z[np.maximum(near, 0)], np.inf)
    best, best_z = near[1:, 1:], zpad[1:, 1:]
    lower, upper = slice(1, None), slice(None, -1)
    for sy, sx in ((lower, upper), (upper, lower), (upper, upper)):
        # ties (one surface sampled twice) go to the later point, as in a far-to-near write
        nearer = (zpad[sy, sx] < best_z) | ((zpad[sy, sx] == best_z) & (near[sy, sx] > best))
        best = np.where(nearer, near[sy, sx], best)
        best_z = np.where(nearer, zpad[sy, sx], best_z)
    best_flat = best.reshape(-1)
    have = np.flatnonzero(best_flat >= 0)
    depth = np.full(h * w, np.nan)
    val = np.full((h * w, *values.shape[1:]), np.nan)
    depth[have] = z[best_flat[have]]
    val[have] = np.take(values, front[best_flat[have]], axis=0)
    return depth.reshape(h, w), val.reshape((h, w, *values.shape[1:]))


class Reprojected(NamedTuple):
    """A baseline view as the test camera would see it, each (h, w) on the test's grid:
    depth_m (NaN: none, or only a borrowed depth), thermal_c, instance_id (0: none)."""

    depth_m: FloatArray
    thermal_c: FloatArray
    instance_id: NDArray[np.int64]


def reproject_view(test: ViewGrid, base: ViewGrid, T_testmap_basemap: FloatArray) -> Reprojected:
    """The baseline view's depth, thermal and instance ids as the test camera would see them
    (z-buffered, see :func:`splat`)."""
    T = np.linalg.inv(test.T_map_cam) @ T_testmap_basemap @ base.T_map_cam
    p = transform_points(T, base.points_cam)
    # the second channel marks borrowed depths (NaN): only real returns give depth
    depth, packed = splat(p, base.splat_values, test.K, test.depth_m.shape)
    real = np.isfinite(packed[..., 1])
    inst = np.nan_to_num(packed[..., 2], nan=0.0).astype(np.int64)
    return Reprojected(np.where(real, depth, np.nan), packed[..., 0], inst)


def nearest_view(T_test: FloatArray, T_bases: list[FloatArray]) -> int:
    """Index of the baseline pose (4, 4 each, same frame as T_test) whose optical axis is
    closest to the test's, ties by position."""
    z_t = T_test[:3, 2]
    best, best_k = -math.inf, 0
    for k, T in enumerate(T_bases):
        score = float(z_t @ T[:3, 2]) - 0.1 * float(np.linalg.norm(T[:3, 3] - T_test[:3, 3]))
        if score > best:
            best, best_k = score, k
    return best_k


@dataclass(frozen=True, slots=True)
class ViewChange:
    """Per-view change features of one test inspection against its baselines (ours).

    near_area_m2 / far_area_m2: the largest connected region nearer (farther) than every
    baseline by more than the depth tolerance, over the views (m² on the surface): a foreign
    object, a member's end moved along its axis, a member moved toward or away from the hub.
    obj_dz_m: the largest |median depth change| of an object that all baselines agree on.
    obj_changed_fraction: the largest share of an object's pixels changed in depth the same way
    against every baseline. cold_patch_c: the most negative mean over a surface patch of the
    relative thermal change (test minus baseline, each object's own median change removed; the
    least cold over the baselines), °C. cold_fraction: the largest share of an object's pixels
    colder than ``VIEW_COLD_THRESHOLD_C`` relative to its own change against every baseline.
    cold_patch_agreed_c: the same, each spot penalised by how much the baselines disagree on it
    (max - min over the baselines; their disagreement is the spot's noise), °C.
    cold_object_c: the coldest object's median thermal change relative to the view's passive
    surfaces (the least cold over the baselines), °C: a member wet over all it shows.
    views: test views compared.
    """

    near_area_m2: float
    far_area_m2: float
    obj_dz_m: float
    obj_changed_fraction: float
    cold_patch_c: float
    cold_fraction: float
    cold_patch_agreed_c: float
    cold_object_c: float
    views: int
    object_cold_patch_c: dict[int, float] = field(default_factory=dict)
    """Per object id, its coldest patch over the views (°C), for the history's floor."""


def _surface_patch_mean(
    g: ViewGrid,
    rel: FloatArray,
    *,
    patch_m: float,
    min_pixels: int,
    clip_c: float,
    min_fraction: float = 0.5,
) -> FloatArray:
    """(nb, h, w) mean of ``rel`` (nb, h, w) over each pixel's patch **on the surface**: the
    pixels of the same object whose 3D points fall in the same ``patch_m`` voxel (camera
    frame) as the pixel's own, in two grids half a voxel apart, the warmer of the two; NaN
    with fewer than ``min_pixels`` values or when less than ``min_fraction`` of the object's
    pixels there have one (the rest were compared with another surface: the foot of a
    foreign object, a moved member's edge).

    Ours. A box of pixels sized by the view's median depth cut a wet patch on a beam flange
    seen at a grazing angle (a few rows tall) with the dry rows around it; on the surface the
    patch is the same few centimetres at any angle and depth. Each pixel is clipped to
    ``+-clip_c`` first: a pixel whose thermal sample lies on the neighbouring hot or chilled
    member (thermal parallax at an edge) moves its patch by at most clip_c / min_pixels.
    """
    nb, h, w = rel.shape
    mask = g.mask.reshape(-1)
    flat = g.flat_index
    use = np.flatnonzero(mask[flat] > 0)
    out = np.full((nb, h * w), np.nan)
    if use.size == 0:
        return out.reshape(nb, h, w)
    pix = flat[use]
    vals = np.clip(rel.reshape(nb, -1)[:, pix], -clip_c, clip_c)
    fin = np.isfinite(vals)
    vals0 = np.where(fin, vals, 0.0)
    # two voxel grids, the second shifted by half a voxel along every axis; a pixel's patch is
    # the warmer of its two voxels: a wet patch (larger than a voxel) is cold in both, a few
    # pixels' worth of structure cut by one grid's boundary is not
    means = []
    for shift in (0.0, 0.5):
        key = _voxel_keys(mask[pix], g.points_cam[use] + shift * patch_m, patch_m)
        uniq, inv = np.unique(key, return_inverse=True)
        inv = inv.reshape(-1)
        total = np.bincount(inv, minlength=uniq.size).astype(np.float64)
        grid = np.full((nb, pix.size), np.nan)
        for i in range(nb):
            n = np.bincount(inv, weights=fin[i], minlength=uniq.size)
            s = np.bincount(inv, weights=vals0[i], minlength=uniq.size)
            enough = (n >= min_pixels) & (n >= min_fraction * total)
            grid[i] = np.where(enough, s / np.maximum(n, 1), np.nan)[inv]
        means.append(grid)
    both = np.isfinite(means[0]) & np.isfinite(means[1])
    out[:, pix] = np.where(both, np.maximum(means[0], means[1]), np.nan)
    return out.reshape(nb, h, w)


def _voxel_keys(ids: NDArray[np.integer], points: FloatArray, voxel_m: float) -> NDArray[np.int64]:
    """(K,) one int64 per (instance id (K,), voxel of points (K, 3)): 20 bits of id, 14 bits
    per axis (+-8192 voxels: +-80 m at 1 cm)."""
    bits, off = 14, 1 << 13
    v = np.clip(np.floor(points / voxel_m).astype(np.int64) + off, 0, 2 * off - 1)
    i = np.asarray(ids, dtype=np.int64) & ((1 << 20) - 1)
    out: NDArray[np.int64] = (
        (i << (3 * bits)) | (v[:, 0] << (2 * bits)) | (v[:, 1] << bits) | v[:, 2]
    )
    return out


def _local_min(
    t: FloatArray,
    half_px: int,
    *,
    max_drop_c: float,
    ids: NDArray[np.int64] | None = None,
    centre_ids: NDArray[np.int64] | None = None,
) -> FloatArray:
    """(h, w) the smallest finite value of ``t`` within ``half_px`` pixels (grey erosion), but
    at most ``max_drop_c`` below the pixel's own; NaN where ``t`` is NaN. With ``ids`` (the
    instance of each value) and ``centre_ids`` (h, w each), only values of the centre pixel's
    instance count.

    Ours: a test pixel is cold only when it is colder than every baseline value of the same
    object near it. The thermal camera's registration to depth is off by a pixel or two
    wherever the depth is borrowed (no return) or at an occlusion edge, and differently from
    each pose, so a thermal edge lands a little elsewhere in every view; a wet patch is colder
    than all the dry surface around the same place. The bound (and the ids) keep a chilled
    pipe beside a tile from making the tile look warm."""
    if half_px <= 0:
        return t
    lo = np.full(t.shape, np.inf)
    for cand, cand_ids in _neighbours(t, ids, half_px):
        if ids is not None and centre_ids is not None:
            cand = np.where(cand_ids == centre_ids, cand, np.inf)
        np.minimum(lo, cand, out=lo)
    out: FloatArray = np.where(np.isfinite(t), np.maximum(lo, t - max_drop_c), np.nan)
    return out


def _neighbours(
    t: FloatArray, ids: NDArray[np.int64] | None, half_px: int
) -> Iterator[tuple[FloatArray, NDArray[np.int64]]]:
    """For each offset of the (2 half_px + 1)² window, ``t`` (h, w) and ``ids`` (h, w; zeros
    when None) moved by it: views of copies padded with +inf and id -1, NaN read as +inf."""
    h, w = t.shape
    r = half_px
    pad_t = np.full((h + 2 * r, w + 2 * r), np.inf)
    pad_t[r : r + h, r : r + w] = np.where(np.isfinite(t), t, np.inf)
    pad_i = np.full((h + 2 * r, w + 2 * r), -1, dtype=np.int64)
    pad_i[r : r + h, r : r + w] = 0 if ids is None else ids
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            yield pad_t[dy : dy + h, dx : dx + w], pad_i[dy : dy + h, dx : dx + w]


def _beside_colder(
    t: FloatArray, mask: NDArray[np.int64], half_px: int, *, contrast_c: float
) -> NDArray[np.bool_]:
    """(h, w) pixels within ``half_px`` of a pixel of another instance that is more than
    ``contrast_c`` colder than the pixel's own instance (its median). Ours: where the thermal
    camera's parallax may have put the colder member's temperature on this one."""
    h, w = t.shape
    out = np.zeros((h, w), dtype=bool)
    if half_px <= 0 or not np.isfinite(t).any():
        return out
    ids = mask.reshape(-1)
    tf = t.reshape(-1)
    ok = np.isfinite(tf) & (ids > 0)
    if not ok.any():
        return out
    n = int(ids.max()) + 1
    # each instance's median, by sorting once
    order = np.argsort(ids[ok], kind="stable")
    sid, st = ids[ok][order], tf[ok][order]
    starts = np.flatnonzero(np.r_[True, sid[1:] != sid[:-1]])
    ends = np.r_[starts[1:], sid.size]
    med = np.full(n, np.nan)
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        med[sid[a]] = float(np.median(st[a:b]))
    own = med[np.maximum(mask, 0)]
    with np.errstate(invalid="ignore"):
        for cand, cand_ids in _neighbours(t, mask, half_px):
            out |= (cand_ids != mask) & (cand < own - contrast_c)
    return out


def _row_nanmedian(a: FloatArray) -> FloatArray:
    """Median of each row's finite values (NaN for none): np.nanmedian(a, axis=1) for the few
    rows (one per baseline) here, without its per-row Python overhead."""
    out = np.full(a.shape[0], np.nan)
    for k, row in enumerate(a):
        finite = row[np.isfinite(row)]
        if finite.size:
            out[k] = np.median(finite)
    return out


def _ray_normal_cos(g: ViewGrid) -> FloatArray:
    """(h, w) |ray_z1 . n|: the factor from a depth change along a pixel's ray (dz) to the
    surface's displacement along its normal; small on surfaces seen at grazing angles."""
    h, w = g.depth_m.shape
    P = np.full((h * w, 3), np.nan)
    P[g.flat_index] = g.points_cam
    P = P.reshape(h, w, 3)
    du = np.full_like(P, np.nan)
    dv = np.full_like(P, np.nan)
    du[:, 1:-1] = P[:, 2:] - P[:, :-2]
    dv[1:-1, :] = P[2:, :] - P[:-2, :]
    n = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        n /= np.linalg.norm(n, axis=2, keepdims=True)
        ray = P / np.where(np.isfinite(P[..., 2:3]) & (P[..., 2:3] > 0), P[..., 2:3], np.nan)
        out: FloatArray = np.abs(np.sum(ray * n, axis=2))
    return out


def _largest_area(region: NDArray[np.bool_], pixel_area: FloatArray) -> float:
    import cv2

    if not region.any():
        return 0.0
    opened = cv2.morphologyEx(region.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    n, lab = cv2.connectedComponents(opened, connectivity=8)
    if n <= 1:
        return 0.0
    areas = np.bincount(lab.reshape(-1), weights=pixel_area.reshape(-1), minlength=n)
    return float(areas[1:].max())


#: Fixed settings of :func:`view_changes` (ours; not in FeatureConfig, no caller sets them).
#: An object's median depth change counts from this (m: about the L515's depth pixel at 3 m).
VIEW_OBJECT_TOLERANCE_M: Final = 0.008
#: A pixel counts as cold for ``cold_fraction`` when this much below its object's change (°C).
VIEW_COLD_THRESHOLD_C: Final = 0.4
#: Fewest inner pixels of an object in a view for its object-level changes.
VIEW_MIN_OBJECT_PIXELS: Final = 60
#: Pixels this close to another instance are left out of the object-level maps (mask rims:
#: reprojection and thermal blur live there).
VIEW_EDGE_PX: Final = 1
#: A test pixel and its baseline sample lie on the same surface when their depths differ by
#: less than this along the normal (and 3x this along the ray), m.
VIEW_SAME_SURFACE_M: Final = 0.02


def view_changes(
    tests: list[ViewGrid],
    bases: list[list[ViewGrid]],
    T_testmap_basemap: list[FloatArray],
    config: FeatureConfig | None = None,
    *,
    same_ids: bool = False,
    trace: list[tuple[str, int, int, float, int]] | None = None,
) -> ViewChange:
    """Per-view change features (see :class:`ViewChange`). tests: the test inspection's views;
    bases[i]: baseline i's views; T_testmap_basemap[i]: (4, 4) baseline i's map frame to the
    test's (the inverse of the global alignment). config: the ``view_*`` settings of
    :class:`anomap.change.config.FeatureConfig` (None: its defaults); the rest are the
    ``VIEW_*`` constants above. Tolerances: a pixel is nearer/farther when the depth differs
    by more than ``view_depth_tolerance_m + view_depth_tolerance_rel * depth`` from every
    baseline; an object's median change counts from ``VIEW_OBJECT_TOLERANCE_M``. A patch is
    the mean over the ``view_patch_m`` cube of the surface around a pixel (at least
    ``view_patch_min_pixels``, each clipped to ``view_pixel_clip_c``; see
    _surface_patch_mean). same_ids: the instance ids are the same in every inspection
    (imported masks), so a pixel's thermal is compared only where the baseline saw the same
    instance there. ``view_shift_px``: the test is compared with the coldest baseline value
    within this many pixels (see _local_min), and a test pixel within as many of a member more
    than ``view_edge_contrast_c`` colder than its own is not compared (see _beside_colder).
    trace: when given, each object's new coldest patch is appended as (name, view, object
    id, °C, flat pixel index on the view grid), for failure analysis."""
    fc = config or FeatureConfig()
    depth_tolerance_m = fc.view_depth_tolerance_m
    depth_tolerance_rel = fc.view_depth_tolerance_rel
    patch_m = fc.view_patch_m
    passive_range_c = fc.view_passive_range_c
    patch_min_pixels = fc.view_patch_min_pixels
    pixel_clip_c = fc.view_pixel_clip_c
    shift_px = fc.view_shift_px
    edge_contrast_c = fc.view_edge_contrast_c
    object_tolerance_m = VIEW_OBJECT_TOLERANCE_M
    cold_threshold_c = VIEW_COLD_THRESHOLD_C
    min_object_pixels = VIEW_MIN_OBJECT_PIXELS
    edge_px = VIEW_EDGE_PX
    same_surface_m = VIEW_SAME_SURFACE_M
    near_best = far_best = 0.0
    dz_best = frac_best = 0.0
    cold_best = cold_z_best = 0.0
    cold_frac_best = 0.0
    cold_obj_best = 0.0
    per_object: dict[int, float] = {}
    views = 0
    for g in tests:
        dzs, dts, bts = [], [], []
        # the test's own thermal samples are registered no better: a pixel beside a colder
        # member may carry that member's temperature by parallax, so it is not compared
        test_t = np.where(
            _beside_colder(g.thermal_c, g.mask, shift_px, contrast_c=edge_contrast_c),
            np.nan,
            g.thermal_c,
        )
        for b_views, T in zip(bases, T_testmap_basemap, strict=True):
            if not b_views:
                continue
            j = nearest_view(g.T_map_cam, [T @ v.T_map_cam for v in b_views])
            d, t, inst = reproject_view(g, b_views[j], T)
            dzs.append(g.depth_m - d)
            near_min = _local_min(
                t,
                shift_px,
                max_drop_c=passive_range_c,
                ids=inst if same_ids else None,
                centre_ids=g.mask if same_ids else None,
            )
            dt_j = test_t - near_min
            if same_ids:
                # one labeller for all inspections: a pixel compares only with the same object
                # (without depth, a wall pixel where a moved hot pipe used to be would be a
                # cold spot)
                dt_j = np.where(inst == g.mask, dt_j, np.nan)
            dts.append(dt_j)
            bts.append(t)
        if not dzs:
            continue
        views += 1
        dz = np.stack(dzs)
        dt = np.stack(dts)
        z = g.depth_m
        cos = _ray_normal_cos(g)
        dn = dz * cos[None]
        # thermal only between the same surface: a pixel whose baseline sample lies on another
        # surface (occlusion edges, a hot pipe in front) compares two objects
        with np.errstate(invalid="ignore"):
            same_surface = (np.abs(dn) < same_surface_m) & (np.abs(dz) < 3 * same_surface_m)
        dt = np.where(same_surface | ~np.isfinite(dz), dt, np.nan)
        # relative to the view's passive surfaces (those near the baseline's typical
        # temperature): the ambient change cancels, hot pipes and ducts (which do not follow
        # the air) are left out, and a wet member stays cold even when it fills its mask
        base_t = np.stack(bts)
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            typical = np.nanmedian(base_t.reshape(base_t.shape[0], -1), axis=1)
            passive = np.abs(base_t - typical[:, None, None]) < passive_range_c
            dt = np.where(passive, dt, np.nan)
            ref = np.nanmedian(dt.reshape(dt.shape[0], -1), axis=1)
            rel_view = dt - ref[:, None, None]
        tol = depth_tolerance_m + depth_tolerance_rel * np.nan_to_num(z, nan=0.0)
        with np.errstate(invalid="ignore"):
            near = np.all(dz < -tol, axis=0)
            far = np.all(dz > tol, axis=0)
        pix_area = (np.nan_to_num(z, nan=0.0) / g.K[0, 0]) ** 2
        near_best = max(near_best, _largest_area(near, pix_area))
        far_best = max(far_best, _largest_area(far, pix_area))
        # object-level maps, away from the mask rims (reprojection and thermal blur live there)
        m = g.mask
        inner = m > 0
        if edge_px > 0:
            inner[:, edge_px:] &= m[:, edge_px:] == m[:, :-edge_px]
            inner[:, :-edge_px] &= m[:, edge_px:] == m[:, :-edge_px]
            inner[edge_px:, :] &= m[edge_px:, :] == m[:-edge_px, :]
            inner[:-edge_px, :] &= m[edge_px:, :] == m[:-edge_px, :]
        # each object's pixels (flat indices in increasing order), grouped once
        flat_inner = np.flatnonzero(inner)
        lab = m.reshape(-1)[flat_inner]
        order = np.argsort(lab, kind="stable")
        ids, starts, counts = np.unique(lab[order], return_index=True, return_counts=True)
        groups = {
            int(o): flat_inner[order[a : a + c]]
            for o, a, c in zip(ids.tolist(), starts.tolist(), counts.tolist(), strict=True)
        }
        nb = dt.shape[0]
        dn_f = dn.reshape(nb, -1)
        rv_f = rel_view.reshape(nb, -1)
        rel = np.full(dt.shape, np.nan)
        rel_f = rel.reshape(nb, -1)
        for sel in groups.values():
            if sel.size < min_object_pixels:
                continue
            dzo = dn_f[:, sel]
            okz = np.all(np.isfinite(dzo), axis=0)
            if okz.sum() >= min_object_pixels:
                dzk = dzo[:, okz]
                med = np.median(dzk, axis=1)
                if np.all(med > 0) or np.all(med < 0):
                    dz_best = max(dz_best, float(np.min(np.abs(med))))
                same = np.all(dzk > object_tolerance_m, axis=0) | np.all(
                    dzk < -object_tolerance_m, axis=0
                )
                frac_best = max(frac_best, float(same.mean()))
            dto = rv_f[:, sel]
            okt = np.isfinite(dto).sum(axis=0) >= min(2, dto.shape[0])
            if okt.sum() >= min_object_pixels:
                obj_i = _row_nanmedian(dto[:, okt])
                if np.isfinite(obj_i).sum() >= min(2, obj_i.size):
                    cold_obj_best = min(cold_obj_best, float(np.nanmax(obj_i)))
                r = dto - obj_i[:, None]
                rel_f[:, sel] = r
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    least = np.nanmax(r[:, okt], axis=0)
                cold_frac_best = max(cold_frac_best, float(np.mean(least < -cold_threshold_c)))
        if np.isfinite(rel).any():
            rel = _surface_patch_mean(
                g, rel, patch_m=patch_m, min_pixels=patch_min_pixels, clip_c=pixel_clip_c
            )
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                # colder than every baseline that saw the spot, and at least two saw it: a
                # baseline whose own thermal sample there lies on the next member (parallax)
                # is outvoted
                seen_by = np.isfinite(rel).sum(axis=0)
                least = np.where(seen_by >= min(2, nb), np.nanmax(rel, axis=0), np.nan)
                # the baselines' disagreement at the spot is its noise: a cold spot that
                # one baseline sees and another does not is view-dependent, not wet
                agreed = least + (least - np.nanmin(rel, axis=0))
            least_f = least.reshape(-1)
            agreed_f = agreed.reshape(-1)
            for oid, sel in groups.items():
                lv = least_f[sel]
                fin = np.isfinite(lv)
                # one patch's worth is enough: a ceiling tile seen 80 degrees off its normal
                # shows a wet patch as a few pixels of one row (the patch rules guard them)
                if fin.sum() < patch_min_pixels:
                    continue
                lv = lv[fin]
                lo = float(lv.min())
                per_object[oid] = min(per_object.get(oid, 0.0), lo)
                if trace is not None and lo <= per_object[oid]:
                    at = int(sel[int(np.nanargmin(least_f[sel]))])
                    trace.append(("cold_patch", views - 1, oid, lo, at))
                cold_best = min(cold_best, lo)
                av = agreed_f[sel]
                av = av[np.isfinite(av)]
                if av.size:
                    cold_z_best = min(cold_z_best, float(av.min()))
    return ViewChange(
        near_best,
        far_best,
        dz_best,
        frac_best,
        cold_best,
        cold_frac_best,
        cold_z_best,
        cold_obj_best,
        views,
        per_object,
    )


def history_floor(per_object: Sequence[Mapping[K, float]]) -> dict[K, float]:
    """Per object (or per object spot), the coldest patch any baseline showed against the
    others (°C, <= 0): what the object's view-dependent thermal structure gives without a
    leak (ours)."""
    out: dict[K, float] = {}
    for d in per_object:
        for oid, v in d.items():
            out[oid] = min(out.get(oid, 0.0), v)
    return out


def cold_patch_excess(test: dict[int, float], floor: dict[int, float]) -> float:
    """The coldest test patch below its object's history floor (°C, <= 0): a patch as cold
    as the baselines show among themselves scores 0."""
    best = 0.0
    for oid, v in test.items():
        best = min(best, v - floor.get(oid, 0.0))
    return best
