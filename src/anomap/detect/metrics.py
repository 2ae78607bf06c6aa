"""Pixel precision, recall, F1 and IoU of a predicted mask against a ground-truth mask.

The crack convention (Shi et al. 2016, "Automatic road crack detection using random structured
forests", IEEE T-ITS 17(12), Sec. V; followed by CrackTree, DeepCrack and most crack papers):
hand labels of thin cracks are uncertain by a pixel or two, so

- a *predicted* pixel is a true positive when a ground-truth pixel lies within ``tolerance_px``
  of it (Euclidean distance), which gives precision = TP_pred / |pred|;
- a *ground-truth* pixel is recovered when a predicted pixel lies within ``tolerance_px`` of it,
  which gives recall = TP_gt / |gt| (the symmetric test);
- F1 = 2 P R / (P + R).

Shi et al. use 2 px on CrackForest's 480 x 320 images. ``tolerance_px=0`` is the plain pixel
count. IoU is the plain (tolerance 0) intersection over union.

Over a data set the counts are summed before the ratios are taken (:func:`sum_counts`), so big
cracks weigh more than small ones, as in the published tables; per-image figures are in
:class:`PixelCounts` too.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from anomap.errors import InputError


@dataclass(frozen=True)
class PixelCounts:
    """Counts behind the figures of one image (or the sum over many)."""

    n_pred: int
    """Predicted pixels."""
    n_gt: int
    """Ground-truth pixels."""
    tp_pred: int
    """Predicted pixels with a ground-truth pixel within the tolerance."""
    tp_gt: int
    """Ground-truth pixels with a predicted pixel within the tolerance."""
    n_intersection: int
    """Pixels in both masks (no tolerance): the IoU numerator."""
    n_union: int
    """Pixels in either mask (no tolerance)."""

    @property
    def precision(self) -> float:
        """TP_pred / n_pred; 1.0 when nothing is predicted (no false alarm was made)."""
        return self.tp_pred / self.n_pred if self.n_pred else 1.0

    @property
    def recall(self) -> float:
        """TP_gt / n_gt; 1.0 when the ground truth is empty."""
        return self.tp_gt / self.n_gt if self.n_gt else 1.0

    @property
    def f1(self) -> float:
        """Harmonic mean of precision and recall (0 when both are 0)."""
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r > 0 else 0.0

    @property
    def iou(self) -> float:
        """|pred ∩ gt| / |pred ∪ gt| without tolerance; 1.0 when both masks are empty."""
        return self.n_intersection / self.n_union if self.n_union else 1.0

    def as_dict(self) -> dict[str, float]:
        """precision, recall, f1, iou rounded to 4 decimals (for JSON)."""
        return {
            "precision": round(self.precision, 4),
            "recall": round(self.recall, 4),
            "f1": round(self.f1, 4),
            "iou": round(self.iou, 4),
        }


def _disk(tolerance_px: float) -> np.ndarray:
    """(2r+1, 2r+1) uint8: the pixel offsets within Euclidean distance ``tolerance_px``."""
    r = int(np.floor(tolerance_px))
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    result: np.ndarray = ((dy * dy + dx * dx) <= tolerance_px * tolerance_px + 1e-9).astype(
        np.uint8
    )
    return result


def _within(mask: np.ndarray, tolerance_px: float) -> np.ndarray:
    """(H, W) bool: pixels whose Euclidean distance to the nearest ``mask`` pixel <= tolerance."""
    if tolerance_px <= 0:
        return mask
    if not mask.any():
        return np.zeros_like(mask)
    if tolerance_px <= 10:
        import cv2

        # dilation by the set of offsets within the tolerance: the same pixels as the distance
        # transform test below, several times faster for the small tolerances of the convention
        grown = cv2.dilate(mask.astype(np.uint8), _disk(tolerance_px), borderValue=0)
        return np.asarray(grown, dtype=bool)
    from scipy.ndimage import distance_transform_edt

    # distance of every pixel to the nearest True pixel of mask
    return np.asarray(distance_transform_edt(~mask)) <= tolerance_px


def pixel_counts(pred: np.ndarray, gt: np.ndarray, *, tolerance_px: float = 2.0) -> PixelCounts:
    """Counts of ``pred`` (H, W) bool against ``gt`` (H, W) bool with a distance tolerance.

    ``tolerance_px``: how far (Euclidean, pixels) a match may be; 2 px is the CrackForest
    convention (Shi et al. 2016), 0 the exact pixel count. Raises InputError for shapes that
    differ or a negative tolerance.
    """
    p = np.asarray(pred, dtype=bool)
    g = np.asarray(gt, dtype=bool)
    if p.shape != g.shape or p.ndim != 2:
        msg = f"prediction {p.shape} and ground truth {g.shape} must be (H, W) masks of one shape"
        raise InputError(msg)
    if tolerance_px < 0:
        msg = f"tolerance_px must be >= 0, not {tolerance_px}"
        raise InputError(msg)
    return PixelCounts(
        n_pred=int(p.sum()),
        n_gt=int(g.sum()),
        tp_pred=int((p & _within(g, tolerance_px)).sum()),
        tp_gt=int((g & _within(p, tolerance_px)).sum()),
        n_intersection=int((p & g).sum()),
        n_union=int((p | g).sum()),
    )


def sum_counts(counts: Iterable[PixelCounts]) -> PixelCounts:
    """The counts of many images added up (data-set precision / recall / F1 / IoU)."""
    items = list(counts)
    return PixelCounts(
        n_pred=sum(c.n_pred for c in items),
        n_gt=sum(c.n_gt for c in items),
        tp_pred=sum(c.tp_pred for c in items),
        tp_gt=sum(c.tp_gt for c in items),
        n_intersection=sum(c.n_intersection for c in items),
        n_union=sum(c.n_union for c in items),
    )
