"""A user's own ONNX segmentation or detection model, run on the CPU with ONNX Runtime.

    seg = OnnxSegmenter.from_yaml("models/spalls.yaml")
    result = seg(image_rgb)        # SegmentationResult at the image's own size

The model is a file the user points to, described by a small yaml (:class:`OnnxModelSpec`,
docs/models-and-masks.md): the input (name, size, layout, colour order, normalisation), how the
image is fitted to it (letterbox or stretch) and what the outputs are:

- ``semantic``: per-class scores (1, C, h, w) (or (1, h, w, C)), logits or
  probabilities, at any resolution covering the input; or (1, h, w) integer class ids
  (0 background).
- ``instance_yolo``: YOLOv8/11-seg: predictions (1, 4 + nc + nm, N) with boxes (cx, cy, w, h in
  input pixels), class scores and nm mask coefficients, and prototypes (1, nm, mh, mw); a mask is
  ``sigmoid(coefficients @ prototypes)`` cropped to its box (Bolya et al. 2019, YOLACT).
- ``detection``: boxes, scores and classes (three outputs, or one (N, 6)
  ``x1 y1 x2 y2 score class``, or a YOLOv8 detection head (1, 4 + nc, N)); each box becomes a
  filled box mask.

Charron et al. Sec. 3.2.2 runs DIS-YOLO (instance segmentation) and SAM; any model exported to ONNX
in one of these shapes plugs in here. Nothing is downloaded: the model is a local file.

Model class k (0-based, as models count) is class id k + 1 here; id 0 is background.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from anomap.config.loading import load_model, read_yaml
from anomap.core.segmentation import BACKGROUND, MaskWindow, SegmentationResult
from anomap.errors import FormatError, InputError

FloatArray = NDArray[np.float32]

OutputKind = Literal["semantic", "instance_yolo", "detection"]


class OnnxModelSpec(BaseModel):
    """The yaml beside an ONNX model: what the model takes and what it gives."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, use_attribute_docstrings=True
    )

    model: Path
    """The .onnx file, relative to the yaml's folder (or absolute)."""
    output: OutputKind
    """What the outputs are: ``semantic``, ``instance_yolo`` or ``detection`` (module docs)."""
    class_names: Annotated[tuple[str, ...], Field(min_length=1)]
    """The model's object classes in its order, without background: model class k is id k+1.
    A semantic model with one more channel than names has a background channel 0."""
    input_size: tuple[Annotated[int, Field(gt=0)], Annotated[int, Field(gt=0)]]
    """(W, H) in pixels of the model's input; must agree with the model's static input dims."""
    input_name: str | None = None
    """The input tensor's name; None: the model's first input."""
    output_names: tuple[str, ...] | None = None
    """Outputs to use, in the order the output kind reads them (detection: boxes, scores,
    classes); None: the model's outputs in their order."""
    channels: Literal[1, 3] = 3
    """3: colour images; 1: single-channel images (grey, thermal °C)."""
    layout: Literal["NCHW", "NHWC"] = "NCHW"
    """Axis order of the input. PyTorch exports are NCHW. A semantic output's channel axis is
    the one whose size fits ``class_names`` (the input's layout where both fit)."""
    color_order: Literal["RGB", "BGR"] = "RGB"
    """Channel order the model was trained on (ultralytics exports: RGB; OpenCV-trained: BGR)."""
    resize: Literal["letterbox", "stretch"] = "letterbox"
    """``letterbox``: scale to fit keeping the aspect ratio, pad the rest (YOLO's
    preprocessing); ``stretch``: scale each axis to the input size (most semantic models)."""
    pad_value: float = 114.0
    """Letterbox padding in pixel units before normalisation (ultralytics pads with 114)."""
    scale: float = 1.0 / 255.0
    """Input = (pixel * scale - mean) / std. 1/255 for 8-bit images trained on [0, 1]; 1 (and
    mean 0, std 1) for models that take uint8 input."""
    mean: tuple[float, ...] = (0.0,)
    """Per channel (or one for all), after ``scale``; ImageNet: [0.485, 0.456, 0.406]."""
    std: tuple[float, ...] = (1.0,)
    """Per channel (or one for all); ImageNet: [0.229, 0.224, 0.225]."""
    score_threshold: Annotated[float, Field(ge=0, le=1)] = 0.25
    """Instances and boxes below this score are dropped (ultralytics' default conf 0.25); a
    semantic model without background channel labels a pixel only where its best class
    probability reaches it."""
    semantic_activation: Literal["softmax", "sigmoid", "none"] = "softmax"
    """How a semantic output becomes probabilities (``none``: it already is); used only where
    a probability is compared with ``score_threshold`` (no background channel)."""
    mask_threshold: Annotated[float, Field(gt=0, lt=1)] = 0.5
    """instance_yolo: a pixel belongs to an instance where sigmoid(mask) exceeds this."""
    nms_iou_threshold: Annotated[float, Field(gt=0, le=1)] | None = 0.7
    """Per-class non-maximum suppression of instances and boxes at this IoU (ultralytics'
    default iou 0.7); None: none (a model that already suppresses)."""
    max_detections: Annotated[int, Field(gt=0)] = 300
    """At most this many instances per image, best first (ultralytics' max_det 300)."""
    box_format: Literal["xyxy", "xywh", "cxcywh"] = "xyxy"
    """detection: how the four box numbers are laid out (YOLO heads are always cxcywh)."""
    boxes_normalized: bool = False
    """detection: boxes in [0, 1] of the input size instead of input pixels."""
    threads: Annotated[int, Field(gt=0)] | None = None
    """ONNX Runtime intra-op threads; None: its default."""

    @model_validator(mode="after")
    def _per_channel(self) -> OnnxModelSpec:
        for name in ("mean", "std"):
            v = getattr(self, name)
            if len(v) not in (1, self.channels):
                msg = f"{name} needs 1 or {self.channels} values (one per channel), got {len(v)}"
                raise ValueError(msg)
        if any(s == 0 for s in self.std):
            msg = "std must not be 0"
            raise ValueError(msg)
        return self

    @property
    def names_with_background(self) -> tuple[str, ...]:
        return (BACKGROUND, *self.class_names)


