"""2D segmenters behind one small interface, and the record they return.

    seg = create_segmenter("onnx", model_yaml="models/spalls.yaml")
    result = seg(image_rgb)          # SegmentationResult, the size of the image
    result.class_id                  # (H, W) int32, 0 = background

Every source of per-pixel labels (a user's ONNX model, a hand-written detector, masks imported
from PNG / COCO / YOLO files by ``anomap.io.masks``) yields a :class:`SegmentationResult`, so the
labeling stage has one thing to fuse. Charron et al. Sec. 3.2.2: "The only requirement for the
labeling is that pixels be labeled on the image to quantify some class type", whatever made the
labels (DIS-YOLO, SAM with a person's prompts, ...).

The registry (:data:`SEGMENTERS`) is an explicit dict of lazy factories, no plugin discovery:
``onnx`` (a user's model, detect/onnx.py), ``cracks`` (the learned crack U-Net,
detect/learned/; ``method="classical"``: the ridge detector) and the classical ``spalls``
detector for RGB, and ``thermal_defects`` / ``thermal_spots`` for °C images; a model's
ONNX session is made when its factory is called. :func:`segmenter_detector` and
:func:`mask_detector` turn a segmenter or imported masks into ``label_stream``'s ``detector``.

Class ids: ``class_names[c]`` is the name of class id ``c``; id 0 is always ``"background"``.
Sources that list only object classes (a model's yaml, YOLO ``names``, COCO categories) give them
ids 1, 2, ... in their order.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from anomap.core.records import ImageRecord
from anomap.core.segmentation import BACKGROUND, IntImage, MaskWindow, SegmentationResult
from anomap.detect import thermal
from anomap.detect.cracks import detect_cracks
from anomap.detect.learned.segmenter import BUILTIN_CRACK_MODEL, LearnedCracks
from anomap.detect.onnx import OnnxSegmenter
from anomap.detect.spalls import segment_spalls
from anomap.errors import InputError

#: Re-exported: the record every segmenter returns lives in core (io.masks makes it too).
__all__ = [
    "BACKGROUND",
    "SEGMENTERS",
    "IntImage",
    "MaskWindow",
    "SegmentationResult",
    "Segmenter",
    "create_segmenter",
    "mask_detector",
    "record_image",
    "segmenter_detector",
]


@runtime_checkable
class Segmenter(Protocol):
    """A 2D segmenter: an image -> a :class:`SegmentationResult` of the same size.

    name: what it is called in logs and reports. class_names: its class ids' names (id 0
    "background"). image: (H, W, 3) uint8 RGB for colour models, (H, W) for single-channel
    ones (thermal °C, grey); what each segmenter takes is in its docstring.
    """

    @property
    def name(self) -> str: ...

    @property
    def class_names(self) -> tuple[str, ...]: ...

    def __call__(self, image: NDArray[Any]) -> SegmentationResult: ...


@dataclass(frozen=True, slots=True)
class FunctionSegmenter:
    """A :class:`Segmenter` from a function ``image -> SegmentationResult`` (the built-ins)."""

    name: str
    class_names: tuple[str, ...]
    run: Callable[[NDArray[Any]], SegmentationResult]

    def __call__(self, image: NDArray[Any]) -> SegmentationResult:
        return self.run(image)


def components_result(
    labels: ArrayLike, class_name: str, scores: ArrayLike | None = None
) -> SegmentationResult:
    """(H, W) connected-component labels (0 none) of one class -> instances 1..K of it;
    ``scores`` (L,): the confidence of label l + 1 (None: 1 each)."""
    lab = np.asarray(labels)
    ids, inv = np.unique(lab, return_inverse=True)
    inst = inv.reshape(lab.shape).astype(np.int32)
    if ids.size and ids[0] != 0:
        inst += 1
    k = int(inst.max()) if inst.size else 0
    conf = np.ones(k, np.float32)
    if scores is not None and k:
        per_label = np.asarray(scores, dtype=np.float32)
        conf = per_label[ids[ids > 0] - 1]
    return SegmentationResult((inst > 0).astype(np.int32), inst, conf, (BACKGROUND, class_name))


def _onnx(*, model_yaml: str | Path | None = None, name: str | None = None) -> Segmenter:
    if model_yaml is None:
        msg = "the onnx segmenter needs model_yaml=<the model's yaml> (docs/models-and-masks.md)"
        raise InputError(msg)
    return OnnxSegmenter.from_yaml(model_yaml, name=name)


def _cracks(
    *,
    method: Literal["learned", "classical"] = "learned",
    model_yaml: str | Path | None = None,
    threshold: float | None = None,
    min_size_px: int = 40,
    widen_px: int = 0,
    **options: Any,
) -> Segmenter:
    """Cracks on (H, W, 3) RGB. ``learned`` (default): the crack U-Net of ``model_yaml`` (None:
    the built-in one, detect/learned/segmenter.py) with its threshold and ``min_size_px``;
    ``classical``: detect/cracks.py's ridge detector with ``options`` (detect_cracks').
    ``widen_px``: each crack's pixels grown by this many (a disk), for labelling a map whose
    points lie farther apart than a hairline crack is wide (jobs/inspect.py)."""
    if method == "classical":

        def classical(image: NDArray[Any]) -> SegmentationResult:
            labels = _widened(detect_cracks(image, **options).labels, widen_px)
            return components_result(labels, "crack")

        return FunctionSegmenter("cracks", (BACKGROUND, "crack"), classical)
    if options:
        msg = f"the learned crack model takes no {', '.join(sorted(options))}; use method=classical"
        raise InputError(msg)
    model = LearnedCracks.from_yaml(
        model_yaml or BUILTIN_CRACK_MODEL, threshold=threshold, min_size_px=min_size_px
    )

    def learned(image: NDArray[Any]) -> SegmentationResult:
        found = model(image)
        scores = [c.score for c in found.components]
        return components_result(_widened(found.labels, widen_px), "crack", scores)

    return FunctionSegmenter("cracks", (BACKGROUND, "crack"), learned)


def _widened(labels: NDArray[Any], widen_px: int) -> NDArray[Any]:
    """(H, W) component labels grown by ``widen_px`` into the background (a grey dilation by a
    disk: where two grow into one pixel the larger label takes it)."""
    if widen_px <= 0 or not np.any(labels):
        return labels
    import cv2

    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * widen_px + 1, 2 * widen_px + 1))
    grown = np.asarray(cv2.dilate(labels.astype(np.float32), disk), dtype=np.int32)
    return np.where(labels > 0, labels, grown).astype(np.int32)


def _spalls(**options: Any) -> Segmenter:
    """Spall / discolouration detector (detect/spalls.py) on RGB; options: segment_spalls'."""

    def run(image: NDArray[Any]) -> SegmentationResult:
        return components_result(segment_spalls(image, **options).labels, "spall")

    return FunctionSegmenter("spalls", (BACKGROUND, "spall"), run)


