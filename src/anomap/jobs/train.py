"""``anomap train cracks``: the crack U-Net trained on a labelled CrackForest-style folder, selected
on held-out images and written as an ONNX model with its yaml.

1. read the training and selection images and their labels (io.crackforest)
2. train and select (detect/learned/train.py: augmented crops, AdamW, best F1 at 2 px)
3. export to ONNX and measure it with ONNX Runtime as inspection runs it (the same figures)
4. write, all or nothing: ``cracks-unet.onnx``, ``cracks-unet.yaml`` (the generic ONNX runner's
   spec, with the selected threshold), ``cracks-unet.train.json`` (command, seed, data digests,
   per-evaluation figures, time) and ``config.resolved.yaml``

    result = run_train_cracks(Path("crackforest"), Path("model"), config=TrainCracksConfig())
"""

from __future__ import annotations

import hashlib
import json
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from anomap import __version__
from anomap.detect.learned.config import TrainCracksConfig
from anomap.detect.learned.segmenter import LearnedCracks
from anomap.detect.learned.train import (
    MEAN,
    SCALE,
    STD,
    Evaluation,
    Pair,
    onnx_bytes,
    train_cracks,
)
from anomap.detect.metrics import PixelCounts, pixel_counts, sum_counts
from anomap.detect.onnx import OnnxModelSpec
from anomap.errors import InputError
from anomap.io.atomic import staged_output_dir
from anomap.io.crackforest import read_sample, sample_names
from anomap.io.yamlfile import save_yaml

STEM = "cracks-unet"
Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class TrainResult:
    """What ``anomap train cracks`` made and how good it is on the selection images."""

    out: Path
    model_path: Path
    n_train: int
    n_select: int
    n_parameters: int
    model_bytes: int
    seconds: float
    best: Evaluation
    onnx_counts: PixelCounts
    """Pooled counts of the exported model's probability maps (ONNX Runtime) on the selection
    images at the selected threshold: the check that the export gives the PyTorch selection
    figure. ``--detect cracks`` also drops small and shallow parts; bench/bench_cracks.py
    measures that whole step."""
    ms_per_image: float
    """The network alone (ONNX Runtime, one thread), mean over the selection images."""

    def text(self) -> str:
        c = self.onnx_counts
        return (
            f"trained on {self.n_train} images, selected on {self.n_select} "
            f"(step {self.best.step}, threshold {self.best.threshold:.2f}) in "
            f"{self.seconds / 60:.1f} min\n"
            f"selection images at 2 px: precision {c.precision:.3f}, recall {c.recall:.3f}, "
            f"F1 {c.f1:.3f} ({self.ms_per_image:.0f} ms per image on one core)\n"
            f"model: {self.model_path} ({self.model_bytes / 1e6:.1f} MB, "
            f"{self.n_parameters:,} parameters)"
        )

    def to_json(self) -> dict[str, Any]:
        c = self.onnx_counts
        return {
            "out": str(self.out),
            "model": str(self.model_path),
            "n_train": self.n_train,
            "n_select": self.n_select,
            "n_parameters": self.n_parameters,
            "model_bytes": self.model_bytes,
            "seconds": round(self.seconds, 1),
            "selected": asdict(self.best),
            "onnx": {"precision": c.precision, "recall": c.recall, "f1": c.f1},
            "ms_per_image": round(self.ms_per_image, 1),
        }


def _read(root: Path, names: Sequence[str], *, what: str) -> tuple[list[Pair], dict[str, str]]:
    """The (image, mask) pairs of ``names`` and the sha256 of each image and label file."""
    have = set(sample_names(root))
    missing = [n for n in names if n not in have]
    if missing:
        msg = (
            f"{root}: the {what} images {', '.join(missing[:5])}"
            f"{' ...' if len(missing) > 5 else ''} have no image/<name>.jpg with seg/<name>.seg; "
            f"the folder has {len(have)} labelled images"
        )
        raise InputError(msg)
    pairs: list[Pair] = []
    digests: dict[str, str] = {}
    for name in names:
        sample = read_sample(root, name)
        pairs.append((sample.image_rgb, sample.crack))
        for sub, ext in (("image", "jpg"), ("seg", "seg")):
            path = root / sub / f"{name}.{ext}"
            digests[f"{sub}/{name}.{ext}"] = hashlib.sha256(path.read_bytes()).hexdigest()
    return pairs, digests


