"""Thermal defects in one thermogram: IR-SfM's segmentation and hot/cold spots by ring contrast.

:func:`segment_thermal_defects` is IR-SfM (Puliti et al. 2021) Sec. 3.2 / Fig. 6:

5. Otsu's threshold splits the thermogram into foreground (the heated object) and background,
   which is discarded (:func:`otsu_foreground`);
6. a sliding temperature window of ``window_c`` (2.5 °C) steps by ``step_c`` (2.5 °C) from
   mu - 1 sigma to mu + 2 sigma of the foreground temperatures (:func:`temperature_windows`);
7. in each window the thermogram, clipped to the window, goes through Canny (OpenCV), and
   the edge pixels are grouped into chains (:func:`sliding_window_segments`);
8. the closed contours of the regions the chains enclose are the defects
   (:func:`defect_contours`), and
9. they can be drawn on the visible image (:func:`overlay_contours`, through the
   thermal-to-visible homography).

Where we go beyond the seed's text, and why: the seed draws the Canny contour itself; on real
thermograms Canny's hysteresis leaves gaps, so few edge loops close, and a one-pixel line on
one side of a step or the other biases a small defect's area by its rim. We keep Canny for
finding and locating the edges and close each chain by the iso-temperature line through it:
the chain's temperature is the median at its sub-pixel gradient maxima, and the defect is a
component of the iso-set at that temperature that touches the chain, stays within the chain's
box grown by ``grow_px`` and has at least ``min_edge_support`` of its boundary on Canny edges.
The contour is closed by construction and lies where the gradient peaks (half way up a blurred
step), so the area carries no rim bias (the seed measures sizes on the 3D model, Tables 1-2).
A defect seen in several windows is kept once (the window in which its edge temperature lies
deepest), a hotter core inside a larger region is reported too unless ``nested="outer"``, and
each defect is compared with a ring of pixels around it (median), which gives its contrast and
kind (hot or cold).

:func:`hot_cold_spots` finds spots by their contrast to a surrounding ring (STF-Inspector Fig. 9;
the ring rule of the map-level warnings in :mod:`anomap.fusion.alarms`), absolute in °C or
relative to the ambient temperature (from the sensor, or a low percentile of the frame).

Pixel coordinates are (x, y) = (column, row), the OpenCV convention; temperatures are °C.
Heavy imports (cv2, scipy.ndimage, skimage) happen inside the functions.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.detect.config import ThermalSegmentationConfig, ThermalSpotConfig
from anomap.errors import InputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int32]
Kind = Literal["hot", "cold"]
KindFilter = Literal["hot", "cold", "both"]
ForegroundMode = Literal["warm", "cold", "all"]
ContrastMode = Literal["absolute", "relative"]

__all__ = [
    "Foreground",
    "Overlay",
    "ThermalDefect",
    "WindowSegments",
    "as_thermogram",
    "defect_contours",
    "defects_mask",
    "estimate_ambient_c",
    "hot_cold_spots",
    "otsu_foreground",
    "overlay_contours",
    "parse_homographies",
    "segment_thermal_defects",
    "sliding_window_segments",
    "temperature_windows",
]


@dataclass(frozen=True)
class ThermalDefect:
    """One thermal defect (or spot) in a thermogram.

    contour_px: (K, 2) float64 (x, y) pixel centres of the region's outer boundary, in order;
    closed (the last point neighbours the first). ``area_px`` counts the pixels it encloses
    (boundary included); ``mask`` rasterises it back (:func:`defects_mask`).
    """

    contour_px: FloatArray
    area_px: int
    """Pixels in the region (holes filled), boundary included."""
    centroid_px: tuple[float, float]
    """(x, y) mean of the region's pixels."""
    bbox_px: tuple[int, int, int, int]
    """(x0, y0, x1, y1), inclusive pixel bounds."""
    mean_c: float
    """Mean temperature inside, °C."""
    peak_c: float
    """Hottest (hot) or coldest (cold) temperature inside, after ``blur_sigma_px``, °C."""
    surroundings_c: float
    """Median temperature of the ring around the region, °C."""
    contrast_c: float
    """``peak_c - surroundings_c``: positive for hot, negative for cold (the same rule as the
    map-level warnings, ``anomap.fusion.alarms``), °C."""
    relative_contrast: float
    """``contrast_c / max(|surroundings_c - ambient_c|, floor)``, dimensionless."""
    kind: Kind
    """``hot`` or ``cold``: the sign of the region's mean against its ring."""
    edge_level_c: float | None
    """Temperature of the iso-line that bounds the region (the median at its Canny edges, or
    the half-contrast level of a spot), °C."""
    window_c: tuple[float, float] | None
    """The sliding window (low, high) °C the defect was found in; None for ring spots."""
    ambient_c: float
    """The ambient temperature the relative contrast used, °C."""

    def to_json(self) -> dict[str, Any]:
        """The defect as JSON (``anomap thermal --defects``): contour as [[x, y], ...] px."""
        return {
            "kind": self.kind,
            "area_px": int(self.area_px),
            "centroid_px": [float(v) for v in self.centroid_px],
            "bbox_px": [int(v) for v in self.bbox_px],
            "mean_c": float(self.mean_c),
            "peak_c": float(self.peak_c),
            "surroundings_c": float(self.surroundings_c),
            "contrast_c": float(self.contrast_c),
            "relative_contrast": float(self.relative_contrast),
            "edge_level_c": None if self.edge_level_c is None else float(self.edge_level_c),
            "window_c": None if self.window_c is None else [float(v) for v in self.window_c],
            "ambient_c": float(self.ambient_c),
            "contour_px": np.round(np.asarray(self.contour_px), 2).tolist(),
        }


