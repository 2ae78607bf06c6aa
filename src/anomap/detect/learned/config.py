"""Settings of ``anomap train cracks`` (:func:`anomap.detect.learned.train.train_cracks`).

Issue #17 fixes the frame: CrackForest 001-030 to train on, 031-059 to select the model (and its
threshold) on, PyTorch on the CPU, seeded, at most 20 min on 2 cores, a model of at most 5 MB
that runs a 480 x 320 image in at most 50 ms on one core. The rest is ours and says why.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from anomap.config.base import StageModel

PositiveFloat = Annotated[float, Field(gt=0)]
PositiveInt = Annotated[int, Field(gt=0)]
Unit = Annotated[float, Field(ge=0, le=1)]


class TrainCracksConfig(StageModel):
    """How the crack U-Net is trained and selected."""

    seed: int = 17
    """Seeds NumPy's augmentation stream and PyTorch's initialisation and batch order; with
    the same threads, the same data and this seed the same model comes out."""
    widths: tuple[PositiveInt, ...] = (8, 16, 32, 64, 128)
    """Channels per U-Net level (detect/learned/unet.py): 0.49 M parameters, 2 MB as ONNX,
    about 35 ms per 480 x 320 image on one core (the issue's budget is 50 ms and 5 MB)."""
    steps: PositiveInt = 6000
    """Optimiser steps. Ours: about 13 min on 2 idle cores at batch 8 of 144 px crops (0.13 s a
    step); 3000 steps with the distractors reached F1 0.865 on 031-059, still rising."""
    batch_size: PositiveInt = 8
    """Crops per step."""
    crop_px: PositiveInt = 144
    """Side of a training crop, px (a multiple of 16): 45 % of a CrackForest image's short
    side before the zoom, so a crop holds a crack and the road beside it."""
    learning_rate: PositiveFloat = 3e-3
    """Peak AdamW learning rate of the one-cycle schedule (Smith and Topin 2019)."""
    weight_decay: Annotated[float, Field(ge=0)] = 1e-4
    """AdamW weight decay."""
    dice_weight: Annotated[float, Field(ge=0)] = 1.0
    """Loss = BCE + this x soft Dice: Dice balances the 2-3 % of crack pixels against the road
    that plain BCE lets win (Milletari et al. 2016)."""
    positive_weight: PositiveFloat = 2.0
    """BCE weight of crack pixels, for the same imbalance."""
    eval_every: PositiveInt = 250
    """Steps between evaluations on the selection images; the best one is kept."""
    tolerance_px: Annotated[float, Field(ge=0)] = 2.0
    """Pixel tolerance of the selection F1 (Shi et al. 2016; anomap.detect.metrics)."""
    thresholds: tuple[Unit, ...] = tuple(round(0.01 * k, 2) for k in range(2, 99))
    """Probability thresholds tried at each evaluation (0.02-0.98); the best (the ODS one) is
    written into the model's yaml."""
    min_size_px: PositiveInt = 40
    """Connected parts of the thresholded map with fewer pixels are dropped (ours: specks of
    texture; a 20 px crack at 2 px width still passes)."""
    scale: tuple[PositiveFloat, PositiveFloat] = (0.6, 1.7)
    """Zoom range of the crops (log-uniform): crack widths of 1-15 px at the camera for
    CrackForest's 2-10 px; wider ranges cost held-out F1 at the images' own scale."""
    threads: PositiveInt = 2
    """PyTorch threads (this project's machines have 2 cores)."""
    train_names: tuple[str, ...] = tuple(f"{k:03d}" for k in range(1, 31))
    """Images trained on (issue #17: CrackForest 001-030)."""
    select_names: tuple[str, ...] = tuple(f"{k:03d}" for k in range(31, 60))
    """Images the model and its threshold are selected on (031-059)."""

    @model_validator(mode="after")
    def _check(self) -> TrainCracksConfig:
        stride = 2 ** (len(self.widths) - 1)
        if self.crop_px % stride:
            levels = len(self.widths)
            msg = f"crop_px ({self.crop_px}) must be a multiple of {stride} for {levels} levels"
            raise ValueError(msg)
        if not self.thresholds:
            msg = "thresholds needs at least one value"
            raise ValueError(msg)
        return self
