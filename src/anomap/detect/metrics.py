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
:class:`PixelCounts` too; :func:`median_f1` is the per-image median.

A probability map (a learned detector's per-pixel score in [0, 1]) is scored over a grid of
thresholds (:func:`threshold_scores`), as the edge and crack literature reports it (BSDS500:
Arbeláez et al. 2011, TPAMI 33(5); HED: Xie & Tu 2015; DeepCrack: Liu et al. 2019,
Neurocomputing 338): a pixel is predicted at threshold ``t`` when its
probability is ``>= t``, and

- ODS (optimal data-set scale): one threshold for the whole set, the one whose pooled counts
  give the best F1;
- OIS (optimal image scale): each image at its own best threshold (best F1 of that image's
  counts), then those counts pooled: the BSDS benchmark's ``collect_eval_bdry``, whose
  figures HED reports. The crack evaluation scripts that circulate with
  DeepCrack-style code (``cal_ois_metrics``, thresholding ``prob > t``) instead average the
  per-image best F1s: that figure is ``ois_mean_f1``; the two differ when images hold very
  different amounts of crack;
- AP: the area under the pooled precision-recall curve of the grid.

The tolerance tests run once per image, not once per threshold: the ground-truth side is the
binary test of :func:`pixel_counts` (``_within``), the prediction side is the largest
probability within the tolerance of each pixel (a grey dilation by the same disk of offsets),
so that ``ground-truth pixel recovered at t`` is ``that maximum >= t``; the counts at every
threshold then come from sorted values (``searchsorted``). Each threshold's counts are exactly
those of :func:`pixel_counts` on ``prob >= t``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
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


def median_f1(counts: Iterable[PixelCounts]) -> float:
    """The median over images of each image's F1 (the per-image figure beside the pooled one:
    a few large cracks cannot hide many small ones missed). Raises InputError when empty."""
    f1s = [c.f1 for c in counts]
    if not f1s:
        msg = "median_f1 needs the counts of at least one image"
        raise InputError(msg)
    return float(np.median(f1s))


#: The default threshold grid of :func:`threshold_scores`: 0.01, 0.02, ..., 0.99.
DEFAULT_THRESHOLDS: tuple[float, ...] = tuple(round(k / 100, 2) for k in range(1, 100))

#: Columns of the count arrays: the fields of PixelCounts, in order.
_FIELDS = ("n_pred", "n_gt", "tp_pred", "tp_gt", "n_intersection", "n_union")


@dataclass(frozen=True)
class ThresholdScores:
    """Figures of probability maps over a threshold grid (:func:`threshold_scores`)."""

    ods_f1: float
    """F1 of the counts pooled over all images at the one best threshold."""
    ods_threshold: float
    """That threshold (the lowest of the grid's ties)."""
    ods_precision: float
    ods_recall: float
    ois_f1: float
    """F1 of the counts pooled over the images, each at its own best threshold (BSDS). Usually
    >= ods_f1 but not always: an image's own best F1 need not help the pooled one most (an
    image of few crack pixels may pick a low threshold that adds many false ones)."""
    ois_precision: float
    ois_recall: float
    ois_mean_f1: float
    """Mean over the images of each image's best F1 (the DeepCrack-style scripts' OIS); always
    >= the mean per-image F1 at the ODS threshold."""
    ap: float
    """Area under the pooled precision-recall curve of the grid (the step rule:
    sum of (R_k - R_{k+1}) P_k over thresholds ascending, R past the last threshold = 0)."""
    median_f1_at_ods: float
    """The per-image median F1 at the ODS threshold."""
    image_thresholds: tuple[float, ...]
    """Each image's best threshold (the lowest of its ties), in input order."""
    thresholds: tuple[float, ...]
    """The grid, ascending."""
    precision: tuple[float, ...]
    """Pooled precision at each threshold (the PR curve)."""
    recall: tuple[float, ...]
    """Pooled recall at each threshold."""
    f1: tuple[float, ...]
    """Pooled F1 at each threshold."""
    tolerance_px: float
    n_images: int

    def as_dict(self, *, curve: bool = False) -> dict[str, object]:
        """The figures rounded to 4 decimals (for JSON); ``curve``: with the PR curve."""
        out: dict[str, object] = {
            "ods_f1": round(self.ods_f1, 4),
            "ods_threshold": self.ods_threshold,
            "ods_precision": round(self.ods_precision, 4),
            "ods_recall": round(self.ods_recall, 4),
            "ois_f1": round(self.ois_f1, 4),
            "ois_precision": round(self.ois_precision, 4),
            "ois_recall": round(self.ois_recall, 4),
            "ois_mean_f1": round(self.ois_mean_f1, 4),
            "ap": round(self.ap, 4),
            "median_f1_at_ods": round(self.median_f1_at_ods, 4),
            "tolerance_px": self.tolerance_px,
            "n_images": self.n_images,
        }
        if curve:
            out["curve"] = {
                "thresholds": list(self.thresholds),
                "precision": [round(v, 4) for v in self.precision],
                "recall": [round(v, 4) for v in self.recall],
                "f1": [round(v, 4) for v in self.f1],
            }
        return out


def _grid(thresholds: Sequence[float] | np.ndarray) -> np.ndarray:
    t = np.unique(np.asarray(thresholds, dtype=np.float64))  # sorted, without repeats
    if t.ndim != 1 or t.size == 0 or not np.isfinite(t).all() or t[0] < 0 or t[-1] > 1:
        msg = f"thresholds must be a non-empty list of numbers in [0, 1], not {thresholds!r}"
        raise InputError(msg)
    return t


def _at_least(values: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """(T,) int64: how many of ``values`` are >= each threshold."""
    ordered = np.sort(values, axis=None)
    return ordered.size - np.searchsorted(ordered, thresholds, side="left").astype(np.int64)


def _max_within(prob: np.ndarray, tolerance_px: float) -> np.ndarray:
    """(H, W) float64: the largest ``prob`` within ``tolerance_px`` of each pixel (Euclidean),
    so that ``_max_within(p, r) >= t`` is ``_within(p >= t, r)`` for every t."""
    if tolerance_px <= 0:
        return prob
    import cv2

    # grey dilation by the offsets within the tolerance; outside the image counts as -inf
    return np.asarray(cv2.dilate(prob, _disk(tolerance_px)), dtype=np.float64)


def _threshold_count_array(
    prob: np.ndarray, gt: np.ndarray, thresholds: np.ndarray, tolerance_px: float
) -> np.ndarray:
    """(T, 6) int64: the PixelCounts fields of ``prob >= t`` against ``gt`` at each t."""
    p = np.asarray(prob, dtype=np.float64)
    g = np.asarray(gt, dtype=bool)
    if p.shape != g.shape or p.ndim != 2:
        msg = f"probabilities {p.shape} and ground truth {g.shape} must be (H, W) of one shape"
        raise InputError(msg)
    if not np.isfinite(p).all() or (p.size and (p.min() < 0 or p.max() > 1)):
        msg = "probabilities must be finite numbers in [0, 1]"
        raise InputError(msg)
    if tolerance_px < 0:
        msg = f"tolerance_px must be >= 0, not {tolerance_px}"
        raise InputError(msg)
    n_gt = int(g.sum())
    n_pred = _at_least(p, thresholds)
    tp_pred = _at_least(p[_within(g, tolerance_px)], thresholds)
    tp_gt = _at_least(_max_within(p, tolerance_px)[g], thresholds)
    n_int = _at_least(p[g], thresholds)
    n_union = n_pred + n_gt - n_int
    return np.stack([n_pred, np.full_like(n_pred, n_gt), tp_pred, tp_gt, n_int, n_union], axis=1)


def _prf(c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Precision, recall, F1 of count rows ``c`` (..., 6) with PixelCounts' conventions."""
    n_pred, n_gt, tp_pred, tp_gt = (c[..., k].astype(np.float64) for k in range(4))
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(n_pred > 0, tp_pred / np.maximum(n_pred, 1), 1.0)
        r = np.where(n_gt > 0, tp_gt / np.maximum(n_gt, 1), 1.0)
        f = np.where(p + r > 0, 2 * p * r / np.where(p + r > 0, p + r, 1.0), 0.0)
    return p, r, f


def _counts(row: np.ndarray) -> PixelCounts:
    return PixelCounts(**{k: int(v) for k, v in zip(_FIELDS, row, strict=True)})


def threshold_counts(
    prob: np.ndarray,
    gt: np.ndarray,
    *,
    thresholds: Sequence[float] | np.ndarray = DEFAULT_THRESHOLDS,
    tolerance_px: float = 2.0,
) -> tuple[PixelCounts, ...]:
    """One image's counts of ``prob >= t`` against ``gt`` at every threshold of the grid
    (ascending, repeats dropped): the same as :func:`pixel_counts` at each, computed with one
    tolerance test per image. Raises InputError for bad shapes, values or thresholds."""
    rows = _threshold_count_array(prob, gt, _grid(thresholds), tolerance_px)
    return tuple(_counts(r) for r in rows)


def threshold_scores(
    probs: Iterable[np.ndarray],
    gts: Iterable[np.ndarray],
    *,
    thresholds: Sequence[float] | np.ndarray = DEFAULT_THRESHOLDS,
    tolerance_px: float = 2.0,
) -> ThresholdScores:
    """ODS, OIS and AP of probability maps ``probs`` ((H, W) floats in [0, 1], one per image)
    against the masks ``gts`` ((H, W) bool), with the distance tolerance of :func:`pixel_counts`
    (see the module doc for the conventions). Images may differ in size. Raises InputError for
    no images, a different number of maps and masks, bad shapes, values or thresholds."""
    grid = _grid(thresholds)
    prob_list, gt_list = list(probs), list(gts)
    if not prob_list or len(prob_list) != len(gt_list):
        msg = (
            f"threshold_scores needs one mask per probability map and at least one image "
            f"(got {len(prob_list)} maps, {len(gt_list)} masks)"
        )
        raise InputError(msg)
    # (N, T, 6): every image's counts at every threshold
    per_image = np.stack(
        [
            _threshold_count_array(p, g, grid, tolerance_px)
            for p, g in zip(prob_list, gt_list, strict=True)
        ]
    )
    pooled = per_image.sum(axis=0)  # (T, 6)
    precision, recall, f1 = _prf(pooled)
    ods = int(np.argmax(f1))  # the first (lowest) threshold of the ties
    _, _, image_f1 = _prf(per_image)  # (N, T)
    best = np.argmax(image_f1, axis=1)  # (N,)
    ois_counts = per_image[np.arange(len(best)), best].sum(axis=0)
    ois_p, ois_r, ois_f = _prf(ois_counts)
    # AP: recall falls as the threshold rises; each step of recall weighs the precision there
    drops = recall - np.append(recall[1:], 0.0)
    ap = float(np.sum(np.clip(drops, 0.0, None) * precision))
    return ThresholdScores(
        ods_f1=float(f1[ods]),
        ods_threshold=float(grid[ods]),
        ods_precision=float(precision[ods]),
        ods_recall=float(recall[ods]),
        ois_f1=float(ois_f),
        ois_precision=float(ois_p),
        ois_recall=float(ois_r),
        ois_mean_f1=float(image_f1[np.arange(len(best)), best].mean()),
        ap=ap,
        median_f1_at_ods=float(np.median(image_f1[:, ods])),
        image_thresholds=tuple(float(grid[k]) for k in best),
        thresholds=tuple(float(t) for t in grid),
        precision=tuple(float(v) for v in precision),
        recall=tuple(float(v) for v in recall),
        f1=tuple(float(v) for v in f1),
        tolerance_px=float(tolerance_px),
        n_images=len(prob_list),
    )
