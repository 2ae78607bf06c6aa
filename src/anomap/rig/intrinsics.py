"""Camera intrinsics from rig entries and calibration files (Kalibr, ROS camera_info YAML, BEAM).

Turns configuration and files into :mod:`anomap.core.camera` models; the models do the math.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml

from anomap.config.loading import parse_yaml
from anomap.core.camera import CameraModel, DoubleSphereCamera, PinholeCamera
from anomap.errors import CalibrationError
from anomap.rig.model import DoubleSphereIntrinsics, FovIntrinsics, Intrinsics, PinholeIntrinsics

# Kalibr's camera_model / distortion_model names -> ours
_KALIBR_DISTORTION = {"radtan": "plumb_bob", "equidistant": "equidistant", "none": "none"}


def camera_from_intrinsics(intrinsics: Intrinsics) -> CameraModel:
    """The camera model a rig's ``intrinsics:`` entry describes."""
    if isinstance(intrinsics, FovIntrinsics):
        return PinholeCamera.from_fov(
            intrinsics.width,
            intrinsics.height,
            hfov_deg=intrinsics.hfov_deg,
            vfov_deg=intrinsics.vfov_deg,
        )
    if isinstance(intrinsics, DoubleSphereIntrinsics):
        return DoubleSphereCamera(
            width=intrinsics.width,
            height=intrinsics.height,
            fx=intrinsics.fx,
            fy=intrinsics.fy,
            cx=intrinsics.cx,
            cy=intrinsics.cy,
            xi=intrinsics.xi,
            alpha=intrinsics.alpha,
        )
    assert isinstance(intrinsics, PinholeIntrinsics)
    return PinholeCamera(
        width=intrinsics.width,
        height=intrinsics.height,
        fx=intrinsics.fx,
        fy=intrinsics.fy,
        cx=intrinsics.cx,
        cy=intrinsics.cy,
        distortion_model=intrinsics.distortion_model,
        D=tuple(intrinsics.D),
    )


def _pinhole(width: int, height: int, K9: list[float], model: str, D: list[float]) -> PinholeCamera:
    return PinholeCamera(
        width=int(width),
        height=int(height),
        fx=float(K9[0]),
        fy=float(K9[4]),
        cx=float(K9[2]),
        cy=float(K9[5]),
        distortion_model=model,  # type: ignore[arg-type]
        D=tuple(float(d) for d in D),
    )


def _from_beam_json(data: dict[str, Any], path: Path) -> CameraModel:
    """libbeam's JSON: ``camera_type`` DOUBLESPHERE (fx, fy, cx, cy, xi, alpha) or the ladybug
    / radtan pinhole types with [fx, fy, cx, cy, k1, k2, p1, p2(, k3)]."""
    kind = str(data["camera_type"]).upper()
    w, h = int(data["image_width"]), int(data["image_height"])
    values = [float(v) for v in data["intrinsics"]]
    if kind == "DOUBLESPHERE":
        fx, fy, cx, cy, xi, alpha = values[:6]
        return DoubleSphereCamera(width=w, height=h, fx=fx, fy=fy, cx=cx, cy=cy, xi=xi, alpha=alpha)
    if kind in ("RADTAN", "PINHOLE"):
        fx, fy, cx, cy, *dist = values
        D = (dist + [0.0] * 5)[:5] if dist else []
        model = "plumb_bob" if dist else "none"
        return _pinhole(w, h, [fx, 0, cx, 0, fy, cy, 0, 0, 1], model, D)
    if kind in ("KANNALABRANDT", "KANNALA_BRANDT", "EQUIDISTANT"):
        fx, fy, cx, cy, *dist = values
        return _pinhole(
            w, h, [fx, 0, cx, 0, fy, cy, 0, 0, 1], "equidistant", (dist + [0.0] * 4)[:4]
        )
    msg = (
        f"{path}: camera_type {kind!r} is not supported; use DOUBLESPHERE, RADTAN or KANNALABRANDT"
    )
    raise CalibrationError(msg)


