"""Object instance masks on the depth frame (STF-Inspector Sec. 2.3.1: SAM3 on the colour image).

Three sources, one output (an (H, W) int32 instance mask on the capture's depth frame, 0 = none):

- imported masks: given with the capture (the simulator's truth masks, ``load_captures(...,
  masks="truth")``), or a detector's result through :func:`mask_from_result`;
- :func:`geometric_segment`: the built-in segmenter from depth alone: back-project, take the
  large planes out one after another (Open3D ``segment_plane``, RANSAC), cluster the rest and
  each plane's inliers (Open3D ``cluster_dbscan``), project the labels back to the pixels. It
  finds surfaces and compact members, not the seed's semantic classes ("beams", "pipes"); its
  ids are per capture, so the association step carries identities by reprojection.
- :func:`onnx_segment`: the user's ONNX model (anomap.detect.onnx) on the capture's colour
  image, each depth pixel taking the instance of the colour pixel its 3D point falls on (the
  seed's SAM3 on the colour image, aligned to depth; Sec. 2.3.1). Ids are per capture too.
- :func:`clean_mask`: drops tiny instances and ignored classes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from anomap.change.capture import Capture, sample_onto_depth
from anomap.change.config import SegmenterConfig
from anomap.detect.onnx import OnnxSegmenter
from anomap.errors import InputError

IntMask = NDArray[np.int32]


def clean_mask(
    mask: NDArray[np.integer[Any]],
    *,
    min_pixels: int,
    ignore_ids: set[int] | None = None,
) -> IntMask:
    """(H, W) instance ids with instances under ``min_pixels`` pixels and ``ignore_ids`` set
    to 0."""
    m = np.asarray(mask).astype(np.int32, copy=True)
    if m.size and int(m.min()) >= 0 and int(m.max()) < 1 << 20:
        # small non-negative ids: counting beats sorting the (H, W) image
        counts = np.bincount(m.reshape(-1))
        ids = np.flatnonzero(counts)
        counts = counts[ids]
    else:
        ids, counts = np.unique(m, return_counts=True)
    drop = ids[(counts < min_pixels) & (ids != 0)].tolist()
    drop += [i for i in (ignore_ids or set()) if i != 0]
    if drop:
        m[np.isin(m, np.asarray(drop, dtype=np.int32))] = 0
    return m


def geometric_segment(
    depth_m: NDArray[np.floating[Any]],
    rays_z1: NDArray[np.float64],
    *,
    plane_distance_m: float = 0.02,
    plane_min_fraction: float = 0.08,
    max_planes: int = 6,
    cluster_eps_m: float = 0.05,
    cluster_min_points: int = 15,
    stride: int = 2,
    seed: int = 0,
) -> IntMask:
    """Instances (H, W) int32 of a depth image: large planes, then DBSCAN clusters (0: none).

    depth_m: (H, W) metres, NaN without return; rays_z1: (H*W, 3) pixel rays with z = 1.
    Every ``stride``-th pixel (both axes) is segmented and its label copied to its block.
    Planes with at least ``plane_min_fraction`` of the points are taken out largest first
    (up to ``max_planes``); each plane's inliers are split into connected pieces by DBSCAN
    (two tiles of one ceiling plane are one instance if they touch: a surface, not a part),
    the remaining points likewise. Labels are numbered from 1 in the order found.
    """
    import open3d as o3d

    h, w = depth_m.shape
    sub = depth_m[::stride, ::stride]
    sh, sw = sub.shape
    grid = (np.arange(sh)[:, None] * stride * w + np.arange(sw)[None, :] * stride).reshape(-1)
    d = sub.reshape(-1).astype(np.float64)
    keep = np.flatnonzero(np.isfinite(d))
    labels = np.zeros(d.shape[0], dtype=np.int32)
    if keep.size < cluster_min_points:
        return np.zeros((h, w), dtype=np.int32)
    pts = rays_z1[grid[keep]] * d[keep, None]
    remaining = np.arange(keep.size)
    next_id = 1
    o3d.utility.random.seed(seed)

    def cluster(idx: NDArray[np.intp]) -> None:
        nonlocal next_id
        if idx.size < cluster_min_points:
            return
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[idx]))
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            lab = np.asarray(cloud.cluster_dbscan(cluster_eps_m, cluster_min_points))
        for c in range(int(lab.max()) + 1 if lab.size else 0):
            members = idx[lab == c]
            if members.size >= cluster_min_points:
                labels[keep[members]] = next_id
                next_id += 1

    for _ in range(max_planes):
        if remaining.size < max(3, int(plane_min_fraction * keep.size)):
            break
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[remaining]))
        _, inliers = cloud.segment_plane(plane_distance_m, 3, 200)
        inl = np.asarray(inliers, dtype=np.intp)
        if inl.size < plane_min_fraction * keep.size:
            break
        cluster(remaining[inl])
        remaining = np.delete(remaining, inl)
    cluster(remaining)
    block = np.repeat(np.repeat(labels.reshape(sh, sw), stride, axis=0), stride, axis=1)
    out: IntMask = block[:h, :w].astype(np.int32)
    out[~np.isfinite(depth_m)] = 0
    return out


def mask_from_result(result: Any, shape: tuple[int, int]) -> IntMask:
    """An (H, W) int32 instance mask from a detector's output.

    Accepts a plain (H, W) integer array; an (K, H, W) stack of boolean masks (instance k+1);
    or an object with one of the attributes ``instance_mask``, ``instances``, ``labels`` or
    ``masks`` holding one of those (anomap.detect's ``SegmentationResult``). Raises
    InputError for anything else or a mask of another size than the depth frame.
    """
    value = result
    for name in ("instance_mask", "instances", "labels", "masks"):
        if hasattr(result, name) and not isinstance(result, np.ndarray):
            value = getattr(result, name)
            break
    arr = np.asarray(value)
    if arr.ndim == 3 and arr.dtype == bool:
        out = np.zeros(arr.shape[1:], dtype=np.int32)
        for k in range(arr.shape[0]):
            out[arr[k] & (out == 0)] = k + 1
        arr = out
    if arr.ndim != 2 or arr.dtype.kind not in "iub":
        msg = (
            f"a segmentation result must be an (H, W) integer instance mask or a (K, H, W) "
            f"stack of boolean masks, got {arr.dtype} {arr.shape}"
        )
        raise InputError(msg)
    if arr.shape != tuple(shape):
        msg = (
            f"the segmentation mask is {arr.shape}, the depth frame {tuple(shape)}: resample "
            "the detector's mask onto the depth camera (anomap.io.masks) first"
        )
        raise InputError(msg)
    return arr.astype(np.int32)


def result_on_depth(result: Any, capture: Capture) -> tuple[IntMask, dict[int, str]]:
    """A colour image's segmentation (anomap.core.segmentation.SegmentationResult at the
    colour image's size) on the capture's depth frame: (H, W) int32 instance ids (0: none)
    and each instance's class name. A depth pixel takes the instance of the colour pixel its
    3D point projects to (nearest; pixels without a return use the nearest return's depth,
    capture.sample_onto_depth); an instance is named by its class. A semantic model's result
    (classes, no instances) gives one instance per connected region of a class."""
    if capture.rgb_camera is None or capture.T_map_rgb is None:
        msg = "the capture has no colour camera: an ONNX segmenter needs the colour images"
        raise InputError(msg)
    inst = np.asarray(result.instance_id)
    cls = np.asarray(result.class_id)
    if not inst.any() and cls.any():
        inst = _class_components(cls)
    cam = capture.rgb_camera
    if inst.shape != (cam.height, cam.width):
        msg = (
            f"the segmentation is {inst.shape}, the colour camera {cam.height} x {cam.width}: "
            "run the model on the capture's colour image"
        )
        raise InputError(msg)
    T_rgb_depth = np.linalg.inv(capture.T_map_rgb) @ capture.T_map_cam
    on_depth = sample_onto_depth(
        capture.depth_m, capture.rays_z1, inst.astype(np.float32), cam, T_rgb_depth, stride=1
    )
    mask = np.where(np.isfinite(on_depth), on_depth, 0).astype(np.int32)
    names = tuple(result.class_names)
    labels: dict[int, str] = {}
    for k in np.unique(mask[mask > 0]).tolist():
        c = cls[inst == k]
        labels[int(k)] = names[int(np.bincount(c).argmax())] if c.size else ""
    return mask, labels


def _class_components(class_id: NDArray[np.integer[Any]]) -> IntMask:
    """Instances (H, W) int32 of a semantic map: the 8-connected regions of each class."""
    from scipy import ndimage

    out = np.zeros(class_id.shape, dtype=np.int32)
    n = 0
    for c in np.unique(class_id[class_id > 0]).tolist():
        lab, k = ndimage.label(class_id == c, structure=np.ones((3, 3), dtype=bool))
        out[lab > 0] = lab[lab > 0] + n
        n += int(k)
    return out


_ONNX: dict[str, Any] = {}


def _onnx_segmenter(model_yaml: Any) -> Any:
    """The ONNX segmenter of a model yaml, loaded once per process."""
    from pathlib import Path

    key = str(Path(model_yaml).resolve())
    if key not in _ONNX:
        _ONNX[key] = OnnxSegmenter.from_yaml(model_yaml)
    return _ONNX[key]


def onnx_segment(capture: Capture, model_yaml: Any) -> tuple[IntMask, dict[int, str]]:
    """The instances (H, W) int32 on the depth frame and their class names that the model of
    ``model_yaml`` finds in the capture's colour image. InputError without colour images."""
    if capture.rgb is None:
        msg = (
            "segmenter source 'onnx' needs the colour images; the rig has no colour camera or "
            "its images were not loaded (capture.load_rgb)"
        )
        raise InputError(msg)
    return result_on_depth(_onnx_segmenter(model_yaml)(capture.rgb), capture)


def segment_capture(capture: Capture, config: SegmenterConfig) -> Capture:
    """The capture with its instance mask from ``config.source`` (cleaned, see the module)."""
    if config.source == "imported":
        if capture.instance_mask is None:
            msg = (
                "segmenter source 'imported' needs masks with the captures (masks='truth' for "
                "simulated inspections, or a detector's masks); or use source 'geometric'"
            )
            raise InputError(msg)
        ignore = {i for i, lab in capture.instance_labels.items() if lab in config.ignore_labels}
        mask = clean_mask(capture.instance_mask, min_pixels=config.min_pixels, ignore_ids=ignore)
        return capture.with_mask(mask, capture.instance_labels)
    if config.source == "onnx":
        mask, labels = onnx_segment(capture, config.model)
        ignore = {i for i, lab in labels.items() if lab in config.ignore_labels}
        mask = clean_mask(mask, min_pixels=config.min_pixels, ignore_ids=ignore)
        return capture.with_mask(mask, labels)
    mask = geometric_segment(
        capture.depth_m,
        capture.rays_z1,
        plane_distance_m=config.plane_distance_m,
        plane_min_fraction=config.plane_min_fraction,
        max_planes=config.max_planes,
        cluster_eps_m=config.cluster_eps_m,
        cluster_min_points=config.cluster_min_points,
        stride=config.stride,
    )
    return capture.with_mask(clean_mask(mask, min_pixels=config.min_pixels), {})
