"""Calibration files into camera models: Kalibr camchains, ROS camera_info YAML, libbeam JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from anomap.core.camera import DoubleSphereCamera, PinholeCamera
from anomap.errors import CalibrationError
from anomap.rig.intrinsics import load_intrinsics_file

KALIBR = """\
cam0:
  camera_model: ds
  intrinsics: [-0.2, 0.6, 350.0, 351.0, 320.0, 240.0]
  distortion_model: none
  distortion_coeffs: []
  resolution: [640, 480]
  rostopic: /cam0/image_raw
cam1:
  camera_model: pinhole
  intrinsics: [500.0, 501.0, 319.5, 239.5]
  distortion_model: radtan
  distortion_coeffs: [-0.1, 0.01, 0.001, -0.002]
  resolution: [640, 480]
"""

ROS_YAML = """\
image_width: 160
image_height: 120
camera_name: lepton
camera_matrix: {rows: 3, cols: 3, data: [150.0, 0, 80.0, 0, 151.0, 60.0, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.1, -0.05, 0, 0, 0]}
"""


def test_kalibr_double_sphere_and_pinhole(tmp_path: Path) -> None:
    path = tmp_path / "camchain.yaml"
    path.write_text(KALIBR)
    ds = load_intrinsics_file(path)
    assert isinstance(ds, DoubleSphereCamera)
    assert (ds.xi, ds.alpha, ds.fx, ds.cx) == (-0.2, 0.6, 350.0, 320.0)
    pin = load_intrinsics_file(path, camera="cam1")
    assert isinstance(pin, PinholeCamera)
    assert pin.distortion_model == "plumb_bob"
    assert pin.D == (-0.1, 0.01, 0.001, -0.002, 0.0)
    with pytest.raises(CalibrationError, match="no camera 'cam7'; it has cam0, cam1"):
        load_intrinsics_file(path, camera="cam7")


def test_ros_camera_info_yaml(tmp_path: Path) -> None:
    path = tmp_path / "lepton.yaml"
    path.write_text(ROS_YAML)
    cam = load_intrinsics_file(path)
    assert isinstance(cam, PinholeCamera)
    np.testing.assert_allclose(cam.K, [[150, 0, 80], [0, 151, 60], [0, 0, 1]])


def test_libbeam_json_of_the_parking_garage(shared_data: Path) -> None:
    path = shared_data / "labeling/beam_parking_garage/calibration/intrinsics/F1.json"
    cam = load_intrinsics_file(path)
    assert isinstance(cam, DoubleSphereCamera)
    assert (cam.width, cam.height) == (2048, 1536)
    raw = json.loads(path.read_text())["intrinsics"]
    assert [cam.fx, cam.fy, cam.cx, cam.cy, cam.xi, cam.alpha] == raw
    rays, ok = cam.unproject(np.array([[cam.cx, cam.cy], [10.0, 10.0]]))
    assert ok.all()
    uv, ok = cam.project(rays)
    np.testing.assert_allclose(uv, [[cam.cx, cam.cy], [10.0, 10.0]], atol=1e-9)


@pytest.mark.parametrize(
    ("text", "suffix", "expected"),
    [
        ("{}", ".json", "not a calibration file anomap knows"),
        (
            '{"camera_type": "FANCY", "image_width": 1, "image_height": 1, "intrinsics": [1]}',
            ".json",
            "camera_type 'FANCY' is not supported",
        ),
        (
            "cam0: {camera_model: omni, intrinsics: [1, 2, 3, 4, 5], resolution: [10, 10]}",
            ".yaml",
            "camera_model 'omni' is not supported",
        ),
        ("image_width: 10\ncamera_matrix: {}\n", ".yaml", "lacks or mangles a field"),
        ("[1, 2", ".yaml", "cannot parse"),
    ],
)
def test_bad_calibration_files(tmp_path: Path, text: str, suffix: str, expected: str) -> None:
    path = tmp_path / f"calib{suffix}"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=expected):
        load_intrinsics_file(path)


def test_missing_calibration_file(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="does not exist"):
        load_intrinsics_file(tmp_path / "nope.yaml")