def _from_kalibr(cam: dict[str, Any], path: Path) -> CameraModel:
    """A Kalibr camchain entry: ``camera_model`` pinhole or ds (intrinsics [xi, alpha, fu, fv,
    pu, pv]), ``distortion_model`` radtan/equidistant/none, ``resolution`` [w, h]."""
    w, h = (int(v) for v in cam["resolution"])
    model = str(cam.get("camera_model", "pinhole"))
    values = [float(v) for v in cam["intrinsics"]]
    if model == "ds":
        xi, alpha, fx, fy, cx, cy = values
        return DoubleSphereCamera(width=w, height=h, fx=fx, fy=fy, cx=cx, cy=cy, xi=xi, alpha=alpha)
    if model != "pinhole":
        msg = f"{path}: Kalibr camera_model {model!r} is not supported; use pinhole or ds"
        raise CalibrationError(msg)
    fx, fy, cx, cy = values
    dist_name = str(cam.get("distortion_model", "none"))
    if dist_name not in _KALIBR_DISTORTION:
        allowed = ", ".join(_KALIBR_DISTORTION)
        msg = f"{path}: Kalibr distortion_model {dist_name!r} is not supported; use {allowed}"
        raise CalibrationError(msg)
    D = [float(v) for v in cam.get("distortion_coeffs", [])]
    ours = _KALIBR_DISTORTION[dist_name]
    if ours == "plumb_bob":
        D = (D + [0.0] * 5)[:5]  # Kalibr radtan has k1, k2, p1, p2; plumb_bob adds k3
    return _pinhole(w, h, [fx, 0, cx, 0, fy, cy, 0, 0, 1], ours, D)


def _from_ros_yaml(data: dict[str, Any]) -> CameraModel:
    """camera_calibration_parsers' YAML (what ROS camera drivers load)."""
    K = data["camera_matrix"]["data"]
    D = data.get("distortion_coefficients", {}).get("data", [])
    model = data.get("distortion_model", "plumb_bob") if D else "none"
    return _pinhole(data["image_width"], data["image_height"], K, model, D)


def load_intrinsics_file(path: Path | str, *, camera: str | None = None) -> CameraModel:
    """Read intrinsics from a Kalibr camchain YAML (``camera`` picks ``cam0``..., default the
    only/first one), a ROS camera_info YAML, or a libbeam JSON."""
    path = Path(path)
    if not path.is_file():
        msg = f"intrinsics file {path} does not exist; fix intrinsics_file in the rig"
        raise CalibrationError(msg)
    try:
        text = path.read_text(encoding="utf-8")
        data = (
            json.loads(text)
            if path.suffix.lower() == ".json"
            else parse_yaml(text, source=f"intrinsics file {path}")
        )
    except (OSError, ValueError, yaml.YAMLError) as err:
        msg = f"cannot parse intrinsics file {path}: {err}"
        raise CalibrationError(msg) from err
    if not isinstance(data, dict):
        msg = f"intrinsics file {path} holds no mapping of calibration keys"
        raise CalibrationError(msg)
    try:
        if "camera_type" in data and "intrinsics" in data:
            return _from_beam_json(data, path)
        if "camera_matrix" in data:
            return _from_ros_yaml(data)
        cams = {k: v for k, v in data.items() if isinstance(v, dict) and "intrinsics" in v}
        if cams:
            key = camera or next(iter(cams))
            if key not in cams:
                msg = f"{path} has no camera {key!r}; it has {', '.join(cams)}"
                raise CalibrationError(msg)
            return _from_kalibr(cams[key], path)
    except (KeyError, TypeError, ValueError, OverflowError) as err:
        msg = f"intrinsics file {path} lacks or mangles a field: {err}"
        raise CalibrationError(msg) from err
    msg = (
        f"{path} is not a calibration file anomap knows: expected a Kalibr camchain YAML, a ROS "
        "camera_info YAML (camera_matrix, distortion_coefficients) or a libbeam JSON"
    )
    raise CalibrationError(msg)