class Foreground(NamedTuple):
    """The Otsu split of a thermogram: mask (H, W) bool of the kept class, and the threshold."""

    mask: BoolArray
    threshold_c: float


class WindowSegments(NamedTuple):
    """What one sliding window found: its bounds, Canny edges and their chains.

    edges: (H, W) bool Canny edge pixels; chains: (H, W) int32, 0 off the edges, 1..n_chains for
    the edge pixels of each chain (8-connected after bridging gaps of ``close_px``).
    """

    window_c: tuple[float, float]
    edges: BoolArray
    chains: IntArray
    n_chains: int


class Overlay(NamedTuple):
    """Contours drawn onto the visible image: the new image and each contour in its pixels."""

    image: NDArray[np.uint8]
    contours_px: list[FloatArray]


# ----------------------------------------------------------------------------- inputs


def as_thermogram(temperature_c: ArrayLike, name: str = "temperature_c") -> FloatArray:
    """``temperature_c`` as (H, W) float64 °C with NaN where a pixel has no value.

    Raises InputError when it is not a 2-D image of at least 3 x 3 with some finite pixels.
    """
    t = np.asarray(temperature_c, dtype=np.float64)
    if t.ndim == 3 and t.shape[2] == 1:
        t = t[:, :, 0]
    if t.ndim != 2 or min(t.shape) < 3:
        msg = (
            f"{name} must be a 2-D (H, W) array of temperatures in °C, got shape {t.shape}; "
            "convert a palette image first (anomap.io.thermal.palette.palette_to_temperature)"
        )
        raise InputError(msg)
    t = np.where(np.isfinite(t), t, np.nan)
    if not np.isfinite(t).any():
        msg = f"{name} has no finite pixel; nothing to segment"
        raise InputError(msg)
    return t


def estimate_ambient_c(temperature_c: ArrayLike, *, percentile: float = 5.0) -> float:
    """The ambient temperature of a frame without an ambient sensor: a low percentile, °C.

    temperature_c: (H, W) °C (NaN ignored). A low percentile is the sky, the ground or the
    unheated surroundings that a heated object stands out from.
    """
    t = as_thermogram(temperature_c)
    if not 0.0 <= percentile <= 100.0:
        msg = f"ambient percentile must be in [0, 100], got {percentile}"
        raise InputError(msg)
    return float(np.nanpercentile(t, percentile))


def _filled(t: FloatArray) -> tuple[NDArray[np.float32], BoolArray]:
    """(H, W) float32 with NaN replaced by the median (so filters do not spread NaN), valid."""
    valid = np.isfinite(t)
    fill = float(np.median(t[valid]))
    return np.where(valid, t, fill).astype(np.float32), valid


def _blur(t32: NDArray[np.float32], sigma_px: float) -> NDArray[np.float32]:
    if sigma_px <= 0:
        return t32
    import cv2

    out = cv2.GaussianBlur(
        t32, (0, 0), sigmaX=sigma_px, sigmaY=sigma_px, borderType=cv2.BORDER_REFLECT
    )
    return np.asarray(out, dtype=np.float32)


def _disk(radius_px: int) -> NDArray[np.uint8]:
    import cv2

    r = max(int(radius_px), 0)
    out = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return np.asarray(out, dtype=np.uint8)


def _dilate(mask: BoolArray, radius_px: int) -> BoolArray:
    if radius_px <= 0:
        return mask.copy()
    import cv2

    out = cv2.dilate(mask.astype(np.uint8), _disk(radius_px), borderType=cv2.BORDER_CONSTANT)
    return out.astype(bool)


# ------------------------------------------------------------------------------- IR-SfM steps


def otsu_foreground(
    temperature_c: ArrayLike,
    *,
    keep: ForegroundMode = "warm",
    bins: int = 1024,
    valid: ArrayLike | None = None,
) -> Foreground:
    """IR-SfM Fig. 6 step 5: Otsu's threshold splits foreground from background.

    temperature_c: (H, W) °C. keep: ``warm`` keeps pixels above the threshold (a heated object
    against sky and ground), ``cold`` those at or below it, ``all`` every valid pixel (the
    threshold is still reported). bins: histogram bins over the frame's range (scikit-image's
    ``threshold_otsu``). valid: optional (H, W) bool of the pixels to consider.
    """
    from skimage.filters import threshold_otsu

    t = as_thermogram(temperature_c)
    ok = np.isfinite(t)
    if valid is not None:
        v = np.asarray(valid, dtype=bool)
        if v.shape != t.shape:
            msg = f"valid mask has shape {v.shape}, the thermogram {t.shape}"
            raise InputError(msg)
        ok &= v
    values = t[ok]
    if values.size == 0:
        msg = "no valid pixel to threshold; check the valid mask"
        raise InputError(msg)
    lo, hi = float(values.min()), float(values.max())
    threshold = lo if hi <= lo else float(threshold_otsu(values, nbins=int(bins)))
    with np.errstate(invalid="ignore"):
        if keep == "warm":
            mask = ok & (t > threshold)
        elif keep == "cold":
            mask = ok & (t <= threshold)
        elif keep == "all":
            mask = ok.copy()
        else:
            msg = f"unknown foreground mode {keep!r}; use 'warm', 'cold' or 'all'"
            raise InputError(msg)
    if hi <= lo:
        mask = ok.copy()
    return Foreground(mask=mask, threshold_c=threshold)


