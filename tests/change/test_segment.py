"""Masks: the geometric segmenter, cleaning, detector adapters."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from tests.change.synth import BOX_ID, WALL_ID, red_box_model, render

from anomap.change.capture import Capture
from anomap.change.config import SegmenterConfig
from anomap.change.segment import (
    clean_mask,
    geometric_segment,
    mask_from_result,
    segment_capture,
)
from anomap.errors import InputError


def test_geometric_segmenter_finds_the_wall_and_the_box() -> None:
    cap = render()
    mask = geometric_segment(
        cap.depth_m,
        cap.rays_z1,
        stride=1,
        cluster_eps_m=0.1,
        cluster_min_points=4,
        plane_min_fraction=0.1,
    )
    truth = cap.instance_mask
    assert truth is not None
    for inst in (WALL_ID, BOX_ID):
        labels, counts = np.unique(mask[truth == inst], return_counts=True)
        best = labels[np.argmax(counts)]
        assert best > 0
        # the segment that covers most of the truth instance is mostly that instance
        assert (truth[mask == best] == inst).mean() > 0.9


def test_clean_mask_and_adapters() -> None:
    m = np.zeros((10, 10), dtype=np.int32)
    m[:5] = 1
    m[9, 9] = 2
    m[6:8, :] = 3
    assert set(np.unique(clean_mask(m, min_pixels=3, ignore_ids={3}))) == {0, 1}
    stack = np.zeros((2, 10, 10), dtype=bool)
    stack[0, :2] = True
    stack[1, 1:4] = True
    out = mask_from_result(stack, (10, 10))
    assert out[0, 0] == 1 and out[1, 0] == 1 and out[3, 0] == 2

    class Result:
        instance_mask = m

    assert np.array_equal(mask_from_result(Result(), (10, 10)), m)
    with pytest.raises(InputError, match="depth frame"):
        mask_from_result(m, (5, 5))
    with pytest.raises(InputError, match="integer"):
        mask_from_result(np.zeros((10, 10), dtype=float), (10, 10))


def _coloured(cap: Capture, red_ids: set[int]) -> Capture:
    """The capture with a colour image from the same camera: red where ``red_ids`` are."""
    truth = cap.instance_mask
    assert truth is not None
    rgb = np.full((*truth.shape, 3), 40, dtype=np.uint8)
    rgb[np.isin(truth, list(red_ids)), 0] = 255
    return dataclasses.replace(cap, rgb=rgb, rgb_camera=cap.depth_camera, T_map_rgb=cap.T_map_cam)


def test_an_onnx_model_segments_the_colour_image_onto_the_depth_frame(tmp_path: Path) -> None:
    spec = red_box_model(tmp_path)
    cfg = SegmenterConfig(source="onnx", model=spec, min_pixels=10)
    # a colour camera at the depth camera's place
    cap = _coloured(render(), {BOX_ID})
    out = segment_capture(cap, cfg)
    assert out.instance_mask is not None and cap.instance_mask is not None
    ids = set(np.unique(out.instance_mask).tolist()) - {0}
    assert len(ids) == 1
    (k,) = ids
    assert out.instance_labels == {k: "box"}
    assert np.array_equal(out.instance_mask == k, cap.instance_mask == BOX_ID)
    # a colour camera 5 cm to the side sees the box elsewhere in its image: the depth frame's
    # box pixels still get the box (through their 3D points), but for its rim
    T = cap.T_map_cam.copy()
    T[0, 3] += 0.05
    shifted = dataclasses.replace(cap, T_map_rgb=T)
    rgb = np.full_like(cap.rgb, 40)
    side = render(T_map_cam=T)
    assert side.instance_mask is not None
    rgb[side.instance_mask == BOX_ID, 0] = 255
    moved = segment_capture(dataclasses.replace(shifted, rgb=rgb), cfg).instance_mask
    assert moved is not None
    box = cap.instance_mask == BOX_ID
    assert ((moved > 0) == box).mean() > 0.99
    # no colour image, or no model: one clear error each
    with pytest.raises(InputError, match="needs the colour images"):
        segment_capture(render(), cfg)
    with pytest.raises(ValidationError, match="needs 'model'"):
        SegmenterConfig(source="onnx")
