"""Images onto the map: which map point takes its value from which pixel, occlusion-correct.

One definition, three ways to compute it (``mode``):

- A map point ``i`` in the camera optical frame is ``q_i``, its range ``rho_i = |q_i|`` and its
  *own pixel* ``o_i = floor(uv_i + 0.5)`` where ``uv_i = camera.project(q_i)`` (TA-Mapping Eq. 1-5;
  OpenCV's pixel centres, :mod:`anomap.core.camera`).
- A pixel ``p``'s ray is the unit vector ``d_p = camera.unproject(p)`` through its centre (the
  same for every camera model: pinhole with any distortion, double sphere).
- Point ``j`` *covers* pixel ``p`` when ``p``'s ray passes within the hit radius ``R`` of it, in
  front of the camera: ``|q_j - (q_j . d_p) d_p| <= R`` and ``q_j . d_p > 0``. Computed as the
  chord ``|q_j / rho_j - d_p|^2 <= kappa_j = 2 s^2 / (1 + sqrt(1 - s^2))``, ``s = min(R / rho_j,
  1)`` (the chord of the cone of half-angle ``asin(s)``), so that every mode decides it with the
  same floating-point expression.
- A pixel's *first hit* is the nearest point covering it, ``rho*(p) = min rho_j`` (Charron et al.
  Sec. 3.3.1: a ray "extended from the camera center, passing through each pixel ... until
  contacting the map"; libbeam's ``RayTrace`` hit threshold is 1 cm).
- Point ``i`` takes the value of its own pixel (TA-Mapping Eq. 6, ``T(p) = Im(u, v)``) when
  ``o_i`` is inside the image and no point covering ``o_i`` is nearer than ``rho_i - delta``
  (``depth_tolerance_m``): it is the pixel's first hit or lies on the same surface, at most
  ``delta`` behind it. A point hidden behind a nearer surface gets nothing from this image; a
  pixel that no point covers hides nothing.

``mode="exact"`` is the reference: the first hit of *every* pixel ray from a KD-tree search for
the points near each ray (exact: every candidate within the cone's chord is tested), then the
test at each point's pixel. Slow (a tree over all pixel rays: ~8 s for 539 k points and a
2048 x 1536 image); for tests.

``mode="zbuffer"`` (the default) is the fast method of Charron et al. Sec. 3.3.1 / Fig. 5 in array
form: (a) the map is cropped to the points that project into the image (plus a margin for points
whose hit radius reaches in); (b) the hit map: each point's own pixel, the only pixels whose values
are transferred, and at each the exact first hit among the points it holds; (c) instead of marching
rays by the distance to the nearest point (sphere tracing: ~10 KD-tree queries per hit-map pixel,
seconds for 500 k points in numpy), each point's hit cone is splatted into a z-buffer by grey-scale
erosion, one per radius class: by the disk the cone may cover (a lower bound of every pixel's first
hit) and by the disk it surely covers (an upper bound). A point with no lower bound in front of it
is labelled at once, a point behind an upper bound is dropped at once, and the few in between (splat
edges, surfaces seen at grazing angles) take the exact cover test against their candidate occluders.
The decisions are those of ``mode="exact"``, computed with the same expressions (tests/labeling:
100 % agreement on simulated scenes with four camera models and on the parking-garage data), ~30x
faster than it on Charron et al.'s case (bench/bench_labeling.py).

``mode="projection"`` is TA-Mapping's plain projection (Eq. 1-6) with no occlusion test: every point
whose projection falls on the image is labelled (what TA-Mapping Sec. 6 names as its limitation).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel, PinholeCamera
from anomap.errors import InputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: (M,) int32 pixel rows / columns (an image has < 2^31 pixels; half the traffic of int64)
PixelArray = NDArray[np.int32]
BoolArray = NDArray[np.bool_]

ProjectionMode = Literal["exact", "zbuffer", "projection"]
PROJECTION_MODES: tuple[str, ...] = ("exact", "zbuffer", "projection")

#: Side of the square tiles over which the camera's magnification (px per radian) is bounded.
_TILE_PX = 16
#: Margin on the finite-difference magnification: it is measured between pixel centres, and the
#: lens' magnification changes by far less than 5 % within a tile (it would take a distortion
#: polynomial that folds within 16 px, which the camera models reject as outside their domain).
_MAG_SAFETY = 1.05
#: Largest distance between a pixel centre and a projection inside that pixel (half a diagonal).
_HALF_DIAGONAL_PX = math.sqrt(0.5) + 1e-6
#: Upper edges of the splat radius classes (px, own pixel centre to the farthest pixel centre a
#: point may cover): up to two erosions each. Below 3 px the edges are the distances at which a
#: disk of pixel centres gains pixels (1, sqrt 2, 2, sqrt 5, sqrt 8), so that each class's disk is
#: the smallest that holds its members' reach; the wider classes hold few points.
_CLASS_EDGES_PX = np.array(
    [1.0, 1.415, 2.0, 2.237, 2.829, 3.606, 5.0, 8.0, 12.0, 16.0, 24.0, 32.0, 64.0, 128.0]
)
#: Disk kernels below this radius (px), squares from it on (see ``_erode``).
_SQUARE_FROM_PX = 3.5
#: The sure radius of a class is the 10 % quantile of every this-many-th member's.
_QUANTILE_STRIDE = 16
#: Candidate (point, occluder) pairs tested at once in the exact step of the z-buffer (bounds its
#: temporary arrays to ~100 MB).
_PAIR_CHUNK = 2_000_000

#: Projections this far (px) outside the image are never within a cone's reach of it.
_FAR_OFF_PX = 1.0e9


@dataclass(frozen=True, slots=True)
class Projection:
    """Which map points one image labels, and from which pixel.

    point_index: (K,) int64, increasing indices into the map's points of the labelled points.
    pixel_index: (K,) int64, the pixel each takes its value from, row-major ``row * width + col``
        (the point's own pixel).
    range_m: (K,) float64, distance from the camera centre to each labelled point.
    view_cos: (K,) float64, cosine of the angle between the ray to each point and the optical
        axis (1 at the image centre; how obliquely the lens sees it).
    camera_center_map: (3,) float64, the camera centre in the map frame (for view-dependent
        fusion: incidence angles, nearest view).
    n_points: number of map points (the length of a per-point field).
    width, height: the image size in pixels.
    """

    point_index: IntArray
    pixel_index: IntArray
    range_m: FloatArray
    view_cos: FloatArray
    camera_center_map: FloatArray
    n_points: int
    width: int
    height: int

    def __len__(self) -> int:
        return int(self.point_index.shape[0])

    @property
    def labelled(self) -> BoolArray:
        """(n_points,) bool, True where this image labels the point."""
        out = np.zeros(self.n_points, dtype=bool)
        out[self.point_index] = True
        return out

    @property
    def rows(self) -> IntArray:
        """(K,) int64 pixel row of each labelled point."""
        out: IntArray = self.pixel_index // self.width
        return out

    @property
    def cols(self) -> IntArray:
        """(K,) int64 pixel column of each labelled point."""
        out: IntArray = self.pixel_index % self.width
        return out


def sample_image(projection: Projection, image: ArrayLike) -> NDArray[np.generic]:
    """The pixel value of every labelled point (TA-Mapping Eq. 6, nearest pixel).

    image: (H, W) or (H, W, C) array of the projection's size, any dtype (temperatures, SPL,
    colour, class or instance ids). Returns (K,) or (K, C) values in the image's dtype, in the
    order of ``projection.point_index``.
    """
    img = np.asarray(image)
    if img.shape[:2] != (projection.height, projection.width) or img.ndim not in (2, 3):
        msg = (
            f"image is {img.shape}, but the projection was made for "
            f"{projection.height} x {projection.width}; pass the image of the camera it was "
            "projected with (or scale the camera to the image first)"
        )
        raise InputError(msg)
    flat = img.reshape(projection.height * projection.width, *img.shape[2:])
    out: NDArray[np.generic] = flat[projection.pixel_index]
    return out


def project_image_to_points(
    points_map: ArrayLike,
    camera: CameraModel,
    T_cam_map: ArrayLike,
    *,
    hit_radius_m: float = 0.01,
    depth_tolerance_m: float = 0.2,
    min_range_m: float = 0.1,
    max_range_m: float | None = None,
    mode: ProjectionMode = "zbuffer",
) -> Projection:
    """Which points of the map the image of ``camera`` at ``T_cam_map`` labels (see the module).

    points_map: (N, 3) float64, map frame, m (non-finite points are never labelled).
    camera: any :class:`~anomap.core.camera.CameraModel` (pinhole with distortion, double sphere).
    T_cam_map: (4, 4) float64, ``p_cam = T_cam_map @ p_map``, camera optical frame.
    hit_radius_m: R, how close a pixel ray must pass to a point to hit it (Charron et al.'s
        software, libbeam ``RayTrace``: 1 cm). Keep it at least the map's point spacing, or rays
        pass between the points of a near surface and label what is behind it.
    depth_tolerance_m: delta, how far behind a pixel's first hit a point still counts as the same
        surface (map noise and the spread of an oblique surface across the hit radius).
    min_range_m: nearer points are skipped (a point at range r covers a cone of half-angle
        asin(R / r): at 0.1 m and R = 1 cm, ~6 deg of the image).
    max_range_m: farther points are not labelled (they still cannot hide nearer ones).
    mode: ``zbuffer`` (fast), ``exact`` (reference), ``projection`` (no occlusion, TA-Mapping).
    Returns a :class:`Projection`; use :func:`sample_image` for the values.
    """
    pts = np.asarray(points_map, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        msg = f"points_map must be (N, 3) in the map frame, got shape {pts.shape}"
        raise InputError(msg)
    T = np.asarray(T_cam_map, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        msg = (
            f"T_cam_map must be a finite (4, 4) transform, got shape {T.shape}; "
            "a NaN pose means the image stamp is outside the trajectory"
        )
        raise InputError(msg)
    _check_options(hit_radius_m, depth_tolerance_m, min_range_m, max_range_m, mode)
    W, H = int(camera.width), int(camera.height)
    x, y, z, rho = _camera_frame(pts, T)
    with np.errstate(invalid="ignore"):
        eligible = np.isfinite(rho) & (rho >= min_range_m)
    uv = _project_front(camera, x, y, z)
    own = _own_pixels(uv, W, H)
    labellable = eligible & (own >= 0)
    if max_range_m is not None:
        labellable &= rho <= max_range_m
    if mode == "projection":
        labelled = labellable
    elif mode == "exact":
        labelled = _exact(
            x, y, z, rho, eligible, own, labellable, camera, hit_radius_m, depth_tolerance_m
        )
    else:
        labelled = _zbuffer(
            x, y, z, rho, uv, eligible, own, labellable, camera, hit_radius_m, depth_tolerance_m
        )
    idx = np.flatnonzero(labelled)
    T_map_cam_t = -T[:3, :3].T @ T[:3, 3]
    return Projection(
        point_index=idx.astype(np.int64),
        pixel_index=own[idx],
        range_m=rho[idx],
        view_cos=z[idx] / rho[idx],
        camera_center_map=T_map_cam_t,
        n_points=int(pts.shape[0]),
        width=W,
        height=H,
    )


def _check_options(
    hit_radius_m: float,
    depth_tolerance_m: float,
    min_range_m: float,
    max_range_m: float | None,
    mode: str,
) -> None:
    if mode not in PROJECTION_MODES:
        msg = f"projection mode {mode!r} is not one of {', '.join(PROJECTION_MODES)}"
        raise InputError(msg)
    checks = (
        ("hit_radius_m", hit_radius_m, hit_radius_m > 0),
        ("depth_tolerance_m", depth_tolerance_m, depth_tolerance_m >= 0),
        ("min_range_m", min_range_m, min_range_m > 0),
    )
    for name, value, ok in checks:
        if not (math.isfinite(value) and ok):
            msg = f"{name} must be finite and {'>= 0' if name == 'depth_tolerance_m' else '> 0'}"
            raise InputError(f"{msg}, got {value}")
    if max_range_m is not None and not max_range_m > min_range_m:
        msg = f"max_range_m ({max_range_m}) must be greater than min_range_m ({min_range_m})"
        raise InputError(msg)


# -- the shared definition ---------------------------------------------------------------------


def _camera_frame(
    points_map: FloatArray, T_cam_map: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """x, y, z (N,) in the optical frame and the range rho (N,).

    Column arithmetic, not ``points @ R.T``: an (N, 3) @ (3, 3) product through BLAS is ~15x
    slower on hosts that pin OpenBLAS to a generic core type.
    """
    R, t = T_cam_map[:3, :3], T_cam_map[:3, 3]
    px, py, pz = points_map[:, 0], points_map[:, 1], points_map[:, 2]
    x = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz + t[0]
    y = R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz + t[1]
    z = R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz + t[2]
    rho = np.sqrt(x * x + y * y + z * z)
    return x, y, z, rho


def _cone_chord2(rho: FloatArray, hit_radius_m: float) -> FloatArray:
    """kappa: the squared chord between a point's direction and a ray at the edge of its hit cone.

    ``2 (1 - cos a)`` with ``sin a = s = min(R / rho, 1)``, written ``2 s^2 / (1 + sqrt(1 - s^2))``
    so that it keeps its digits for s ~ 1e-3 (a point 10 m away, R = 1 cm).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        s2 = np.minimum((hit_radius_m / rho) ** 2, 1.0)
    out: FloatArray = 2.0 * s2 / (1.0 + np.sqrt(1.0 - s2))
    return out