def temperature_windows(
    temperature_c: ArrayLike,
    foreground: ArrayLike,
    *,
    window_c: float = 2.5,
    step_c: float | None = None,
    low_sigma: float = -1.0,
    high_sigma: float = 2.0,
    max_windows: int = 64,
) -> list[tuple[float, float]]:
    """IR-SfM Fig. 6 step 6: the sliding windows [a_k, a_k + window_c], °C.

    a_k = lo + k * step_c from lo = mu + low_sigma * sigma of the foreground temperatures until
    a window reaches hi = mu + high_sigma * sigma ("the absolute minimum and maximum ... in the
    [-1 s; +2 s] range", Sec. 3.2). step_c None: ``window_c``. A range narrower than one window
    gives one window from lo.
    """
    t = as_thermogram(temperature_c)
    fg = np.asarray(foreground, dtype=bool)
    if fg.shape != t.shape:
        msg = f"foreground mask has shape {fg.shape}, the thermogram {t.shape}"
        raise InputError(msg)
    if not window_c > 0:
        msg = f"window_c must be positive, got {window_c}"
        raise InputError(msg)
    step = window_c if step_c is None else float(step_c)
    if not step > 0:
        msg = f"step_c must be positive, got {step_c}"
        raise InputError(msg)
    values = t[fg & np.isfinite(t)]
    if values.size == 0:
        msg = "the foreground is empty: no temperature window can be set"
        raise InputError(msg)
    mu, sd = float(values.mean()), float(values.std())
    lo, hi = mu + low_sigma * sd, mu + high_sigma * sd
    n = 1 if hi - lo <= window_c else math.ceil((hi - lo - window_c) / step - 1e-9) + 1
    if n > max_windows:
        msg = (
            f"{n} temperature windows of {window_c} °C every {step} °C over "
            f"[{lo:.2f}, {hi:.2f}] °C is more than max_windows={max_windows}; "
            "use a larger step_c or raise max_windows"
        )
        raise InputError(msg)
    return [(lo + k * step, lo + k * step + window_c) for k in range(n)]


def _canny_threshold_u8(gradient_c_per_px: float, window: tuple[float, float]) -> float:
    # OpenCV's Canny takes 8-bit images; the window maps to 0..255 and its 3x3 Sobel answers a
    # ramp of slope g per pixel with 8 g (kernel weights 1-2-1 times the central difference)
    return 8.0 * gradient_c_per_px * 255.0 / (window[1] - window[0])


def _window_edges(
    t_blur: NDArray[np.float32],
    foreground: BoolArray,
    window: tuple[float, float],
    *,
    canny_low_c_per_px: float,
    canny_high_c_per_px: float,
) -> BoolArray:
    import cv2

    a, b = window
    # background pixels "set to zero" (Fig. 6 step 5): the window's floor after clipping
    clipped = np.where(foreground, np.clip(t_blur, a, b), a)
    img = np.rint((clipped - a) * (255.0 / (b - a))).astype(np.uint8)
    edges = cv2.Canny(
        img,
        _canny_threshold_u8(canny_low_c_per_px, window),
        _canny_threshold_u8(canny_high_c_per_px, window),
        apertureSize=3,
        L2gradient=True,
    )
    out: BoolArray = edges > 0
    return out


def _edge_chains(edges: BoolArray, close_px: int) -> tuple[IntArray, int]:
    from scipy import ndimage

    # hysteresis breaks an edge where the contrast dips: pixels within close_px are one chain
    grouped = _dilate(edges, close_px) if close_px > 0 else edges
    labels, count = ndimage.label(grouped, structure=np.ones((3, 3), dtype=bool))
    chains = np.where(edges, labels, 0).astype(np.int32)
    return chains, int(count)


def sliding_window_segments(
    temperature_c: ArrayLike,
    foreground: ArrayLike,
    *,
    window_c: float = 2.5,
    step_c: float | None = None,
    low_sigma: float = -1.0,
    high_sigma: float = 2.0,
    blur_sigma_px: float = 1.0,
    canny_low_c_per_px: float = 0.08,
    canny_high_c_per_px: float = 0.2,
    close_px: int = 2,
    max_windows: int = 64,
) -> list[WindowSegments]:
    """IR-SfM Fig. 6 steps 6-7: per sliding window, the Canny edges and their chains.

    temperature_c: (H, W) °C; foreground: (H, W) bool (:func:`otsu_foreground`). The thermogram
    is smoothed (Gaussian, ``blur_sigma_px``), clipped to each window (background pixels at the
    window's floor), scaled to 8 bits and passed to OpenCV's Canny with hysteresis thresholds
    given as temperature gradients (°C/px). Edge pixels within ``close_px`` of each other form
    one chain (``chains``); :func:`segment_thermal_defects` closes each chain into regions.
    """
    t = as_thermogram(temperature_c)
    fg = np.asarray(foreground, dtype=bool) & np.isfinite(t)
    windows = temperature_windows(
        t,
        fg,
        window_c=window_c,
        step_c=step_c,
        low_sigma=low_sigma,
        high_sigma=high_sigma,
        max_windows=max_windows,
    )
    t32, _ = _filled(t)
    t_blur = _blur(t32, blur_sigma_px)
    out: list[WindowSegments] = []
    for window in windows:
        edges = _window_edges(
            t_blur,
            fg,
            window,
            canny_low_c_per_px=canny_low_c_per_px,
            canny_high_c_per_px=canny_high_c_per_px,
        )
        chains, count = _edge_chains(edges, close_px)
        out.append(WindowSegments(window_c=window, edges=edges, chains=chains, n_chains=count))
    return out


