"""Augmentation: shapes, seeding, and the mask moving with the image."""

from __future__ import annotations

import numpy as np

from anomap.detect.learned.augment import (
    AugmentSettings,
    augment_sample,
    photometric,
    random_affine,
    warp_pair,
)


def _line_image(h: int = 120, w: int = 160) -> tuple[np.ndarray, np.ndarray]:
    img = np.full((h, w, 3), 180, np.uint8)
    mask = np.zeros((h, w), bool)
    rr = np.arange(20, 100)
    cc = (rr * 1.3).astype(int)
    for d in (0, 1):
        mask[rr, cc + d] = True
    img[mask] = 40
    return img, mask


def test_crop_has_the_asked_shape_and_types() -> None:
    img, mask = _line_image()
    out, m = augment_sample(
        img, mask, rng=np.random.default_rng(0), settings=AugmentSettings(crop_px=64)
    )
    assert out.shape == (64, 64, 3) and out.dtype == np.uint8
    assert m.shape == (64, 64) and m.dtype == bool


def test_same_seed_same_sample() -> None:
    img, mask = _line_image()
    a = augment_sample(img, mask, rng=np.random.default_rng(5))
    b = augment_sample(img, mask, rng=np.random.default_rng(5))
    c = augment_sample(img, mask, rng=np.random.default_rng(6))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_the_mask_follows_the_geometry() -> None:
    """Without photometric changes, the warped crack pixels are the dark pixels of the crop."""
    img, mask = _line_image()
    rng = np.random.default_rng(3)
    for _ in range(10):
        k = int(np.flatnonzero(mask)[rng.integers(mask.sum())])
        affine = random_affine(
            mask.shape,
            rng=rng,
            centre_rc=(k // 160, k % 160),
            crop_px=64,
            scale_range=(0.8, 1.5),
            flip=True,
        )
        out, m = warp_pair(img, mask, affine, crop_px=64)
        assert m.any()
        assert out[m].mean() < 110 < out[~m].mean()


def test_identity_affine_is_a_plain_crop() -> None:
    img, mask = _line_image()
    affine = np.array([[1.0, 0.0, -10.0], [0.0, 1.0, -20.0]])
    out, m = warp_pair(img, mask, affine, crop_px=32)
    assert np.array_equal(out, img[20:52, 10:42])
    assert np.array_equal(m, mask[20:52, 10:42])


def test_photometric_keeps_shape_and_range_and_varies() -> None:
    img, _ = _line_image()
    rng = np.random.default_rng(1)
    outs = [photometric(img, rng=rng, settings=AugmentSettings()) for _ in range(5)]
    assert all(o.shape == img.shape and o.dtype == np.uint8 for o in outs)
    assert len({int(o.mean()) for o in outs}) > 1
