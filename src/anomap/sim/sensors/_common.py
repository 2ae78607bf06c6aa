"""Helpers every sensor model shares: bounded Gaussian noise and casting a camera's pixels."""

from __future__ import annotations

import functools
import math
import typing
from collections.abc import Hashable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel
from anomap.errors import InputError
from anomap.sim import _parallel, _vec
from anomap.sim.raycast import Hits, SceneRaycaster

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


#: Rows per block of a frame's ray rotation (768 kB of float64 rays).
_BLOCK_ROWS = 1 << 15


def truncated_normal(
    rng: np.random.Generator, shape: int | tuple[int, ...], clip_sigma: float
) -> FloatArray:
    """Standard normal samples, redrawn until all lie within ``±clip_sigma`` (inf: plain).

    A datasheet accuracy is a bound on what a sensor reports; drawing the noise from a
    Gaussian truncated at ``clip_sigma`` makes "every return within 3σ of its surface" a hard
    property that truth tests can check point by point, instead of failing for the 0.27 % of
    a plain Gaussian's samples beyond 3σ. Deterministic for a given generator state.
    """
    x = rng.standard_normal(shape)
    if not math.isfinite(clip_sigma):
        return x
    if clip_sigma <= 0:
        msg = f"clip_sigma must be > 0, got {clip_sigma}"
        raise InputError(msg)
    flat = x.reshape(-1)
    bad = np.flatnonzero(np.abs(flat) > clip_sigma)
    while bad.size:
        flat[bad] = rng.standard_normal(bad.size)
        bad = bad[np.abs(flat[bad]) > clip_sigma]
    return x


def as_T(T: ArrayLike, name: str = "T_map_sensor") -> FloatArray:
    """A (4, 4) float64 transform, checked."""
    arr = np.asarray(T, dtype=np.float64)
    if arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
        msg = f"{name} must be a finite (4, 4) transform, got shape {arr.shape}"
        raise InputError(msg)
    return arr


def rotate(R: FloatArray, v: FloatArray) -> FloatArray:
    """``v @ R.T`` for v (N, 3): each row rotated by R (3, 3). Column by column, not ``@``:
    numpy sends the skinny product to BLAS, whose spinning threads make it ~10x slower on a
    busy machine (sim/_vec.py)."""
    return _vec.rotate_rows(v, R)


@dataclass(frozen=True, slots=True)
class CameraView:
    """One ray per pixel centre of a camera, cast into the scene.

    rays_cam: (H*W, 3) unit rays in the optical frame, row-major (NaN where the model has no
        ray); valid: (H*W,) where the camera model gives a ray; hits: the first hits (map
        frame; a pixel without a ray is a miss); dirs_map: (H*W, 3) the rays in the map frame
        (0 where there is none); origin: (3,) camera centre in the map.
    """

    rays_cam: FloatArray
    dirs_map: FloatArray
    valid: BoolArray
    hits: Hits
    origin: FloatArray
    height: int
    width: int


def pixel_rays(camera: CameraModel) -> tuple[FloatArray, BoolArray]:
    """Unit rays (H*W, 3) through every pixel centre (OpenCV: integer coordinates), row-major,
    in the optical frame, and which pixels have one (``camera.unproject``'s validity). Cached
    per camera model and read-only: see :func:`_camera_rays`."""
    rays, valid, _, _, _ = _camera_rays(camera)
    return rays, valid


_PixelRays = tuple[FloatArray, BoolArray, BoolArray, FloatArray, bool]


def _unproject_pixels(camera: CameraModel) -> _PixelRays:
    """(rays, valid, ok, cast, unit) of every pixel centre, read-only: ``camera.unproject``'s
    rays and validity, where the ray is also finite, the rays with 0 where not ``ok`` (what a
    frame casts), and whether those are unit to 1e-12."""
    u, v = np.meshgrid(np.arange(camera.width, dtype=np.float64), np.arange(camera.height))
    uv = np.stack([u.reshape(-1), v.reshape(-1)], axis=1)
    rays, valid = camera.unproject(uv)
    ok = valid & np.all(np.isfinite(rays), axis=1)
    cast = rays if ok.all() else np.where(ok[:, None], rays, 0.0)
    for arr in (rays, valid, ok, cast):
        arr.flags.writeable = False
    # unit rays (as camera models give them, to ~1e-16) are cast without normalising again
    norm = _vec.norm_rows(cast[ok])
    unit = bool(np.all(np.abs(norm - 1.0) <= 1e-12))
    return rays, valid, ok, cast, unit


@functools.lru_cache(maxsize=8)
def _cached_unproject(camera: Hashable) -> _PixelRays:
    """The pixel rays of the last few camera models. A frame used to unproject every pixel
    again (for a distorted 1080p camera, Newton iteration on 2 M pixels: ~1.5 s, more than the
    rest of the frame); a rig has a handful of cameras, each ~50 MB of rays at 1080p."""
    return _unproject_pixels(typing.cast(CameraModel, camera))


def _camera_rays(camera: CameraModel) -> _PixelRays:
    """:func:`_unproject_pixels`, from the cache when ``camera`` is hashable (the frozen
    dataclasses of anomap.core.camera are: equal models share one entry)."""
    try:
        hash(camera)
    except TypeError:
        return _unproject_pixels(camera)
    return _cached_unproject(typing.cast(Hashable, camera))


def cast_camera(
    raycaster: SceneRaycaster,
    camera: CameraModel,
    T_map_cam: ArrayLike,
    *,
    refine: bool | None = None,
) -> CameraView:
    """Cast every pixel of ``camera`` at pose ``T_map_cam`` (4, 4); ``refine``: the float64
    refinement of the hit distances (None: the raycaster's; see ``SceneRaycaster.cast``).
    Unit pixel rays (or 0; checked once per camera model) are cast as they are
    (``unit=True``), without normalising them again. The view's arrays are read-only."""
    T = as_T(T_map_cam, "T_map_cam")
    rays, _, ok, cast, unit = _camera_rays(camera)
    # Not @: see rotate(); per block of rows (in cache, on all cores).
    dirs = np.empty(cast.shape)
    R = T[:3, :3]

    def turn(sl: slice) -> None:
        _vec.rotate_rows(cast[sl], R, out=dirs[sl])

    _parallel.for_blocks(turn, cast.shape[0], _BLOCK_ROWS)
    hits = raycaster.cast(T[:3, 3], dirs, refine=refine, unit=unit)
    origin = T[:3, 3].copy()
    for arr in (dirs, origin, hits.range_m, hits.instance_id, hits.triangle_id, hits.normal):
        arr.flags.writeable = False
    hits.point.flags.writeable = False
    return CameraView(rays, dirs, ok, hits, origin, camera.height, camera.width)