def defect_contours(mask: ArrayLike) -> list[FloatArray]:
    """IR-SfM Fig. 6 step 8: the closed outer contour of each 8-connected region of ``mask``.

    mask: (H, W) bool. Returns (K, 2) float64 (x, y) boundary pixel centres per region, in
    order (OpenCV ``findContours``, RETR_EXTERNAL, no approximation): consecutive points, and
    the last and the first, are 8-neighbours.
    """
    import cv2

    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        msg = f"a region mask must be 2-D (H, W), got shape {m.shape}"
        raise InputError(msg)
    found, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return [c.reshape(-1, 2).astype(np.float64) for c in found]


def defects_mask(defects: list[ThermalDefect], shape: tuple[int, int]) -> BoolArray:
    """(H, W) bool: the pixels inside the defects' contours (boundary included)."""
    import cv2

    canvas = np.zeros(shape, dtype=np.uint8)
    polys = [np.rint(d.contour_px).astype(np.int32).reshape(-1, 1, 2) for d in defects]
    if polys:
        cv2.fillPoly(canvas, polys, 1)
        cv2.polylines(canvas, polys, isClosed=True, color=1, thickness=1)
    out: BoolArray = canvas > 0
    return out


# ----------------------------------------------------------------------------- regions


class _Crop(NamedTuple):
    rows: slice
    cols: slice


def _crop_around(mask: BoolArray, margin: int) -> _Crop:
    ys, xs = np.nonzero(mask)
    h, w = mask.shape
    return _Crop(
        slice(max(int(ys.min()) - margin, 0), min(int(ys.max()) + margin + 1, h)),
        slice(max(int(xs.min()) - margin, 0), min(int(xs.max()) + margin + 1, w)),
    )


def _components_touching(region: BoolArray, seed: BoolArray) -> BoolArray:
    """The 8-connected components of ``region`` that overlap ``seed``, holes filled."""
    from scipy import ndimage

    labels, count = ndimage.label(region, structure=np.ones((3, 3), dtype=bool))
    if count == 0:
        return region
    keep = np.unique(labels[seed & region])
    keep = keep[keep > 0]
    out: BoolArray = ndimage.binary_fill_holes(np.isin(labels, keep))
    return out


def _ring_median(
    t: FloatArray, region: BoolArray, allowed: BoolArray, *, gap_px: int, width_px: int
) -> tuple[float, int]:
    ring = _dilate(region, gap_px + width_px) & ~_dilate(region, gap_px) & allowed
    n = int(ring.sum())
    if n == 0:
        return float("nan"), 0
    return float(np.median(t[ring])), n


def _describe(
    region: BoolArray,
    t: FloatArray,
    t_blur: NDArray[np.float32],
    surroundings_c: float,
    *,
    ambient_c: float,
    relative_floor_c: float,
    edge_level_c: float | None,
    window_c: tuple[float, float] | None,
    offset: tuple[int, int],
) -> ThermalDefect | None:
    """A record of ``region`` (a crop whose top-left pixel is ``offset`` = (row, col))."""
    contours = defect_contours(region)
    if not contours:
        return None
    contour = max(contours, key=len) + np.array([offset[1], offset[0]], dtype=np.float64)
    ys, xs = np.nonzero(region)
    inside = t[region]
    inside = inside[np.isfinite(inside)]
    if inside.size == 0:
        return None
    mean_c = float(inside.mean())
    kind: Kind = "hot" if mean_c >= surroundings_c else "cold"
    blurred = t_blur[region].astype(np.float64)
    peak_c = float(blurred.max() if kind == "hot" else blurred.min())
    contrast_c = peak_c - surroundings_c
    denominator = max(abs(surroundings_c - ambient_c), relative_floor_c)
    return ThermalDefect(
        contour_px=contour,
        area_px=int(region.sum()),
        centroid_px=(float(xs.mean()) + offset[1], float(ys.mean()) + offset[0]),
        bbox_px=(
            int(xs.min()) + offset[1],
            int(ys.min()) + offset[0],
            int(xs.max()) + offset[1],
            int(ys.max()) + offset[0],
        ),
        mean_c=mean_c,
        peak_c=peak_c,
        surroundings_c=surroundings_c,
        contrast_c=contrast_c,
        relative_contrast=contrast_c / denominator,
        kind=kind,
        edge_level_c=edge_level_c,
        window_c=window_c,
        ambient_c=ambient_c,
    )


def _kind_wanted(kind: Kind, kinds: KindFilter) -> bool:
    return kinds == "both" or kinds == kind


class _Candidate(NamedTuple):
    defect: ThermalDefect
    mask: BoolArray  # crop
    crop: _Crop
    margin_c: float  # how deep the edge level lies inside its window


def _overlap(a: _Candidate, b: _Candidate) -> tuple[float, float]:
    """(IoU, share of ``a`` inside ``b``) of two candidates' masks."""
    ra = (a.crop.rows.start, a.crop.rows.stop, a.crop.cols.start, a.crop.cols.stop)
    rb = (b.crop.rows.start, b.crop.rows.stop, b.crop.cols.start, b.crop.cols.stop)
    if ra[1] <= rb[0] or rb[1] <= ra[0] or ra[3] <= rb[2] or rb[3] <= ra[2]:
        return 0.0, 0.0
    r0, r1 = min(ra[0], rb[0]), max(ra[1], rb[1])
    c0, c1 = min(ra[2], rb[2]), max(ra[3], rb[3])
    ma = np.zeros((r1 - r0, c1 - c0), dtype=bool)
    mb = np.zeros_like(ma)
    ma[ra[0] - r0 : ra[1] - r0, ra[2] - c0 : ra[3] - c0] = a.mask
    mb[rb[0] - r0 : rb[1] - r0, rb[2] - c0 : rb[3] - c0] = b.mask
    inter = float((ma & mb).sum())
    union = float((ma | mb).sum())
    size_a = float(ma.sum())
    return (inter / union if union else 0.0), (inter / size_a if size_a else 0.0)