def _thermal(method: Literal["defects", "spots"], options: dict[str, Any]) -> Segmenter:
    """Thermal defects (IR-SfM) or hot/cold spots (detect/thermal.py) on (H, W) °C images;
    each defect one instance of class ``hot`` (1) or ``cold`` (2)."""
    find = thermal.segment_thermal_defects if method == "defects" else thermal.hot_cold_spots
    names = (BACKGROUND, "hot", "cold")

    def run(image: NDArray[Any]) -> SegmentationResult:
        t = np.asarray(image, dtype=np.float64)
        h, w = t.shape[:2]
        defects = find(t, **options)
        return SegmentationResult.from_instances(
            [thermal.defects_mask([d], (h, w)) for d in defects],
            [1 if d.kind == "hot" else 2 for d in defects],
            height=h,
            width=w,
            class_names=names,
        )

    return FunctionSegmenter(f"thermal_{method}", names, run)


def _thermal_defects(**options: Any) -> Segmenter:
    return _thermal("defects", options)


def _thermal_spots(**options: Any) -> Segmenter:
    return _thermal("spots", options)


#: Every segmenter by name, as lazy factories ``(**options) -> Segmenter``; a factory imports
#: its module when called. Options go to the detector function (its keyword arguments).
SEGMENTERS: dict[str, Callable[..., Segmenter]] = {
    "onnx": _onnx,  # model_yaml=...: a user's ONNX model (detect/onnx.py)
    "cracks": _cracks,  # RGB, class crack (detect/learned; method=classical: detect/cracks.py)
    "spalls": _spalls,  # RGB, class spall (detect/spalls.py: segment_spalls)
    "thermal_defects": _thermal_defects,  # °C, hot / cold (thermal.segment_thermal_defects)
    "thermal_spots": _thermal_spots,  # °C, hot / cold (thermal.hot_cold_spots)
}


