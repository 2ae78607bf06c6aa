"""``anomap calibrate thermal-offset``: the thermal–colour pixel offset C (STF-Inspector
Sec. 2.2.1, Eq. 1-3) from a recording of a heated target seen by both cameras.

1. resolve the rig on the recording: the colour, thermal (and depth) cameras
2. find the target in each image (change.calibrate.target_blob) and its depth
3. pair each thermal capture with the nearest colour capture, undistort
4. fit C (Eq. 3), or the baseline and C, and write offset.yaml
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from anomap.core.records import ImageRecord
from anomap.errors import CalibrationError, InputError
from anomap.io.recording import open_recording
from anomap.io.yamlfile import save_yaml
from anomap.labeling.values import thermal_celsius
from anomap.rig.model import load_rig
from anomap.rig.resolution import resolve_rig
from anomap.rig.thermal_offset import (
    FloatArray,
    OffsetFit,
    Polarity,
    ProgressCallback,
    depth_in_color_mask,
    estimate_offset,
    fit_baseline_and_offset,
    luminance,
    target_blob,
    undistorted_pixels,
)

__all__ = [
    "CalibrateResult",
    "TargetPair",
    "ThermalOffsetCalibration",
    "calibrate_thermal_offset",
    "parse_baseline",
    "run_calibrate",
    "write_offset_yaml",
]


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
    return save_yaml(
        Path(path),
        calibration.to_yaml_dict(),
        header="# anomap calibrate thermal-offset (STF-Inspector Sec. 2.2.1, Eq. 1-3)",
    )


@dataclass(frozen=True)
class CalibrateResult:
    """The calibration and the offset.yaml it was written to."""

    calibration: ThermalOffsetCalibration
    out: Path

    def text(self) -> str:
        """The command's printed text: C, θ, rms, the baseline, then the file."""
        return "".join(f"{line}\n" for line in [*self.calibration.lines(), f"  {self.out}"])

    def to_json(self) -> dict[str, Any]:
        """offset.yaml's content."""
        return self.calibration.to_yaml_dict()


def parse_baseline(text: str | None) -> list[float] | None:
    """``--baseline L_u,L_v`` (m) as two finite numbers (None: none given); InputError
    otherwise."""
    if text is None:
        return None
    msg = f"--baseline must be two numbers in m, e.g. 0.06,0, got {text!r}"
    try:
        L = [float(x) for x in text.split(",")]
    except ValueError as err:
        raise InputError(msg) from err
    if len(L) != 2 or not all(math.isfinite(x) for x in L):
        raise InputError(msg)
    return L


def run_calibrate(
    recording: Path | str,
    rig: Path | str,
    out: Path,
    *,
    color_sensor: str = "rgb",
    thermal_sensor: str = "thermal",
    depth_sensor: str | None = "depth",
    distance_m: float | None = None,
    baseline_m: Sequence[float] | None = None,
    fit: str = "offset",
    color_polarity: str = "dark",
    progress: ProgressCallback | None = None,
) -> CalibrateResult:
    """:func:`calibrate_thermal_offset` on ``recording`` and offset.yaml written to ``out``.
    Raises InputError for an unknown ``fit`` or ``color_polarity`` (before any work)."""
    if fit not in ("offset", "baseline_and_offset"):
        msg = f"--fit must be offset or baseline_and_offset, got {fit!r}"
        raise InputError(msg)
    if color_polarity not in ("dark", "bright"):
        msg = f"--polarity must be dark or bright, got {color_polarity!r}"
        raise InputError(msg)
    calibration = calibrate_thermal_offset(
        recording,
        rig,
        color_sensor=color_sensor,
        thermal_sensor=thermal_sensor,
        depth_sensor=depth_sensor,
        distance_m=distance_m,
        baseline_m=baseline_m,
        fit=fit,  # type: ignore[arg-type]
        color_polarity=color_polarity,  # type: ignore[arg-type]
        progress=progress,
    )
    write_offset_yaml(out, calibration)
    return CalibrateResult(calibration, out)