def segment_thermal_defects(
    temperature_c: ArrayLike,
    *,
    config: ThermalSegmentationConfig | None = None,
    ambient_c: float | None = None,
    valid: ArrayLike | None = None,
) -> list[ThermalDefect]:
    """IR-SfM Sec. 3.2: the defects of one thermogram, strongest contrast first.

    temperature_c: (H, W) °C (NaN: no value). config: :class:`ThermalSegmentationConfig`
    (defaults: the seed's). ambient_c: the ambient temperature from a sensor, °C; None: the
    ``ambient_percentile`` of the frame. valid: optional (H, W) bool of usable pixels.

    Steps: Otsu foreground; windows over [mu - 1 sigma, mu + 2 sigma]; per window Canny on the
    clipped thermogram; per edge chain, its temperature (the median at the sub-pixel gradient
    maxima) and the regions of the iso-temperature set at it that the chain encloses (inside
    its bounding box grown by ``grow_px``, not running out of it) and whose boundary follows
    Canny edges (``min_edge_support``); each compared with its ring and kept when large
    enough, not the object itself, with ``min_contrast_c`` of contrast and a wanted kind; one
    per defect across windows (``merge_iou``).
    """
    cfg = config if config is not None else ThermalSegmentationConfig()
    t = as_thermogram(temperature_c)
    shape = (int(t.shape[0]), int(t.shape[1]))
    fg = otsu_foreground(t, keep=cfg.foreground, bins=cfg.otsu_bins, valid=valid).mask
    if not fg.any():
        return []
    if ambient_c is None:
        ambient_c = estimate_ambient_c(t, percentile=cfg.ambient_percentile)
    segments = sliding_window_segments(
        t,
        fg,
        window_c=cfg.window_c,
        step_c=cfg.step_c,
        low_sigma=cfg.low_sigma,
        high_sigma=cfg.high_sigma,
        blur_sigma_px=cfg.blur_sigma_px,
        canny_low_c_per_px=cfg.canny_low_c_per_px,
        canny_high_c_per_px=cfg.canny_high_c_per_px,
        close_px=cfg.close_px,
        max_windows=cfg.max_windows,
    )
    t32, _ = _filled(t)
    t_blur = _blur(t32, cfg.blur_sigma_px)
    level_px = _subpixel_edge_levels(t_blur)
    max_area = cfg.max_area_fraction * float(fg.sum())
    ring_px = cfg.ring_gap_px + cfg.ring_width_px + 1
    candidates: list[_Candidate] = []
    for seg in segments:
        support = _dilate(seg.edges, cfg.support_px)
        for label, sl in enumerate(_label_slices(seg.chains), start=1):
            if sl is None:
                continue
            chain = seg.chains[sl] == label
            if int(chain.sum()) < cfg.min_chain_px:
                continue
            level = float(np.median(level_px[sl][chain]))
            box = _grow_slices(sl, cfg.grow_px, shape)
            crop = _grow_slices(sl, cfg.grow_px + ring_px, shape)
            in_box = np.zeros(
                (crop.rows.stop - crop.rows.start, crop.cols.stop - crop.cols.start), dtype=bool
            )
            in_box[
                box.rows.start - crop.rows.start : box.rows.stop - crop.rows.start,
                box.cols.start - crop.cols.start : box.cols.stop - crop.cols.start,
            ] = True
            for cand in _chain_candidates(
                t[crop],
                t_blur[crop],
                fg[crop],
                support[crop],
                _chain_in(seg.chains, label, crop),
                in_box,
                level=level,
                cfg=cfg,
                window=seg.window_c,
                ambient_c=ambient_c,
                max_area=max_area,
                crop=crop,
            ):
                candidates.append(cand)
    # one record per defect: the window in which its edge level lies deepest wins
    candidates.sort(key=lambda c: (-c.margin_c, -abs(c.defect.contrast_c)))
    kept: list[_Candidate] = []
    for cand in candidates:
        if all(_overlap(cand, k)[0] < cfg.merge_iou for k in kept):
            kept.append(cand)
    # a hotter core found in a higher window lies inside a larger region: optionally the outer
    # contour alone is the defect (as findContours' RETR_EXTERNAL keeps outer contours)
    if cfg.nested == "outer":
        kept.sort(key=lambda c: -c.defect.area_px)
        outer: list[_Candidate] = []
        for cand in kept:
            if all(_overlap(cand, k)[1] < cfg.nested_fraction for k in outer):
                outer.append(cand)
        kept = outer
    return sorted((k.defect for k in kept), key=lambda d: -abs(d.contrast_c))


def _label_slices(labels: IntArray) -> list[Any]:
    from scipy import ndimage

    return list(ndimage.find_objects(labels))


def _grow_slices(sl: tuple[slice, slice], grow_px: int, shape: tuple[int, int]) -> _Crop:
    rows, cols = sl
    return _Crop(
        slice(max(rows.start - grow_px, 0), min(rows.stop + grow_px, shape[0])),
        slice(max(cols.start - grow_px, 0), min(cols.stop + grow_px, shape[1])),
    )


def _chain_in(chains: IntArray, label: int, crop: _Crop) -> BoolArray:
    out: BoolArray = chains[crop] == label
    return out