def _chord2(
    ux: FloatArray, uy: FloatArray, uz: FloatArray, rays: NDArray[np.float32]
) -> FloatArray:
    """Squared chord ``|u - d|^2`` between unit point directions (float64) and pixel rays.

    The one expression every mode uses for the cover test ``chord2 <= kappa``; float32 rays are
    promoted, so the result does not depend on how the pairs were found.
    """
    dx = ux - rays[:, 0]
    dy = uy - rays[:, 1]
    dz = uz - rays[:, 2]
    out: FloatArray = dx * dx + dy * dy + dz * dz
    return out


def _project_front(camera: CameraModel, x: FloatArray, y: FloatArray, z: FloatArray) -> FloatArray:
    """(N, 2) pixel coordinates of the optical-frame points (NaN outside the model's domain).
    A pinhole camera's domain is z > 0: only the points in front go through its model (about
    half of a map is behind any one view); other models (double sphere, wider than 180 deg)
    take every point."""
    if not isinstance(camera, PinholeCamera):
        uv, _ = camera.project(np.stack([x, y, z], axis=1))
        return uv
    front = np.flatnonzero(z > 0)
    uv = np.full((z.shape[0], 2), np.nan)
    if front.size:
        uv[front], _ = camera.project(np.stack([x[front], y[front], z[front]], axis=1))
    return uv


