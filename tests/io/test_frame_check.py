"""frame_check: one image against its camera's spec, and the counts of the dropped ones."""

from __future__ import annotations

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.core.records import ImageRecord
from anomap.errors import DataQualityWarning, InputError
from anomap.io.frame_check import DroppedFrames, FrameSpec, frame_problem

CAM = PinholeCamera.from_fov(8, 6, hfov_deg=60.0, vfov_deg=47.0)


def _image(encoding: str, pixels: np.ndarray) -> ImageRecord:
    return ImageRecord(1, "cam", encoding, pixels)


@pytest.mark.parametrize(
    ("kind", "units", "image", "reason"),
    [
        ("acoustic", "db", _image("32FC1", np.zeros((6, 8), np.float32)), None),
        ("acoustic", "db", _image("32FC1", np.full((6, 8), np.nan, np.float32)), "NaN/inf"),
        ("thermal", "kelvin", _image("64FC1", np.full((6, 8), np.inf)), "NaN/inf"),
        ("thermal", "centikelvin", _image("16UC1", np.zeros((6, 8), np.uint16)), None),
        ("thermal", "centikelvin", _image("8UC5", np.zeros((6, 8, 5), np.uint8)), "8UC5, not"),
        ("thermal", "centikelvin", _image("16UC1", np.zeros((5, 8), np.uint16)), "8x5 pixels"),
        # depth images mark "no return" with NaN (REP 117); inf is never a measurement
        ("depth", "m", _image("32FC1", np.full((6, 8), np.nan, np.float32)), None),
        ("depth", "m", _image("32FC1", np.full((6, 8), np.inf, np.float32)), "inf pixels"),
    ],
)
def test_frame_problem(kind: str, units: str, image: ImageRecord, reason: str | None) -> None:
    got = frame_problem(image, FrameSpec.of(kind, units=units, camera=CAM))
    if reason is None:
        assert got is None
    else:
        assert got is not None and reason in got


def test_without_units_a_stream_keeps_its_first_encoding() -> None:
    spec = FrameSpec.of("rgb", camera=CAM, encoding="bgr8")
    assert frame_problem(_image("bgr8", np.zeros((6, 8, 3), np.uint8)), spec) is None
    assert frame_problem(_image("mono8", np.zeros((6, 8), np.uint8)), spec) == (
        "encoding mono8, not bgr8"
    )
    # nothing known: nothing to hold the image to but finite pixels
    assert frame_problem(_image("mono8", np.zeros((1, 2), np.uint8)), FrameSpec.of("rgb")) is None


def test_dropped_frames_count_merge_and_stop() -> None:
    d = DroppedFrames()
    for _ in range(4):
        d.seen("/a")
    d.drop("/a", "NaN/inf pixels")
    d.drop("/a", "NaN/inf pixels")
    d.drop("/a", "7x5 pixels")
    assert d.dropped("/a") == 3 and d.commonest("/a") == ("NaN/inf pixels", 2)
    # a second stage streaming the same topic drops the same frames: counted once
    again = DroppedFrames({("/a", "NaN/inf pixels"): 2}, {"/a": 4})
    other = DroppedFrames({("/b", "inf pixels"): 1}, {"/b": 10})
    merged = d.merged(again).merged(other)
    assert merged.to_json() == [
        {"topic": "/a", "reason": "NaN/inf pixels", "frames": 2, "of": 4},
        {"topic": "/a", "reason": "7x5 pixels", "frames": 1, "of": 4},
        {"topic": "/b", "reason": "inf pixels", "frames": 1, "of": 10},
    ]
    merged.check("/b", 0.5)
    with pytest.raises(InputError, match=r"3 of 4 frames of /a .*NaN/inf pixels, 2 frames"):
        merged.check("/a", 0.5)
    # against the topic's index count a run can stop before it has read every frame
    with pytest.raises(InputError, match="3 of 5 frames"):
        merged.check("/a", 0.5, total=5)
    merged.check("/a", 0.5, total=6)
    with pytest.warns(DataQualityWarning, match=r"3 of 4 images of 'cam' \(/a\)") as caught:
        merged.warn("/a", "cam")
    assert len(caught) == 1
