"""Pixel metrics with a distance tolerance: exact cases, shifted lines, symmetry, aggregation."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.detect.metrics import PixelCounts, pixel_counts, sum_counts
from anomap.errors import InputError


def _hline(
    row: int, *, shape: tuple[int, int] = (40, 60), cols: slice = slice(10, 50)
) -> np.ndarray:
    m = np.zeros(shape, dtype=bool)
    m[row, cols] = True
    return m


def test_identical_masks_are_perfect() -> None:
    gt = _hline(20)
    c = pixel_counts(gt, gt, tolerance_px=0)
    assert (c.precision, c.recall, c.f1, c.iou) == (1.0, 1.0, 1.0, 1.0)


@pytest.mark.parametrize(
    ("shift", "tol", "hit"), [(1, 0, False), (1, 1, True), (2, 2, True), (3, 2, False)]
)
def test_a_shifted_line_counts_only_within_the_tolerance(shift: int, tol: float, hit: bool) -> None:
    gt, pred = _hline(20), _hline(20 + shift)
    c = pixel_counts(pred, gt, tolerance_px=tol)
    assert c.precision == c.recall == (1.0 if hit else 0.0)
    assert c.iou == 0.0  # IoU takes no tolerance


def test_diagonal_distance_is_euclidean() -> None:
    gt = np.zeros((10, 10), bool)
    gt[5, 5] = True
    pred = np.zeros_like(gt)
    pred[7, 7] = True  # sqrt(8) = 2.83 px away
    assert pixel_counts(pred, gt, tolerance_px=2).tp_pred == 0
    assert pixel_counts(pred, gt, tolerance_px=3).tp_pred == 1


def test_half_the_prediction_false_gives_precision_one_half() -> None:
    gt = _hline(10)
    pred = gt | _hline(30)
    c = pixel_counts(pred, gt, tolerance_px=2)
    assert c.precision == pytest.approx(0.5)
    assert c.recall == 1.0
    assert c.f1 == pytest.approx(2 / 3)


def test_swapping_prediction_and_truth_swaps_precision_and_recall() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.random((50, 50)) > 0.9, rng.random((50, 50)) > 0.8
    ab, ba = pixel_counts(a, b, tolerance_px=1.5), pixel_counts(b, a, tolerance_px=1.5)
    assert ab.precision == ba.recall and ab.recall == ba.precision and ab.iou == ba.iou


@pytest.mark.parametrize("tol", [1, 1.5, 2, 2.9, 4, 12])
def test_tolerance_test_equals_the_distance_transform(tol: float) -> None:
    from scipy.ndimage import distance_transform_edt

    rng = np.random.default_rng(2)
    gt = rng.random((64, 80)) > 0.995
    pred = rng.random((64, 80)) > 0.97
    expected = int((pred & (distance_transform_edt(~gt) <= tol)).sum())
    assert pixel_counts(pred, gt, tolerance_px=tol).tp_pred == expected


def test_empty_masks() -> None:
    empty = np.zeros((8, 8), bool)
    c = pixel_counts(empty, _hline(4, shape=(8, 8), cols=slice(0, 8)))
    assert (c.precision, c.recall, c.f1) == (1.0, 0.0, 0.0)
    assert pixel_counts(empty, empty).f1 == 1.0


def test_sum_counts_pools_pixels_not_ratios() -> None:
    big, small = _hline(10, cols=slice(0, 60)), _hline(10, cols=slice(0, 2))
    both = sum_counts([pixel_counts(big, big), pixel_counts(np.zeros_like(small), small)])
    assert isinstance(both, PixelCounts)
    assert both.recall == pytest.approx(60 / 62)
    assert both.as_dict()["precision"] == 1.0


def test_bad_inputs_raise_input_error() -> None:
    with pytest.raises(InputError, match="one shape"):
        pixel_counts(np.zeros((3, 3), bool), np.zeros((3, 4), bool))
    with pytest.raises(InputError, match="tolerance_px"):
        pixel_counts(np.zeros((3, 3), bool), np.zeros((3, 3), bool), tolerance_px=-1)


# ----------------------------------------------------------------------------------------------
# probability maps over a threshold grid: ODS, OIS, AP, per-image median


def _prob_maps(n: int = 4, seed: int = 3) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Noisy, blurred probability maps of a few lines each, of different sizes."""
    import cv2

    rng = np.random.default_rng(seed)
    probs, gts = [], []
    for k in range(n):
        shape = (40 + 8 * k, 60 + 4 * k)
        gt = np.zeros(shape, bool)
        for _ in range(1 + k % 3):
            r = int(rng.integers(3, shape[0] - 3))
            gt[r, int(rng.integers(0, 20)) : int(rng.integers(30, shape[1]))] = True
        p = cv2.GaussianBlur(gt.astype(np.float64), (5, 5), 1.0) * 2 + rng.random(shape) * 0.6
        probs.append(np.clip(p / p.max(), 0, 1))
        gts.append(gt)
    return probs, gts


def test_median_f1_is_the_median_of_per_image_f1() -> None:
    from anomap.detect.metrics import median_f1

    gt = _hline(10)
    half = pixel_counts(gt | _hline(30), gt)  # F1 2/3
    assert median_f1([pixel_counts(gt, gt), half, pixel_counts(np.zeros_like(gt), gt)]) == (
        pytest.approx(2 / 3)
    )
    with pytest.raises(InputError, match="at least one"):
        median_f1([])


