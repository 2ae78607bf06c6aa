"""The per-stage metrics of the without-truth-masks measurement (change/study/transfer.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tests.change.synth import render

from anomap.change.study.transfer import (
    AssociationTally,
    SegmentationTally,
    depth_noise,
    localisation_error,
    majority_truth,
    perturbed,
    roc_auc,
    thermal_netd,
)


def _truth() -> np.ndarray:
    t = np.zeros((40, 40), dtype=np.int32)
    t[:, :20] = 1
    t[:, 20:] = 2
    return t


def test_segmentation_perfect_split_and_merge() -> None:
    valid = np.ones((40, 40), dtype=bool)
    perfect = SegmentationTally()
    perfect.add(_truth(), _truth() + 10 * (_truth() > 0), valid)
    s = perfect.summary()
    assert s["truth_instances"] == 2
    assert s["mean_iou"] == pytest.approx(1.0)
    assert s["split_fraction"] == 0 and s["merged_fraction"] == 0

    merged = SegmentationTally()
    merged.add(_truth(), np.ones((40, 40), dtype=np.int32), valid)
    m = merged.summary()
    assert m["merged_fraction"] == 1.0
    assert m["mean_iou"] == pytest.approx(0.5)

    split = SegmentationTally()
    p = _truth().copy()
    p[:20, :20] = 7  # truth 1 in two halves
    split.add(_truth(), p, valid)
    sp = split.summary()
    assert sp["split_fraction"] == pytest.approx(0.5)
    assert sp["recall_iou50"] == 1.0


def test_segmentation_scores_valid_pixels_only() -> None:
    valid = np.zeros((40, 40), dtype=bool)
    valid[:, :20] = True
    t = SegmentationTally()
    t.add(_truth(), np.ones((40, 40), dtype=np.int32), valid)
    assert t.summary()["truth_instances"] == 1
    assert t.summary()["mean_iou"] == pytest.approx(1.0)


def test_majority_truth_and_association() -> None:
    pred = np.where(_truth() == 1, 101, 102).astype(np.int32)
    pred[:5, :20] = 102  # a few pixels of truth 1 on 102: the majority still rules
    m = majority_truth([pred], [_truth()], [np.ones((40, 40), dtype=bool)])
    assert m == {101: 1, 102: 2}
    tally = AssociationTally()
    tally.add("right", 10)
    tally.add("wrong", 30)
    tally.add("none", 10)
    s = tally.summary()
    assert s["right_fraction"] == pytest.approx(1 / 3)
    assert s["right_point_weighted"] == pytest.approx(10 / 50)


def test_roc_auc() -> None:
    y = np.array([0, 0, 1, 1])
    assert roc_auc(np.array([0.1, 0.2, 0.3, 0.4]), y) == 1.0
    assert roc_auc(np.array([0.4, 0.3, 0.2, 0.1]), y) == 0.0
    assert roc_auc(np.array([1.0, 1.0, 1.0, 1.0]), y) == 0.5
    assert math.isnan(roc_auc(np.array([1.0, 2.0]), np.array([1, 1])))


def test_perturbations_are_seeded_and_keep_shapes() -> None:
    cap = render()
    for fn in (depth_noise, localisation_error, thermal_netd):
        a = perturbed([cap], fn, "s000")[0]
        b = perturbed([cap], fn, "s000")[0]
        assert a.depth_m.shape == cap.depth_m.shape
        np.testing.assert_array_equal(a.T_map_cam, b.T_map_cam)
        np.testing.assert_array_equal(a.depth_m, b.depth_m)
        np.testing.assert_array_equal(a.thermal_c, b.thermal_c)
    moved = perturbed([cap], localisation_error, "s000")[0]
    assert not np.allclose(moved.T_map_cam, cap.T_map_cam)
    # the error is about the camera: a yaw error keeps its position within the planar error
    assert np.linalg.norm(moved.T_map_cam[:3, 3] - cap.T_map_cam[:3, 3]) < 0.2
    dropped = perturbed([cap], depth_noise, "s000")[0]
    assert np.isnan(dropped.depth_m).sum() > np.isnan(cap.depth_m).sum()
    assert perturbed([cap], None, "x")[0] is cap
