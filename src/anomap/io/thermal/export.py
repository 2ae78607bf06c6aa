"""Temperature images to files: float32 °C TIFF, or CSV (one image row per line); thermal
defects as JSON and their overlay as PNG."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from anomap.errors import InputError
from anomap.io.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from anomap.io.jsonfile import write_json

TemperatureFormat = Literal["tiff", "csv"]

_BY_SUFFIX: dict[str, TemperatureFormat] = {
    ".tif": "tiff",
    ".tiff": "tiff",
    ".csv": "csv",
}


def temperature_format_for_path(path: Path | str) -> TemperatureFormat:
    """The format an output path's extension names (.tif/.tiff, .csv)."""
    suffix = Path(path).suffix.lower()
    if suffix not in _BY_SUFFIX:
        msg = f"{path}: unknown temperature image extension {suffix!r}; use .tiff or .csv"
        raise InputError(msg)
    return _BY_SUFFIX[suffix]


def write_temperature(
    path: Path | str, temperature_c: ArrayLike, *, format: TemperatureFormat | None = None
) -> Path:
    """Write (H, W) °C atomically as float32 TIFF (NaN kept) or CSV (``%.4f``, NaN as ``nan``).

    format: None picks it from the extension (:func:`temperature_format_for_path`).
    """
    temp = np.asarray(temperature_c, dtype=np.float32)
    if temp.ndim != 2:
        msg = f"a temperature image must be (H, W), got shape {temp.shape}"
        raise InputError(msg)
    fmt = format or temperature_format_for_path(path)
    if fmt == "tiff":
        import tifffile

        with atomic_path(path, suffix=".tiff") as tmp:
            tifffile.imwrite(tmp, temp, photometric="minisblack")
        return Path(path)
    if fmt == "csv":
        rows = "\n".join(",".join(f"{v:.4f}" for v in row) for row in temp.tolist())
        return atomic_write_text(path, rows + "\n")
    msg = f"unknown temperature format {fmt!r}; use tiff or csv"
    raise InputError(msg)


def write_defects_json(
    path: Path | str, defects: Sequence[Mapping[str, Any]], *, source: str, shape: tuple[int, int]
) -> Path:
    """Write thermal defects (``ThermalDefect.to_json()`` records) with the image they came
    from: ``{"schema_version": 1, "source", "height", "width", "defects": [...]}``, atomic."""
    doc = {
        "schema_version": 1,
        "source": source,
        "height": int(shape[0]),
        "width": int(shape[1]),
        "defects": list(defects),
    }
    return write_json(path, doc, indent=1)


def write_png(path: Path | str, image_rgb: ArrayLike) -> Path:
    """Write an (H, W, 3) uint8 RGB image as PNG, atomically."""
    import cv2

    img = np.asarray(image_rgb, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        msg = f"an RGB image must be (H, W, 3), got shape {img.shape}"
        raise InputError(msg)
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img[:, :, ::-1]))
    if not ok:
        msg = f"cannot encode {path} as PNG"
        raise InputError(msg)
    return atomic_write_bytes(path, buf.tobytes())
