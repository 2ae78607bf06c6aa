"""A classical crack detector for RGB images: dark thin lines, found at the scales of cracks.

The steps (each a pure function of arrays, so they can be tested and tuned apart):

1. :func:`to_grey`: luminance in [0, 1] (ITU-R BT.709 weights, ``skimage.color.rgb2gray``).
2. :func:`flatten_illumination`: the grey image divided by its background, a large median or a
   morphological closing (which erases dark details narrower than its disk), so shading and
   stains of the surface become ~1 and a crack becomes a dip below 1 whatever the lighting.
3. :func:`ridge_response`: a multi-scale Hessian ridge filter for *dark* lines
   (``skimage.filters.sato`` / ``frangi`` / ``meijering`` with ``black_ridges=True``) at sigmas
   that match crack half-widths, as a robust z-score (median / MAD of the image), so one pair of
   thresholds works for images of any contrast.
4. :func:`crack_mask`: hysteresis on the z-score (``skimage.filters.apply_hysteresis_threshold``,
   as in Canny: weak ridge pixels are kept only where they connect to strong ones), then
   components smaller than ``min_size_px`` are removed.
5. :func:`measure_cracks`: skeleton (``skimage.morphology.skeletonize``), and per connected crack
   its length along the skeleton and its width from the distance transform.

:func:`detect_cracks` runs them in order. The defaults are the ones tuned on the first 30
CrackForest images (``bench/bench_cracks.py --tune``; the last 29 are held out for the figures of
``docs/rgb-defects.md``): a grey closing of 21 px, sato at sigmas 3, 4, 5 px, hysteresis at
3.25 / 2.44 robust sigmas, 4-connected parts under 250 px removed, the mask trimmed to the crack
cores: F1 0.823 at 2 px tolerance on those 30 images. In a first screening (median
flattening, coarse thresholds) sato beat frangi and meijering (best F1 0.78 / 0.72 / 0.75).

Charron et al. extract defects from images with a learned model; this classical detector is the
model-free one (no weights to download), and the bench measures how far it gets.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from anomap.errors import InputError

RidgeFilter = Literal["sato", "frangi", "meijering"]
FlattenMode = Literal["median", "closing", "none"]
MaskMode = Literal["ridge", "core"]
Connectivity = Literal[4, 8]

_SQRT2 = float(np.sqrt(2.0))


@dataclass(frozen=True)
class CrackComponent:
    """One connected crack (8-connected component of the crack mask)."""

    label: int
    """Its label in :attr:`CrackResult.labels` (1, 2, ...)."""
    length_px: float
    """Length along its skeleton: 1 per 4-neighbour step, sqrt(2) per diagonal step."""
    mean_width_px: float
    """Mean width: of the half-depth core (area / (length + 1)) when measured on the image, else
    the mean over its skeleton pixels of 2 d - 1, d the distance to the nearest non-crack pixel
    (exact for odd widths; 1 px low for even ones)."""
    max_width_px: float
    """The largest 2 d - 1 in it (d from the distance transform of the core, or the mask)."""
    area_px: int
    """Pixels of the component in the mask."""
    bbox: tuple[int, int, int, int]
    """(row_min, col_min, row_max + 1, col_max + 1)."""
    score: float = 1.0
    """Confidence in [0, 1]: the mean crack probability over its pixels where a learned model
    found it (detect/learned), 1 for the classical detector (which has no probability)."""


@dataclass(frozen=True)
class CrackResult:
    """What :func:`detect_cracks` finds in one image of H x W pixels."""

    mask: np.ndarray
    """(H, W) bool crack pixels."""
    skeleton: np.ndarray
    """(H, W) bool one-pixel-wide centre lines of the mask."""
    labels: np.ndarray
    """(H, W) int32 component label of each crack pixel, 0 elsewhere."""
    response: np.ndarray
    """(H, W) float32 ridge z-score the mask was thresholded from."""
    components: tuple[CrackComponent, ...]
    """One record per connected crack, in label order."""


def to_grey(image: np.ndarray) -> np.ndarray:
    """(H, W) float64 luminance in [0, 1] of an (H, W) or (H, W, 3) uint8 / float image.

    Floats are taken to be in [0, 1] already. Raises InputError for other shapes.
    """
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 4:
        a = a[..., :3]
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] != 3) or min(a.shape[:2]) < 3:
        msg = f"image must be (H, W) grey or (H, W, 3) RGB with H, W >= 3, not {a.shape}"
        raise InputError(msg)
    scale = 255.0 if a.dtype == np.uint8 else 65535.0 if a.dtype == np.uint16 else 1.0
    f = a.astype(np.float64) / scale
    if f.ndim == 2:
        return f
    from skimage.color import rgb2gray

    return np.asarray(rgb2gray(f), dtype=np.float64)


def flatten_illumination(
    grey: np.ndarray, *, mode: FlattenMode = "closing", size_px: int = 15
) -> np.ndarray:
    """(H, W) float64 ``grey / background``: ~1 on the surface, < 1 on darker details.

    ``mode``: ``closing`` (grey closing with a disk of diameter ``size_px``: removes dark
    details narrower than it, so the background follows the surface right up to a crack's
    edges), ``median`` (a median of ``size_px`` x ``size_px``), ``none`` (returns ``grey``).
    """
    g = np.asarray(grey, dtype=np.float64)
    if mode == "none":
        return g
    import cv2

    size = int(size_px) | 1  # odd, so the window is centred
    if mode == "closing":
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        background = cv2.morphologyEx(g.astype(np.float32), cv2.MORPH_CLOSE, disk)
    elif mode == "median":
        # OpenCV's median beyond 5 px needs uint8; 1/255 steps are finer than road texture
        background = cv2.medianBlur(np.clip(g * 255.0 + 0.5, 0, 255).astype(np.uint8), size)
        background = background.astype(np.float64) / 255.0
    else:
        msg = f"flatten mode must be 'closing', 'median' or 'none', not {mode!r}"
        raise InputError(msg)
    return g / np.maximum(np.asarray(background, dtype=np.float64), 1e-3)


def ridge_response(
    flat: np.ndarray,
    *,
    ridge_filter: RidgeFilter = "sato",
    sigmas_px: Sequence[float] = (2.0, 3.0, 4.0),
) -> np.ndarray:
    """(H, W) float32 robust z-score of a multi-scale dark-ridge filter.

    ``z = (r - median(r)) / (1.4826 MAD(r))`` of the filter output ``r``, so a threshold is in
    units of the image's own background spread. ``sigmas_px``: Gaussian scales of the Hessian; a
    line of width w answers most at sigma ~ w / 2 (sato) to w / sqrt(3).
    """
    from skimage import filters

    sig = [float(s) for s in sigmas_px]
    if not sig or min(sig) <= 0:
        msg = f"sigmas_px must be positive pixel scales, not {list(sigmas_px)}"
        raise InputError(msg)
    f = np.asarray(flat, dtype=np.float64)
    if ridge_filter == "sato":
        r = filters.sato(f, sigmas=sig, black_ridges=True, mode="reflect")
    elif ridge_filter == "meijering":
        r = filters.meijering(f, sigmas=sig, black_ridges=True, mode="reflect")
    elif ridge_filter == "frangi":
        r = filters.frangi(f, sigmas=sig, black_ridges=True, beta=0.5, gamma=None, mode="reflect")
    else:
        msg = f"ridge_filter must be 'sato', 'frangi' or 'meijering', not {ridge_filter!r}"
        raise InputError(msg)
    r = np.asarray(r, dtype=np.float64)
    med = float(np.median(r))
    mad = float(np.median(np.abs(r - med))) * 1.4826
    spread = mad if mad > 0 else float(r.std()) or 1.0
    result: np.ndarray = ((r - med) / spread).astype(np.float32)
    return result


def crack_mask(
    response: np.ndarray,
    *,
    low_z: float,
    high_z: float,
    min_size_px: int = 40,
    connectivity: Connectivity = 8,
) -> np.ndarray:
    """(H, W) bool: hysteresis of ``response`` between ``low_z`` and ``high_z``, small parts off.

    A pixel is kept when its response exceeds ``high_z``, or exceeds ``low_z`` and is connected
    (8-connected) to such a pixel; then components (``connectivity``-connected) of fewer than
    ``min_size_px`` pixels are removed (texture specks; a crack is long).
    """
    from skimage.filters import apply_hysteresis_threshold

    if low_z > high_z:
        msg = f"low_z ({low_z}) must not exceed high_z ({high_z})"
        raise InputError(msg)
    m = np.asarray(apply_hysteresis_threshold(np.asarray(response), low_z, high_z), dtype=bool)
    return remove_small_components(m, min_size_px=min_size_px, connectivity=connectivity)


def remove_small_components(
    mask: np.ndarray, *, min_size_px: int, connectivity: Connectivity = 8
) -> np.ndarray:
    """(H, W) bool ``mask`` without its components of fewer than ``min_size_px`` pixels.

    ``connectivity``: 4 counts only edge neighbours as joined (so specks touching at a corner
    are judged apart), 8 also diagonal ones.

    (``skimage.morphology.remove_small_objects`` changed its size argument in 0.26; this is the
    same operation without depending on which version is installed.)
    """
    from scipy import ndimage as ndi

    m = np.asarray(mask, dtype=bool)
    if min_size_px <= 1 or not m.any():
        return m.copy()
    structure = ndi.generate_binary_structure(2, 1 if connectivity == 4 else 2)
    labels, _ = ndi.label(m, structure=structure)
    sizes = np.bincount(labels.ravel())
    keep = sizes >= min_size_px
    keep[0] = False
    return np.asarray(keep[labels])


def skeleton_length_px(skeleton: np.ndarray) -> float:
    """Length (px) of a one-pixel-wide skeleton: steps between 8-neighbours, diagonals sqrt(2).

    A diagonal step is not counted where the two pixels are also joined through a common
    4-neighbour (an L corner), so a staircase is not counted twice.
    """
    s = np.asarray(skeleton, dtype=bool)
    p = np.pad(s, 1)
    c = p[1:-1, 1:-1]
    right = p[1:-1, 2:]
    down = p[2:, 1:-1]
    left = p[1:-1, :-2]
    n_straight = int((c & right).sum() + (c & down).sum())
    # diagonal down-right: skip if right or down of c is set (the pair is joined via it)
    dr = c & p[2:, 2:] & ~right & ~down
    dl = c & p[2:, :-2] & ~left & ~down
    return n_straight + _SQRT2 * int(dr.sum() + dl.sum())


def crack_core(mask: np.ndarray, flat: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels of each crack at least half as dark as its darkest line.

    The ridge filter's mask is as wide as the filter's scale, not the crack; the full width at
    half depth (FWHM) of the dip in the flattened image is the crack's own width. Per component
    the depth is the median over its pixels' 3 x 3 minima of ``1 - flat`` taken along the mask's
    skeleton; the core is the mask where ``1 - flat`` reaches half that.
    """
    from scipy import ndimage as ndi
    from skimage.morphology import skeletonize

    dip = 1.0 - np.asarray(flat, dtype=np.float64)
    # the darkest pixel near each skeleton pixel: the skeleton of a blurred mask can sit off
    # the crack's centre by a pixel
    deepest = ndi.maximum_filter(dip, size=3)
    skeleton = np.asarray(skeletonize(mask), dtype=bool)
    n = int(labels.max())
    if n == 0:
        return np.zeros_like(mask, dtype=bool)
    depth = np.asarray(
        ndi.median(deepest, labels=np.where(skeleton, labels, 0), index=np.arange(1, n + 1))
    )
    depth_map = np.concatenate([[np.inf], np.maximum(depth, 1e-6)])[labels]
    result: np.ndarray = mask & (dip >= 0.5 * depth_map)
    return result