def create_segmenter(name: str, **options: Any) -> Segmenter:
    """The segmenter ``name`` of :data:`SEGMENTERS`, built with ``options``.

    ``create_segmenter("onnx", model_yaml=path)``. Raises InputError for an unknown name.
    """
    factory = SEGMENTERS.get(name)
    if factory is None:
        msg = f"no segmenter {name!r}; known: {', '.join(sorted(SEGMENTERS))}"
        raise InputError(msg)
    return factory(**options)


# ----------------------------------------------------------------------------------------------
# adapters to labeling.stream's detector: ImageRecord -> (H, W) ids (or None: not labelled)


def record_image(record: ImageRecord) -> NDArray[Any]:
    """The pixels of an image record as a segmenter takes them: colour as RGB (H, W, 3)."""
    px = np.asarray(record.pixels)
    enc = record.encoding.lower()
    if px.ndim == 3 and px.shape[2] >= 3:
        rgb = px[:, :, :3]
        return np.ascontiguousarray(rgb[:, :, ::-1] if enc.startswith("bgr") else rgb)
    return px


def segmenter_detector(
    segmenter: Segmenter,
    *,
    kind: Literal["class", "instance"] = "class",
    image_of: Callable[[ImageRecord], NDArray[Any]] = record_image,
) -> Callable[[ImageRecord], IntImage]:
    """``label_stream``'s ``detector=`` from a segmenter: every image is segmented."""

    def detect(record: ImageRecord) -> IntImage:
        return segmenter(image_of(record)).labels(kind)

    return detect


def mask_detector(
    masks_by_stamp: Mapping[int, SegmentationResult],
    *,
    kind: Literal["class", "instance"] = "class",
    max_offset_ns: int = 0,
) -> Callable[[ImageRecord], IntImage | None]:
    """``detector=`` from imported masks keyed by image stamp (ns).

    An image gets the mask of the nearest stamp within ``max_offset_ns``; an image without one
    gives None: it was not labelled, which is no evidence (an all-background mask would be
    negative evidence for every point it sees).
    """
    stamps = np.array(sorted(masks_by_stamp), dtype=np.int64)

    def detect(record: ImageRecord) -> IntImage | None:
        if stamps.size == 0:
            return None
        t = int(record.stamp_ns)
        i = int(np.searchsorted(stamps, t))
        near = [j for j in (i - 1, i) if 0 <= j < stamps.size]
        j = min(near, key=lambda j: abs(int(stamps[j]) - t))
        if abs(int(stamps[j]) - t) > max_offset_ns:
            return None
        result = masks_by_stamp[int(stamps[j])]
        if (result.height, result.width) != (record.height, record.width):
            msg = (
                f"the mask for the image at stamp {t} is {result.width}x{result.height}, the "
                f"image {record.width}x{record.height}; masks must be at the image's resolution"
            )
            raise InputError(msg)
        return result.labels(kind)

    return detect
