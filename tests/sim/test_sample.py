"""The sample robot-rig recording: topics, counts, timing, physics, determinism."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from anomap.core.records import CameraInfoRecord, ImageRecord, ImuRecord, ScanRecord
from anomap.errors import InputError
from anomap.io.recording import open_recording
from anomap.io.recording.writer import WRITER_FORMATS
from anomap.rig.model import Rig
from anomap.sim.sample import (
    EXTRINSICS,
    ROOM_MAX_M,
    ROOM_MIN_M,
    SAMPLE_RIG,
    START_NS,
    expected_counts,
    sample_messages,
    sample_T_odom_base,
    write_sample_recording,
)

DURATION_S = 1.0


def _path(root: Path, fmt: str) -> Path:
    return root / ("sample.bag" if fmt == "ros1" else f"sample_{fmt}")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("sample")
    return {
        fmt: write_sample_recording(_path(root, fmt), format=fmt, duration_s=DURATION_S)
        for fmt in WRITER_FORMATS
    }


def test_expected_counts() -> None:
    assert expected_counts(6.0) == {
        "/velodyne_points": 60,
        "/imu/data": 600,
        "/thermal/image_raw": 12,
        "/thermal/camera_info": 12,
        "/acoustic/spl": 12,
        "/acoustic/camera_info": 12,
        "/env/temperature": 6,
        "/env/humidity": 6,
        "/tf": 300,
        "/odom": 300,
        "/tf_static": 1,
    }
    with pytest.raises(InputError, match="positive"):
        expected_counts(0.0)


@pytest.mark.parametrize("fmt", WRITER_FORMATS)
def test_every_format_lists_the_topics_and_counts(recordings: dict[str, Path], fmt: str) -> None:
    with open_recording(recordings[fmt]) as rec:
        topics = rec.topics()
        counts = {name: info.count for name, info in topics.items()}
        read: dict[str, int] = {}
        for m in rec.messages():
            read[m.topic] = read.get(m.topic, 0) + 1
    assert counts == expected_counts(DURATION_S)
    assert read == counts
    assert topics["/velodyne_points"].msgtype == "sensor_msgs/msg/PointCloud2"
    assert topics["/odom"].msgtype == "nav_msgs/msg/Odometry"
    assert topics["/env/humidity"].msgtype == "sensor_msgs/msg/RelativeHumidity"


def test_sample_rig_matches_the_recording(recordings: dict[str, Path]) -> None:
    rig = Rig.model_validate(SAMPLE_RIG)
    counts = expected_counts(DURATION_S)
    for sensor in rig.sensors.values():
        assert sensor.topic in counts
        if sensor.camera_info_topic is not None:
            assert sensor.camera_info_topic in counts


@pytest.mark.parametrize("fmt", ["ros2-mcap", "folder"])
def test_log_time_is_later_than_the_stamp(recordings: dict[str, Path], fmt: str) -> None:
    delays: dict[str, set[int]] = {}
    with open_recording(recordings[fmt]) as rec:
        for m in rec.messages():
            delays.setdefault(m.topic, set()).add(m.log_ns - m.stamp_ns)
    ms = 1_000_000
    assert delays["/velodyne_points"] == {100 * ms}  # logged when the 100 ms sweep ends
    assert delays["/thermal/image_raw"] == {20 * ms}
    assert delays["/acoustic/camera_info"] == {20 * ms}
    assert delays["/imu/data"] == {1 * ms}
    assert delays["/tf_static"] == {0}


def test_velodyne_scan_has_the_vlp16_pattern(recordings: dict[str, Path]) -> None:
    from rosbags.highlevel import AnyReader

    with AnyReader([recordings["ros1"]]) as reader:
        conns = [c for c in reader.connections if c.topic == "/velodyne_points"]
        _, _, raw = next(reader.messages(connections=conns))
        msg: Any = reader.deserialize(raw, conns[0].msgtype)
    assert msg.point_step == 22 and msg.header.frame_id == "velodyne"
    assert [f.name for f in msg.fields] == ["x", "y", "z", "intensity", "ring", "time"]
    with open_recording(recordings["ros1"]) as rec:
        scan = next(m.record for m in rec.messages(["/velodyne_points"]))
    assert isinstance(scan, ScanRecord)
    ring = scan.cloud.fields["ring"]
    assert ring.dtype == np.uint16 and sorted(np.unique(ring).tolist()) == list(range(16))
    time = scan.cloud.fields["time_offset_s"]
    assert time.min() >= 0.0 and time.max() < 0.1 and np.all(np.diff(time) >= 0)
    # ring 0 is the lowest beam (-15 deg), ring 15 the highest (+15 deg)
    elevation = np.degrees(
        np.arcsin(scan.cloud.positions[:, 2] / np.linalg.norm(scan.cloud.positions, axis=1))
    )
    assert abs(np.median(elevation[ring == 0]) + 15) < 0.5
    assert abs(np.median(elevation[ring == 15]) - 15) < 0.5


def test_lidar_points_lie_on_the_room_walls() -> None:
    scan = next(r for _, _, t, r in sample_messages(0.2, seed=1) if t == "/velodyne_points")
    assert isinstance(scan, ScanRecord)
    # each point moved to the odom frame with the sensor pose at its firing time
    t_s = (scan.stamp_ns - START_NS) / 1e9 + scan.cloud.fields["time_offset_s"]
    T_ov = sample_T_odom_base(t_s) @ EXTRINSICS["velodyne"]
    p = np.einsum("nij,nj->ni", T_ov[:, :3, :3], scan.cloud.positions) + T_ov[:, :3, 3]
    to_wall = np.minimum(np.abs(p - ROOM_MIN_M), np.abs(p - ROOM_MAX_M)).min(axis=1)
    assert np.percentile(to_wall, 99) < 0.04  # 1 cm range noise
    assert np.all(p > ROOM_MIN_M - 0.1) and np.all(p < ROOM_MAX_M + 0.1)


def test_imu_measures_gravity_and_cameras_see_the_faults() -> None:
    imu: list[ImuRecord] = []
    thermal_max_c: list[float] = []
    acoustic_max_db: list[float] = []
    infos: list[CameraInfoRecord] = []
    for _, _, topic, rec in sample_messages(2.0, seed=0):
        if isinstance(rec, ImuRecord):
            imu.append(rec)
        elif isinstance(rec, ImageRecord) and topic == "/thermal/image_raw":
            assert rec.encoding == "16UC1" and rec.pixels.shape == (120, 160)
            thermal_max_c.append(float(rec.pixels.max()) / 100 - 273.15)
        elif isinstance(rec, ImageRecord):
            assert rec.encoding == "32FC1" and rec.pixels.shape == (48, 64)
            acoustic_max_db.append(float(rec.pixels.max()))
        elif isinstance(rec, CameraInfoRecord):
            infos.append(rec)
    accel = np.array([r.linear_acceleration_m_s2 for r in imu])
    assert abs(np.linalg.norm(accel.mean(axis=0)) - 9.80665) < 0.05
    assert all(r.orientation_xyzw is not None for r in imu)
    assert min(thermal_max_c) > 35.0  # the hot spot: 25 K above a ~20 degC wall
    assert min(acoustic_max_db) > 50.0  # the leak, over a 38 dB background
    thermal = next(i for i in infos if i.frame_id == "thermal_optical_frame")
    # FLIR A70's 51 deg horizontal field of view at 160 px (TA-Mapping, Eq. 4)
    assert thermal.K[0, 0] == pytest.approx(80 / np.tan(np.radians(25.5)))


@pytest.mark.parametrize("fmt", WRITER_FORMATS)
def test_same_seed_same_bytes(tmp_path: Path, fmt: str) -> None:
    def digest(path: Path) -> dict[str, str]:
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        return {
            str(p.relative_to(path.parent if path.is_file() else path)): hashlib.sha256(
                p.read_bytes()
            ).hexdigest()
            for p in files
        }

    a = write_sample_recording(_path(tmp_path / "a", fmt), format=fmt, duration_s=0.5, seed=3)
    b = write_sample_recording(_path(tmp_path / "b", fmt), format=fmt, duration_s=0.5, seed=3)
    c = write_sample_recording(_path(tmp_path / "c", fmt), format=fmt, duration_s=0.5, seed=4)
    assert digest(a) == digest(b)
    assert digest(a) != digest(c)


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    path = write_sample_recording(tmp_path / "s", duration_s=0.1)
    with pytest.raises(InputError, match="exists already"):
        write_sample_recording(path, duration_s=0.1)
    write_sample_recording(path, duration_s=0.1, overwrite=True)
