"""Finding thumbnails: the image frame that saw a finding's peak, with the finding outlined.

The frame's values (°C or dB) are colour-mapped over a fixed range (so two thumbnails of one
modality compare), scaled up to a readable size, and the finding's alarmed points (dots and
their convex hull) and its PCA box (12 edges) are projected into it with the camera model and
the frame's pose.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.camera import CameraModel
from anomap.report.html import ReportImage
from anomap.report.render import encode_png

UInt8Array = NDArray[np.uint8]
FloatArray = NDArray[np.float64]

#: The 12 edges of a box whose corners are ``itertools.product((-1, 1), repeat=3)``.
BOX_EDGES: tuple[tuple[int, int], ...] = (
    (0, 1), (2, 3), (4, 5), (6, 7),
    (0, 2), (1, 3), (4, 6), (5, 7),
    (0, 4), (1, 5), (2, 6), (3, 7),
)  # fmt: skip


def colour_map(values: ArrayLike, value_range: tuple[float, float], *, modality: str) -> UInt8Array:
    """(H, W, 3) RGB uint8 of an (H, W) image of values: inferno for temperature, jet for SPL;
    NaN is black."""
    import cv2

    v = np.asarray(values, dtype=np.float64)
    lo, hi = value_range
    scaled = np.clip((np.nan_to_num(v, nan=lo) - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    grey = np.rint(scaled * 255.0).astype(np.uint8)
    cmap = cv2.COLORMAP_INFERNO if modality == "thermal" else cv2.COLORMAP_JET
    bgr = cv2.applyColorMap(grey, cmap)
    rgb: UInt8Array = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
    rgb[~np.isfinite(v)] = 0
    return rgb


def _project(
    camera: CameraModel, T_cam_map: FloatArray, points_map: FloatArray
) -> tuple[FloatArray, NDArray[np.bool_]]:
    p = np.asarray(points_map, dtype=np.float64).reshape(-1, 3)
    q = p @ T_cam_map[:3, :3].T + T_cam_map[:3, 3]
    uv, _ = camera.project(q)
    front = (q[:, 2] > 1e-3) & np.isfinite(uv).all(axis=1)
    return uv, front


def finding_thumbnail(
    values: ArrayLike,
    camera: CameraModel,
    T_cam_map: ArrayLike,
    points_map: ArrayLike,
    *,
    box_corners_map: ArrayLike | None = None,
    value_range: tuple[float, float],
    modality: str,
    label: str = "",
    width_px: int = 320,
) -> UInt8Array:
    """(H, W, 3) RGB uint8: the frame ``values`` (H, W) with the finding drawn on it.

    camera: the frame's camera model (of the image's size); T_cam_map: (4, 4) ``p_cam =
    T_cam_map @ p_map`` at the frame's stamp; points_map: (K, 3) the finding's points;
    box_corners_map: (8, 3) its box (:meth:`OrientedBox.corners`), or None.
    """
    import cv2

    img = colour_map(values, value_range, modality=modality)
    h, w = img.shape[:2]
    s = max(float(width_px) / max(w, 1), 1.0)
    out_w, out_h = round(w * s), round(h * s)
    big = cv2.resize(img, (out_w, out_h), interpolation=cv2.INTER_LINEAR)
    T = np.asarray(T_cam_map, dtype=np.float64)

    def to_px(uv: FloatArray) -> NDArray[np.int32]:
        # pixel centres at integers (OpenCV): centre of pixel c maps to (c + 0.5) s - 0.5
        return np.rint((uv + 0.5) * s - 0.5).astype(np.int32)

    if box_corners_map is not None:
        uv, front = _project(camera, T, np.asarray(box_corners_map, dtype=np.float64))
        if uv.shape[0] == 8:
            px = to_px(np.nan_to_num(uv))
            for i, j in BOX_EDGES:
                if front[i] and front[j]:
                    a, b = (int(px[i, 0]), int(px[i, 1])), (int(px[j, 0]), int(px[j, 1]))
                    cv2.line(big, a, b, (0, 255, 255), 1, cv2.LINE_AA)
    uv, front = _project(camera, T, np.asarray(points_map, dtype=np.float64))
    if bool(front.any()):
        px = to_px(uv[front])
        for x, y in px[:: max(1, px.shape[0] // 400)]:
            cv2.circle(big, (int(x), int(y)), 1, (255, 255, 255), -1)
        if px.shape[0] >= 3:
            hull = cv2.convexHull(px.reshape(-1, 1, 2))
            cv2.polylines(big, [hull], True, (0, 255, 0), 2, cv2.LINE_AA)
        else:
            for x, y in px:
                cv2.circle(big, (int(x), int(y)), 8, (0, 255, 0), 2, cv2.LINE_AA)
    if label:
        _caption(big, label)
    out: UInt8Array = np.asarray(big, dtype=np.uint8)
    return out


def _caption(img: NDArray[Any], label: str) -> None:
    """Write ``label`` in the top-left corner of ``img`` (in place), white on a black outline
    so that it reads on any colour map."""
    import cv2

    for colour, thickness in (((0, 0, 0), 3), ((255, 255, 255), 1)):
        cv2.putText(
            img, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, thickness, cv2.LINE_AA
        )


def mask_thumbnail(
    values: ArrayLike,
    mask: ArrayLike,
    *,
    value_range: tuple[float, float],
    modality: str,
    label: str = "",
    width_px: int = 240,
) -> UInt8Array:
    """(H', W', 3) RGB uint8: an image of values (H, W) (°C, or depth in m as ``modality``
    ``depth``, jet) scaled to ``width_px`` with the (H, W) bool ``mask`` outlined in green:
    the before/after views of a change finding (one capture of the object)."""
    import cv2

    img = colour_map(values, value_range, modality="thermal" if modality == "thermal" else "depth")
    m = np.asarray(mask, dtype=bool)
    h, w = img.shape[:2]
    s = max(float(width_px) / max(w, 1), 1.0)
    big = cv2.resize(img, (round(w * s), round(h * s)), interpolation=cv2.INTER_NEAREST)
    big_mask = cv2.resize(
        m.astype(np.uint8), (big.shape[1], big.shape[0]), interpolation=cv2.INTER_NEAREST
    )
    contours, _ = cv2.findContours(big_mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(big, contours, -1, (0, 255, 0), 2, cv2.LINE_AA)
    if label:
        _caption(big, label)
    out: UInt8Array = np.asarray(big, dtype=np.uint8)
    return out


def before_after_thumbnails(
    views: Sequence[tuple[str, int, ArrayLike, ArrayLike]], *, modality: str
) -> list[ReportImage]:
    """The report's images of a change finding: per view (``when`` "before" or "after", the
    capture's stamp in ns, its (H, W) values in °C or m as ``modality`` "thermal" or
    "depth", the (H, W) bool outline of the object) a :func:`mask_thumbnail`, all over one
    colour range (2nd-98th percentile of their finite values) so that before and after
    compare; [] when no value is finite."""
    shots = [(when, stamp, np.asarray(values), mask) for when, stamp, values, mask in views]
    finite = np.concatenate([v[np.isfinite(v)].astype(np.float64) for _, _, v, _ in shots] or [[]])
    if finite.size == 0:
        return []
    lo, hi = float(np.percentile(finite, 2)), float(np.percentile(finite, 98))
    unit = "C" if modality == "thermal" else "m"
    out = []
    for when, stamp, values, mask in shots:
        img = mask_thumbnail(
            values,
            mask,
            value_range=(lo, max(hi, lo + 1e-3)),
            modality=modality,
            label=f"{when}: {lo:.1f}-{hi:.1f} {unit}",
        )
        source = "baseline" if when == "before" else "this inspection"
        out.append(ReportImage(encode_png(img), f"{when} ({source}), capture {stamp}"))
    return out
