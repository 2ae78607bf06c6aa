"""Training, export and the trained model at inference: a tiny U-Net on synthetic cracks.

The figures of the real model (CrackForest) are bench/bench_cracks.py's; here the invariants:
a seeded run repeats, the exported ONNX gives PyTorch's probabilities, the yaml loads in both
ONNX runners, and `anomap train cracks` writes its folder whole.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="anomap train needs PyTorch (the train extra)")

from anomap.detect.learned.config import TrainCracksConfig  # noqa: E402
from anomap.detect.learned.segmenter import LearnedCracks  # noqa: E402
from anomap.detect.learned.train import (  # noqa: E402
    best_threshold,
    onnx_bytes,
    predict_probability,
    train_cracks,
)
from anomap.detect.onnx import OnnxSegmenter  # noqa: E402
from anomap.errors import InputError  # noqa: E402
from anomap.jobs.train import model_spec, run_train_cracks  # noqa: E402

TINY = {"widths": (4, 8), "crop_px": 32, "batch_size": 2, "steps": 4, "eval_every": 2, "threads": 1}


def _crack_image(seed: int, h: int = 48, w: int = 64) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    img = rng.normal(170, 12, size=(h, w, 3)).clip(0, 255).astype(np.uint8)
    mask = np.zeros((h, w), bool)
    r0, slope = rng.integers(5, h - 5), rng.uniform(-0.5, 0.5)
    for c in range(w):
        r = int(r0 + slope * (c - w / 2))
        if 0 <= r < h - 1:
            mask[r : r + 2, c] = True
    img[mask] = 50
    return img, mask


def _folder(root: Path, names: list[str]) -> Path:
    import cv2

    (root / "image").mkdir(parents=True)
    (root / "seg").mkdir()
    for k, name in enumerate(names):
        img, mask = _crack_image(k)
        cv2.imwrite(str(root / "image" / f"{name}.jpg"), img[:, :, ::-1])
        runs = []
        for r in range(mask.shape[0]):
            cols = np.flatnonzero(mask[r])
            for c in cols:
                runs.append(f"1 {r} {c} {c}")
        h, w = mask.shape
        head = f"format ascii cr\nwidth {w}\nheight {h}\nsegments 2\ndata\n"
        (root / "seg" / f"{name}.seg").write_text(head + "\n".join(runs) + "\n")
    return root


def _cfg(**extra: object) -> TrainCracksConfig:
    return TrainCracksConfig.model_validate({**TINY, **extra})


def test_a_seeded_run_repeats() -> None:
    pairs = [_crack_image(k) for k in range(3)]
    a = train_cracks(pairs[:2], pairs[2:], config=_cfg())
    b = train_cracks(pairs[:2], pairs[2:], config=_cfg())
    assert [e.f1 for e in a.history] == [e.f1 for e in b.history]
    assert len(a.history) == 2 and a.best in a.history
    pa = predict_probability(a.model, pairs[2][0])
    assert np.array_equal(pa, predict_probability(b.model, pairs[2][0]))


def test_onnx_gives_the_torch_probabilities_at_any_size(tmp_path: Path) -> None:
    pairs = [_crack_image(k) for k in range(2)]
    trained = train_cracks(pairs[:1], pairs[1:], config=_cfg())
    path = tmp_path / "m.onnx"
    path.write_bytes(onnx_bytes(trained.model))
    onnx = LearnedCracks(model_spec(0.5), path)
    for h, w in ((48, 64), (37, 53)):  # 37 x 53: padded to the stride and cropped back
        img = _crack_image(3, h, w)[0]
        p_onnx = onnx.probability(img)
        p_torch = predict_probability(trained.model, img)
        assert p_onnx.shape == (h, w)
        np.testing.assert_allclose(p_onnx, p_torch, atol=1e-4)


def test_best_threshold_is_the_best_of_the_grid() -> None:
    mask = np.zeros((20, 20), bool)
    mask[10, 2:18] = True
    prob = np.where(mask, 0.6, 0.3).astype(np.float32)
    t, counts = best_threshold([prob], [mask], thresholds=(0.2, 0.5, 0.7), tolerance_px=0)
    assert t == 0.5 and counts.f1 == 1.0


def test_train_cracks_writes_the_model_folder(tmp_path: Path) -> None:
    data = _folder(tmp_path / "data", ["001", "002", "003"])
    cfg = _cfg(train_names=("001", "002"), select_names=("003",))
    result = run_train_cracks(data, tmp_path / "model", config=cfg, command="anomap train cracks")
    out = tmp_path / "model"
    assert sorted(p.name for p in out.iterdir()) == [
        "config.resolved.yaml",
        "cracks-unet.onnx",
        "cracks-unet.train.json",
        "cracks-unet.yaml",
    ]
    record = json.loads((out / "cracks-unet.train.json").read_text())
    assert record["seed"] == cfg.seed and set(record["data"]["train"]) == {
        "image/001.jpg",
        "seg/001.seg",
        "image/002.jpg",
        "seg/002.seg",
    }
    # the yaml runs in the generic ONNX runner (--model) and in the crack segmenter
    generic = OnnxSegmenter.from_yaml(out / "cracks-unet.yaml")
    img = _crack_image(9)[0]
    assert generic(img).class_id.shape == img.shape[:2]
    assert LearnedCracks.from_yaml(out / "cracks-unet.yaml").probability(img).shape == img.shape[:2]
    assert result.model_bytes == (out / "cracks-unet.onnx").stat().st_size
    assert "F1" in result.text() and result.to_json()["n_train"] == 2


def test_missing_images_are_named(tmp_path: Path) -> None:
    data = _folder(tmp_path / "data", ["001"])
    cfg = _cfg(train_names=("001",), select_names=("031",))
    with pytest.raises(InputError, match="selection images 031"):
        run_train_cracks(data, tmp_path / "model", config=cfg)
    assert not (tmp_path / "model").exists()


def test_overlapping_sets_are_refused(tmp_path: Path) -> None:
    data = _folder(tmp_path / "data", ["001", "002"])
    cfg = _cfg(train_names=("001", "002"), select_names=("002",))
    with pytest.raises(InputError, match="both the training and the selection"):
        run_train_cracks(data, tmp_path / "model", config=cfg)
