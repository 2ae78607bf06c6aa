"""The learned crack segmenter at inference (ONNX Runtime only; no torch needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anomap.detect.learned.segmenter import (
    BUILTIN_CRACK_MODEL,
    LearnedCracks,
    line_depth,
    threshold_cracks,
)
from anomap.detect.onnx import OnnxModelSpec
from anomap.detect.registry import create_segmenter
from anomap.errors import InputError


def test_threshold_drops_small_parts_and_scores_each_crack() -> None:
    prob = np.zeros((40, 60), np.float32)
    prob[10, 5:45] = 0.9  # a 40 px crack
    prob[11, 5:45] = 0.7
    prob[30, 50:53] = 0.95  # a 3 px speck
    mask, labels, scores = threshold_cracks(prob, threshold=0.5, min_size_px=10)
    assert mask.sum() == 80 and not mask[30, 50]
    assert labels.max() == 1 and scores.shape == (1,)
    assert scores[0] == pytest.approx(0.8)


def test_threshold_with_nothing_above_it() -> None:
    mask, labels, scores = threshold_cracks(
        np.full((8, 8), 0.2, np.float32), threshold=0.5, min_size_px=1
    )
    assert not mask.any() and labels.max() == 0 and scores.size == 0


def test_a_model_of_another_kind_is_refused(tmp_path: Path) -> None:
    spec = OnnxModelSpec(
        model=Path("x.onnx"), output="semantic", class_names=("crack", "spall"), input_size=(8, 8)
    )
    with pytest.raises(InputError, match="one class on colour images"):
        LearnedCracks(spec, tmp_path / "x.onnx")


def _crack_scene(h: int = 320, w: int = 480) -> tuple[np.ndarray, np.ndarray]:
    """A concrete-grey textured surface with a dark meandering crack 3 px wide."""
    rng = np.random.default_rng(0)
    img = rng.normal(150, 8, (h, w, 3)).clip(0, 255).astype(np.uint8)
    crack = np.zeros((h, w), bool)
    cols = np.arange(w // 8, w - w // 8)
    rows = (h // 2 + (h // 8) * np.sin(cols / 50.0)).astype(int)
    for d in (-1, 0, 1):
        crack[rows + d, cols] = True
    img[crack] = (55, 52, 50)
    return img, crack


def test_the_builtin_model_finds_a_crack_and_not_a_plain_surface() -> None:
    assert BUILTIN_CRACK_MODEL.is_file(), "the built-in crack model ships with anomap"
    model = LearnedCracks.from_yaml()
    img, crack = _crack_scene()
    found = model(img)
    assert found.response.shape == crack.shape and found.response.dtype == np.float32
    assert (found.mask & crack).sum() > 0.7 * crack.sum()
    assert len(found.components) >= 1 and all(0 < c.score <= 1 for c in found.components)
    longest = max(found.components, key=lambda c: c.length_px)
    assert longest.length_px > 300
    rng = np.random.default_rng(1)
    plain = rng.normal(150, 8, img.shape).clip(0, 255).astype(np.uint8)
    assert model(plain).mask.mean() < 0.001


def test_odd_sizes_and_grey_images_come_back_at_their_size() -> None:
    model = LearnedCracks.from_yaml()
    img, _ = _crack_scene(101, 157)
    assert model.probability(img).shape == (101, 157)
    assert model.probability(img[:, :, 0]).shape == (101, 157)
    with pytest.raises(InputError, match="colour images"):
        model.probability(np.zeros((0, 5, 3), np.uint8))


def test_the_registry_runs_the_learned_model_by_default_and_the_classical_on_request() -> None:
    img, crack = _crack_scene()
    learned = create_segmenter("cracks")(img)
    classical = create_segmenter("cracks", method="classical")(img)
    for r in (learned, classical):
        assert r.class_names == ("background", "crack")
        assert ((r.class_id == 1) & crack).sum() > 0.5 * crack.sum()
    assert learned.scores.size == learned.n_instances and (learned.scores < 1).all()
    with pytest.raises(InputError, match="use method=classical"):
        create_segmenter("cracks", high_z=3.0)


def test_line_depth_tells_a_dark_line_from_a_step_edge() -> None:
    img = np.full((60, 80), 160, np.uint8)
    img[:, 40:] = 90  # a step: a panel's edge
    img[20:22, 5:35] = 80  # a dark line 2 px wide on the bright side
    labels = np.zeros((60, 80), np.int32)
    labels[20:22, 5:35] = 1
    labels[5:55, 39:41] = 2  # what a model might mark along the step
    depth = line_depth(img, labels, window_px=15)
    assert depth[0] > 0.4 and abs(depth[1]) < 0.05


def test_step_edges_are_not_cracks_for_the_builtin_model() -> None:
    """A grey surface with bright and dark panels (an indoor wall): nothing is found."""
    rng = np.random.default_rng(4)
    img = rng.normal(140, 5, (320, 480, 3)).clip(0, 255).astype(np.uint8)
    img[40:280, 100:220] = (img[40:280, 100:220] * 1.35).clip(0, 255).astype(np.uint8)
    img[60:300, 300:420] = (img[60:300, 300:420] * 0.6).astype(np.uint8)
    assert LearnedCracks.from_yaml()(img).mask.sum() < 50
