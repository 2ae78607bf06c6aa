"""``anomap thermal``: a thermal image file to a float32 °C TIFF (or CSV), and with
``--defects``/``--overlay`` its defects (IR-SfM Sec. 3.2) and their contours drawn on the visible
image (or on the thermogram itself).

1. read the file to °C (io.thermal, the given overrides)
2. write the temperatures, where asked
3. segment the defects, write them as JSON and draw the overlay, where asked

    found, drawn = thermal_defect_outputs(temperature_c, visible=Path("rgb.jpg"),
                                          homography=Path("H.txt"), overlay=True)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.detect.thermal import (
    ThermalDefect,
    overlay_contours,
    parse_homographies,
    segment_thermal_defects,
)
from anomap.errors import InputError
from anomap.io.images import read_image_file
from anomap.io.thermal import ThermalOverrides, read_thermal
from anomap.io.thermal.export import (
    temperature_format_for_path,
    write_defects_json,
    write_png,
    write_temperature,
)
from anomap.io.thermal.palette import temperature_to_palette

#: ThermalOverrides re-exported: run_thermal takes one.
__all__ = ["ThermalOverrides", "ThermalResult", "run_thermal", "thermal_defect_outputs"]


@dataclass(frozen=True)
class ThermalResult:
    """One thermal file read: its size, how it stored temperatures, its camera, the °C range of
    its valid pixels (None without any), what was written, and the defects (when asked for)."""

    file: Path
    width: int
    height: int
    source: str
    camera: str
    min_c: float | None
    mean_c: float | None
    max_c: float | None
    out: Path | None = None
    defects_path: Path | None = None
    overlay_path: Path | None = None
    defects: list[ThermalDefect] | None = field(default=None)

    def text(self) -> str:
        """The command's printed text: one line for the file, one for the defects."""
        stats = (
            f"min {self.min_c:.2f} / mean {self.mean_c:.2f} / max {self.max_c:.2f} °C"
            if self.min_c is not None
            else "no valid pixels"
        )
        line = f"{self.file.name}: {self.width}x{self.height} {self.source}, {self.camera}, {stats}"
        if self.out is not None:
            line += f" -> {self.out}"
        lines = [line]
        if self.defects is not None:
            found = self.defects
            hot = sum(d.kind == "hot" for d in found)
            where = ", ".join(str(p) for p in (self.defects_path, self.overlay_path) if p)
            lines.append(
                f"{len(found)} thermal defects ({hot} hot, {len(found) - hot} cold) -> {where}"
            )
        return "".join(f"{x}\n" for x in lines)

    def to_json(self) -> dict[str, Any]:
        """The result as JSON: the file, its size and °C range, outputs and defects."""
        return {
            "file": str(self.file),
            "width": self.width,
            "height": self.height,
            "source": self.source,
            "camera": self.camera,
            "min_c": self.min_c,
            "mean_c": self.mean_c,
            "max_c": self.max_c,
            "out": None if self.out is None else str(self.out),
            "defects_file": None if self.defects_path is None else str(self.defects_path),
            "overlay": None if self.overlay_path is None else str(self.overlay_path),
            "defects": None if self.defects is None else [d.to_json() for d in self.defects],
        }


def run_thermal(
    file: Path,
    *,
    overrides: ThermalOverrides | None = None,
    out: Path | None = None,
    defects: Path | None = None,
    overlay: Path | None = None,
    visible: Path | None = None,
    homography: Path | None = None,
) -> ThermalResult:
    """Read ``file`` to °C; write it to ``out`` (.tiff float32 or .csv); with ``defects`` or
    ``overlay`` segment its defects and write them as JSON / draw them as a PNG.

    Raises InputError for options that go only together given alone (before any work).
    """
    overrides = overrides or ThermalOverrides()
    palette_opts = (overrides.palette, overrides.t_min_c, overrides.t_max_c)
    if (visible is not None or homography is not None) and overlay is None:
        msg = "--visible and --homography are for the overlay; give --overlay OUT.png too"
        raise InputError(msg)
    if any(v is not None for v in palette_opts) and None in palette_opts:
        msg = "a palette image needs all of --palette, --t-min-c and --t-max-c"
        raise InputError(msg)
    fmt = temperature_format_for_path(out) if out is not None else None
    # 1. read the file to °C
    image = read_thermal(file, overrides=overrides)
    temp = image.temperature_c
    finite = temp[np.isfinite(temp)]
    h, w = image.shape
    # 2. write the temperatures
    if out is not None:
        write_temperature(out, temp, format=fmt)
    found: list[ThermalDefect] | None = None
    # 3. the defects and their overlay
    if defects is not None or overlay is not None:
        found, drawn = thermal_defect_outputs(
            temp, visible=visible, homography=homography, overlay=overlay is not None
        )
        if defects is not None:
            records = [d.to_json() for d in found]
            write_defects_json(defects, records, source=str(file), shape=temp.shape)
        if overlay is not None and drawn is not None:
            write_png(overlay, drawn)
    return ThermalResult(
        file=file,
        width=w,
        height=h,
        source=str(image.source),
        camera=image.metadata.camera_model.strip() or "camera unknown",
        min_c=float(finite.min()) if finite.size else None,
        mean_c=float(finite.mean()) if finite.size else None,
        max_c=float(finite.max()) if finite.size else None,
        out=out,
        defects_path=defects,
        overlay_path=overlay,
        defects=found,
    )


def thermal_defect_outputs(
    temperature_c: NDArray[np.floating[Any]],
    *,
    visible: Path | None = None,
    homography: Path | None = None,
    overlay: bool = False,
    config: Any = None,
) -> tuple[list[Any], NDArray[np.uint8] | None]:
    """The defects of ``temperature_c: (H, W) °C`` (:func:`anomap.detect.thermal.
    segment_thermal_defects`, seed defaults unless ``config``), and with ``overlay`` their
    contours drawn on ``visible`` (through the first 3x3 matrix of the ``homography`` file,
    thermal -> visible pixels) or, without a visible image, on the thermogram in iron."""
    found = segment_thermal_defects(temperature_c, config=config)
    if not overlay:
        return found, None
    H = None
    if homography is not None:
        try:
            text = homography.read_text(encoding="utf-8", errors="replace")
        except OSError as err:
            msg = f"cannot read the homography file {homography}: {err.strerror}"
            raise InputError(msg) from err
        matrices = parse_homographies(text)
        if not matrices:
            msg = f"{homography} holds no 3x3 matrix [a b c; d e f; g h i]"
            raise InputError(msg)
        H = matrices[0]
    if visible is not None:
        base = _read_rgb(visible)
    else:
        finite = temperature_c[np.isfinite(temperature_c)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        base = temperature_to_palette(
            temperature_c, colormap="iron", t_min_c=lo, t_max_c=max(hi, lo + 1e-3)
        )
    return found, overlay_contours(base, found, H_visible_thermal=H).image


def _read_rgb(path: Path) -> NDArray[np.uint8]:
    import cv2

    img = read_image_file(
        path,
        what="visible image",
        flags=cv2.IMREAD_COLOR,
        error=InputError,
        hint="give a PNG or JPEG",
    )
    return np.ascontiguousarray(img[:, :, ::-1])