def _subpixel_edge_levels(t_blur: NDArray[np.float32]) -> FloatArray:
    """(H, W) the temperature at the sub-pixel gradient maximum next to each pixel, °C.

    A Canny pixel sits up to half a pixel off the step; a parabola through the gradient
    magnitude one pixel either side along the gradient gives the offset, and the temperature
    there is read off the local slope (the usual sub-pixel refinement of Canny edges).
    """
    import cv2
    from scipy import ndimage

    f = t_blur.astype(np.float64)
    # a 3x3 Sobel answers a unit ramp with 8
    gx = cv2.Sobel(f, cv2.CV_64F, 1, 0, ksize=3, borderType=cv2.BORDER_REFLECT) / 8.0
    gy = cv2.Sobel(f, cv2.CV_64F, 0, 1, ksize=3, borderType=cv2.BORDER_REFLECT) / 8.0
    mag = np.hypot(gx, gy)
    with np.errstate(invalid="ignore", divide="ignore"):
        ny = np.where(mag > 0, gy / mag, 0.0)
        nx = np.where(mag > 0, gx / mag, 0.0)
    yy, xx = np.mgrid[0 : f.shape[0], 0 : f.shape[1]].astype(np.float64)
    m_minus = ndimage.map_coordinates(mag, [yy - ny, xx - nx], order=1, mode="nearest")
    m_plus = ndimage.map_coordinates(mag, [yy + ny, xx + nx], order=1, mode="nearest")
    curvature = m_minus - 2.0 * mag + m_plus
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = np.where(curvature < 0, 0.5 * (m_minus - m_plus) / curvature, 0.0)
    delta = np.clip(np.nan_to_num(delta), -0.5, 0.5)
    # the slope along the unit gradient is the magnitude itself
    out: FloatArray = f + delta * mag
    return out


def _chain_candidates(
    t: FloatArray,
    t_blur: NDArray[np.float32],
    fg: BoolArray,
    support: BoolArray,
    chain: BoolArray,
    in_box: BoolArray,
    *,
    level: float,
    cfg: ThermalSegmentationConfig,
    window: tuple[float, float],
    ambient_c: float,
    max_area: float,
    crop: _Crop,
) -> list[_Candidate]:
    """The regions one edge chain closes: iso-set components at ``level`` next to the chain
    that stay inside the chain's box (``in_box``: its bounding box grown by ``grow_px``)."""
    from scipy import ndimage

    near_chain = _dilate(chain, 1)
    # the iso-set beyond the box edge: a component reaching it runs out past the chain
    outside = ~in_box
    offset = (crop.rows.start, crop.cols.start)
    out: list[_Candidate] = []
    sides: list[Kind] = ["hot", "cold"] if cfg.kinds == "both" else [cfg.kinds]
    for side in sides:
        with np.errstate(invalid="ignore"):
            iso = (t_blur >= level) if side == "hot" else (t_blur <= level)
        iso &= fg
        labels, _ = ndimage.label(iso, structure=np.ones((3, 3), dtype=bool))
        for label in np.unique(labels[near_chain & iso]):
            if label == 0:
                continue
            region = labels == label
            if (region & outside).any():
                continue
            region = ndimage.binary_fill_holes(region)
            area = int(region.sum())
            if area < cfg.min_area_px or area > max_area:
                continue
            boundary = region & ~ndimage.binary_erosion(region, border_value=0)
            if float(support[boundary].mean()) < cfg.min_edge_support:
                continue
            surroundings, n_ring = _ring_median(
                t,
                region,
                fg & np.isfinite(t),
                gap_px=cfg.ring_gap_px,
                width_px=cfg.ring_width_px,
            )
            if n_ring < cfg.min_ring_px or not np.isfinite(surroundings):
                continue
            defect = _describe(
                region,
                t,
                t_blur,
                surroundings,
                ambient_c=ambient_c,
                relative_floor_c=cfg.relative_floor_c,
                edge_level_c=level,
                window_c=window,
                offset=offset,
            )
            if defect is None or defect.kind != side:
                continue
            if abs(defect.contrast_c) < cfg.min_contrast_c:
                continue
            margin_c = min(level - window[0], window[1] - level)
            out.append(_Candidate(defect=defect, mask=region, crop=crop, margin_c=margin_c))
    return out


# ----------------------------------------------------------------------------- ring spots


def _annulus_mean(
    t32: NDArray[np.float32], valid: BoolArray, inner_px: int, outer_px: int
) -> NDArray[np.float32]:
    import cv2

    yy, xx = np.mgrid[-outer_px : outer_px + 1, -outer_px : outer_px + 1]
    r = np.hypot(yy, xx)
    kernel = ((r > inner_px) & (r <= outer_px)).astype(np.float32)
    v = valid.astype(np.float32)
    num = cv2.filter2D(t32 * v, -1, kernel, borderType=cv2.BORDER_CONSTANT)
    den = cv2.filter2D(v, -1, kernel, borderType=cv2.BORDER_CONSTANT)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: NDArray[np.float32] = np.where(den > 0.5, num / np.maximum(den, 1e-6), np.nan)
    return out.astype(np.float32)


