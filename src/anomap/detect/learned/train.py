"""Training of the crack U-Net on labelled images, model selection, and its ONNX export.

    trained = train_cracks(train_pairs, select_pairs, config=TrainCracksConfig())
    model_onnx = onnx_bytes(trained.model)

The recipe (settings and why: :class:`~anomap.detect.learned.config.TrainCracksConfig`):

1. random crops of the training images, augmented (:mod:`anomap.detect.learned.augment`);
2. AdamW with a one-cycle schedule on BCE (crack pixels weighted) + soft Dice;
3. every ``eval_every`` steps, the probability maps of the whole selection images and the
   pixel F1 at the tolerance for each threshold; the best step and threshold are kept
   (CrackForest's held-out images, as issue #17 asks: the figure quoted is of that selection).

Everything is seeded and single-process, so a run is repeatable for the same threads.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch.nn import functional

from anomap.detect.learned.augment import AugmentSettings, augment_sample
from anomap.detect.learned.config import TrainCracksConfig
from anomap.detect.learned.segmenter import PAD_STRIDE, pad_to_stride
from anomap.detect.learned.unet import UNet
from anomap.detect.metrics import PixelCounts, pixel_counts, sum_counts, threshold_scores

#: Input = (pixel / 255 - MEAN) / STD, the same for all three channels (written into the yaml).
SCALE = 1.0 / 255.0
MEAN = 0.5
STD = 0.25

Pair = tuple[NDArray[np.uint8], NDArray[np.bool_]]
Progress = Callable[[int, int, str], None]
"""(step, steps, message): called after every step; the message is empty but after an
evaluation."""


@dataclass(frozen=True)
class Evaluation:
    """The selection images' figures after ``step`` optimiser steps, at the best threshold."""

    step: int
    threshold: float
    precision: float
    recall: float
    f1: float
    loss: float
    """Mean training loss over the steps since the previous evaluation."""


@dataclass(frozen=True)
class TrainedCracks:
    """The selected network and how it was reached."""

    model: Any
    """The torch ``UNet`` (eval mode) with the best evaluation's weights."""
    best: Evaluation
    history: tuple[Evaluation, ...]
    seconds: float
    n_parameters: int