def test_a_perfect_probability_map_scores_one() -> None:
    from anomap.detect.metrics import threshold_scores

    gts = [_hline(10), _hline(20, shape=(30, 70))]
    s = threshold_scores([g.astype(float) for g in gts], gts)
    assert (s.ods_f1, s.ois_f1, s.ois_mean_f1, s.ap) == (1.0, 1.0, 1.0, 1.0)
    assert s.median_f1_at_ods == 1.0 and s.n_images == 2


def test_an_empty_prediction_scores_zero() -> None:
    from anomap.detect.metrics import threshold_scores

    gts = [_hline(10), _hline(25)]
    s = threshold_scores([np.zeros(g.shape) for g in gts], gts)
    assert (s.ods_f1, s.ois_f1, s.ois_mean_f1, s.ap) == (0.0, 0.0, 0.0, 0.0)
    assert s.ods_recall == 0.0 and s.ods_precision == 1.0  # nothing predicted, no false alarm


@pytest.mark.parametrize("tol", [0, 1.5, 2, 12])
def test_every_threshold_counts_as_pixel_counts_does(tol: float) -> None:
    from anomap.detect.metrics import threshold_counts

    probs, gts = _prob_maps(2)
    grid = [0.0, 0.05, 0.3, 0.5, 0.77, 0.9, 1.0]
    for p, g in zip(probs, gts, strict=True):
        got = threshold_counts(p, g, thresholds=grid, tolerance_px=tol)
        assert got == tuple(pixel_counts(p >= t, g, tolerance_px=tol) for t in grid)


def test_ods_and_ois_are_the_pooled_counts_at_their_thresholds() -> None:
    from anomap.detect.metrics import DEFAULT_THRESHOLDS, threshold_scores

    probs, gts = _prob_maps(5)
    s = threshold_scores(probs, gts, tolerance_px=2)
    assert s.ods_threshold in DEFAULT_THRESHOLDS
    assert set(s.image_thresholds) <= set(DEFAULT_THRESHOLDS)
    assert s.thresholds == DEFAULT_THRESHOLDS
    # ODS: the pooled counts of pixel_counts at that one threshold, and the best of the grid
    ods = sum_counts(pixel_counts(p >= s.ods_threshold, g) for p, g in zip(probs, gts, strict=True))
    assert s.ods_f1 == pytest.approx(ods.f1) and s.ods_recall == pytest.approx(ods.recall)
    assert s.ods_f1 == pytest.approx(max(s.f1))
    # OIS: each image at its own threshold, its best there, and the counts pooled
    own = [pixel_counts(p >= t, g) for p, g, t in zip(probs, gts, s.image_thresholds, strict=True)]
    assert s.ois_f1 == pytest.approx(sum_counts(own).f1)
    assert s.ois_mean_f1 == pytest.approx(np.mean([c.f1 for c in own]))
    for p, g, c in zip(probs, gts, own, strict=True):
        assert c.f1 >= max(pixel_counts(p >= t, g).f1 for t in DEFAULT_THRESHOLDS[::7]) - 1e-12
    assert s.ois_f1 >= s.ods_f1
    # the per-image mean at each image's best can only beat the mean at one shared threshold
    at_ods = [pixel_counts(p >= s.ods_threshold, g).f1 for p, g in zip(probs, gts, strict=True)]
    assert s.ois_mean_f1 >= np.mean(at_ods) and s.median_f1_at_ods == np.median(at_ods)
    assert 0.0 < s.ap <= 1.0


def test_a_sharper_map_scores_higher() -> None:
    from anomap.detect.metrics import threshold_scores

    probs, gts = _prob_maps(3)
    noisy = [np.clip(p + np.random.default_rng(9).random(p.shape) * 0.8, 0, 1) for p in probs]
    good, bad = threshold_scores(probs, gts), threshold_scores(noisy, gts)
    assert good.ods_f1 > bad.ods_f1 and good.ap > bad.ap


def test_threshold_scores_json_and_curve() -> None:
    import json

    from anomap.detect.metrics import threshold_scores

    probs, gts = _prob_maps(2)
    s = threshold_scores(probs, gts, thresholds=[0.5, 0.1, 0.5, 0.9])
    assert s.thresholds == (0.1, 0.5, 0.9)  # sorted, repeats dropped
    d = s.as_dict(curve=True)
    assert json.loads(json.dumps(d))["curve"]["thresholds"] == [0.1, 0.5, 0.9]
    assert set(d) >= {"ods_f1", "ods_threshold", "ois_f1", "ap", "median_f1_at_ods"}


def test_threshold_scores_bad_inputs_raise_input_error() -> None:
    from anomap.detect.metrics import threshold_scores

    g = _hline(10)
    with pytest.raises(InputError, match="one mask per"):
        threshold_scores([g.astype(float)], [])
    with pytest.raises(InputError, match="one mask per"):
        threshold_scores([], [])
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        threshold_scores([g * 2.0], [g])
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        threshold_scores([np.full(g.shape, np.nan)], [g])
    with pytest.raises(InputError, match="thresholds"):
        threshold_scores([g.astype(float)], [g], thresholds=[1.5])
    with pytest.raises(InputError, match="thresholds"):
        threshold_scores([g.astype(float)], [g], thresholds=[])
    with pytest.raises(InputError, match="one shape"):
        threshold_scores([np.zeros((3, 3))], [np.zeros((3, 4), bool)])
    with pytest.raises(InputError, match="tolerance_px"):
        threshold_scores([g.astype(float)], [g], tolerance_px=-1)