def hot_cold_spots(
    temperature_c: ArrayLike,
    *,
    ring_px: tuple[int, int] = (15, 25),
    ring_gap_px: int = 2,
    mode: ContrastMode = "absolute",
    min_contrast_c: float = 1.0,
    min_relative_contrast: float = 0.2,
    ambient_c: float | None = None,
    ambient_percentile: float = 5.0,
    relative_floor_c: float = 1.0,
    blur_sigma_px: float = 1.0,
    edge_fraction: float = 0.5,
    min_area_px: int = 9,
    min_ring_px: int = 10,
    kinds: KindFilter = "both",
    valid: ArrayLike | None = None,
) -> list[ThermalDefect]:
    """Hot and cold spots: regions warmer or colder than a ring around them, strongest first.

    temperature_c: (H, W) °C. ring_px: (inner, outer) radii of the first-pass annulus, px: a
    pixel's background is the annulus mean, and pixels beyond the contrast threshold seed the
    spots. Each seed's surroundings are then the median over a ring (``ring_gap_px``,
    ``ring_gap_px + outer - inner``] px around it (other seeds excluded), its peak is its
    hottest (coldest) smoothed pixel, and its extent the connected pixels within ``inner`` px
    whose contrast reaches ``edge_fraction`` of the peak's (half maximum by default).

    mode ``absolute``: a spot needs |peak - ring| >= ``min_contrast_c`` °C; ``relative``:
    |peak - ring| / max(|ring - ambient|, ``relative_floor_c``) >= ``min_relative_contrast``.
    ambient_c: from the sensor, °C; None: the ``ambient_percentile`` of the frame. A spot must
    be at least ``min_area_px`` with ``min_ring_px`` valid pixels in its ring.
    """
    from scipy import ndimage

    t = as_thermogram(temperature_c)
    inner, outer = int(ring_px[0]), int(ring_px[1])
    if not 1 <= inner < outer:
        msg = f"ring_px must be (inner, outer) with 1 <= inner < outer, got {ring_px}"
        raise InputError(msg)
    if mode not in ("absolute", "relative"):
        msg = f"unknown contrast mode {mode!r}; use 'absolute' or 'relative'"
        raise InputError(msg)
    if not 0 < edge_fraction <= 1:
        msg = f"edge_fraction must be in (0, 1], got {edge_fraction}"
        raise InputError(msg)
    t32, ok = _filled(t)
    if valid is not None:
        v = np.asarray(valid, dtype=bool)
        if v.shape != t.shape:
            msg = f"valid mask has shape {v.shape}, the thermogram {t.shape}"
            raise InputError(msg)
        ok = ok & v
    amb = (
        float(ambient_c)
        if ambient_c is not None
        else estimate_ambient_c(np.where(ok, t, np.nan), percentile=ambient_percentile)
    )
    t_blur = _blur(t32, blur_sigma_px)
    background = _annulus_mean(t32, ok, inner, outer)
    with np.errstate(invalid="ignore"):
        d = t_blur - background
        if mode == "absolute":
            threshold = np.full(t.shape, min_contrast_c, dtype=np.float64)
        else:
            threshold = min_relative_contrast * np.maximum(
                np.abs(background - amb), relative_floor_c
            )
        hot_seed = ok & (d >= threshold)
        cold_seed = ok & (d <= -threshold)
    seeds_any = hot_seed | cold_seed
    width = outer - inner
    margin = 2 * inner + ring_gap_px + width + 2
    out: list[ThermalDefect] = []
    taken = np.zeros(t.shape, dtype=bool)
    for sign, seeds in ((1.0, hot_seed), (-1.0, cold_seed)):
        kind: Kind = "hot" if sign > 0 else "cold"
        if not _kind_wanted(kind, kinds):
            continue
        # fragments of one spot (its middle sees itself in the annulus) are one seed
        labels, _ = ndimage.label(_dilate(seeds, 2), structure=np.ones((3, 3), dtype=bool))
        labels = np.where(seeds, labels, 0)
        for label, sl in enumerate(ndimage.find_objects(labels), start=1):
            if sl is None:
                continue
            seed_full = np.zeros(t.shape, dtype=bool)
            seed_full[sl] = labels[sl] == label
            if (seed_full & taken).any():
                continue
            crop = _crop_around(seed_full, margin)
            spot = _ring_spot(
                seed_full[crop],
                t[crop],
                t_blur[crop],
                ok[crop],
                seeds_any[crop],
                sign=sign,
                inner=inner,
                ring_gap_px=ring_gap_px,
                width=width,
                edge_fraction=edge_fraction,
                min_area_px=min_area_px,
                min_ring_px=min_ring_px,
                ambient_c=amb,
                relative_floor_c=relative_floor_c,
                offset=(crop.rows.start, crop.cols.start),
            )
            if spot is None:
                continue
            defect, region = spot
            passes = (
                abs(defect.contrast_c) >= min_contrast_c
                if mode == "absolute"
                else abs(defect.relative_contrast) >= min_relative_contrast
            )
            if not passes or defect.kind != kind:
                continue
            taken[crop] |= region
            out.append(defect)
    return sorted(out, key=lambda s: -abs(s.contrast_c))


