"""Thermal–colour offset calibration (STF-Inspector, Sec. 2.2.1, Eq. 1–3; ``anomap calibrate
thermal-offset``).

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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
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


# ----------------------------------------------------------------------------------------------
# the recording loader and the job


@dataclass(frozen=True, slots=True)
class TargetPair:
    """One colour/thermal capture of the target: stamps (ns), undistorted pixels, depth (m)."""

    color_stamp_ns: int
    thermal_stamp_ns: int
    uv_color: tuple[float, float]
    uv_thermal: tuple[float, float]
    z_m: float
    target_temperature_c: float


@dataclass(frozen=True, slots=True)
class ThermalOffsetCalibration:
    """What ``anomap calibrate thermal-offset`` found; :meth:`to_yaml_dict` is offset.yaml."""

    fit: OffsetFit
    pairs: tuple[TargetPair, ...]
    K_color: FloatArray
    K_thermal: FloatArray
    color_sensor: str
    thermal_sensor: str
    baseline_source: str
    extrinsics_baseline_m: FloatArray | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_yaml_dict(self) -> dict[str, Any]:
        f = self.fit
        return {
            "method": "STF-Inspector Eq. 1-3: u_T = f_T((u_C - c_C)/f_C + L/z) + c_T + C",
            "color_sensor": self.color_sensor,
            "thermal_sensor": self.thermal_sensor,
            "offset_px": [float(x) for x in f.offset_px],
            "baseline_m": [float(x) for x in f.baseline_m],
            "baseline_source": self.baseline_source,
            "theta_deg": [float(x) for x in f.theta_deg],
            "rms_px": float(f.rms_px),
            "pairs": f.n_pairs,
            "K_color": np.asarray(self.K_color).tolist(),
            "K_thermal": np.asarray(self.K_thermal).tolist(),
            "extrinsics_baseline_m": (
                None
                if self.extrinsics_baseline_m is None
                else [float(x) for x in self.extrinsics_baseline_m]
            ),
            "captures": [
                {
                    "color_stamp_ns": p.color_stamp_ns,
                    "thermal_stamp_ns": p.thermal_stamp_ns,
                    "uv_color": list(p.uv_color),
                    "uv_thermal": list(p.uv_thermal),
                    "z_m": p.z_m,
                    "target_temperature_c": p.target_temperature_c,
                }
                for p in self.pairs
            ],
        }

    def lines(self) -> list[str]:
        f = self.fit
        return [
            f"thermal offset C = ({f.offset_px[0]:+.2f}, {f.offset_px[1]:+.2f}) px "
            f"(θ = {f.theta_deg[0]:+.3f}°, {f.theta_deg[1]:+.3f}°) from {f.n_pairs} captures, "
            f"rms {f.rms_px:.2f} px",
            f"baseline L = ({f.baseline_m[0]:+.4f}, {f.baseline_m[1]:+.4f}) m "
            f"({self.baseline_source})",
        ]


def _sensor_named(resolution: Any, name: str, kind: str) -> Any:
    try:
        s = resolution.sensor(name)
    except StopIteration:
        msg = f"the rig has no sensor {name!r}; name the {kind} camera with --{kind}"
        raise InputError(msg) from None
    if not s.found or s.camera is None:
        msg = (
            f"sensor {name!r} has no images or no intrinsics in the recording "
            f"({'; '.join(p.message for p in s.problems) or 'no CameraInfo'}); check the rig"
        )
        raise CalibrationError(msg)
    return s


def calibrate_thermal_offset(
    recording: Path | str,
    rig: Path | str,
    *,
    color_sensor: str = "rgb",
    thermal_sensor: str = "thermal",
    depth_sensor: str | None = "depth",
    distance_m: float | None = None,
    baseline_m: Sequence[float] | None = None,
    fit: Literal["offset", "baseline_and_offset"] = "offset",
    color_polarity: Polarity = "dark",
    max_gap_s: float = 1.0,
    progress: ProgressCallback | None = None,
) -> ThermalOffsetCalibration:
    """The thermal–colour offset (Eq. 3) from a recording of a heated target.

    For each thermal image, the colour image nearest in time (within ``max_gap_s``) is paired;
    the target is the hottest blob in the thermal image and the ``color_polarity`` blob in the
    colour image; its depth is ``distance_m`` or the median reprojected depth (``depth_sensor``)
    inside the colour blob. The baseline is ``baseline_m`` or the rig's extrinsics (/tf_static);
    ``fit="baseline_and_offset"`` fits both (targets at several distances).
    Raises CalibrationError when no capture shows the target in both cameras.
    """
    from anomap.config.loading import load_rig
    from anomap.core.records import ImageRecord
    from anomap.io.recording import open_recording
    from anomap.io.rig_resolution import resolve_rig
    from anomap.labeling.values import thermal_celsius

    rig_model = load_rig(rig)
    notes: list[str] = []
    with open_recording(recording) as rec:
        res = resolve_rig(rec, rig_model)
        col = _sensor_named(res, color_sensor, "color")
        th = _sensor_named(res, thermal_sensor, "thermal")
        dep = None
        if distance_m is None:
            if depth_sensor is None:
                msg = "give the target's distance (--distance) or a depth sensor (--depth)"
                raise InputError(msg)
            dep = _sensor_named(res, depth_sensor, "depth")
        units = rig_model.sensors[thermal_sensor].units or "centikelvin"
        depth_units = (
            rig_model.sensors[depth_sensor].units
            if dep is not None and depth_sensor is not None
            else None
        )
        extrinsic_L: FloatArray | None = None
        T_color_depth: FloatArray | None = None
        if col.T_base_sensor is not None and th.T_base_sensor is not None:
            T_thermal_color = np.linalg.inv(th.T_base_sensor) @ col.T_base_sensor
            extrinsic_L = np.asarray(T_thermal_color[:2, 3], dtype=np.float64)
        if dep is not None:
            if col.T_base_sensor is None or dep.T_base_sensor is None:
                msg = (
                    f"the extrinsics of {color_sensor!r} or {depth_sensor!r} are unknown (no "
                    "/tf_static); give --distance instead of the depth camera"
                )
                raise CalibrationError(msg)
            T_color_depth = np.linalg.inv(col.T_base_sensor) @ dep.T_base_sensor
        topics = [col.topic, th.topic] + ([dep.topic] if dep is not None else [])
        colors: list[tuple[int, FloatArray, NDArray[np.bool_]]] = []
        depths: list[tuple[int, NDArray[np.float64]]] = []
        thermals: list[tuple[int, FloatArray, float]] = []
        for message in rec.messages(topics, progress=progress):
            record = message.record
            if not isinstance(record, ImageRecord):
                continue
            pixels = record.pixels
            if message.topic == col.topic:
                blob = target_blob(luminance(pixels), polarity=color_polarity)
                if blob is not None:
                    colors.append((record.stamp_ns, blob.uv, blob.mask))
            elif message.topic == th.topic:
                temp = thermal_celsius(pixels, units=units, encoding=record.encoding)
                blob = target_blob(temp, polarity="bright")
                if blob is not None:
                    thermals.append((record.stamp_ns, blob.uv, float(np.nanmean(temp[blob.mask]))))
            elif dep is not None and message.topic == dep.topic:
                scale = 0.001 if (depth_units or "mm") == "mm" else 1.0
                d = np.asarray(pixels, dtype=np.float64) * scale
                d[d <= 0] = np.nan
                depths.append((record.stamp_ns, d))
    # pair each thermal capture with the nearest colour capture (and depth), undistort
    pairs: list[TargetPair] = []
    gap_ns = round(max_gap_s * 1e9)
    for t_stamp, uv_t, temp_c in thermals:
        if not colors:
            break
        ci = int(np.argmin([abs(c[0] - t_stamp) for c in colors]))
        c_stamp, uv_c, mask = colors[ci]
        if abs(c_stamp - t_stamp) > gap_ns:
            continue
        if distance_m is not None:
            z = float(distance_m)
        else:
            if not depths:
                continue
            di = int(np.argmin([abs(d[0] - c_stamp) for d in depths]))
            if abs(depths[di][0] - c_stamp) > gap_ns:
                continue
            z = depth_in_color_mask(
                depths[di][1],
                mask,
                depth_camera=dep.camera,  # type: ignore[union-attr]
                color_camera=col.camera,
                T_color_depth=T_color_depth,  # type: ignore[arg-type]
            )
        if not math.isfinite(z):
            continue
        u_c = undistorted_pixels(col.camera, uv_c)[0]
        u_t = undistorted_pixels(th.camera, uv_t)[0]
        pairs.append(
            TargetPair(
                c_stamp,
                t_stamp,
                (float(u_c[0]), float(u_c[1])),
                (float(u_t[0]), float(u_t[1])),
                z,
                temp_c,
            )
        )
    if not pairs:
        msg = (
            f"no capture shows the target in both {color_sensor!r} and {thermal_sensor!r} "
            f"({len(colors)} colour and {len(thermals)} thermal detections); record a heated "
            "target that stands out in both images, away from the image border"
        )
        raise CalibrationError(msg)
    K_c, K_t = np.asarray(col.camera.K), np.asarray(th.camera.K)
    uv_c = np.array([p.uv_color for p in pairs])
    uv_t = np.array([p.uv_thermal for p in pairs])
    z_arr = np.array([p.z_m for p in pairs])
    if fit == "baseline_and_offset":
        result = fit_baseline_and_offset(uv_c, uv_t, z_arr, K_color=K_c, K_thermal=K_t)
        source = "fitted"
    else:
        if baseline_m is not None:
            L = np.asarray(baseline_m, dtype=np.float64).reshape(2)
            source = "given"
        elif extrinsic_L is not None:
            L, source = extrinsic_L, "extrinsics (/tf_static)"
        else:
            msg = (
                "the baseline between the colour and thermal cameras is unknown (no "
                "/tf_static); give --baseline or fit it (--fit baseline_and_offset)"
            )
            raise CalibrationError(msg)
        result = estimate_offset(uv_c, uv_t, z_arr, K_color=K_c, K_thermal=K_t, baseline_m=L)
    return ThermalOffsetCalibration(
        result,
        tuple(pairs),
        K_c,
        K_t,
        color_sensor,
        thermal_sensor,
        source,
        extrinsic_L,
        tuple(notes),
    )


def write_offset_yaml(path: Path | str, calibration: ThermalOffsetCalibration) -> Path:
    """offset.yaml (atomically)."""
    from anomap.config.loading import save_yaml

    return save_yaml(
        Path(path),
        calibration.to_yaml_dict(),
        header="# anomap calibrate thermal-offset (STF-Inspector Sec. 2.2.1, Eq. 1-3)",
    )


__all__ = [
    "Blob",
    "OffsetFit",
    "TargetPair",
    "ThermalOffsetCalibration",
    "calibrate_thermal_offset",
    "depth_in_color_mask",
    "estimate_offset",
    "fit_baseline_and_offset",
    "ideal_thermal_pixels",
    "luminance",
    "map_color_to_thermal",
    "target_blob",
    "undistorted_pixels",
    "write_offset_yaml",
]
