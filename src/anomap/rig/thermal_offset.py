"""Thermal–colour offset calibration (STF-Inspector, Sec. 2.2.1, Eq. 1–3): the kernels of
``anomap calibrate thermal-offset`` (reading the recording is the job's,
:mod:`anomap.jobs.calibrate`).

The seed's thermal and colour cameras are coplanar with parallel axes, a baseline ``L`` apart
(Fig. 6). After distortion removal both are pinhole cameras, and a point seen at colour pixel
``u_C`` at depth ``z`` (from the depth camera) lands in the thermal image at (Eq. 1)::

    u_T = f_T ((u_C − c_C) / f_C + L / z) + c_T

A small installation error θ of the thermal camera shifts every thermal pixel by a constant
(Eq. 2–3)::

    ū_T = u_T − f_T tan θ = u_T + C

so the calibration is the offset ``C``, found by "identifying the same object in the colour and
thermal images of a heated object". Here the object is found in each image as the dominant blob
(Otsu threshold, connected components, the largest component off the image border; its
centroid weighted by the contrast) and its depth is the median depth (from the depth camera,
reprojected into the colour camera) inside the colour blob. The seed writes the horizontal axis;
the same holds for ``v`` with the vertical baseline (0 for side-by-side cameras), so ``C`` is a
pixel vector ``(C_u, C_v)``.

Beyond the seed: with captures at several distances, ``L`` and ``C`` separate (the residual
``u_T − f_T (u_C − c_C)/f_C − c_T = f_T L / z + C`` is linear in ``1/z``), so
:func:`fit_baseline_and_offset` recovers the baseline too, a check of the rig's extrinsics.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.transforms import transform_points
from anomap.errors import CalibrationError, InputError

FloatArray = NDArray[np.float64]
Polarity = Literal["bright", "dark"]
ProgressCallback = Callable[[int, int | None], None]


# ----------------------------------------------------------------------------------------------
# kernels


def _K_parts(K: ArrayLike) -> tuple[FloatArray, FloatArray]:
    k = np.asarray(K, dtype=np.float64)
    if k.shape != (3, 3):
        msg = f"intrinsics must be a 3x3 K matrix, got shape {k.shape}"
        raise InputError(msg)
    return np.array([k[0, 0], k[1, 1]]), np.array([k[0, 2], k[1, 2]])


def ideal_thermal_pixels(
    uv_color: ArrayLike,
    z_m: ArrayLike,
    *,
    K_color: ArrayLike,
    K_thermal: ArrayLike,
    baseline_m: ArrayLike,
) -> FloatArray:
    """Eq. 1: where colour pixels land in the thermal image of an ideal (θ = 0) rig.

    uv_color: (N, 2) undistorted colour pixels; z_m: (N,) depth along the optical axis, m;
    K_color, K_thermal: (3, 3); baseline_m: (L_u, L_v), the colour camera's position in the
    thermal optical frame (x right, y down), m — ``T_thermal_color[:2, 3]``.
    Returns (N, 2) float64 thermal pixels.
    """
    uv = np.asarray(uv_color, dtype=np.float64).reshape(-1, 2)
    z = np.asarray(z_m, dtype=np.float64).reshape(-1)
    f_c, c_c = _K_parts(K_color)
    f_t, c_t = _K_parts(K_thermal)
    L = np.asarray(baseline_m, dtype=np.float64).reshape(2)
    out: FloatArray = f_t * ((uv - c_c) / f_c + L / z[:, None]) + c_t
    return out


def map_color_to_thermal(
    uv_color: ArrayLike,
    z_m: ArrayLike,
    *,
    K_color: ArrayLike,
    K_thermal: ArrayLike,
    baseline_m: ArrayLike,
    offset_px: ArrayLike,
) -> FloatArray:
    """Eq. 3: the calibrated mapping ``ū_T = u_T + C`` (arguments as
    :func:`ideal_thermal_pixels`; offset_px: (C_u, C_v))."""
    ideal = ideal_thermal_pixels(
        uv_color, z_m, K_color=K_color, K_thermal=K_thermal, baseline_m=baseline_m
    )
    out: FloatArray = ideal + np.asarray(offset_px, dtype=np.float64).reshape(2)
    return out


@dataclass(frozen=True, slots=True)
class OffsetFit:
    """A fitted thermal–colour mapping.

    offset_px: (2,) C (Eq. 3); baseline_m: (2,) L used (given, or fitted); theta_deg: (2,)
    installation error θ = −atan(C / f_T) about the thermal camera's y (u) and x (v) axes;
    residuals_px: (N, 2) observed − mapped thermal pixels; rms_px: their RMS norm.
    """

    offset_px: FloatArray
    baseline_m: FloatArray
    theta_deg: FloatArray
    residuals_px: FloatArray
    rms_px: float
    n_pairs: int
    baseline_fitted: bool


def _check_pairs(
    uv_color: ArrayLike, uv_thermal: ArrayLike, z_m: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    c = np.asarray(uv_color, dtype=np.float64).reshape(-1, 2)
    t = np.asarray(uv_thermal, dtype=np.float64).reshape(-1, 2)
    z = np.asarray(z_m, dtype=np.float64).reshape(-1)
    if not (len(c) == len(t) == len(z)) or len(c) == 0:
        msg = (
            f"need matching colour/thermal pixels and depths, got {len(c)}, {len(t)}, {len(z)}; "
            "capture the heated target at least once in both cameras"
        )
        raise CalibrationError(msg)
    ok = np.isfinite(c).all(axis=1) & np.isfinite(t).all(axis=1) & np.isfinite(z) & (z > 0)
    if not ok.any():
        msg = "no pair has finite pixels and a positive depth; check the target and depth"
        raise CalibrationError(msg)
    return c[ok], t[ok], z[ok]


def estimate_offset(
    uv_color: ArrayLike,
    uv_thermal: ArrayLike,
    z_m: ArrayLike,
    *,
    K_color: ArrayLike,
    K_thermal: ArrayLike,
    baseline_m: ArrayLike,
    statistic: Literal["median", "mean"] = "median",
) -> OffsetFit:
    """The seed's calibration (Eq. 3): ``C`` = the (median) difference between the observed
    thermal pixel of the heated target and its ideal mapping (Eq. 1) at its depth.

    uv_color, uv_thermal: (N, 2) undistorted pixels of the same target; z_m: (N,) its depth in
    the colour camera, m; baseline_m: (L_u, L_v) from the rig (see :func:`ideal_thermal_pixels`).
    """
    c, t, z = _check_pairs(uv_color, uv_thermal, z_m)
    ideal = ideal_thermal_pixels(c, z, K_color=K_color, K_thermal=K_thermal, baseline_m=baseline_m)
    diff = t - ideal
    C = np.median(diff, axis=0) if statistic == "median" else diff.mean(axis=0)
    L = np.asarray(baseline_m, dtype=np.float64).reshape(2)
    return _fit(C, L, t - (ideal + C), K_thermal, False)


def fit_baseline_and_offset(
    uv_color: ArrayLike,
    uv_thermal: ArrayLike,
    z_m: ArrayLike,
    *,
    K_color: ArrayLike,
    K_thermal: ArrayLike,
) -> OffsetFit:
    """``L`` and ``C`` together by least squares: per axis, the residual of the zero-baseline
    mapping is ``f_T L / z + C``, linear in ``1/z`` (needs targets at two or more distances)."""
    c, t, z = _check_pairs(uv_color, uv_thermal, z_m)
    inv_z = 1.0 / z
    if len(z) < 2 or float(np.ptp(inv_z)) < 1e-6:
        msg = (
            "fitting the baseline needs the target at two or more distances; move the target "
            "or give the baseline (the rig's extrinsics) and fit the offset only"
        )
        raise CalibrationError(msg)
    f_t, _ = _K_parts(K_thermal)
    r = t - ideal_thermal_pixels(c, z, K_color=K_color, K_thermal=K_thermal, baseline_m=(0, 0))
    A = np.column_stack([inv_z, np.ones_like(inv_z)])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)  # (2, 2): rows slope, intercept; cols u, v
    L = coef[0] / f_t
    C = coef[1]
    residuals = r - A @ coef
    return _fit(C, L, residuals, K_thermal, True)


def _fit(
    C: FloatArray, L: FloatArray, residuals: FloatArray, K_thermal: ArrayLike, fitted: bool
) -> OffsetFit:
    f_t, _ = _K_parts(K_thermal)
    theta = -np.degrees(np.arctan(np.asarray(C) / f_t))
    rms = float(np.sqrt(np.mean(np.sum(residuals**2, axis=1)))) if len(residuals) else 0.0
    return OffsetFit(
        np.asarray(C, dtype=np.float64),
        np.asarray(L, dtype=np.float64),
        theta,
        residuals,
        rms,
        len(residuals),
        fitted,
    )


@dataclass(frozen=True, slots=True)
class Blob:
    """The dominant blob of an image: ``uv`` (2,) its contrast-weighted centroid (x = column,
    y = row, px), ``mask`` (H, W) bool, ``area_px``, ``threshold`` (Otsu, image units)."""

    uv: FloatArray
    mask: NDArray[np.bool_]
    area_px: int
    threshold: float


def target_blob(
    image: ArrayLike,
    *,
    polarity: Polarity = "bright",
    min_area_px: int = 4,
) -> Blob | None:
    """The heated (``bright``) or dark target of a single-channel ``image`` (H, W): Otsu
    threshold on its finite pixels, 8-connected components, the largest one not touching the
    image border; None when there is none of ``min_area_px`` or more."""
    from scipy import ndimage
    from skimage.filters import threshold_otsu

    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2:
        msg = f"target_blob needs a single-channel image, got shape {img.shape}"
        raise InputError(msg)
    finite = np.isfinite(img)
    values = img[finite]
    if values.size < 2 or float(np.ptp(values)) <= 0:
        return None
    thr = float(threshold_otsu(values))
    fg = finite & ((img > thr) if polarity == "bright" else (img < thr))
    labels, n = ndimage.label(fg, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return None
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    sizes[0] = 0
    sizes[border] = 0
    best = int(np.argmax(sizes))
    if sizes[best] < min_area_px:
        return None
    mask = labels == best
    rows, cols = np.nonzero(mask)
    w = np.abs(img[rows, cols] - thr)
    w = w if float(w.sum()) > 0 else np.ones_like(w)
    uv = np.array([np.average(cols, weights=w), np.average(rows, weights=w)])
    return Blob(uv, mask, int(sizes[best]), thr)


def luminance(rgb: ArrayLike) -> FloatArray:
    """(H, W) Rec. 601 luma of an (H, W, 3) RGB image (any numeric dtype)."""
    a = np.asarray(rgb, dtype=np.float64)
    if a.ndim == 2:
        return a
    out: FloatArray = 0.299 * a[..., 0] + 0.587 * a[..., 1] + 0.114 * a[..., 2]
    return out


def depth_in_color_mask(
    depth_m: ArrayLike,
    mask_color: NDArray[np.bool_],
    *,
    depth_camera: Any,
    color_camera: Any,
    T_color_depth: ArrayLike,
) -> float:
    """Median depth (colour optical z, m) of the depth pixels that reproject into
    ``mask_color`` (H_c, W_c): the L515's depth-to-colour alignment, for the target's z.
    depth_m: (H_d, W_d) m, NaN or 0 where no return; cameras: anomap CameraModels."""
    d = np.asarray(depth_m, dtype=np.float64)
    rows, cols = np.nonzero(np.isfinite(d) & (d > 0))
    if rows.size == 0:
        return math.nan
    rays, ok = depth_camera.unproject(np.column_stack([cols, rows]).astype(np.float64))
    rays = rays[ok]
    z = d[rows[ok], cols[ok]]
    # depth images hold z along the optical axis (REP 118), not the range
    pts = rays / rays[:, 2:3] * z[:, None]
    T = np.asarray(T_color_depth, dtype=np.float64)
    pc = transform_points(T, pts)
    uv, valid = color_camera.project(pc)
    uv_i = np.rint(uv[valid]).astype(np.int64)
    zc = pc[valid, 2]
    h, w = mask_color.shape
    inside = (uv_i[:, 0] >= 0) & (uv_i[:, 0] < w) & (uv_i[:, 1] >= 0) & (uv_i[:, 1] < h)
    hit = mask_color[uv_i[inside, 1], uv_i[inside, 0]]
    values = zc[inside][hit]
    return float(np.median(values)) if values.size else math.nan


def undistorted_pixels(camera: Any, uv: ArrayLike) -> FloatArray:
    """Pixels of ``camera`` (a distorted model) as the ideal pinhole with the same K sees them
    (the seed's "distortion removal" before Eq. 1)."""
    rays, _ = camera.unproject(np.asarray(uv, dtype=np.float64).reshape(-1, 2))
    K = np.asarray(camera.K)
    x = rays[:, 0] / rays[:, 2]
    y = rays[:, 1] / rays[:, 2]
    return np.column_stack([K[0, 0] * x + K[0, 2], K[1, 1] * y + K[1, 2]])


__all__ = [
    "Blob",
    "OffsetFit",
    "depth_in_color_mask",
    "estimate_offset",
    "fit_baseline_and_offset",
    "ideal_thermal_pixels",
    "luminance",
    "map_color_to_thermal",
    "target_blob",
    "undistorted_pixels",
]