def _ring_spot(
    seed: BoolArray,
    t: FloatArray,
    t_blur: NDArray[np.float32],
    ok: BoolArray,
    seeds_any: BoolArray,
    *,
    sign: float,
    inner: int,
    ring_gap_px: int,
    width: int,
    edge_fraction: float,
    min_area_px: int,
    min_ring_px: int,
    ambient_c: float,
    relative_floor_c: float,
    offset: tuple[int, int],
) -> tuple[ThermalDefect, BoolArray] | None:
    allowed = ok & ~seeds_any
    # first guess of the surroundings: the first pass's annulus radii around the seed, beyond
    # any part of the spot the seed missed
    ring_c, n = _ring_median(t, seed, allowed, gap_px=inner, width_px=width)
    if n < min_ring_px:
        return None
    s = sign * (t_blur.astype(np.float64) - ring_c)
    peak = float(s[seed].max())
    if peak <= 0:
        return None
    # where the peak is: the extent is the half-maximum set connected to it
    peak_px = seed & (s >= peak)
    with np.errstate(invalid="ignore"):
        level_set = ok & (s >= edge_fraction * peak) & _dilate(seed, inner)
    region = _components_touching(level_set, peak_px)
    if int(region.sum()) < min_area_px:
        return None
    # a spot is compact at the ring's scale; a long warm band (an object's rim against the
    # sky) is an edge, not a spot
    ys, xs = np.nonzero(region)
    if max(int(np.ptp(ys)), int(np.ptp(xs))) + 1 > 2 * (2 * inner + width):
        return None
    # the ring of the final extent, away from every spot
    ring_c, n = _ring_median(t, region, allowed & ~region, gap_px=ring_gap_px, width_px=width)
    if n < min_ring_px or not np.isfinite(ring_c):
        return None
    level = ring_c + sign * edge_fraction * peak
    defect = _describe(
        region,
        t,
        t_blur,
        ring_c,
        ambient_c=ambient_c,
        relative_floor_c=relative_floor_c,
        edge_level_c=level,
        window_c=None,
        offset=offset,
    )
    if defect is None:
        return None
    return defect, region


def find_spots(
    temperature_c: ArrayLike,
    *,
    config: ThermalSpotConfig | None = None,
    ambient_c: float | None = None,
    valid: ArrayLike | None = None,
) -> list[ThermalDefect]:
    """:func:`hot_cold_spots` with the settings of a :class:`ThermalSpotConfig`."""
    cfg = config if config is not None else ThermalSpotConfig()
    return hot_cold_spots(
        temperature_c,
        ring_px=(cfg.ring_inner_px, cfg.ring_outer_px),
        ring_gap_px=cfg.ring_gap_px,
        mode=cfg.mode,
        min_contrast_c=cfg.min_contrast_c,
        min_relative_contrast=cfg.min_relative_contrast,
        ambient_c=ambient_c,
        ambient_percentile=cfg.ambient_percentile,
        relative_floor_c=cfg.relative_floor_c,
        blur_sigma_px=cfg.blur_sigma_px,
        edge_fraction=cfg.edge_fraction,
        min_area_px=cfg.min_area_px,
        min_ring_px=cfg.min_ring_px,
        kinds=cfg.kinds,
        valid=valid,
    )


# ----------------------------------------------------------------------------- overlay


def overlay_contours(
    visible_rgb: ArrayLike,
    contours_px: list[FloatArray] | list[ThermalDefect],
    *,
    H_visible_thermal: ArrayLike | None = None,
    color_rgb: tuple[int, int, int] = (255, 0, 0),
    thickness_px: int = 2,
) -> Overlay:
    """IR-SfM Fig. 6 step 9: thermal contours drawn on the visible image.

    visible_rgb: (H, W, 3) uint8 (or (H, W) grey, drawn in colour). contours_px: (K, 2) (x, y)
    thermal pixel contours, or :class:`ThermalDefect` records. H_visible_thermal: 3 x 3
    homography taking thermal pixels to visible pixels (p_vis ~ H @ [x, y, 1]); None: the two
    images share one pixel grid. The input is not modified; the mapped contours come back too
    (points may fall outside the visible image where the views differ).
    """
    import cv2

    img = np.asarray(visible_rgb)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        msg = f"visible image must be (H, W, 3) RGB or (H, W) grey, got shape {img.shape}"
        raise InputError(msg)
    canvas = np.ascontiguousarray(img[:, :, :3], dtype=np.uint8).copy()
    H = None
    if H_visible_thermal is not None:
        H = np.asarray(H_visible_thermal, dtype=np.float64)
        if H.shape != (3, 3) or not np.isfinite(H).all() or abs(np.linalg.det(H)) < 1e-12:
            msg = f"H_visible_thermal must be an invertible 3 x 3 homography, got {H.shape}"
            raise InputError(msg)
    mapped: list[FloatArray] = []
    for c in contours_px:
        pts = c.contour_px if isinstance(c, ThermalDefect) else np.asarray(c, dtype=np.float64)
        pts = pts.reshape(-1, 2)
        if H is not None:
            warped = cv2.perspectiveTransform(pts.reshape(-1, 1, 2), H)
            pts = np.asarray(warped, dtype=np.float64).reshape(-1, 2)
        mapped.append(np.asarray(pts, dtype=np.float64))
    polys = [np.rint(p).astype(np.int32).reshape(-1, 1, 2) for p in mapped if len(p)]
    if polys:
        cv2.polylines(
            canvas,
            polys,
            isClosed=True,
            color=tuple(int(v) for v in color_rgb),
            thickness=max(int(thickness_px), 1),
            lineType=cv2.LINE_AA,
        )
    return Overlay(image=canvas, contours_px=mapped)


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def parse_homographies(text: str) -> list[FloatArray]:
    """Every 3 x 3 matrix written as ``[a b c; d e f; g h i]`` (any separators) in ``text``.

    For homography files such as the UAV facade dataset's ("... from rectified thermal image
    point to RGB image point: [4.50434 -0.392672 442.433 ...]"), in the order they appear.
    """
    out: list[FloatArray] = []
    for block in re.findall(r"\[([^\]]*)\]", text):
        values = [float(v) for v in re.findall(_NUMBER, block)]
        if len(values) != 9:
            msg = f"a bracketed matrix has {len(values)} numbers, a homography needs 9"
            raise InputError(msg)
        out.append(np.array(values, dtype=np.float64).reshape(3, 3))
    return out