def load_model_spec(path: Path | str) -> tuple[OnnxModelSpec, Path]:
    """The spec of a model yaml and the model file's resolved path (InputError when missing)."""
    yaml_path = Path(path)
    spec = load_model(OnnxModelSpec, read_yaml(yaml_path), source=str(yaml_path), error=InputError)
    model_path = spec.model if spec.model.is_absolute() else yaml_path.parent / spec.model
    if not model_path.is_file():
        msg = (
            f"{yaml_path}: the model file {model_path} does not exist; 'model:' is relative to "
            "the yaml's folder"
        )
        raise InputError(msg)
    return spec, model_path.resolve()


@dataclass(frozen=True, slots=True)
class _Fit:
    """How an image of (width, height) sits in the model's input canvas."""

    width: int
    height: int
    sx: float
    sy: float
    left: int
    top: int
    inner_w: int
    inner_h: int

    def to_image(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """(..., 2) canvas pixel coordinates -> image pixel coordinates."""
        out = np.empty_like(xy)
        out[..., 0] = (xy[..., 0] - self.left) / self.sx
        out[..., 1] = (xy[..., 1] - self.top) / self.sy
        return out


def fit_image(
    width: int, height: int, *, input_size: tuple[int, int], mode: Literal["letterbox", "stretch"]
) -> _Fit:
    """Where an image goes in the (W, H) input: scale and offset of letterbox / stretch."""
    W, H = input_size
    if mode == "stretch":
        return _Fit(width, height, W / width, H / height, 0, 0, W, H)
    r = min(W / width, H / height)
    iw, ih = max(1, round(width * r)), max(1, round(height * r))
    left, top = (W - iw) // 2, (H - ih) // 2
    return _Fit(width, height, iw / width, ih / height, left, top, iw, ih)


def preprocess(image: NDArray[Any], spec: OnnxModelSpec) -> tuple[FloatArray, _Fit]:
    """The image as the model's (1, C, H, W) / (1, H, W, C) float32 input, and its fit."""
    import cv2

    img = np.asarray(image)
    if spec.channels == 3:
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        if img.ndim != 3 or img.shape[2] not in (3, 4):
            msg = f"the model takes colour images (H, W, 3), got shape {img.shape}"
            raise InputError(msg)
        img = img[:, :, :3]
        if spec.color_order == "BGR":
            img = img[:, :, ::-1]
    else:
        if img.ndim == 3 and img.shape[2] == 1:
            img = img[:, :, 0]
        if img.ndim != 2:
            msg = f"the model takes single-channel images (H, W), got shape {img.shape}"
            raise InputError(msg)
    h, w = img.shape[:2]
    if h == 0 or w == 0:
        msg = "the image is empty"
        raise InputError(msg)
    fit = fit_image(w, h, input_size=spec.input_size, mode=spec.resize)
    # NaN pixels (a thermogram's dead pixels) would spread through every convolution
    x = np.nan_to_num(np.asarray(img, dtype=np.float32), nan=spec.pad_value)
    if (fit.inner_w, fit.inner_h) != (w, h):
        resized = cv2.resize(x, (fit.inner_w, fit.inner_h), interpolation=cv2.INTER_LINEAR)
        x = np.asarray(resized, dtype=np.float32)
    if x.ndim == 2:
        x = x[:, :, None]
    W, H = spec.input_size
    padded: FloatArray = np.full((H, W, spec.channels), spec.pad_value, dtype=np.float32)
    padded[fit.top : fit.top + fit.inner_h, fit.left : fit.left + fit.inner_w] = x
    mean = np.asarray(spec.mean, dtype=np.float32)
    std = np.asarray(spec.std, dtype=np.float32)
    # float32 throughout: numpy >= 2.4 types the float32 scalar product as float64
    canvas = np.asarray((padded * np.float32(spec.scale) - mean) / std, dtype=np.float32)
    tensor = canvas.transpose(2, 0, 1)[None] if spec.layout == "NCHW" else canvas[None]
    return np.ascontiguousarray(tensor, dtype=np.float32), fit


def _crop_to_image(
    maps: FloatArray,
    fit: _Fit,
    input_size: tuple[int, int],
    *,
    window: tuple[int, int, int, int] | None = None,
) -> FloatArray:
    """(h, w, K) maps over the input canvas -> (height, width, K) over the image (bilinear).

    window: (x0, y0, w, h) of the image to compute, instead of all of it.
    """
    import cv2

    h, w = maps.shape[:2]
    W, H = input_size
    fx, fy = w / W, h / H
    x0, x1 = fit.left * fx, (fit.left + fit.inner_w) * fx
    y0, y1 = fit.top * fy, (fit.top + fit.inner_h) * fy
    wx, wy, ww, wh = window or (0, 0, fit.width, fit.height)
    # image pixel centre u + 0.5 lies at x0 + (u + 0.5) * sx on the map, whose pixel centres
    # are at integer + 0.5: an affine warp with sub-pixel offsets, from the window's origin
    sx, sy = (x1 - x0) / fit.width, (y1 - y0) / fit.height
    M = np.array(
        [
            [sx, 0.0, x0 + (wx + 0.5) * sx - 0.5],
            [0.0, sy, y0 + (wy + 0.5) * sy - 0.5],
        ]
    )
    k = maps.shape[2]
    out = np.zeros((wh, ww, k), dtype=np.float32)
    if ww == 0 or wh == 0:  # a box wholly in the letterbox padding
        return out
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    for j in range(0, k, 4):  # warpAffine takes at most 4 channels
        part = np.ascontiguousarray(maps[:, :, j : j + 4], dtype=np.float32)
        warped = cv2.warpAffine(part, M, (ww, wh), flags=flags, borderMode=cv2.BORDER_REPLICATE)
        out[:, :, j : j + 4] = warped.reshape(wh, ww, -1)
    return out


def semantic_result(output: NDArray[Any], fit: _Fit, spec: OnnxModelSpec) -> SegmentationResult:
    """A semantic output (module docs) -> class ids at the image's size."""
    names = spec.names_with_background
    out = np.asarray(output)
    if out.dtype.kind in "iu":
        idx = out.reshape(out.shape[-2:]) if out.ndim >= 2 else out
        if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= len(names)):
            msg = (
                f"the model's class-id output holds {int(idx.max())}, but class_names gives ids "
                f"0..{len(names) - 1} (0 background)"
            )
            raise InputError(msg)
        onehot = idx[:, :, None] == np.arange(len(names))[None, None, :]
        scores = _crop_to_image(onehot.astype(np.float32), fit, spec.input_size)
        return SegmentationResult.from_class_mask(np.argmax(scores, axis=2), names)
    if out.ndim == 4 and out.shape[0] == 1:
        out = out[0]
    if out.ndim != 3:
        msg = f"a semantic output must be (1, C, h, w), got shape {np.asarray(output).shape}"
        raise InputError(msg)
    n = len(spec.class_names)
    # the channel axis is the one that fits the class names (NCHW or NHWC); if both or
    # neither fit, the input's layout decides
    fits = [ax for ax in (0, 2) if out.shape[ax] in (n, n + 1)]
    channel_axis = fits[0] if len(fits) == 1 else (0 if spec.layout == "NCHW" else 2)
    hwc = out.transpose(1, 2, 0) if channel_axis == 0 else out
    c = hwc.shape[2]
    if c not in (n, n + 1):
        msg = (
            f"the semantic output has {c} channels for {n} class names; list one name per "
            f"channel (a background channel 0 may be left out of class_names)"
        )
        raise InputError(msg)
    maps = _crop_to_image(hwc.astype(np.float32), fit, spec.input_size)
    best = np.argmax(maps, axis=2)
    if c == n + 1:
        return SegmentationResult.from_class_mask(best, names)
    prob = _activate(maps, spec.semantic_activation)
    best_p = np.take_along_axis(prob, best[:, :, None], axis=2)[:, :, 0]
    ids = np.where(best_p >= spec.score_threshold, best + 1, 0)
    return SegmentationResult.from_class_mask(ids, names)


