"""What ``anomap thermal --defects/--overlay`` runs: one thermogram's defects (IR-SfM Sec. 3.2)
and their contours drawn on the visible image (or on the thermogram itself).

    found, drawn = thermal_defect_outputs(temperature_c, visible=Path("rgb.jpg"),
                                          homography=Path("H.txt"), overlay=True)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.errors import InputError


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
    from anomap.detect.thermal import (
        overlay_contours,
        parse_homographies,
        segment_thermal_defects,
    )
    from anomap.io.thermal.palette import temperature_to_palette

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

    from anomap.io.images import read_image_file

    img = read_image_file(
        path,
        what="visible image",
        flags=cv2.IMREAD_COLOR,
        error=InputError,
        hint="give a PNG or JPEG",
    )
    return np.ascontiguousarray(img[:, :, ::-1])
