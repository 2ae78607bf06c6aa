"""The learned crack segmenter at inference: an ONNX U-Net run with ONNX Runtime at the image's
own resolution, its probability map, and cracks measured as the classical detector measures them.

    cracks = LearnedCracks.from_yaml(BUILTIN_CRACK_MODEL)
    prob = cracks.probability(image_rgb)       # (H, W) float32 in [0, 1]
    result = cracks(image_rgb)                 # CrackResult: mask, labels, components, scores

The yaml is the one of :class:`~anomap.detect.onnx.OnnxModelSpec` (``anomap inspect --model``
runs the same file through the generic ONNX runner, stretched to its ``input_size``); here the
image is not resized but reflected out to a multiple of the network's stride, so a crack keeps
its width in pixels whatever the camera. The yaml's ``score_threshold`` is the threshold model
selection chose. The built-in model (``detect/models/cracks-unet.*``) was made by
``anomap train cracks``; its ``.train.json`` says with what command, seed and data.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.detect.cracks import (
    CrackResult,
    flatten_illumination,
    measure_cracks,
    remove_small_components,
    to_grey,
)
from anomap.detect.onnx import OnnxModelSpec, load_model_spec
from anomap.errors import FormatError, InputError

#: Images are reflected out to multiples of this: any U-Net of up to six levels fits, and training
#: (detect/learned/train.py) pads the same way, so both see the same borders.
PAD_STRIDE = 32

#: The model anomap ships (trained by ``anomap train cracks``; see its .train.json).
BUILTIN_CRACK_MODEL = Path(__file__).resolve().parents[1] / "models" / "cracks-unet.yaml"


def threshold_cracks(
    probability: NDArray[np.floating[Any]], *, threshold: float, min_size_px: int
) -> tuple[NDArray[np.bool_], NDArray[np.int32], NDArray[np.float32]]:
    """Crack mask (H, W) bool, component labels (H, W) int32 (8-connected, 1..K) and per-crack
    score (K,) float32 (the mean probability over the crack's pixels) from an (H, W) probability
    map; parts with fewer than ``min_size_px`` pixels are dropped."""
    from scipy import ndimage as ndi

    p = np.asarray(probability, dtype=np.float32)
    mask = remove_small_components(p >= threshold, min_size_px=min_size_px, connectivity=8)
    labels, k = ndi.label(mask, structure=np.ones((3, 3), dtype=bool))
    if k == 0:
        return mask, labels.astype(np.int32), np.zeros(0, np.float32)
    scores = ndi.mean(p, labels=labels, index=np.arange(1, k + 1))
    return mask, labels.astype(np.int32), np.asarray(scores, dtype=np.float32)


def pad_to_stride(image: NDArray[Any], stride: int = 32) -> NDArray[Any]:
    """The (H', W', ...) image reflected out to multiples of ``stride`` (edge-repeated where it
    is too small to reflect); crop a result back with ``[:H, :W]``."""
    h, w = image.shape[:2]
    ph, pw = (-h) % stride, (-w) % stride
    if ph == 0 and pw == 0:
        return image
    pad = [(0, ph), (0, pw)] + [(0, 0)] * (image.ndim - 2)
    if min(h, w) > max(ph, pw):
        return np.pad(image, pad, mode="reflect")
    return np.pad(image, pad, mode="edge")


def line_depth(
    image: NDArray[Any], labels: NDArray[np.int32], *, window_px: int
) -> NDArray[np.float32]:
    """(K,) float32: how much darker than its surroundings each crack 1..K of ``labels`` is:
    the mean over its pixels of ``d = 1 - grey / closing(grey)`` (a grey closing with a
    ``window_px`` disk fills lines narrower than the disk and leaves step edges as they are),
    less the median ``d`` of the ring ``window_px`` around it (texture and noise have a depth
    of their own).

    A crack is a line darker than the surface on both of its sides; the boundary of a panel, a
    machine or a shadow is a step, whose closing is itself (no depth above its ring's). The
    classical detector flattens by the same closing (detect/cracks.py); here it screens what a
    learned model that never saw indoor scenes takes for a crack."""
    import cv2
    from scipy import ndimage as ndi

    k = int(labels.max()) if labels.size else 0
    if k == 0:
        return np.zeros(0, np.float32)
    flat = flatten_illumination(to_grey(image), mode="closing", size_px=window_px)
    depth = 1.0 - flat
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (window_px | 1, window_px | 1))
    index = np.arange(1, k + 1)
    inside = np.asarray(ndi.mean(depth, labels=labels, index=index), dtype=np.float64)
    # each crack's ring: its label spread by the disk, where no crack is
    spread = np.asarray(cv2.dilate(labels.astype(np.float32), disk), dtype=np.int32)
    ring = np.where(labels == 0, spread, 0)
    around = np.asarray(ndi.median(depth, labels=ring, index=index), dtype=np.float64)
    around = np.nan_to_num(around, nan=0.0)  # a crack filling its window has no ring
    return (inside - around).astype(np.float32)


class LearnedCracks:
    """Cracks from an ONNX crack model (module docs). ``threshold``: None takes the yaml's
    ``score_threshold``; parts under ``min_size_px`` pixels are dropped, and so are cracks
    less than ``min_depth`` darker than their surroundings (:func:`line_depth` with a
    ``depth_window_px`` disk; 0 keeps all). ``threads``: ONNX Runtime's intra-op threads (None:
    the yaml's, else 1: the labeling stage already runs images on the cores)."""

    def __init__(
        self,
        spec: OnnxModelSpec,
        model_path: Path | str,
        *,
        threshold: float | None = None,
        min_size_px: int = 40,
        min_depth: float = 0.04,
        depth_window_px: int = 15,
        threads: int | None = None,
    ):
        import onnxruntime as ort

        if spec.output != "semantic" or len(spec.class_names) != 1 or spec.channels != 3:
            msg = (
                f"{model_path}: a crack model is a semantic model of one class on colour "
                f"images (output: semantic, class_names: [crack], channels: 3), not "
                f"{spec.output} of {list(spec.class_names)} on {spec.channels} channel(s)"
            )
            raise InputError(msg)
        options = ort.SessionOptions()
        options.log_severity_level = 3
        options.intra_op_num_threads = threads or spec.threads or 1
        try:
            self._session = ort.InferenceSession(
                str(model_path), sess_options=options, providers=["CPUExecutionProvider"]
            )
        except Exception as err:  # onnxruntime raises its own untyped exceptions
            msg = f"ONNX Runtime cannot load {model_path}: {str(err).splitlines()[0]}"
            raise FormatError(msg) from err
        self.spec = spec
        self.model_path = Path(model_path)
        self.threshold = spec.score_threshold if threshold is None else float(threshold)
        self.min_size_px = int(min_size_px)
        self.min_depth = float(min_depth)
        self.depth_window_px = int(depth_window_px)
        self._input = self._session.get_inputs()[0].name

    @classmethod
    def from_yaml(cls, path: Path | str = BUILTIN_CRACK_MODEL, **options: Any) -> LearnedCracks:
        """The segmenter of a crack model's yaml (default: the built-in model)."""
        spec, model_path = load_model_spec(path)
        return cls(spec, model_path, **options)

    def probability(self, image: NDArray[Any]) -> NDArray[np.float32]:
        """(H, W) float32 crack probability of an (H, W, 3) uint8 RGB (or (H, W) grey) image."""
        img = np.asarray(image)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        if img.ndim != 3 or img.shape[2] < 3 or 0 in img.shape[:2]:
            msg = f"the crack model takes colour images (H, W, 3), got shape {img.shape}"
            raise InputError(msg)
        img = img[:, :, :3]
        if self.spec.color_order == "BGR":
            img = img[:, :, ::-1]
        h, w = img.shape[:2]
        x = pad_to_stride(img.astype(np.float32), PAD_STRIDE)
        mean = np.asarray(self.spec.mean, dtype=np.float32)
        std = np.asarray(self.spec.std, dtype=np.float32)
        normed = np.asarray((x * np.float32(self.spec.scale) - mean) / std, dtype=np.float32)
        feed = np.ascontiguousarray(normed.transpose(2, 0, 1)[None])
        (logits,) = self._session.run(None, {self._input: feed})
        z = np.asarray(logits, dtype=np.float32).reshape(x.shape[:2])[:h, :w]
        return np.asarray(1.0 / (1.0 + np.exp(-z)), dtype=np.float32)

    def __call__(self, image: NDArray[Any]) -> CrackResult:
        """The cracks of one image, measured (:func:`anomap.detect.cracks.measure_cracks`); the
        result's ``response`` is the probability map, each component's ``score`` its mean."""
        prob = self.probability(image)
        mask, labels, _ = threshold_cracks(
            prob, threshold=self.threshold, min_size_px=self.min_size_px
        )
        if self.min_depth > 0 and mask.any():
            # step edges (panels, machines, shadows) are not lines darker than both sides
            deep = line_depth(image, labels, window_px=self.depth_window_px) >= self.min_depth
            mask = np.concatenate([[False], deep])[labels]
        skeleton, labels, comps = measure_cracks(mask, probability=prob)
        return CrackResult(
            mask=mask, skeleton=skeleton, labels=labels, response=prob, components=comps
        )


__all__ = [
    "BUILTIN_CRACK_MODEL",
    "PAD_STRIDE",
    "LearnedCracks",
    "line_depth",
    "pad_to_stride",
    "threshold_cracks",
]