def _activate(x: FloatArray, kind: str) -> FloatArray:
    if kind == "sigmoid":
        return (1.0 / (1.0 + np.exp(-x))).astype(np.float32)
    if kind == "softmax":
        e = np.exp(x - x.max(axis=-1, keepdims=True))
        result: FloatArray = (e / e.sum(axis=-1, keepdims=True)).astype(np.float32)
        return result
    return x


def _nms(
    boxes_xyxy: NDArray[np.float64],
    scores: NDArray[np.float64],
    classes: NDArray[np.int64],
    spec: OnnxModelSpec,
) -> NDArray[np.int64]:
    """Indices kept (best first): score threshold, per-class NMS, at most max_detections."""
    import cv2

    keep = np.flatnonzero(scores >= spec.score_threshold)
    keep = keep[np.argsort(-scores[keep], kind="stable")]
    if spec.nms_iou_threshold is not None and keep.size:
        b = boxes_xyxy[keep]
        xywh = np.stack([b[:, 0], b[:, 1], b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]], axis=1)
        kept = cv2.dnn.NMSBoxesBatched(
            xywh.tolist(),
            scores[keep].tolist(),
            classes[keep].astype(int).tolist(),
            float(spec.score_threshold),
            float(spec.nms_iou_threshold),
        )
        sel = np.asarray(kept, dtype=np.int64).reshape(-1)
        keep = keep[np.sort(sel)]
    return keep[: spec.max_detections]


