"""Family 8 (part): messages that named a symptom instead of the cause. A LiDAR topic missing
from the recording ("the rig has no depth sensor"), a 1x1 thermal camera ("the camera model
gives no pixel rays"), a corrupt metadata.yaml of a ROS 2 bag (four lines of PyYAML): each is
one line naming what is wrong and where."""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
import yaml
from tests.hostile.harness import Case, Prepare, cases_param, run_case

# --- inputs the cases write ---------------------------------------------------------------------


def _rig(edit: str) -> Prepare:
    """The sample's rig with its LiDAR on another topic (``moved``) or without a LiDAR
    (``removed``), as ``{rig}``."""

    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        rig = yaml.safe_load((env["sample"] / "rig.yaml").read_text())
        if edit == "moved":
            rig["sensors"]["lidar"]["topic"] = "/velodyne_points"
        else:
            del rig["sensors"]["lidar"]
        (tmp / "rig.yaml").write_text(yaml.safe_dump(rig, sort_keys=False))
        return {"rig": tmp / "rig.yaml"}

    return prepare


def _one_pixel_thermal(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
    """The sample recording with 1x1 thermal images and a 1x1 CameraInfo to match."""
    import cv2

    rec = tmp / "recording"
    shutil.copytree(env["sample"] / "recording", rec)
    for path in sorted((rec / "thermal").iterdir()):
        pixels = np.asarray(cv2.imread(str(path), cv2.IMREAD_UNCHANGED))
        path.unlink()
        assert cv2.imwrite(str(path), np.ascontiguousarray(pixels[60:61, 80:81]))
    calibration = rec / "calibration.yaml"
    data = yaml.safe_load(calibration.read_text())
    info = data["sensors"]["thermal"]["camera_info"]
    fx, fy = info["K"][0], info["K"][4]
    info.update(width=1, height=1, K=[fx, 0, 0.5, 0, fy, 0.5, 0, 0, 1])
    info["P"] = [fx, 0, 0.5, 0, 0, fy, 0.5, 0, 0, 0, 1, 0]
    calibration.unlink()
    calibration.write_text(yaml.safe_dump(data, sort_keys=False))
    return {"rec": rec}


def _metadata(content: bytes) -> Prepare:
    """The tiny ROS 2 bag with ``content`` as its metadata.yaml, as ``{bag}``."""

    def prepare(tmp: Path, env: Mapping[str, Path]) -> dict[str, Path]:
        bag = tmp / "bag"
        shutil.copytree(env["tiny"], bag)
        (bag / "metadata.yaml").unlink()
        (bag / "metadata.yaml").write_bytes(content)
        return {"bag": bag}

    return prepare


UNCLOSED = (
    b"rosbag2_bagfile_information:\n  version: 5\n  topics_with_message_count: [\n   - {a: 1\n"
)
TAB = b"rosbag2_bagfile_information:\n  version: 5\n\tstorage_identifier: sqlite3\n"

MISSING_LIDAR = "topic /velodyne_points of sensor 'lidar' is not in the recording"
ONE_PIXEL = "sends 1x1 images: one pixel has no field of view to project onto the map"
SAMPLE = ("{sample}/recording", "--rig", "{rig}", "--out", "{out}")

CASES = [
    # the LiDAR topic is not in the recording: what info says, not "no depth sensor"
    Case(
        "info-lidar-topic-missing",
        ("info", "{sample}/recording", "--rig", "{rig}"),
        message=MISSING_LIDAR,
        prepare=_rig("moved"),
    ),
    Case(
        "inspect-lidar-topic-missing",
        ("inspect", *SAMPLE),
        message=MISSING_LIDAR,
        prepare=_rig("moved"),
    ),
    Case("map-lidar-topic-missing", ("map", *SAMPLE), message=MISSING_LIDAR, prepare=_rig("moved")),
    Case(
        "map-rig-without-lidar-or-depth",
        ("map", *SAMPLE),
        message="the rig has no lidar or depth sensor to build the map from",
        prepare=_rig("removed"),
    ),
    # a 1x1 thermal camera: its size, not "check its intrinsics"
    Case(
        "info-one-pixel-thermal",
        ("info", "{rec}", "--rig", "{sample}/rig.yaml"),
        message=ONE_PIXEL,
        prepare=_one_pixel_thermal,
    ),
    Case(
        "inspect-one-pixel-thermal",
        ("inspect", "{rec}", "--rig", "{sample}/rig.yaml", "--out", "{out}"),
        message=ONE_PIXEL,
        prepare=_one_pixel_thermal,
    ),
    # a corrupt metadata.yaml: one line naming the file and the YAML problem's line
    Case(
        "ros2-metadata-unclosed",
        ("info", "{bag}"),
        message="metadata.yaml is not a readable rosbag2 metadata file (invalid YAML at line 4",
        prepare=_metadata(UNCLOSED),
    ),
    Case(
        "ros2-metadata-tab",
        ("info", "{bag}"),
        message="(invalid YAML at line 3, column 1: found a tab character",
        prepare=_metadata(TAB),
    ),
    Case(
        "ros2-metadata-not-text",
        ("info", "{bag}"),
        message="metadata.yaml is not a readable rosbag2 metadata file ('utf-8' codec",
        prepare=_metadata(b"\xff\xfe\x00\x01garbage"),
    ),
    Case(
        "ros2-metadata-no-bag-key",
        ("info", "{bag}"),
        message="(no key 'rosbag2_bagfile_information')",
        prepare=_metadata(b"version: 5\n"),
    ),
    Case(
        "inspect-ros2-metadata-unclosed",
        ("inspect", "{bag}", "--rig", "{tiny_rig}", "--out", "{out}"),
        message="metadata.yaml is not a readable rosbag2 metadata file (invalid YAML at line 4",
        prepare=_metadata(UNCLOSED),
    ),
]


@cases_param(CASES)
def test_message_names_the_cause(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    _, _, err = run_case(case, tmp_path, hostile_places, capsys)
    assert "<unicode string>" not in err and "has no depth sensor" not in err, err