def model_spec(threshold: float) -> OnnxModelSpec:
    """The yaml of an exported crack U-Net (detect/onnx.py's spec; ``stretch`` to 480 x 320 is
    what the generic runner does, detect/learned/segmenter.py runs it at the image's size)."""
    return OnnxModelSpec(
        model=Path(f"{STEM}.onnx"),
        output="semantic",
        class_names=("crack",),
        input_size=(480, 320),
        channels=3,
        layout="NCHW",
        color_order="RGB",
        resize="stretch",
        pad_value=0.0,
        scale=SCALE,
        mean=(MEAN,),
        std=(STD,),
        score_threshold=threshold,
        semantic_activation="sigmoid",
        threads=1,
    )


def _measure(
    model: LearnedCracks, pairs: Sequence[Pair], *, tolerance_px: float
) -> tuple[PixelCounts, float]:
    counts, seconds = [], 0.0
    for image, mask in pairs:
        t0 = time.perf_counter()
        prob = model.probability(image)
        seconds += time.perf_counter() - t0
        counts.append(pixel_counts(prob >= model.threshold, mask, tolerance_px=tolerance_px))
    return sum_counts(counts), 1000.0 * seconds / max(len(pairs), 1)


def run_train_cracks(
    data: Path,
    out: Path,
    *,
    config: TrainCracksConfig,
    command: str = "anomap train cracks",
    progress: Progress | None = None,
) -> TrainResult:
    """Train, select, export and write the crack model (module docstring)."""
    train_pairs, train_digests = _read(data, config.train_names, what="training")
    select_pairs, select_digests = _read(data, config.select_names, what="selection")
    overlap = sorted(set(config.train_names) & set(config.select_names))
    if overlap:
        msg = f"images {', '.join(overlap[:5])} are in both the training and the selection set"
        raise InputError(msg)
    trained = train_cracks(train_pairs, select_pairs, config=config, progress=progress)
    blob = onnx_bytes(trained.model)
    spec = model_spec(trained.best.threshold)
    with staged_output_dir(out) as staging:
        (staging / f"{STEM}.onnx").write_bytes(blob)
        spec_data = spec.model_dump(mode="json", exclude_defaults=False)
        save_yaml(
            staging / f"{STEM}.yaml",
            spec_data,
            header=f"# {command}: a crack U-Net (anomap {__version__}); see {STEM}.train.json",
        )
        onnx_model = LearnedCracks(spec, staging / f"{STEM}.onnx", min_size_px=1)
        counts, ms = _measure(onnx_model, select_pairs, tolerance_px=config.tolerance_px)
        record = {
            "command": command,
            "anomap": __version__,
            "seed": config.seed,
            "config": config.model_dump(mode="json"),
            "python": platform.python_version(),
            "torch": _torch_version(),
            "seconds": round(trained.seconds, 1),
            "n_parameters": trained.n_parameters,
            "selected": asdict(trained.best),
            "onnx_on_selection": {
                "precision": counts.precision,
                "recall": counts.recall,
                "f1": counts.f1,
                "ms_per_image_one_thread": round(ms, 1),
            },
            "history": [asdict(e) for e in trained.history],
            "data": {"train": train_digests, "select": select_digests},
        }
        (staging / f"{STEM}.train.json").write_text(json.dumps(record, indent=1) + "\n")
        save_yaml(
            staging / "config.resolved.yaml",
            config.model_dump(mode="json"),
            header=f"# {command}: the configuration this training ran with, defaults filled in",
        )
    return TrainResult(
        out=out,
        model_path=out / f"{STEM}.onnx",
        n_train=len(train_pairs),
        n_select=len(select_pairs),
        n_parameters=trained.n_parameters,
        model_bytes=len(blob),
        seconds=trained.seconds,
        best=trained.best,
        onnx_counts=counts,
        ms_per_image=ms,
    )


def _torch_version() -> str:
    import torch

    return str(torch.__version__)


__all__ = ["STEM", "TrainResult", "model_spec", "run_train_cracks"]