def _cxcywh_to_xyxy(b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack(
        [
            b[:, 0] - b[:, 2] / 2,
            b[:, 1] - b[:, 3] / 2,
            b[:, 0] + b[:, 2] / 2,
            b[:, 1] + b[:, 3] / 2,
        ],
        axis=1,
    )


def _boxes_to_image(boxes_xyxy: NDArray[np.float64], fit: _Fit) -> NDArray[np.float64]:
    """Canvas xyxy -> image xyxy, clipped to the image."""
    corners = fit.to_image(boxes_xyxy.reshape(-1, 2, 2)).reshape(-1, 4)
    corners[:, 0::2] = np.clip(corners[:, 0::2], 0, fit.width)
    corners[:, 1::2] = np.clip(corners[:, 1::2], 0, fit.height)
    return corners


def _box_window(box_img: NDArray[np.float64], fit: _Fit) -> tuple[int, int, int, int]:
    """(x0, y0, w, h) of the pixels whose centres lie inside an image xyxy box (w, h >= 0)."""
    x0 = min(max(math.ceil(box_img[0] - 0.5), 0), fit.width)
    y0 = min(max(math.ceil(box_img[1] - 0.5), 0), fit.height)
    x1 = min(max(math.floor(box_img[2] - 0.5) + 1, x0), fit.width)
    y1 = min(max(math.floor(box_img[3] - 0.5) + 1, y0), fit.height)
    return x0, y0, x1 - x0, y1 - y0


def _box_masks(boxes_img: NDArray[np.float64], fit: _Fit) -> list[MaskWindow]:
    """One filled window per image xyxy box (pixels whose centres lie inside it)."""
    out = []
    for b in boxes_img:
        x0, y0, w, h = _box_window(b, fit)
        out.append(MaskWindow(y0, x0, np.ones((h, w), dtype=bool)))
    return out


def _yolo_head(pred: NDArray[Any], n_fields: int) -> NDArray[np.float64]:
    """(1, F, N) or (1, N, F) YOLO predictions -> (N, F)."""
    p = np.asarray(pred, dtype=np.float64)
    if p.ndim == 3 and p.shape[0] == 1:
        p = p[0]
    if p.ndim != 2 or n_fields not in p.shape:
        msg = (
            f"a YOLO prediction output must be (1, {n_fields}, N) (4 box values, one score per "
            f"class, mask coefficients), got shape {np.asarray(pred).shape}; check class_names"
        )
        raise InputError(msg)
    return p.T if p.shape[0] == n_fields and p.shape[1] != n_fields else p


def instance_yolo_result(
    pred: NDArray[Any], protos: NDArray[Any], fit: _Fit, spec: OnnxModelSpec
) -> SegmentationResult:
    """YOLOv8-seg outputs (module docs) -> instances at the image's size."""
    proto = np.asarray(protos, dtype=np.float32)
    if proto.ndim == 4 and proto.shape[0] == 1:
        proto = proto[0]
    if proto.ndim != 3:
        msg = f"YOLO mask prototypes must be (1, nm, mh, mw), got {np.asarray(protos).shape}"
        raise InputError(msg)
    nm, mh, mw = proto.shape
    nc = len(spec.class_names)
    p = _yolo_head(pred, 4 + nc + nm)
    cls_scores = p[:, 4 : 4 + nc]
    classes = np.argmax(cls_scores, axis=1)
    scores = cls_scores[np.arange(p.shape[0]), classes]
    boxes = _cxcywh_to_xyxy(p[:, :4])
    keep = _nms(boxes, scores, classes, spec)
    names = spec.names_with_background
    if keep.size == 0:
        return SegmentationResult.empty(fit.height, fit.width, names)
    coef = p[keep, 4 + nc :].astype(np.float32)
    logits = (coef @ proto.reshape(nm, -1)).reshape(-1, mh, mw)
    # a threshold on sigmoid(logit) is one on the logit: no exp needed
    cut = math.log(spec.mask_threshold / (1.0 - spec.mask_threshold))
    boxes_img = _boxes_to_image(boxes[keep], fit)
    masks = []
    for j in range(keep.size):
        window = _box_window(boxes_img[j], fit)
        inside = _crop_to_image(logits[j][:, :, None], fit, spec.input_size, window=window)
        masks.append(MaskWindow(window[1], window[0], inside[:, :, 0] > cut))
    return SegmentationResult.from_instances(
        masks,
        classes[keep] + 1,
        height=fit.height,
        width=fit.width,
        class_names=names,
        scores=scores[keep],
    )


def detection_result(
    outputs: list[NDArray[Any]], fit: _Fit, spec: OnnxModelSpec
) -> SegmentationResult:
    """Box outputs (module docs) -> filled box instances at the image's size."""
    nc = len(spec.class_names)
    W, H = spec.input_size
    if len(outputs) >= 3:
        boxes = np.asarray(outputs[0], dtype=np.float64).reshape(-1, 4)
        scores = np.asarray(outputs[1], dtype=np.float64).reshape(-1)
        classes = np.asarray(outputs[2]).reshape(-1).astype(np.int64)
        fmt, normalized = spec.box_format, spec.boxes_normalized
    elif len(outputs) == 1 and np.asarray(outputs[0]).shape[-1] == 6:
        rows = np.asarray(outputs[0], dtype=np.float64).reshape(-1, 6)
        boxes, scores, classes = rows[:, :4], rows[:, 4], rows[:, 5].astype(np.int64)
        fmt, normalized = spec.box_format, spec.boxes_normalized
    elif len(outputs) == 1:
        p = _yolo_head(outputs[0], 4 + nc)
        classes = np.argmax(p[:, 4:], axis=1)
        scores = p[np.arange(p.shape[0]), 4 + classes]
        boxes, fmt, normalized = p[:, :4], "cxcywh", False
    else:
        msg = (
            f"a detection model needs boxes, scores and classes (3 outputs) or one (N, 6) "
            f"output, got {len(outputs)} outputs; set output_names"
        )
        raise InputError(msg)
    if not boxes.shape[0] == scores.shape[0] == classes.shape[0]:
        msg = (
            f"detection outputs disagree: {boxes.shape[0]} boxes, {scores.shape[0]} scores, "
            f"{classes.shape[0]} classes"
        )
        raise InputError(msg)
    if normalized:
        boxes = boxes * np.array([W, H, W, H], dtype=np.float64)
    if fmt == "xywh":
        boxes = np.concatenate([boxes[:, :2], boxes[:, :2] + boxes[:, 2:]], axis=1)
    elif fmt == "cxcywh":
        boxes = _cxcywh_to_xyxy(boxes)
    bad = (classes < 0) | (classes >= nc)
    if bad.any():
        msg = (
            f"the model gave class index {int(classes[bad][0])}, but class_names lists {nc} "
            "classes (0-based)"
        )
        raise InputError(msg)
    keep = _nms(boxes, scores, classes, spec)
    names = spec.names_with_background
    if keep.size == 0:
        return SegmentationResult.empty(fit.height, fit.width, names)
    boxes_img = _boxes_to_image(boxes[keep], fit)
    return SegmentationResult.from_instances(
        _box_masks(boxes_img, fit),
        classes[keep] + 1,
        height=fit.height,
        width=fit.width,
        class_names=names,
        scores=scores[keep],
    )


_ORT_TYPES = {"tensor(float)": np.float32, "tensor(float16)": np.float16, "tensor(uint8)": np.uint8}


class OnnxSegmenter:
    """A :class:`~anomap.detect.registry.Segmenter` running an ONNX model on the CPU.

    spec: the model's description; model_path: the .onnx file. The session is created here
    (CPUExecutionProvider only: no GPU or network is needed, results are the same everywhere).
    Raises InputError when the file is missing, FormatError when ONNX Runtime cannot load it,
    InputError when its input does not match the spec.
    """

    def __init__(self, spec: OnnxModelSpec, model_path: Path | str, *, name: str | None = None):
        import onnxruntime as ort

        path = Path(model_path)
        if not path.is_file():
            msg = f"the model file {path} does not exist; check 'model:' in its yaml"
            raise InputError(msg)
        options = ort.SessionOptions()
        options.log_severity_level = 3  # ONNX Runtime's warnings go to stderr otherwise
        if spec.threads is not None:
            options.intra_op_num_threads = spec.threads
        try:
            session = ort.InferenceSession(
                str(path), sess_options=options, providers=["CPUExecutionProvider"]
            )
        except Exception as err:  # onnxruntime raises its own untyped exceptions
            msg = f"ONNX Runtime cannot load {path}: {str(err).splitlines()[0]}"
            raise FormatError(msg) from err
        self.spec = spec
        self.model_path = path
        self._session = session
        self._name = name or path.stem
        self._input = self._check_input()
        self._dtype = _ORT_TYPES[self._input.type]
        self._outputs = self._check_outputs()

    @classmethod
    def from_yaml(cls, path: Path | str, *, name: str | None = None) -> OnnxSegmenter:
        """The segmenter a model yaml describes (``model:`` relative to the yaml)."""
        spec, model_path = load_model_spec(path)
        return cls(spec, model_path, name=name or Path(path).stem)

    @property
    def name(self) -> str:
        return self._name

    @property
    def class_names(self) -> tuple[str, ...]:
        return self.spec.names_with_background

    def _check_input(self) -> Any:
        inputs = {i.name: i for i in self._session.get_inputs()}
        name = self.spec.input_name or next(iter(inputs))
        if name not in inputs:
            msg = (
                f"{self.model_path.name} has no input {name!r}; its inputs: "
                f"{', '.join(inputs)}; fix input_name"
            )
            raise InputError(msg)
        info = inputs[name]
        if info.type not in _ORT_TYPES:
            msg = f"input {name!r} is {info.type}; anomap feeds float, float16 or uint8 inputs"
            raise InputError(msg)
        shape = list(info.shape)
        W, H = self.spec.input_size
        c = self.spec.channels
        want = [1, c, H, W] if self.spec.layout == "NCHW" else [1, H, W, c]
        axes = "NCHW" if self.spec.layout == "NCHW" else "NHWC"
        fixed = [d if isinstance(d, int) and d > 0 else None for d in shape]
        if len(shape) != 4 or any(
            f is not None and f != w for f, w in zip(fixed, want, strict=False)
        ):
            got = "x".join(str(d) for d in shape)
            msg = (
                f"{self.model_path.name}: input {name!r} is {got}, but the yaml describes "
                f"{'x'.join(map(str, want))} ({axes}, input_size [W, H] = [{W}, {H}], "
                f"channels {c}); make input_size, layout and channels match the model"
            )
            raise InputError(msg)
        return info

    def _check_outputs(self) -> list[str]:
        names = [o.name for o in self._session.get_outputs()]
        wanted = list(self.spec.output_names) if self.spec.output_names else names
        missing = [n for n in wanted if n not in names]
        if missing:
            msg = (
                f"{self.model_path.name} has no output {missing[0]!r}; its outputs: "
                f"{', '.join(names)}; fix output_names"
            )
            raise InputError(msg)
        need = {"semantic": 1, "instance_yolo": 2, "detection": 1}[self.spec.output]
        if len(wanted) < need:
            msg = (
                f"output kind {self.spec.output} needs {need} outputs, {self.model_path.name} "
                f"has {len(wanted)}"
            )
            raise InputError(msg)
        return wanted

    def __call__(self, image: NDArray[Any]) -> SegmentationResult:
        """Segment one image: (H, W, 3) uint8 RGB (channels 3) or (H, W) (channels 1)."""
        tensor, fit = preprocess(image, self.spec)
        if self._dtype == np.uint8:
            feed = np.clip(np.rint(tensor), 0, 255).astype(np.uint8)
        else:
            feed = tensor.astype(self._dtype)
        outputs = self._session.run(self._outputs, {self._input.name: feed})
        kind = self.spec.output
        if kind == "semantic":
            return semantic_result(outputs[0], fit, self.spec)
        if kind == "instance_yolo":
            by_rank = sorted(outputs[:2], key=lambda a: np.asarray(a).ndim)
            return instance_yolo_result(by_rank[0], by_rank[1], fit, self.spec)
        return detection_result(list(outputs), fit, self.spec)
