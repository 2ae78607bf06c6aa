"""`anomap info` on recordings of a real robot rig (LiDAR, IMU, thermal 16UC1, acoustic 32FC1,
/tf_static, CameraInfo, Temperature, RelativeHumidity) in every format: every topic with the
right counts, each camera's intrinsics and every sensor's extrinsics resolved."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anomap.core.camera import PinholeCamera
from anomap.io.yamlfile import save_yaml
from anomap.jobs.info import RecordingReport, describe_path
from anomap.sim.sample import EXTRINSICS, SAMPLE_RIG, expected_counts, write_sample_recording

FRAME_OF_SENSOR = {
    "lidar": "velodyne",
    "imu": "imu_link",
    "thermal": "thermal_optical_frame",
    "acoustic": "acoustic_optical_frame",
}


@pytest.fixture(scope="module")
def rig_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_yaml(tmp_path_factory.mktemp("rig") / "rig.yaml", SAMPLE_RIG)


@pytest.mark.parametrize("fmt", ["ros1", "ros2-sqlite3", "ros2-mcap", "folder"])
def test_info_on_a_robot_rig_recording(fmt: str, tmp_path: Path, rig_path: Path) -> None:
    rec = write_sample_recording(
        tmp_path / ("rec.bag" if fmt == "ros1" else "rec"), format=fmt, duration_s=2.0
    )  # type: ignore[arg-type]
    report = describe_path(rec, rig_path=rig_path)
    assert isinstance(report, RecordingReport)
    assert report.summary.format == fmt
    counts = {t.name: t.count for t in report.summary.topics}
    expected = expected_counts(2.0)
    for topic, count in expected.items():
        assert counts.get(topic) == count, topic
    assert report.rig is not None
    assert report.errors() == []
    assert report.rig.missing == []
    for sensor in report.rig.sensors:
        assert sensor.found
        assert sensor.T_base_sensor is not None, sensor.name
        frame = FRAME_OF_SENSOR.get(sensor.name)
        if frame is not None:
            np.testing.assert_allclose(sensor.T_base_sensor, EXTRINSICS[frame], atol=1e-9)
    thermal = report.rig.sensor("thermal")
    assert isinstance(thermal.camera, PinholeCamera)
    assert (thermal.camera.width, thermal.camera.height) == (160, 120)
    assert thermal.encoding == "16UC1"
    acoustic = report.rig.sensor("acoustic")
    assert acoustic.camera is not None
    assert acoustic.encoding == "32FC1"
    # sensor stamps, not log times: the LiDAR is logged 100 ms after its sweep starts
    scan = next(t for t in report.summary.topics if t.name == "/velodyne_points")
    assert scan.stamps_from_header
    assert scan.log_delay_s == pytest.approx(0.1, abs=1e-6)
    assert scan.rate_hz == pytest.approx(10.0)


def test_rig_intrinsics_and_extrinsics_override_the_recording(tmp_path: Path) -> None:
    rec = write_sample_recording(tmp_path / "rec", duration_s=1.0)
    rig = {
        "base_frame": "base_link",
        "sensors": {
            "thermal": {
                "kind": "thermal",
                "topic": "/thermal/image_raw",
                "intrinsics": {
                    "model": "fov",
                    "width": 160,
                    "height": 120,
                    "hfov_deg": 51.0,
                    "vfov_deg": 39.0,
                },
                "extrinsics": {"parent": "velodyne", "translation": [0.1, 0.0, 0.0]},
            }
        },
    }
    report = describe_path(rec, rig_path=save_yaml(tmp_path / "rig.yaml", rig))
    assert isinstance(report, RecordingReport) and report.rig is not None
    thermal = report.rig.sensor("thermal")
    assert thermal.camera_source == "rig"
    assert isinstance(thermal.camera, PinholeCamera)
    assert thermal.camera.fx == pytest.approx(160 / (2 * np.tan(np.radians(25.5))))
    assert thermal.extrinsics_source == "rig + tf"
    expected = EXTRINSICS["velodyne"].copy()
    expected[:3, 3] += expected[:3, :3] @ [0.1, 0.0, 0.0]
    np.testing.assert_allclose(thermal.T_base_sensor, expected, atol=1e-12)


def test_missing_extrinsics_and_intrinsics_are_reported(tmp_path: Path) -> None:
    rec = write_sample_recording(tmp_path / "rec", duration_s=1.0)
    rig = {
        "base_frame": "body",  # no such frame in the recording's tf tree
        "sensors": {
            "acoustic": {
                "kind": "acoustic",
                "topic": "/acoustic/spl",
                "camera_info_topic": "/acoustic/camera_info",
            }
        },
    }
    report = describe_path(rec, rig_path=save_yaml(tmp_path / "rig.yaml", rig))
    assert isinstance(report, RecordingReport) and report.rig is not None
    assert report.errors() == []
    ((name, problem),) = report.rig.missing
    assert name == "acoustic"
    assert "does not connect to 'body'" in problem.message


def test_double_sphere_intrinsics_file_from_the_parking_garage(
    shared_data: Path, tmp_path: Path
) -> None:
    """The real Kalibr double-sphere calibration (libbeam JSON) resolves through the rig."""
    from anomap.core.camera import DoubleSphereCamera

    f1 = shared_data / "labeling" / "beam_parking_garage" / "calibration" / "intrinsics" / "F1.json"
    rec = write_sample_recording(tmp_path / "rec", duration_s=1.0)
    rig = {
        "sensors": {
            "cam": {
                "kind": "rgb",
                "topic": "/thermal/image_raw",
                "units": None,
                "intrinsics_file": str(f1),
            }
        }
    }
    report = describe_path(rec, rig_path=save_yaml(tmp_path / "rig.yaml", rig))
    assert isinstance(report, RecordingReport) and report.rig is not None
    cam = report.rig.sensor("cam").camera
    assert isinstance(cam, DoubleSphereCamera)
    assert cam.xi == pytest.approx(-0.1645046092972157)
    # its 2048x1536 calibration does not fit the 160x120 images on that topic: an error
    assert any("images are 160x120" in e for e in report.errors())
