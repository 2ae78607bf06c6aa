"""Training augmentation for crack segmentation: pure functions of arrays and a seeded RNG.

The learned crack segmenter is trained on 30 road images (CrackForest 001-030) and must hold on
concrete, masonry and painted surfaces it never saw, under other cameras and light. So the
augmentation randomises what differs between those: geometry (a zoom, any rotation, flips: cracks
have no preferred direction or width in pixels) and appearance (brightness, contrast, gamma,
colour cast, saturation, grey, blur, sensor noise, JPEG); structures that are not cracks are
painted in (step edges of panels, walls and shadows, thin bright lines); and crops are drawn
around a crack pixel most of the time so that the 1-3 % of crack pixels are not drowned.

Geometry is one affine warp per sample (OpenCV), the mask warped with it as a float and
thresholded at 0.35, so a 1-px crack shrunk by 2 stays a line instead of vanishing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float32]


@dataclass(frozen=True)
class AugmentSettings:
    """Ranges of the random transforms (each drawn uniformly unless said otherwise)."""

    crop_px: int = 192
    """Side of the square training crop, px (a multiple of the network's 16)."""
    crack_centre_share: float = 0.7
    """Share of crops centred on a random crack pixel (the rest anywhere)."""
    scale: tuple[float, float] = (0.5, 2.0)
    """Zoom, drawn log-uniformly: crack widths of 1-20 px at the camera."""
    flip: bool = True
    """Horizontal and vertical flips, each with probability 1/2."""
    brightness: float = 0.25
    """Added offset, as a share of full scale, +-."""
    contrast: tuple[float, float] = (0.5, 1.5)
    """Gain about the image's mean."""
    gamma: tuple[float, float] = (0.6, 1.6)
    """Power applied to [0, 1] intensities (log-uniform)."""
    colour_cast: float = 0.15
    """Per-channel gain, 1 +- this."""
    grey_probability: float = 0.2
    """Share of samples turned grey (monochrome inspection cameras)."""
    saturation: tuple[float, float] = (0.3, 1.5)
    """Mix with the grey image: 0 grey, 1 unchanged, > 1 more saturated."""
    blur_sigma_px: tuple[float, float] = (0.0, 1.5)
    """Gaussian blur (defocus, motion); below 0.3 none."""
    noise_sigma: tuple[float, float] = (0.0, 0.04)
    """Gaussian sensor noise, share of full scale."""
    jpeg_probability: float = 0.3
    """Share of samples re-encoded as JPEG at quality 30-90."""
    distractor_probability: float = 0.6
    """Share of samples given 1-4 shapes of another brightness (rectangles, half-planes, thin
    bright lines), labelled as background: CrackForest has almost no straight step edges, and
    a model trained on it alone takes every object boundary, wall-floor junction and panel
    edge of an indoor scene for a crack (seen on the simulated machine room)."""
    distractor_gain: tuple[float, float] = (0.5, 1.5)
    """Brightness factor inside a distractor shape."""


def random_affine(
    shape_hw: tuple[int, int],
    *,
    rng: np.random.Generator,
    centre_rc: tuple[float, float],
    crop_px: int,
    scale_range: tuple[float, float],
    flip: bool,
) -> NDArray[np.float64]:
    """(2, 3) affine matrix mapping source pixels (x, y) to a ``crop_px`` square crop: a
    rotation by any angle and a log-uniform zoom about ``centre_rc`` (row, col), optional flips,
    the centre landing in the crop's middle."""
    lo, hi = np.log(scale_range[0]), np.log(scale_range[1])
    s = float(np.exp(rng.uniform(lo, hi)))
    a = float(rng.uniform(0.0, 2.0 * np.pi))
    fx = -1.0 if flip and rng.random() < 0.5 else 1.0
    fy = -1.0 if flip and rng.random() < 0.5 else 1.0
    c, si = np.cos(a) * s, np.sin(a) * s
    linear = np.array([[fx, 0.0], [0.0, fy]]) @ np.array([[c, -si], [si, c]])
    centre_xy = np.array([centre_rc[1], centre_rc[0]], dtype=np.float64)
    half = (crop_px - 1) / 2.0
    offset = np.array([half, half]) - linear @ centre_xy
    return np.hstack([linear, offset[:, None]])


def warp_pair(
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    affine: NDArray[np.float64],
    *,
    crop_px: int,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """The (crop, crop, 3) image and (crop, crop) mask under ``affine`` (borders reflected)."""
    import cv2

    size = (crop_px, crop_px)
    img = cv2.warpAffine(
        image, affine, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101
    )
    m = cv2.warpAffine(
        mask.astype(np.float32),
        affine,
        size,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REFLECT_101,
    )
    return np.asarray(img, dtype=np.uint8), np.asarray(m > 0.35)


def add_distractors(
    image: NDArray[np.uint8], *, rng: np.random.Generator, settings: AugmentSettings
) -> NDArray[np.uint8]:
    """(H, W, 3) uint8 with 1-4 random non-crack structures: a rectangle or half-plane of other
    brightness (a step edge on both of its sides, sharp or slightly soft) or a thin bright line.
    The crack mask does not change: these are the hard negatives of indoor scenes."""
    import cv2

    h, w = image.shape[:2]
    x = image.astype(np.float32)
    for _ in range(int(rng.integers(1, 5))):
        kind = rng.random()
        if kind < 0.15:
            # a thin bright line (a cable, a painted line, a lit edge): lighter, not darker
            shape = np.zeros((h, w), np.uint8)
            p0 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            p1 = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            cv2.line(shape, p0, p1, 1, int(rng.integers(1, 4)))
            region = shape.astype(np.float32)
            x = x + region[:, :, None] * float(rng.uniform(40, 100))
            continue
        shape = np.zeros((h, w), np.uint8)
        if kind < 0.6:
            # a rotated rectangle: a panel, a box, a door
            centre = (float(rng.uniform(0, w)), float(rng.uniform(0, h)))
            size = (float(rng.uniform(0.2, 1.2) * w), float(rng.uniform(0.2, 1.2) * h))
            box = cv2.boxPoints((centre, size, float(rng.uniform(0, 180))))
            cv2.fillPoly(shape, [np.round(box).astype(np.int32)], 1)
        else:
            # a half-plane: a wall meeting the floor, a shadow's edge
            a = float(rng.uniform(0, 2 * np.pi))
            yy, xx = np.mgrid[0:h, 0:w]
            d = (xx - rng.uniform(0, w)) * np.cos(a) + (yy - rng.uniform(0, h)) * np.sin(a)
            shape = (d > 0).astype(np.uint8)
        region = shape.astype(np.float32)
        soft = float(rng.uniform(0.0, 1.5))
        if soft >= 0.3:
            region = np.asarray(cv2.GaussianBlur(region, (0, 0), soft), dtype=np.float32)
        # a colour of its own now and then (an orange machine on a grey floor)
        gain = rng.uniform(*settings.distractor_gain, size=3 if rng.random() < 0.3 else 1)
        g32 = gain.astype(np.float32)
        x = np.asarray(x * (1.0 + (g32 - 1.0) * region[:, :, None]), dtype=np.float32)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def photometric(
    image: NDArray[np.uint8], *, rng: np.random.Generator, settings: AugmentSettings
) -> NDArray[np.uint8]:
    """(H, W, 3) uint8 with random brightness, contrast, gamma, colour, blur, noise and JPEG."""
    import cv2

    st = settings
    x = image.astype(np.float32) / 255.0
    grey = x @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    if rng.random() < st.grey_probability:
        x = np.repeat(grey[:, :, None], 3, axis=2)
    else:
        sat = float(rng.uniform(*st.saturation))
        x = grey[:, :, None] + sat * (x - grey[:, :, None])
        x = x * (1.0 + rng.uniform(-st.colour_cast, st.colour_cast, size=3)).astype(np.float32)
    mean = float(x.mean())
    x = (x - mean) * float(rng.uniform(*st.contrast)) + mean
    x = x + float(rng.uniform(-st.brightness, st.brightness))
    g = float(np.exp(rng.uniform(np.log(st.gamma[0]), np.log(st.gamma[1]))))
    x = np.clip(x, 0.0, 1.0) ** g
    sigma = float(rng.uniform(*st.blur_sigma_px))
    if sigma >= 0.3:
        x = np.asarray(cv2.GaussianBlur(x, (0, 0), sigma), dtype=np.float32)
    x = x + rng.normal(0.0, float(rng.uniform(*st.noise_sigma)), size=x.shape).astype(np.float32)
    out = np.clip(np.rint(x * 255.0), 0, 255).astype(np.uint8)
    if rng.random() < st.jpeg_probability:
        quality = int(rng.integers(30, 91))
        ok, buf = cv2.imencode(".jpg", out[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        decoded = cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else None
        if decoded is not None:
            out = np.ascontiguousarray(np.asarray(decoded, dtype=np.uint8)[:, :, ::-1])
    return out


def augment_sample(
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    *,
    rng: np.random.Generator,
    settings: AugmentSettings | None = None,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """One random training crop of a labelled (H, W, 3) uint8 image and its (H, W) bool mask:
    (crop, crop, 3) uint8 and (crop, crop) bool (module docstring)."""
    st = settings or AugmentSettings()
    h, w = mask.shape
    crack_rc = np.flatnonzero(mask)
    if crack_rc.size and rng.random() < st.crack_centre_share:
        k = int(crack_rc[rng.integers(crack_rc.size)])
        centre = (float(k // w), float(k % w))
    else:
        centre = (float(rng.uniform(0, h - 1)), float(rng.uniform(0, w - 1)))
    affine = random_affine(
        (h, w),
        rng=rng,
        centre_rc=centre,
        crop_px=st.crop_px,
        scale_range=st.scale,
        flip=st.flip,
    )
    img, m = warp_pair(image, mask, affine, crop_px=st.crop_px)
    if rng.random() < st.distractor_probability:
        img = add_distractors(img, rng=rng, settings=st)
    return photometric(img, rng=rng, settings=st), m


__all__ = [
    "AugmentSettings",
    "add_distractors",
    "augment_sample",
    "photometric",
    "random_affine",
    "warp_pair",
]
