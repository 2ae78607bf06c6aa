"""Palette thermograms back to temperatures: invert a colour map with a known scale.

A palette thermogram is an 8-bit RGB rendering of a temperature field: each pixel's colour is
``colormap[round(255 * (T - t_min) / (t_max - t_min))]``. Given the colour map and the scale
(``t_min_c``, ``t_max_c``, read off the image's colour bar), :func:`palette_to_temperature` finds
for every pixel the nearest entry of the colour map (in CIE Lab, or in RGB) and refines it to a
fractional level by projecting the colour onto the polyline segments beside that entry, so a map
of 256 colours resolves the scale to better than 1/255 where the rendering interpolated colours.

The accuracy is that of the rendering: JPEG compression moves colours by a few levels, and the
scale is only as good as the numbers printed on the colour bar. Pixels whose colour lies farther
than ``max_distance`` from the colour map (text, cross-hairs, colour-bar labels) become NaN.

Colour maps by name (:data:`COLORMAP_NAMES`): ``grey`` (``gray``, ``white_hot``), ``black_hot``
(inverted grey), ``iron`` (``ironbow``, FLIR's Iron palette from 13 anchor colours; a FLIR
file's exact palette is :attr:`anomap.io.thermal.flir.FlirFrame.palette_rgb`), OpenCV's maps
(``rainbow``, ``jet``, ``inferno``, ``magma``, ``plasma``, ``viridis``, ``turbo``, ``hot``,
``bone``, ``parula``, ...). A ``_r`` suffix reverses any of them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.errors import InputError

__all__ = [
    "COLORMAP_NAMES",
    "colormap_table",
    "palette_to_temperature",
    "temperature_to_palette",
]

#: Anchor colours (position 0..1, R, G, B) of the iron (ironbow) palette: FLIR's Iron as the
#: cameras store it in their files (PaletteInfo record, 224 YCrCb colours), sampled at 13 evenly
#: spaced positions; linear between anchors it is within 1.5 RGB levels of FLIR's on average.
_IRON_ANCHORS = np.array(
    [
        (0.0000, 0, 31, 37),
        (0.0833, 43, 14, 117),
        (0.1667, 97, 9, 155),
        (0.2500, 142, 17, 161),
        (0.3333, 177, 34, 143),
        (0.4167, 204, 57, 109),
        (0.5000, 224, 86, 70),
        (0.5833, 237, 118, 34),
        (0.6667, 243, 149, 11),
        (0.7500, 245, 181, 12),
        (0.8333, 241, 208, 44),
        (0.9167, 234, 227, 115),
        (1.0000, 225, 239, 239),
    ],
    dtype=np.float64,
)

_OPENCV_MAPS = (
    "autumn",
    "bone",
    "cividis",
    "cool",
    "deepgreen",
    "hot",
    "hsv",
    "inferno",
    "jet",
    "magma",
    "ocean",
    "parula",
    "pink",
    "plasma",
    "rainbow",
    "spring",
    "summer",
    "turbo",
    "twilight",
    "viridis",
    "winter",
)

#: Every name :func:`colormap_table` knows (each also with a ``_r`` suffix, reversed).
COLORMAP_NAMES: tuple[str, ...] = (
    "grey",
    "gray",
    "white_hot",
    "black_hot",
    "iron",
    "ironbow",
    *_OPENCV_MAPS,
)


def colormap_table(colormap: str | ArrayLike) -> NDArray[np.float64]:
    """The (K, 3) float64 RGB table (0..255, coldest first) of a colour map name or array.

    colormap: a name of :data:`COLORMAP_NAMES` (optionally ``_r``), or a (K, 3) array of RGB
    colours, K >= 2, coldest first (uint8 0..255, or floats in 0..1).
    """
    if isinstance(colormap, str):
        name = colormap.strip().lower()
        reverse = name.endswith("_r")
        base = name[:-2] if reverse else name
        table = _named_table(base)
        return table[::-1].copy() if reverse else table
    table = np.asarray(colormap, dtype=np.float64)
    if table.ndim != 2 or table.shape[1] != 3 or table.shape[0] < 2:
        msg = f"a colour map array must be (K, 3) RGB with K >= 2, got shape {table.shape}"
        raise InputError(msg)
    if not np.all(np.isfinite(table)):
        msg = "a colour map array must hold finite RGB values"
        raise InputError(msg)
    if table.max() <= 1.0:
        table = table * 255.0
    return table


def _named_table(name: str) -> NDArray[np.float64]:
    ramp = np.arange(256, dtype=np.float64)
    if name in ("grey", "gray", "white_hot"):
        return np.repeat(ramp[:, None], 3, axis=1)
    if name == "black_hot":
        return np.repeat(ramp[::-1, None], 3, axis=1)
    if name in ("iron", "ironbow"):
        pos = ramp / 255.0
        return np.stack(
            [np.interp(pos, _IRON_ANCHORS[:, 0], _IRON_ANCHORS[:, c]) for c in (1, 2, 3)], axis=1
        )
    if name in _OPENCV_MAPS:
        import cv2

        code = getattr(cv2, f"COLORMAP_{name.upper()}", None)
        if code is not None:
            bgr = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], code)
            return bgr[:, 0, ::-1].astype(np.float64)
    known = ", ".join(COLORMAP_NAMES)
    msg = f"unknown colour map {name!r}; use one of {known} (or pass a (256, 3) RGB array)"
    raise InputError(msg)


def _to_space(rgb: NDArray[np.float64], space: Literal["lab", "rgb"]) -> NDArray[np.float64]:
    """(N, 3) RGB 0..255 -> (N, 3) coordinates of ``space`` (CIE Lab D65 via OpenCV, or RGB)."""
    if space == "rgb":
        return rgb
    import cv2

    lab = cv2.cvtColor((rgb / 255.0).astype(np.float32)[None, :, :], cv2.COLOR_RGB2Lab)
    return np.asarray(lab[0], dtype=np.float64)


def palette_to_temperature(
    image_rgb: ArrayLike,
    *,
    colormap: str | ArrayLike,
    t_min_c: float,
    t_max_c: float,
    space: Literal["lab", "rgb"] = "lab",
    max_distance: float | None = None,
) -> NDArray[np.float32]:
    """(H, W) float32 °C of a palette thermogram, by inverting its colour map.

    image_rgb: (H, W, 3) uint8 RGB (or floats 0..255), or (H, W) grey (taken as R=G=B).
    colormap: a name (:data:`COLORMAP_NAMES`) or a (K, 3) RGB table, coldest first.
    t_min_c, t_max_c: the temperatures of the first and last colours of the map (the colour
    bar's ends), °C; ``t_min_c < t_max_c``.
    space: where "nearest colour" is measured: ``lab`` (perceptual, CIE Lab D65) or ``rgb``.
    max_distance: pixels farther than this from the colour map (in ``space`` units: ΔE for Lab,
    0..255 steps for RGB) become NaN; None keeps every pixel.

    Each distinct colour is looked up once (a KD-tree over the map's entries), then refined to
    a fractional level on the segment to its better neighbour; the level l in [0, K-1] gives
    ``t_min_c + l / (K - 1) * (t_max_c - t_min_c)``.
    """
    if not (np.isfinite(t_min_c) and np.isfinite(t_max_c)) or not t_min_c < t_max_c:
        msg = (
            f"the palette scale must have t_min_c < t_max_c, got {t_min_c} and {t_max_c}; "
            "read both ends off the image's colour bar"
        )
        raise InputError(msg)
    if space not in ("lab", "rgb"):
        msg = f"unknown colour space {space!r}; use 'lab' or 'rgb'"
        raise InputError(msg)
    img = np.asarray(image_rgb)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        msg = f"a palette thermogram must be (H, W, 3) RGB or (H, W) grey, got {img.shape}"
        raise InputError(msg)
    img = img[:, :, :3]
    h, w = img.shape[:2]
    table = colormap_table(colormap)
    levels = table.shape[0]

    # distinct colours once: a 640x512 thermogram has a few thousand at most
    flat = np.clip(np.rint(img.reshape(-1, 3).astype(np.float64)), 0, 255).astype(np.int64)
    keys = (flat[:, 0] << 16) | (flat[:, 1] << 8) | flat[:, 2]
    uniq, inverse = np.unique(keys, return_inverse=True)
    colours = np.stack([(uniq >> 16) & 255, (uniq >> 8) & 255, uniq & 255], axis=1).astype(
        np.float64
    )

    level, dist = _nearest_level(_to_space(colours, space), _to_space(table, space))
    temp = t_min_c + level / (levels - 1) * (t_max_c - t_min_c)
    if max_distance is not None:
        temp = np.where(dist <= max_distance, temp, np.nan)
    return np.asarray(temp[inverse.reshape(-1)].reshape(h, w), dtype=np.float32)


def _nearest_level(
    points: NDArray[np.float64], table: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Fractional level (N,) in [0, K-1] and distance (N,) of each point to the table polyline."""
    from scipy.spatial import cKDTree

    k = table.shape[0]
    _, idx = cKDTree(table).query(points)
    idx = np.asarray(idx, dtype=np.int64)
    best_level = idx.astype(np.float64)
    best_dist = np.linalg.norm(points - table[idx], axis=1)
    for step in (-1, 1):
        nb = np.clip(idx + step, 0, k - 1)
        seg = table[nb] - table[idx]
        seg_len2 = np.einsum("ij,ij->i", seg, seg)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.einsum("ij,ij->i", points - table[idx], seg) / seg_len2
        t = np.where(seg_len2 > 0, np.clip(t, 0.0, 1.0), 0.0)
        d = np.linalg.norm(points - (table[idx] + t[:, None] * seg), axis=1)
        better = d < best_dist - 1e-12
        best_level = np.where(better, idx + step * t, best_level)
        best_dist = np.where(better, d, best_dist)
    return best_level, best_dist


def temperature_to_palette(
    temperature_c: ArrayLike,
    *,
    colormap: str | ArrayLike,
    t_min_c: float,
    t_max_c: float,
) -> NDArray[np.uint8]:
    """(H, W, 3) uint8 RGB rendering of (H, W) °C with a colour map and scale (the forward map).

    Temperatures outside the scale are clipped to its ends; NaN renders as the coldest colour.
    The inverse of :func:`palette_to_temperature` to within half a level.
    """
    if not t_min_c < t_max_c:
        msg = f"the palette scale must have t_min_c < t_max_c, got {t_min_c} and {t_max_c}"
        raise InputError(msg)
    table = colormap_table(colormap)
    temp = np.nan_to_num(np.asarray(temperature_c, dtype=np.float64), nan=t_min_c)
    frac = np.clip((temp - t_min_c) / (t_max_c - t_min_c), 0.0, 1.0)
    idx = np.rint(frac * (table.shape[0] - 1)).astype(np.int64)
    return np.asarray(np.clip(np.rint(table[idx]), 0, 255), dtype=np.uint8)