def _own_pixels(uv: FloatArray, width: int, height: int) -> IntArray:
    """(N,) row-major index of the pixel each projection falls on, -1 off the image or NaN."""
    with np.errstate(invalid="ignore"):
        col = np.floor(uv[:, 0] + 0.5)
        row = np.floor(uv[:, 1] + 0.5)
        inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    own = np.full(uv.shape[0], -1, dtype=np.int64)
    own[inside] = row[inside].astype(np.int64) * width + col[inside].astype(np.int64)
    return own


@dataclass(frozen=True, slots=True)
class _CameraGeometry:
    """What the projection needs of a camera, computed once per model.

    rays: (H*W, 3) float32 unit rays through the pixel centres, row-major (NaN: no ray).
    tile_mag: (ceil(H/16), ceil(W/16)) float32, an upper bound of the magnification (px per
        radian, in any direction) over each tile and its 8 neighbours.
    tile_mag_min: the same shape, a lower bound (0 where a tile has pixels without a ray).
    max_mag: the upper bound over the whole image.
    """

    rays: NDArray[np.float32]
    tile_mag: NDArray[np.float32]
    tile_mag_min: NDArray[np.float32]
    max_mag: float


def _geometry_uncached(camera: CameraModel) -> _CameraGeometry:
    import cv2

    W, H = int(camera.width), int(camera.height)
    if W * H < 2:
        # the magnification is the angle between neighbouring rays: one pixel has none
        msg = (
            f"a {W}x{H} camera has no field of view to project onto the map; its images must "
            "have at least 2 pixels (check the driver's output size and the intrinsics)"
        )
        raise InputError(msg)
    cols, rows = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    uv = np.stack([cols.reshape(-1), rows.reshape(-1)], axis=1)
    rays64, ok = camera.unproject(uv)
    ok &= np.all(np.isfinite(rays64), axis=1)
    rays64[~ok] = np.nan
    rays = rays64.astype(np.float32)
    grid = rays.reshape(H, W, 3)
    # Angle per pixel step along x (a) and y (b), float32 (its 1e-7 is 1e-4 of a step); the
    # largest magnification (px per radian, in any direction) is 1 / the smallest singular
    # value of [a b], the smallest 1 / the largest.
    a = np.full((H, W, 3), np.nan, dtype=np.float32)
    b = np.full((H, W, 3), np.nan, dtype=np.float32)
    if W > 1:
        np.subtract(grid[:, 1:], grid[:, :-1], out=a[:, :-1])
        a[:, -1] = a[:, -2]
    else:
        a[:] = 0.0
    if H > 1:
        np.subtract(grid[1:], grid[:-1], out=b[:-1])
        b[-1] = b[-2]
    else:
        b[:] = 0.0
    aa = a[..., 0] ** 2 + a[..., 1] ** 2 + a[..., 2] ** 2
    bb = b[..., 0] ** 2 + b[..., 1] ** 2 + b[..., 2] ** 2
    ab = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]
    if W == 1:
        aa, ab = bb, np.zeros_like(bb)
    if H == 1:
        bb, ab = aa, np.zeros_like(aa)
    half_tr = 0.5 * (aa + bb)
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(np.maximum(half_tr * half_tr - (aa * bb - ab * ab), 0.0))
        mag = 1.0 / np.sqrt(half_tr - root)
        mag_min = 1.0 / np.sqrt(half_tr + root)
    mag[~np.isfinite(mag)] = 0.0
    # a pixel without a ray (or next to one) gives no lower bound: 0 turns the bound off there
    mag_min[~np.isfinite(mag_min)] = 0.0
    max_mag = float(mag.max()) * _MAG_SAFETY
    if not max_mag > 0:
        msg = "the camera model gives no pixel rays; check its intrinsics"
        raise InputError(msg)
    th, tw = -(-H // _TILE_PX), -(-W // _TILE_PX)
    padded = np.zeros((th * _TILE_PX, tw * _TILE_PX), dtype=np.float32)
    padded[:H, :W] = mag
    tile = padded.reshape(th, _TILE_PX, tw, _TILE_PX).max(axis=(1, 3)).astype(np.float32)
    # A point's cover disk may reach into the neighbouring tiles (radii up to one tile use this
    # bound; larger ones the global bound).
    dilated = cv2.dilate(tile, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)
    tile = np.asarray(dilated, dtype=np.float32) * np.float32(_MAG_SAFETY)
    padded[:] = np.inf  # tiles reaching past the image edge: the minimum of their real pixels
    padded[:H, :W] = mag_min
    tile_min = padded.reshape(th, _TILE_PX, tw, _TILE_PX).min(axis=(1, 3)).astype(np.float32)
    eroded = cv2.erode(tile_min, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)
    tile_min = np.asarray(eroded, dtype=np.float32) / np.float32(_MAG_SAFETY)
    for arr in (rays, tile, tile_min):
        arr.flags.writeable = False
    return _CameraGeometry(rays=rays, tile_mag=tile, tile_mag_min=tile_min, max_mag=max_mag)


#: Pixel rays of the last few camera models (a 2048 x 1536 camera: 38 MB of float32 rays and
#: ~1 s of unprojection, more than labelling a frame).
_geometry_cached = functools.lru_cache(maxsize=8)(_geometry_uncached)


def camera_geometry(camera: CameraModel) -> _CameraGeometry:
    """Pixel rays and magnification bounds of ``camera``, cached for hashable (frozen) models."""
    try:
        hash(camera)
    except TypeError:
        return _geometry_uncached(camera)
    return _geometry_cached(cast(Any, camera))


def pixel_rays(camera: CameraModel) -> NDArray[np.float32]:
    """(H*W, 3) float32 unit rays through every pixel centre, row-major, NaN where the model has
    none: the rays every projection mode tests (read-only, cached per camera model)."""
    return camera_geometry(camera).rays


# -- exact reference ---------------------------------------------------------------------------


def _exact(
    x: FloatArray,
    y: FloatArray,
    z: FloatArray,
    rho: FloatArray,
    eligible: BoolArray,
    own: IntArray,
    labellable: BoolArray,
    camera: CameraModel,
    hit_radius_m: float,
    delta: float,
) -> BoolArray:
    """First hit of every pixel ray (KD-tree candidates, exact cover test), then the test."""
    from scipy.spatial import cKDTree

    geom = camera_geometry(camera)
    rays = geom.rays
    n_pix = rays.shape[0]
    good = np.flatnonzero(np.isfinite(rays[:, 0]))
    # first[p] = min over points covering p of (rho + delta), so that "i is labelled" reads
    # rho_i <= first[o_i], the same float expression as the z-buffer's occluder test.
    first = np.full(n_pix, np.inf)
    idx = np.flatnonzero(eligible)
    if idx.size and good.size:
        r = rho[idx]
        ux, uy, uz = x[idx] / r, y[idx] / r, z[idx] / r
        kappa = _cone_chord2(r, hit_radius_m)
        ray_tree = cKDTree(rays[good].astype(np.float64))
        # Buckets of kappa within a factor 4 (chord within 2): each bucket's search radius is its
        # largest chord, so near points (wide cones) do not widen the search for far ones.
        bucket = np.floor(np.log2(kappa) / 2.0).astype(np.int64)
        for b in np.unique(bucket):
            sel = np.flatnonzero(bucket == b)
            radius = math.sqrt(float(kappa[sel].max())) * (1.0 + 1e-6) + 1e-9
            point_tree = cKDTree(np.stack([ux[sel], uy[sel], uz[sel]], axis=1))
            pairs = ray_tree.sparse_distance_matrix(point_tree, radius, output_type="ndarray")
            pix = good[pairs["i"]]
            j = sel[pairs["j"]]
            c2 = _chord2(ux[j], uy[j], uz[j], rays[pix])
            cover = c2 <= kappa[j]
            np.minimum.at(first, pix[cover], r[j[cover]] + delta)
    labelled = labellable.copy()
    li = np.flatnonzero(labellable)
    labelled[li] = rho[li] <= first[own[li]]
    return labelled


# -- fast z-buffer -----------------------------------------------------------------------------


def _zbuffer(
    x: FloatArray,
    y: FloatArray,
    z: FloatArray,
    rho: FloatArray,
    uv: FloatArray,
    eligible: BoolArray,
    own: IntArray,
    labellable: BoolArray,
    camera: CameraModel,
    hit_radius_m: float,
    delta: float,
) -> BoolArray:
    """Crop, hit map, splat bounds by erosion, exact test of the undecided (module doc)."""
    geom = camera_geometry(camera)
    W, H = int(camera.width), int(camera.height)
    # (a) crop: points whose cone can reach a pixel centre of the image.
    u_all, v_all = uv[:, 0], uv[:, 1]
    with np.errstate(invalid="ignore"):
        finite_uv = eligible & np.isfinite(u_all) & np.isfinite(v_all)
    # projections far off the image (a point nearly beside the lens) would overflow int32
    # pixel indices; they are cropped below whatever their exact value
    with np.errstate(invalid="ignore"):
        finite_uv &= (np.abs(u_all) < _FAR_OFF_PX) & (np.abs(v_all) < _FAR_OFF_PX)
    ci = np.flatnonzero(finite_uv)
    u, v, r_c = u_all[ci], v_all[ci], rho[ci]
    kappa = _cone_chord2(r_c, hit_radius_m)
    # the cone's half-angle 2 asin(c / 2) for chord c, bounded above without asin:
    # 2 asin(c / 2) = c + c^3 / 24 + ... <= c (1 + c^2 / 12) up to c = sqrt 2 (kappa <= 2)
    half_angle = (np.sqrt(kappa) * (1.0 + kappa / 12.0)).astype(np.float32)
    colf = np.floor(u + 0.5)
    rowf = np.floor(v + 0.5)
    # how far the projection is from its own pixel centre (<= half a diagonal)
    du, dv = u - colf, v - rowf
    off = (np.sqrt(du * du + dv * dv) + 1e-9).astype(np.float32)
    # int32 pixel indices: an image has < 2^31 pixels, and half the memory traffic of int64
    col = colf.astype(np.int32)
    row = rowf.astype(np.int32)
    th, tw = geom.tile_mag.shape
    tile = np.clip(row // _TILE_PX, 0, th - 1) * tw + np.clip(col // _TILE_PX, 0, tw - 1)
    radius = geom.tile_mag.reshape(-1)[tile] * half_angle
    wide = np.flatnonzero(radius > _TILE_PX - _HALF_DIAGONAL_PX)
    radius[wide] = np.float32(geom.max_mag) * half_angle[wide]
    # reach: distance from the own pixel centre to the farthest pixel centre the point may cover
    reach = radius + off
    # sure: pixel centres this close to the own pixel centre are covered for certain (the lower
    # magnification bound holds within the tile and its neighbours)
    sure = np.minimum(
        geom.tile_mag_min.reshape(-1)[tile] * half_angle, np.float32(_TILE_PX - _HALF_DIAGONAL_PX)
    )
    sure -= off
    keep = (col >= -reach) & (col <= W - 1 + reach) & (row >= -reach) & (row <= H - 1 + reach)
    if not keep.all():
        ci, r_c, kappa, col, row, reach, sure = (
            a[keep] for a in (ci, r_c, kappa, col, row, reach, sure)
        )
    ux, uy, uz = x[ci] / r_c, y[ci] / r_c, z[ci] / r_c

    labelled = np.zeros(rho.shape[0], dtype=bool)
    # (b) hit map: the exact first hit among the points each pixel holds (an upper bound of
    # rho*: other points may cover it too). A point behind it by more than delta is hidden.
    on_img = (col >= 0) & (col < W) & (row >= 0) & (row < H)
    oi = np.flatnonzero(on_img)
    own_c = row[oi] * W + col[oi]
    # a point whose sure radius reaches its own pixel centre covers it; the others are tested
    covers_own = sure[oi] >= 0.0
    test = np.flatnonzero(~covers_own)
    ti = oi[test]
    covers_own[test] = _chord2(ux[ti], uy[ti], uz[ti], geom.rays[own_c[test]]) <= kappa[ti]
    # float32 rounded up: "behind it" stays certain; the rare point within a float32 step of
    # the bound goes on to the exact test
    first_own = np.full(H * W, np.inf, dtype=np.float32)
    depth_up = np.nextafter((r_c[oi[covers_own]] + delta).astype(np.float32), np.float32(np.inf))
    np.minimum.at(first_own, own_c[covers_own], depth_up)
    cand = oi[labellable[ci[oi]]]
    cand = cand[r_c[cand] <= first_own[row[cand] * W + col[cand]]]
    if cand.size == 0:
        return labelled
    # (c) splat classes. A point covers no pixel centre farther than its reach from its own
    # pixel centre, and surely covers those within ``sure``. Eroding a class's (rho + delta) at
    # the own pixels by a disk of the class's largest reach gives, at every pixel, a lower bound
    # of its nearest cover; by a disk of the class's (most members') sure radius, an upper bound.
    # Over all classes: a point with no lower bound below its range is labelled, a point behind
    # an upper bound is hidden, and only the rest take the exact test.
    low, high, classes = _splat_bounds(row, col, r_c + delta, reach, sure, W, H)
    at = row[cand] * W + col[cand]
    rc = r_c[cand]
    # float32 bounds: the margin that keeps both on the safe side of float64 decisions
    slack = 1e-6 * (rc + 1.0)
    hidden = high[at] < rc - slack
    maybe = ~hidden & (low[at] < rc + slack)
    labelled[ci[cand[~hidden & ~maybe]]] = True
    tests = cand[maybe]
    if tests.size == 0:
        return labelled
    # which classes may hide each undecided point: its class lower bound is below its range
    t_rc, t_slack = rc[maybe], slack[maybe]
    t_row, t_col = row[tests], col[tests]
    flagged: list[tuple[float, IntArray]] = []
    for kr, r0, c0, class_low in classes:
        h, w = class_low.shape
        inside = np.flatnonzero((t_row >= r0) & (t_row < r0 + h) & (t_col >= c0) & (t_col < c0 + w))
        bound = class_low[t_row[inside] - r0, t_col[inside] - c0]
        hit = inside[bound < t_rc[inside] + t_slack[inside]]
        if hit.size:
            flagged.append((kr, hit))
    occluded = _exact_occluders(
        tests, flagged, row, col, r_c, ux, uy, uz, kappa, geom.rays, W, delta
    )
    labelled[ci[tests[~occluded]]] = True
    return labelled


def _splat_bounds(
    row: PixelArray,
    col: PixelArray,
    depth: FloatArray,
    reach: NDArray[np.float32],
    sure: NDArray[np.float32],
    width: int,
    height: int,
) -> tuple[
    NDArray[np.float32], NDArray[np.float32], list[tuple[float, int, int, NDArray[np.float32]]]
]:
    """Lower and upper bounds of the nearest cover's (rho + delta) at every pixel, by erosion.

    row, col: (M,) own pixels (may lie off the image); depth: (M,) rho + delta; reach, sure:
    (M,) px. Returns flat (H*W,) float32 ``low`` <= first cover <= ``high`` (inf where no point
    may / surely covers), and per radius class (its largest reach, the row and column of its
    box's corner on the image, its lower bound over that box).
    """

    low = np.full((height, width), np.inf, dtype=np.float32)
    high = np.full((height, width), np.inf, dtype=np.float32)
    classes: list[tuple[float, int, int, NDArray[np.float32]]] = []
    klass = np.searchsorted(_CLASS_EDGES_PX, reach, side="left").astype(np.int16)
    order = np.argsort(klass, kind="stable")
    bounds = np.searchsorted(klass[order], np.arange(_CLASS_EDGES_PX.size + 2))
    depth32 = depth.astype(np.float32)
    # rounded up, so that a float32 upper bound is never below the float64 depth it stands for
    depth_up = np.nextafter(depth32, np.float32(np.inf))
    for k in range(_CLASS_EDGES_PX.size + 1):
        members = order[bounds[k] : bounds[k + 1]]
        if members.size == 0:
            continue
        kr = float(reach[members].max())
        ki = math.floor(kr)
        mr, mc = row[members], col[members]
        r0, r1 = int(mr.min()) - ki, int(mr.max()) + ki + 1
        c0, c1 = int(mc.min()) - ki, int(mc.max()) + ki + 1
        # the image part of the splat's box
        a0, a1, b0, b1 = max(r0, 0), min(r1, height), max(c0, 0), min(c1, width)
        if a0 >= a1 or b0 >= b1:
            continue
        splat = np.full((r1 - r0, c1 - c0), np.inf, dtype=np.float32)
        flat = splat.reshape(-1)
        cells = (mr - r0) * (c1 - c0) + (mc - c0)
        np.minimum.at(flat, cells, depth32[members])
        eroded = _erode(splat, kr, cover="outer")
        part = eroded[a0 - r0 : a1 - r0, b0 - c0 : b1 - c0]
        np.minimum(low[a0:a1, b0:b1], part, out=low[a0:a1, b0:b1])
        classes.append((kr, a0, b0, part))
        # the surely covered disk of most of the class (members with a smaller one stay out)
        sure_k = float(np.quantile(sure[members[::_QUANTILE_STRIDE]], 0.1))
        # below 1 px the disk is the own pixel alone, which the hit map's exact first hits bound
        if sure_k >= 1.0:
            inner = sure[members] >= sure_k
            splat.fill(np.inf)
            np.minimum.at(flat, cells[inner], depth_up[members[inner]])
            eroded = _erode(splat, sure_k, cover="inner")
            part = eroded[a0 - r0 : a1 - r0, b0 - c0 : b1 - c0]
            np.minimum(high[a0:a1, b0:b1], part, out=high[a0:a1, b0:b1])
    return low.reshape(-1), high.reshape(-1), classes


def _erode(
    image: NDArray[np.float32], radius: float, *, cover: Literal["outer", "inner"]
) -> NDArray[np.float32]:
    """Grey-scale erosion over the pixel offsets within ``radius`` px; +inf beyond the border.

    As a splat: the value at a pixel is the minimum over the sources within the radius (the
    kernel is symmetric, so erosion and scattering agree). From ``_SQUARE_FROM_PX`` on, a square
    kernel replaces the disk (OpenCV erodes by a rectangle in two 1-D passes, 3-4x faster than
    by a disk of radius 5-8): the square around the disk for an ``outer`` (lower) bound, the
    square inside it for an ``inner`` (upper) bound, so that both bounds stay bounds.
    """
    import cv2

    if radius < _SQUARE_FROM_PX:
        kernel = _disk(radius)
    else:
        half = math.floor(radius) if cover == "outer" else math.floor(radius / math.sqrt(2.0))
        kernel = np.ones((2 * half + 1, 2 * half + 1), dtype=np.uint8)
    out = cv2.erode(image, kernel, borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)
    return np.asarray(out, dtype=np.float32)


def _disk(radius: float) -> NDArray[np.uint8]:
    """Structuring element of the pixel offsets within ``radius`` (px) of the centre."""
    k = math.floor(radius)
    dy, dx = np.mgrid[-k : k + 1, -k : k + 1]
    out: NDArray[np.uint8] = ((dx * dx + dy * dy) <= radius * radius).astype(np.uint8)
    return out


def _exact_occluders(
    tests: IntArray,
    flagged: list[tuple[float, IntArray]],
    row: PixelArray,
    col: PixelArray,
    r_c: FloatArray,
    ux: FloatArray,
    uy: FloatArray,
    uz: FloatArray,
    kappa: FloatArray,
    rays: NDArray[np.float32],
    width: int,
    delta: float,
) -> BoolArray:
    """Exact cover test of the tested points' own pixels by every nearer candidate occluder.

    tests: (T,) cropped indices of the undecided points; flagged: per radius class that may
    hide some of them, (its largest reach in px, positions into ``tests``). Candidates are the
    cropped points nearer than the farthest tested point whose own pixel lies within that reach
    of a tested pixel (pairs from a k-d tree of own pixels; points of other classes are tested
    too, which is exact, only redundant). Returns (T,) bool: True where a point covering
    ``o_i`` has ``rho + delta < rho_i``.

    The test runs per tested *pixel*, not per tested point: a pixel's exact first cover
    ``min rho_j`` over the candidates covering its ray decides every tested point in it at once
    (``first + delta < rho_i``). A low-resolution camera (acoustic: hundreds of map points per
    pixel) would otherwise test the same candidates once for each point of the pixel.
    """
    import cv2
    from scipy.spatial import cKDTree

    occluded = np.zeros(tests.size, dtype=bool)
    # (own pixels may lie off the image: grid them on the cropped points' bounding box)
    r0, c0 = int(row.min()), int(col.min())
    gh, gw = int(row.max()) - r0 + 1, int(col.max()) - c0 + 1
    # the candidates: points within the largest flagged reach of a tested pixel (a dilation of
    # the tested pixels), nearer than the farthest tested point
    near = np.zeros((gh, gw), dtype=np.uint8)
    near[row[tests] - r0, col[tests] - c0] = 1
    near = np.asarray(cv2.dilate(near, _disk(max(kr for kr, _ in flagged))), dtype=np.uint8)
    cand = np.flatnonzero(near[row - r0, col - c0].astype(bool))
    cand = cand[r_c[cand] + delta < float(r_c[tests].max())]
    if cand.size == 0:
        return occluded
    # candidates grouped by own pixel (CSR; a coarse camera has hundreds per pixel), one tree
    # node per occupied pixel
    cell = (row[cand] - r0).astype(np.int64) * gw + (col[cand] - c0)
    order = np.argsort(cell, kind="stable")
    cand, cell = cand[order], cell[order]
    cells, starts, counts = np.unique(cell, return_index=True, return_counts=True)
    cand_tree = cKDTree(np.stack([cells // gw + r0, cells % gw + c0], axis=1).astype(np.float64))
    # the tested pixels: per pixel its farthest tested point (candidates behind it decide
    # nothing) and its exact first cover so far
    t_cell = row[tests].astype(np.int64) * width + col[tests]
    pixels, t_pixel = np.unique(t_cell, return_inverse=True)
    t_pixel = t_pixel.reshape(-1)
    farthest = np.full(pixels.size, -np.inf)
    np.maximum.at(farthest, t_pixel, r_c[tests])
    first = np.full(pixels.size, np.inf)
    p_rc = np.stack([pixels // width, pixels % width], axis=1).astype(np.float64)
    p_rays = rays[pixels]
    for kr, positions in flagged:
        positions = positions[~occluded[positions]]
        if positions.size == 0:
            continue
        todo = np.unique(t_pixel[positions])
        # a few thousand tested pixels at a time bounds the pair arrays
        step = max(1, _PAIR_CHUNK // max(1, int(4.0 * kr * kr)))
        for s in range(0, todo.size, step):
            px = todo[s : s + step]
            pairs = cKDTree(p_rc[px]).sparse_distance_matrix(
                cand_tree, kr * (1.0 + 1e-9) + 1e-9, output_type="ndarray"
            )
            # ragged expansion: one pair per (tested pixel, candidate of an occupied pixel)
            n = counts[pairs["j"]]
            total = int(n.sum())
            lo = np.repeat(starts[pairs["j"]], n)
            j = cand[lo + np.arange(total) - np.repeat(np.cumsum(n) - n, n)]
            p = px[np.repeat(pairs["i"], n)]
            nearer = r_c[j] + delta < farthest[p]
            p, j = p[nearer], j[nearer]
            c2 = _chord2(ux[j], uy[j], uz[j], p_rays[p])
            cover = c2 <= kappa[j]
            np.minimum.at(first, p[cover], r_c[j[cover]])
        occluded |= first[t_pixel] + delta < r_c[tests]
    return occluded