def trim_to_core(mask: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """(H, W) bool: ``mask`` where it lies within one pixel (4-neighbour) of its crack core."""
    from scipy import ndimage as ndi

    m = np.asarray(mask, dtype=bool)
    labels, _ = ndi.label(m, structure=np.ones((3, 3), dtype=bool))
    core = crack_core(m, flat, labels.astype(np.int32))
    result: np.ndarray = m & np.asarray(ndi.binary_dilation(core), dtype=bool)
    return result


def measure_cracks(
    mask: np.ndarray, *, flat: np.ndarray | None = None, probability: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, tuple[CrackComponent, ...]]:
    """Skeleton (H, W) bool, labels (H, W) int32 and one :class:`CrackComponent` per crack.
    ``probability`` (H, W): each crack's score is its mean over the crack's pixels.

    Widths: from the distance transform of the mask (``2 d - 1`` at the skeleton), or, when the
    flattened image ``flat`` (H, W) is given, of the half-depth core of each crack
    (:func:`crack_core`), whose area divided by the skeleton length is the mean width.
    """
    from scipy import ndimage as ndi
    from skimage.morphology import skeletonize

    m = np.asarray(mask, dtype=bool)
    skeleton = np.asarray(skeletonize(m), dtype=bool)
    labels, n = ndi.label(m, structure=np.ones((3, 3), dtype=bool))
    labels = labels.astype(np.int32)
    if n == 0:
        return skeleton, labels, ()
    core = m if flat is None else crack_core(m, flat, labels)
    dist = np.asarray(ndi.distance_transform_edt(core))
    widths = np.maximum(2.0 * dist - 1.0, 0.0)
    comps = []
    for k, sl in enumerate(ndi.find_objects(labels), start=1):
        if sl is None:
            continue
        own = labels[sl] == k
        sk = skeleton[sl] & own
        length = skeleton_length_px(sk)
        w_sk = widths[sl][sk]
        if flat is None:
            mean_w = float(w_sk.mean()) if w_sk.size else 1.0
        else:
            # core area over centre-line length: the mean FWHM width; +1 for the end caps
            mean_w = float((core[sl] & own).sum()) / (length + 1.0)
        comps.append(
            CrackComponent(
                label=k,
                length_px=length,
                mean_width_px=mean_w,
                max_width_px=float(widths[sl][own].max()),
                area_px=int(own.sum()),
                bbox=(sl[0].start, sl[1].start, sl[0].stop, sl[1].stop),
                score=1.0 if probability is None else float(probability[sl][own].mean()),
            )
        )
    return skeleton, labels, tuple(comps)


def detect_cracks(
    image: np.ndarray,
    *,
    flatten: FlattenMode = "closing",
    flatten_size_px: int = 21,
    ridge_filter: RidgeFilter = "sato",
    sigmas_px: Sequence[float] = (3.0, 4.0, 5.0),
    high_z: float = 3.25,
    low_z: float = 2.4375,
    min_size_px: int = 250,
    connectivity: Connectivity = 4,
    mask_mode: MaskMode = "core",
) -> CrackResult:
    """Cracks in one (H, W, 3) RGB or (H, W) grey image; see the module docstring for the steps.

    ``mask_mode``: ``ridge`` returns the hysteresis mask (as wide as the filter's scale),
    ``core`` trims it to the half-depth core of each crack grown by one pixel
    (:func:`crack_core`), closer to the crack's own width.
    Defaults: tuned on CrackForest images 001-030 (``bench/bench_cracks.py --tune``).
    """
    grey = to_grey(image)
    # shading and stains divided out, so thresholds hold across lighting
    flat = flatten_illumination(grey, mode=flatten, size_px=flatten_size_px)
    # dark thin lines at crack scales, in units of the image's own texture
    z = ridge_response(flat, ridge_filter=ridge_filter, sigmas_px=sigmas_px)
    # strong ridge pixels, grown along weaker connected ones; specks removed
    mask = crack_mask(
        z, low_z=low_z, high_z=high_z, min_size_px=min_size_px, connectivity=connectivity
    )
    if mask_mode == "core":
        mask = trim_to_core(mask, flat)
    # length along the centre line, width of the half-depth core of each crack
    skeleton, labels, comps = measure_cracks(mask, flat=flat)
    return CrackResult(mask=mask, skeleton=skeleton, labels=labels, response=z, components=comps)