def normalise(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    """(H, W, 3) uint8 RGB -> (3, H, W) float32 network input."""
    x = (image.astype(np.float32) * SCALE - MEAN) / STD
    return np.ascontiguousarray(x.transpose(2, 0, 1))


def predict_probability(model: Any, image: NDArray[np.uint8]) -> NDArray[np.float32]:
    """(H, W) float32 crack probability of a (H, W, 3) uint8 RGB image (torch, for training)."""
    h, w = image.shape[:2]
    padded = pad_to_stride(image, PAD_STRIDE)
    with torch.no_grad():
        x = torch.from_numpy(normalise(padded))[None]
        logits = model(x.contiguous(memory_format=torch.channels_last))
    prob = torch.sigmoid(logits)[0, 0].numpy()[:h, :w]
    return np.asarray(prob, dtype=np.float32)


def best_threshold(
    probabilities: Sequence[NDArray[np.float32]],
    masks: Sequence[NDArray[np.bool_]],
    *,
    thresholds: Sequence[float],
    tolerance_px: float,
) -> tuple[float, PixelCounts]:
    """The threshold of ``thresholds`` with the best pooled F1 over the images (the ODS of the
    crack literature, anomap.detect.metrics.threshold_scores) and its pooled counts."""
    scores = threshold_scores(
        probabilities, masks, thresholds=thresholds, tolerance_px=tolerance_px
    )
    t = scores.ods_threshold
    counts = sum_counts(
        pixel_counts(p >= t, m, tolerance_px=tolerance_px)
        for p, m in zip(probabilities, masks, strict=True)
    )
    return float(t), counts


def _loss(logits: Any, target: Any, *, positive_weight: float, dice_weight: float) -> Any:
    weight = torch.where(target > 0.5, positive_weight, 1.0)
    bce = functional.binary_cross_entropy_with_logits(logits, target, weight=weight)
    prob = torch.sigmoid(logits)
    inter = (prob * target).sum(dim=(1, 2, 3))
    dice = 1.0 - (2.0 * inter + 1.0) / (prob.sum(dim=(1, 2, 3)) + target.sum(dim=(1, 2, 3)) + 1.0)
    return bce + dice_weight * dice.mean()


def _batch(
    pairs: Sequence[Pair], *, rng: np.random.Generator, size: int, settings: AugmentSettings
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    images, masks = [], []
    for k in rng.integers(len(pairs), size=size):
        img, m = augment_sample(pairs[int(k)][0], pairs[int(k)][1], rng=rng, settings=settings)
        images.append(normalise(img))
        masks.append(m[None].astype(np.float32))
    return np.stack(images), np.stack(masks)


def evaluate(
    model: Any, pairs: Sequence[Pair], *, config: TrainCracksConfig, step: int, loss: float
) -> Evaluation:
    """The selection figures of ``model`` (eval mode) on ``pairs``."""
    probs = [predict_probability(model, img) for img, _ in pairs]
    t, counts = best_threshold(
        probs,
        [m for _, m in pairs],
        thresholds=config.thresholds,
        tolerance_px=config.tolerance_px,
    )
    return Evaluation(step, t, counts.precision, counts.recall, counts.f1, loss)


def train_cracks(
    train_pairs: Sequence[Pair],
    select_pairs: Sequence[Pair],
    *,
    config: TrainCracksConfig,
    progress: Progress | None = None,
) -> TrainedCracks:
    """Train the U-Net on ``train_pairs`` ((H, W, 3) uint8 RGB, (H, W) bool crack mask) and
    keep the weights and threshold of the best evaluation on ``select_pairs`` (module docs)."""
    import copy

    if not train_pairs or not select_pairs:
        msg = "training needs at least one training and one selection image"
        raise ValueError(msg)
    t0 = time.perf_counter()
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    rng = np.random.default_rng(config.seed)
    settings = AugmentSettings(crop_px=config.crop_px, scale=config.scale)
    # channels-last: oneDNN's convolutions run 2x faster on the CPU in that layout
    model = UNet(config.widths)
    model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # untyped in torch
    n_params = int(sum(p.numel() for p in model.parameters()))
    opt = torch.optim.AdamW(
        model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=config.learning_rate, total_steps=config.steps, pct_start=0.1
    )
    history: list[Evaluation] = []
    best: Evaluation | None = None
    best_state: dict[str, Any] | None = None
    running: list[float] = []
    for step in range(1, config.steps + 1):
        model.train()
        x, y = _batch(train_pairs, rng=rng, size=config.batch_size, settings=settings)
        loss = _loss(
            model(torch.from_numpy(x).contiguous(memory_format=torch.channels_last)),
            torch.from_numpy(y),
            positive_weight=config.positive_weight,
            dice_weight=config.dice_weight,
        )
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        running.append(float(loss.detach()))
        if step % config.eval_every == 0 or step == config.steps:
            model.eval()
            ev = evaluate(
                model, select_pairs, config=config, step=step, loss=float(np.mean(running))
            )
            running.clear()
            history.append(ev)
            if best is None or ev.f1 > best.f1:
                best, best_state = ev, copy.deepcopy(model.state_dict())
            if progress is not None:
                progress(
                    step,
                    config.steps,
                    f"step {step}: loss {ev.loss:.3f}, selection F1 {ev.f1:.3f} "
                    f"(P {ev.precision:.3f} R {ev.recall:.3f} at {ev.threshold:.2f})",
                )
        elif progress is not None:
            progress(step, config.steps, "")
    assert best is not None and best_state is not None  # steps >= 1 evaluates at least once
    model.load_state_dict(best_state)
    model.eval()
    return TrainedCracks(model, best, tuple(history), time.perf_counter() - t0, n_params)


def onnx_bytes(model: Any, *, opset: int = 17) -> bytes:
    """The model as ONNX: input ``image`` (1, 3, H, W) float32 normalised as :func:`normalise`
    (H, W any multiples of the stride), output ``logits`` (1, 1, H, W)."""
    import tempfile
    import warnings

    stride = 2 ** (len(model.widths) - 1)
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        # the TorchScript exporter (no onnxscript needed) warns that it is the legacy one
        warnings.simplefilter("ignore")
        torch.onnx.export(
            model,
            (torch.zeros(1, 3, 2 * stride, 3 * stride),),
            Path(tmp) / "model.onnx",
            dynamo=False,
            input_names=["image"],
            output_names=["logits"],
            opset_version=opset,
            dynamic_axes={"image": {2: "height", 3: "width"}, "logits": {2: "height", 3: "width"}},
        )
        return (Path(tmp) / "model.onnx").read_bytes()


__all__ = [
    "MEAN",
    "SCALE",
    "STD",
    "Evaluation",
    "TrainedCracks",
    "best_threshold",
    "evaluate",
    "normalise",
    "onnx_bytes",
    "predict_probability",
    "train_cracks",
]
