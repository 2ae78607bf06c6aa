"""The folder recording: hand-made folders, the writer's layout, lazy merged streaming."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml

from anomap.core.records import (
    CameraInfoRecord,
    ImageRecord,
    ImuRecord,
    ScalarRecord,
    ScanRecord,
    TransformRecord,
    TransformsRecord,
)
from anomap.errors import (
    DamagedRecordingWarning,
    DataQualityWarning,
    DecodeError,
    RecordingError,
)
from anomap.io.recording import Recording, open_recording
from anomap.io.recording.folder import FolderRecording
from anomap.io.recording.writer import open_writer

T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def _yaml(path: Path, data: dict[str, Any]) -> None:
    path.write_text(yaml.safe_dump(data, sort_keys=False))


@pytest.fixture
def handmade(tmp_path: Path) -> Path:
    """A folder as a user would make it from another logger: fov intrinsics, per-sensor
    extrinsics, a TUM file with float-looking stamps, IMU rows with and without orientation."""
    rec = tmp_path / "handmade"
    (rec / "thermal").mkdir(parents=True)
    (rec / "lidar").mkdir()
    for i in range(3):
        pixels = np.full((6, 8), 29315 + i, np.uint16)
        cv2.imwrite(str(rec / "thermal" / f"{T0 + i * 500 * MS}.png"), pixels)
    ply = (
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
        "property float z\nproperty float time_offset_s\nend_header\n1 2 3 0\n4 5 6 0.05\n"
    )
    for i in range(2):
        (rec / "lidar" / f"{T0 + 50 * MS + i * 100 * MS}.ply").write_text(ply)
    (rec / "imu.csv").write_text(
        "stamp_ns,ax,ay,az,wx,wy,wz,qx,qy,qz,qw\n"
        f"{T0 + 10 * MS},0,0,9.81,0.1,0.2,0.3,0,0,0,1\n"
        f"{T0 + 20 * MS},0,0,9.8,0.1,0.2,0.3,,,,\n"
    )
    (rec / "env.csv").write_text(f"stamp_ns,temperature_c\n{T0 + 5 * MS},21.5\n")
    (rec / "poses.tum").write_text(
        "# t x y z qx qy qz qw\n1700000000.000000001 1 2 3 0 0 0 1\n1700000000.5 2 2 3 0 0 0 1\n"
    )
    _yaml(
        rec / "recording.yaml",
        {
            "format": "anomap-folder",
            "version": 1,
            "sensors": {
                "thermal": {"kind": "thermal", "frame_id": "thermal_optical", "encoding": "16UC1"},
                "lidar": {"kind": "lidar", "topic": "/points", "frame_id": "os_sensor"},
                "imu": {"kind": "imu", "frame_id": "imu"},
                "env": {"kind": "env_temperature", "frame_id": "base_link"},
                "odom": {"kind": "odometry", "frame_id": "odom", "files": "poses.tum"},
            },
        },
    )
    _yaml(
        rec / "calibration.yaml",
        {
            "sensors": {
                "thermal": {
                    "intrinsics": {
                        "model": "fov",
                        "width": 8,
                        "height": 6,
                        "hfov_deg": 90,
                        "vfov_deg": 90,
                    },
                    "extrinsics": {"parent": "base_link", "translation": [0.3, 0, 0.2]},
                },
                "lidar": {
                    "extrinsics": {
                        "parent": "base_link",
                        "translation": [0, 0, 0.5],
                        "rotation_xyzw": [0, 0, 1, 0],
                    }
                },
            },
            "static_transforms": [
                {"parent": "base_link", "child": "imu", "translation": [0, 0, 0.1]}
            ],
        },
    )
    return rec


def test_handmade_folder_reads_like_a_bag(handmade: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = open_recording(handmade)
        assert isinstance(rec, FolderRecording) and isinstance(rec, Recording)
        assert rec.format == "folder"
        topics = rec.topics()
        messages = list(rec.messages())
    assert {t: i.count for t, i in topics.items()} == {
        "/thermal": 3,
        "/thermal/camera_info": 3,
        "/points": 2,
        "/imu": 2,
        "/env": 1,
        "/odom": 2,
        "/tf_static": 1,
    }
    assert topics["/thermal"].log_start_ns == T0 and topics["/thermal"].log_end_ns == T0 + 1000 * MS
    stamps = [m.stamp_ns for m in messages]
    assert stamps == sorted(stamps)
    assert messages[0].topic == "/tf_static"
    static = messages[0].record
    assert isinstance(static, TransformsRecord) and static.stamp_ns == T0
    assert [(t.parent_frame, t.child_frame, t.static) for t in static.transforms] == [
        ("base_link", "thermal_optical", True),
        ("base_link", "os_sensor", True),
        ("base_link", "imu", True),
    ]
    np.testing.assert_allclose(
        static.transforms[1].T_parent_child[:3, :3], np.diag([-1, -1, 1.0]), atol=1e-12
    )
    by_topic: dict[str, list[Any]] = {}
    for m in messages:
        by_topic.setdefault(m.topic, []).append(m.record)
    # CameraInfo right before each image, same stamp; fov intrinsics per TA-Mapping, Eq. 4
    order = [m.topic for m in messages if m.topic.startswith("/thermal")]
    assert order == ["/thermal/camera_info", "/thermal"] * 3
    info = by_topic["/thermal/camera_info"][0]
    assert isinstance(info, CameraInfoRecord)
    assert (info.width, info.height, info.frame_id) == (8, 6, "thermal_optical")
    np.testing.assert_allclose(info.K, [[4.0, 0, 4.0], [0, 3.0, 3.0], [0, 0, 1]])
    image = by_topic["/thermal"][2]
    assert isinstance(image, ImageRecord) and image.encoding == "16UC1"
    assert image.pixels.dtype == np.uint16 and int(image.pixels[0, 0]) == 29317
    scan = by_topic["/points"][1]
    assert isinstance(scan, ScanRecord) and scan.frame_id == "os_sensor"
    np.testing.assert_array_equal(scan.cloud.positions, [[1, 2, 3], [4, 5, 6]])
    imu = by_topic["/imu"]
    assert isinstance(imu[0], ImuRecord) and isinstance(imu[1], ImuRecord)
    np.testing.assert_array_equal(imu[0].angular_velocity_rad_s, [0.1, 0.2, 0.3])
    assert imu[0].orientation_xyzw is not None and imu[1].orientation_xyzw is None
    env = by_topic["/env"][0]
    assert isinstance(env, ScalarRecord) and env.quantity == "temperature_c"
    assert (env.value, env.variance) == (21.5, 0.0)
    odom = by_topic["/odom"]
    assert isinstance(odom[0], TransformRecord)
    # TUM seconds are parsed as decimals: the nanosecond survives
    assert [o.stamp_ns for o in odom] == [T0 + 1, T0 + 500 * MS]
    assert (odom[0].parent_frame, odom[0].child_frame) == ("odom", "base_link")


def test_topic_filter_and_stamp_scan(handmade: Path) -> None:
    rec = FolderRecording(handmade)
    only = list(rec.messages("/thermal/camera_info"))
    assert [m.topic for m in only] == ["/thermal/camera_info"] * 3
    with pytest.raises(RecordingError, match="no topic /nope; its topics are /thermal"):
        rec.messages(["/thermal", "/nope"])
    done: list[tuple[int, int | None]] = []
    entries = list(rec.scan_stamps(progress=lambda n, total: done.append((n, total))))
    assert len(entries) == 14 and done[-1] == (14, 14)
    assert [e.stamp_ns for e in entries] == sorted(e.stamp_ns for e in entries)
    assert all(e.log_ns == e.stamp_ns for e in entries)
    sizes = {e.topic: e.size_bytes for e in entries}
    assert sizes["/points"] == (handmade / "lidar" / f"{T0 + 50 * MS}.ply").stat().st_size


def test_stamp_scan_reads_no_file_and_damage_is_reported(handmade: Path) -> None:
    bad = handmade / "thermal" / f"{T0 + 500 * MS}.png"
    bad.write_bytes(b"\x89PNG truncated")
    rec = FolderRecording(handmade)
    assert len(list(rec.scan_stamps(["/thermal"]))) == 3
    assert rec.damage is None
    with pytest.warns(DamagedRecordingWarning, match="left out 1 unreadable"):
        images = list(rec.messages(["/thermal"], on_error="skip"))
    assert [m.stamp_ns for m in images] == [T0, T0 + 1000 * MS]
    assert rec.damage is not None
    assert rec.damage.messages_read == 1 and rec.damage.last_good_stamp_ns == T0
    with pytest.raises(DecodeError, match=f"stamp {T0 + 500 * MS}"):
        list(FolderRecording(handmade).messages())


def test_files_not_named_by_stamp_are_skipped_with_one_warning(handmade: Path) -> None:
    (handmade / "thermal" / "notes.txt").write_text("x")
    (handmade / "thermal" / "frame_0001.png").write_bytes(b"")
    (handmade / "lidar" / "123.txt").write_text("x")
    (handmade / "lidar" / ".DS_Store").write_text("x")
    with pytest.warns(DataQualityWarning, match="3 file") as record:
        rec = FolderRecording(handmade)
    assert len(record) == 1
    assert rec.topics()["/thermal"].count == 3


def test_folder_without_manifest_says_what_it_needs(tmp_path: Path) -> None:
    (tmp_path / "lidar").mkdir()
    with pytest.raises(RecordingError, match=r"no recording\.yaml.*format: anomap-folder"):
        FolderRecording(tmp_path)
    with pytest.raises(RecordingError, match=r"recording\.yaml"):
        FolderRecording(tmp_path / "missing")


@pytest.mark.parametrize(
    ("manifest", "match"),
    [
        ({"format": "other"}, "'format' must be 'anomap-folder'"),
        ({"format": "anomap-folder", "version": 2}, "version 2"),
        ({"format": "anomap-folder", "sensors": {}}, "names no sensors"),
        ({"format": "anomap-folder", "sensors": {"x": {"kind": "radar"}}}, "kind 'radar'"),
        (
            {"format": "anomap-folder", "sensors": {"lidar": {"kind": "lidar"}}},
            "folder lidar/ is missing",
        ),
        ({"format": "anomap-folder", "sensors": {"imu": {"kind": "imu"}}}, "imu.csv is missing"),
    ],
)
def test_bad_manifests_are_explained(tmp_path: Path, manifest: dict[str, Any], match: str) -> None:
    _yaml(tmp_path / "recording.yaml", manifest)
    with pytest.raises(RecordingError, match=match):
        FolderRecording(tmp_path)


def test_unsorted_csv_warns(tmp_path: Path) -> None:
    _yaml(
        tmp_path / "recording.yaml",
        {"format": "anomap-folder", "sensors": {"t": {"kind": "env_temperature"}}},
    )
    (tmp_path / "t.csv").write_text(f"stamp_ns,temperature_c\n{T0 + 5},1\n{T0},2\n")
    with pytest.warns(DataQualityWarning, match="not sorted"):
        values = [m.record.value for m in FolderRecording(tmp_path).messages()]  # type: ignore[union-attr]
    assert values == [1.0, 2.0]


def test_writer_layout_is_plain_files(tmp_path: Path) -> None:
    path = tmp_path / "rec"
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 0] = 255  # pure red
    info = CameraInfoRecord(
        T0, "cam", 5, 4, "plumb_bob", np.zeros(5), np.eye(3), np.eye(3), np.eye(3, 4)
    )
    with open_writer(path, format="folder") as w:
        w.add_topic("/camera/color/image_raw", "sensor_msgs/msg/Image")
        w.add_topic("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo")
        w.add_topic("/odom", "nav_msgs/msg/Odometry", sensor="odometry")
        w.write("/camera/color/image_raw", ImageRecord(T0, "cam", "rgb8", rgb))
        w.write("/camera/color/camera_info", info)
        w.write("/odom", TransformRecord(T0 + 7, "odom", "base_link", np.eye(4)))
    files = sorted(str(p.relative_to(path)) for p in path.rglob("*") if p.is_file())
    assert files == [
        "calibration.yaml",
        f"camera_color_image_raw/{T0}.png",
        "odometry.tum",
        "recording.yaml",
    ]
    # the PNG holds blue-green-red, so any viewer shows red
    on_disk = cv2.imread(str(path / f"camera_color_image_raw/{T0}.png"))
    assert on_disk[0, 0].tolist() == [0, 0, 255]
    assert (path / "odometry.tum").read_text().splitlines()[1].startswith("1700000000.000000007 ")
    manifest = yaml.safe_load((path / "recording.yaml").read_text())
    assert (
        manifest["sensors"]["camera_color_image_raw"]["camera_info_topic"]
        == "/camera/color/camera_info"
    )
    with FolderRecording(path) as rec:
        (image,) = [m.record for m in rec.messages(["/camera/color/image_raw"])]
    assert isinstance(image, ImageRecord) and np.array_equal(image.pixels, rgb)


def test_writer_keeps_first_calibration_and_frame_with_a_warning(tmp_path: Path) -> None:
    info = CameraInfoRecord(
        T0, "cam", 5, 4, "plumb_bob", np.zeros(5), np.eye(3), np.eye(3), np.eye(3, 4)
    )
    changed = CameraInfoRecord(
        T0, "cam", 5, 4, "plumb_bob", np.ones(5), np.eye(3), np.eye(3), np.eye(3, 4)
    )
    image = np.zeros((4, 5), np.uint8)
    with open_writer(tmp_path / "rec", format="folder") as w:
        w.add_topic("/cam/image", "sensor_msgs/msg/Image")
        w.add_topic("/cam/camera_info", "sensor_msgs/msg/CameraInfo")
        w.write("/cam/image", ImageRecord(T0, "cam", "mono8", image))
        w.write("/cam/camera_info", info)
        with pytest.warns(DataQualityWarning, match="changed during the recording"):
            w.write("/cam/camera_info", changed)
        with pytest.warns(DataQualityWarning, match="changed frame_id"):
            w.write("/cam/image", ImageRecord(T0 + 1, "other", "mono8", image))
        with pytest.raises(Exception, match="two messages with stamp"):
            w.write("/cam/image", ImageRecord(T0, "cam", "mono8", image))
    with FolderRecording(tmp_path / "rec") as rec:
        infos = [m.record for m in rec.messages(["/cam/camera_info"])]
    assert len(infos) == 2
    assert all(isinstance(i, CameraInfoRecord) and not i.D.any() for i in infos)


def test_camera_info_without_its_image_topic_is_refused(tmp_path: Path) -> None:
    info = CameraInfoRecord(
        T0, "cam", 5, 4, "plumb_bob", np.zeros(5), np.eye(3), np.eye(3), np.eye(3, 4)
    )
    with (
        pytest.raises(Exception, match="which image topic"),
        open_writer(tmp_path / "rec", format="folder") as w,
    ):
        w.add_topic("/cam/camera_info", "sensor_msgs/msg/CameraInfo")
        w.write("/cam/camera_info", info)
    assert list(tmp_path.iterdir()) == []


def test_one_env_csv_serves_both_ambient_sensors(tmp_path: Path) -> None:
    """The issue's layout: `env.csv` with temperature and humidity columns side by side."""
    from anomap.io.recording import open_recording
    from anomap.sim.sample import write_sample_recording

    rec = write_sample_recording(tmp_path / "rec", format="folder", duration_s=2.0)
    (rec / "env_temperature.csv").unlink()
    (rec / "env_humidity.csv").unlink()
    (rec / "env.csv").write_text(
        "stamp_ns,temperature_c,relative_humidity\n"
        "1700000000500000000,21.0,0.45\n1700000001500000000,21.5,0.5\n"
    )
    manifest = (rec / "recording.yaml").read_text()
    manifest = manifest.replace("files: env_temperature.csv", "files: env.csv")
    manifest = manifest.replace("files: env_humidity.csv", "files: env.csv")
    (rec / "recording.yaml").write_text(manifest)
    with open_recording(rec) as recording:
        temps = [m.record.value for m in recording.messages(["/env/temperature"])]  # type: ignore[union-attr]
        hums = [m.record.value for m in recording.messages(["/env/humidity"])]  # type: ignore[union-attr]
    assert temps == [21.0, 21.5]
    assert hums == [0.45, 0.5]
