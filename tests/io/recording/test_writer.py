"""Recording writers: every record type to every format and back, atomicity, overwrite."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from anomap.core.pointcloud import PointCloud
from anomap.core.records import (
    CameraInfoRecord,
    ImageRecord,
    ImuRecord,
    ScalarRecord,
    ScanRecord,
    SensorRecord,
    TransformRecord,
    TransformsRecord,
)
from anomap.core.transforms import T_from_translation_quat
from anomap.errors import InputError
from anomap.io.recording import open_recording
from anomap.io.recording.encode import (
    OUSTER_LAYOUT,
    VELODYNE_LAYOUT,
    encode_record,
    generic_layout,
    typestore_for,
)
from anomap.io.recording.writer import WRITER_FORMATS, open_writer

T0 = 1_700_000_000_123_456_789
MS = 1_000_000


def assert_same_record(a: Any, b: Any, path: str = "record") -> None:
    """Equal records: arrays bit for bit with dtype and shape; transforms to 1e-12 (they pass
    through a quaternion)."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), f"{path}: {type(a).__name__} != {type(b).__name__}"
        for f in dataclasses.fields(a):
            assert_same_record(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_record(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        x, y = np.asarray(a), np.asarray(b)
        if path.endswith("T_parent_child"):
            np.testing.assert_allclose(x, y, atol=1e-12, err_msg=path)
        else:
            assert (x.dtype, x.shape) == (y.dtype, y.shape), f"{path}: {x.dtype}{x.shape}"
            assert np.array_equal(x, y, equal_nan=True), path
    elif hasattr(a, "items"):
        assert set(a) == set(b), f"{path}: {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same_record(a[k], b[k], f"{path}[{k!r}]")
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def _T(t: tuple[float, float, float], q: tuple[float, float, float, float]) -> np.ndarray:
    return np.asarray(T_from_translation_quat(np.array(t), np.array(q)))


def _cloud(n: int, seed: int) -> PointCloud:
    rng = np.random.default_rng(seed)
    positions = rng.normal(0, 5, (n, 3)).astype(np.float32).astype(np.float64)
    time = np.sort(rng.uniform(0, 0.1, n)).astype(np.float32)
    return PointCloud(
        positions,
        {
            "intensity": rng.uniform(0, 255, n).astype(np.float32),
            "ring": rng.integers(0, 16, n).astype(np.uint16),
            "time": time,
            "time_offset_s": time.astype(np.float64),
        },
    )


def _generic_cloud(n: int) -> PointCloud:
    rng = np.random.default_rng(7)
    positions = rng.normal(0, 5, (n, 3)).astype(np.float32).astype(np.float64)
    return PointCloud(
        positions,
        {
            "intensity": rng.integers(0, 65535, n).astype(np.uint16),
            "label": rng.integers(-100, 100, n).astype(np.int8),
            "range_m": rng.uniform(0, 100, n),
            "rgb": rng.integers(0, 256, (n, 3)).astype(np.uint8),
        },
    )


# topic, msgtype, add_topic options, records (each logged 30 ms after its stamp)
Spec = tuple[str, str, dict[str, Any], list[SensorRecord]]


def all_specs() -> list[Spec]:
    """One topic per record type and encoding the writers handle, three messages each."""
    rng = np.random.default_rng(0)
    stamps = [T0 + i * 100 * MS for i in range(3)]
    K = np.array([[160.0, 0.0, 80.0], [0.0, 161.0, 60.5], [0.0, 0.0, 1.0]])
    P = np.hstack([K, np.zeros((3, 1))])
    D = np.array([-0.1, 0.01, 0.001, -0.002, 0.0])
    q = np.array([0.1, -0.2, 0.3, 0.9])
    q /= np.linalg.norm(q)
    T_base_lidar = _T((0.1, 0.0, 0.3), (0.0, 0.0, 0.0, 1.0))
    T_base_cam = _T((0.3, 0.05, 0.2), (-0.5, 0.5, -0.5, 0.5))

    def images(encoding: str, make: Any) -> list[SensorRecord]:
        return [ImageRecord(s, "cam_optical", encoding, make()) for s in stamps]

    f32 = rng.normal(300, 10, (12, 16)).astype(np.float32)
    f32[0, 0] = np.nan
    return [
        (
            "/lidar/velodyne",
            "sensor_msgs/msg/PointCloud2",
            {"layout": "velodyne", "sensor": "velodyne"},
            [ScanRecord(s, "velodyne", _cloud(50, i)) for i, s in enumerate(stamps)],
        ),
        (
            "/lidar/generic",
            "sensor_msgs/msg/PointCloud2",
            {},
            [ScanRecord(s, "lidar", _generic_cloud(40)) for s in stamps],
        ),
        (
            "/cam/mono16",
            "sensor_msgs/msg/Image",
            {},
            images("16UC1", lambda: rng.integers(0, 65535, (12, 16)).astype(np.uint16)),
        ),
        ("/cam/float", "sensor_msgs/msg/Image", {}, images("32FC1", lambda: f32.copy())),
        (
            "/cam/rgb",
            "sensor_msgs/msg/Image",
            {"sensor": "rgb"},
            images("rgb8", lambda: rng.integers(0, 256, (12, 16, 3)).astype(np.uint8)),
        ),
        (
            "/cam/bgra",
            "sensor_msgs/msg/Image",
            {},
            images("bgra8", lambda: rng.integers(0, 256, (12, 16, 4)).astype(np.uint8)),
        ),
        (
            "/cam/f64",
            "sensor_msgs/msg/Image",
            {},
            images("64FC1", lambda: rng.normal(size=(12, 16))),
        ),
        (
            "/cam/rgb_info",
            "sensor_msgs/msg/CameraInfo",
            {"sensor": "rgb"},
            [
                CameraInfoRecord(s, "cam_optical", 16, 12, "plumb_bob", D, K, np.eye(3), P)
                for s in stamps
            ],
        ),
        (
            "/imu/data",
            "sensor_msgs/msg/Imu",
            {},
            [
                ImuRecord(
                    s,
                    "imu_link",
                    rng.normal(size=3),
                    rng.normal(size=3) + np.array([0, 0, 9.81]),
                    q.copy() if i != 1 else None,
                )
                for i, s in enumerate(stamps)
            ],
        ),
        (
            "/env/temperature",
            "sensor_msgs/msg/Temperature",
            {},
            [
                ScalarRecord(s, "env", 21.25 + i, 0.01, "temperature_c")
                for i, s in enumerate(stamps)
            ],
        ),
        (
            "/env/humidity",
            "sensor_msgs/msg/RelativeHumidity",
            {},
            [
                ScalarRecord(s, "env", 0.4 + i / 10, 1e-4, "relative_humidity")
                for i, s in enumerate(stamps)
            ],
        ),
        (
            "/odom",
            "nav_msgs/msg/Odometry",
            {},
            [
                TransformRecord(s, "odom", "base_link", _T((i, 2.0, 0.5), tuple(q)))
                for i, s in enumerate(stamps)
            ],
        ),
        (
            "/tf",
            "tf2_msgs/msg/TFMessage",
            {},
            [
                TransformsRecord(
                    s,
                    (
                        TransformRecord(s, "odom", "base_link", _T((i, 0.0, 0.0), tuple(q))),
                        TransformRecord(s, "base_link", "arm", _T((0.0, i, 0.0), (0, 0, 0, 1))),
                    ),
                )
                for i, s in enumerate(stamps)
            ],
        ),
        (
            "/tf_static",
            "tf2_msgs/msg/TFMessage",
            {"latched": True},
            [
                TransformsRecord(
                    stamps[0],
                    (
                        TransformRecord(stamps[0], "base_link", "velodyne", T_base_lidar, True),
                        TransformRecord(stamps[0], "base_link", "cam_optical", T_base_cam, True),
                    ),
                )
            ],
        ),
    ]


def _path(tmp_path: Path, fmt: str, name: str = "rec") -> Path:
    return tmp_path / (f"{name}.bag" if fmt == "ros1" else name)


def _write_all(path: Path, fmt: str, specs: list[Spec]) -> None:
    with open_writer(path, format=fmt) as w:  # type: ignore[arg-type]
        for topic, msgtype, opts, _ in specs:
            w.add_topic(topic, msgtype, **opts)
        for i in range(3):
            for topic, _, _, records in specs:
                if i < len(records):
                    w.write(topic, records[i], log_ns=records[i].stamp_ns + 30 * MS)


@pytest.mark.parametrize("fmt", WRITER_FORMATS)
def test_every_record_round_trips(tmp_path: Path, fmt: str) -> None:
    specs = all_specs()
    path = _path(tmp_path, fmt)
    _write_all(path, fmt, specs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with open_recording(path) as rec:
            topics = rec.topics()
            got: dict[str, list[Any]] = {}
            for m in rec.messages():
                got.setdefault(m.topic, []).append(m)
            assert rec.damage is None
    for topic, msgtype, _, records in specs:
        assert topics[topic].msgtype == msgtype
        assert topics[topic].count == len(records)
        assert [m.msgtype for m in got[topic]] == [msgtype] * len(records)
        for written, message in zip(records, got[topic], strict=True):
            assert_same_record(written, message.record, topic)
            # a folder keeps the constant delay of each sensor (tf_static: none)
            offset = 0 if fmt == "folder" and topic == "/tf_static" else 30 * MS
            assert message.log_ns == written.stamp_ns + offset


def test_log_time_defaults_to_stamp_and_orders_messages(tmp_path: Path) -> None:
    path = tmp_path / "rec"
    with open_writer(path, format="ros2-mcap") as w:
        w.add_topic("/t", "sensor_msgs/Temperature")  # ROS 1 spelling is accepted
        w.write("/t", ScalarRecord(T0, "env", 20.0, 0.0, "temperature_c"))
        w.write("/t", ScalarRecord(T0 + 1, "env", 21.0, 0.0, "temperature_c"), log_ns=T0 + 99)
    with open_recording(path) as rec:
        assert [m.log_ns for m in rec.messages()] == [T0, T0 + 99]
        assert rec.topics()["/t"].msgtype == "sensor_msgs/msg/Temperature"


def _raw_messages(path: Path) -> dict[str, list[Any]]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list[Any]] = {}
    with AnyReader([path], default_typestore=typestore_for("ros2")) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append((conn, reader.deserialize(raw, conn.msgtype)))
    return out


@pytest.mark.parametrize("fmt", ["ros1", "ros2-sqlite3"])
def test_velodyne_and_ouster_layouts_are_the_drivers(tmp_path: Path, fmt: str) -> None:
    cloud = _cloud(30, 1).with_fields(reflectivity=np.arange(30, dtype=np.uint16))
    scan = ScanRecord(T0, "os_sensor", cloud)
    path = _path(tmp_path, fmt)
    with open_writer(path, format=fmt) as w:  # type: ignore[arg-type]
        w.add_topic("/velodyne_points", "sensor_msgs/msg/PointCloud2", layout="velodyne")
        w.add_topic("/ouster/points", "sensor_msgs/msg/PointCloud2", layout=OUSTER_LAYOUT)
        w.write("/velodyne_points", scan)
        w.write("/ouster/points", scan)
    raw = _raw_messages(path)
    ((_, velo),) = raw["/velodyne_points"]
    assert velo.point_step == 22 and velo.row_step == 22 * 30 and velo.height == 1
    assert [(f.name, f.offset, f.datatype, f.count) for f in velo.fields] == [
        ("x", 0, 7, 1),
        ("y", 4, 7, 1),
        ("z", 8, 7, 1),
        ("intensity", 12, 7, 1),
        ("ring", 16, 4, 1),
        ("time", 18, 7, 1),
    ]
    points = np.frombuffer(velo.data.tobytes(), VELODYNE_LAYOUT.numpy_dtype())
    assert np.array_equal(points["ring"], cloud.fields["ring"])
    assert np.array_equal(points["x"], cloud.positions[:, 0].astype(np.float32))
    ((_, ouster),) = raw["/ouster/points"]
    assert ouster.point_step == 48
    assert [(f.name, f.offset, f.datatype) for f in ouster.fields] == [
        ("x", 0, 7),
        ("y", 4, 7),
        ("z", 8, 7),
        ("intensity", 16, 7),
        ("t", 20, 6),
        ("reflectivity", 24, 4),
        ("ring", 26, 4),
        ("ambient", 28, 4),
        ("range", 32, 6),
    ]
    opoints = np.frombuffer(ouster.data.tobytes(), OUSTER_LAYOUT.numpy_dtype())
    # t: uint32 ns from time_offset_s; range: mm from the positions (the driver's conventions)
    expected_t = np.rint(cloud.fields["time_offset_s"] * 1e9).astype(np.uint32)
    assert np.array_equal(opoints["t"], expected_t)
    expected_mm = np.rint(np.linalg.norm(cloud.positions, axis=1) * 1000).astype(np.uint32)
    assert np.array_equal(opoints["range"], expected_mm)
    assert np.array_equal(opoints["reflectivity"], np.arange(30))
    assert not opoints["ambient"].any()
    with open_recording(path) as rec:
        decoded = {m.topic: m.record for m in rec.messages()}
    ouster_scan = decoded["/ouster/points"]
    assert isinstance(ouster_scan, ScanRecord)
    np.testing.assert_allclose(
        ouster_scan.cloud.fields["time_offset_s"], cloud.fields["time_offset_s"], atol=1e-9
    )


def test_ros1_headers_carry_seq_and_upper_case_camera_info(tmp_path: Path) -> None:
    info = CameraInfoRecord(
        T0, "cam", 4, 3, "plumb_bob", np.zeros(5), np.eye(3), np.eye(3), np.eye(3, 4)
    )
    path = tmp_path / "rec.bag"
    with open_writer(path, format="ros1") as w:
        w.add_topic("/cam/camera_info", "sensor_msgs/msg/CameraInfo")
        w.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        for i in range(3):
            w.write("/cam/camera_info", dataclasses.replace(info, stamp_ns=T0 + i))
        w.write("/tf_static", TransformsRecord(T0, (TransformRecord(T0, "a", "b", np.eye(4)),)))
    raw = _raw_messages(path)
    assert [m.header.seq for _, m in raw["/cam/camera_info"]] == [0, 1, 2]
    conn, msg = raw["/cam/camera_info"][0]
    assert msg.K.tolist() == np.eye(3).ravel().tolist() and msg.D.size == 5
    assert msg.header.stamp.sec == T0 // 10**9 and msg.header.stamp.nanosec == T0 % 10**9
    static_conn, _ = raw["/tf_static"][0]
    assert static_conn.ext.latching == 1
    assert conn.ext.latching == 0


@pytest.mark.parametrize("fmt", ["ros2-sqlite3", "ros2-mcap"])
def test_ros2_tf_static_is_transient_local(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / "rec"
    with open_writer(path, format=fmt) as w:  # type: ignore[arg-type]
        w.add_topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True)
        w.add_topic("/tf", "tf2_msgs/msg/TFMessage")
        tf = TransformsRecord(T0, (TransformRecord(T0, "a", "b", np.eye(4)),))
        w.write("/tf_static", tf)
        w.write("/tf", tf)
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in meta["topics_with_message_count"]
    }
    assert qos["/tf_static"][0]["durability"] == "transient_local"
    assert qos["/tf_static"][0]["reliability"] == "reliable"
    assert qos["/tf"][0]["durability"] == "volatile"
    storage = "rec.db3" if fmt == "ros2-sqlite3" else "rec.mcap"
    assert meta["relative_file_paths"] == [storage]
    assert sorted(p.name for p in path.iterdir()) == sorted(["metadata.yaml", storage])


@pytest.mark.parametrize("fmt", WRITER_FORMATS)
def test_refuses_to_overwrite_unless_asked(tmp_path: Path, fmt: str) -> None:
    path = _path(tmp_path, fmt)
    record = ScalarRecord(T0, "env", 20.0, 0.0, "temperature_c")

    def write(value: float, **kw: Any) -> None:
        with open_writer(path, format=fmt, **kw) as w:  # type: ignore[arg-type]
            w.add_topic("/t", "sensor_msgs/msg/Temperature")
            w.write("/t", dataclasses.replace(record, value=value))

    write(20.0)
    with pytest.raises(InputError, match=r"exists already.*overwrite=True"):
        write(30.0)
    write(40.0, overwrite=True)
    with open_recording(path) as rec:
        values = [m.record.value for m in rec.messages()]  # type: ignore[union-attr]
    assert values == [40.0]
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


@pytest.mark.parametrize("fmt", WRITER_FORMATS)
def test_crash_inside_with_leaves_nothing(tmp_path: Path, fmt: str) -> None:
    path = _path(tmp_path, fmt)
    specs = all_specs()
    with pytest.raises(RuntimeError, match="boom"), open_writer(path, format=fmt) as w:  # type: ignore[arg-type]
        for topic, msgtype, opts, _ in specs:
            w.add_topic(topic, msgtype, **opts)
        for topic, _, _, records in specs:
            w.write(topic, records[0])
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_crash_keeps_the_previous_recording(tmp_path: Path) -> None:
    path = tmp_path / "rec"
    record = ScalarRecord(T0, "env", 20.0, 0.0, "temperature_c")
    with open_writer(path, format="ros2-sqlite3") as w:
        w.add_topic("/t", "sensor_msgs/msg/Temperature")
        w.write("/t", record)
    before = {p.name: p.read_bytes() for p in path.iterdir()}
    with pytest.raises(InputError), open_writer(path, format="ros2-sqlite3", overwrite=True) as w:
        w.add_topic("/t", "sensor_msgs/msg/Temperature")
        w.write("/t", ScalarRecord(T0, "env", 0.5, 0.0, "relative_humidity"))
    assert {p.name: p.read_bytes() for p in path.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["rec"]


def test_writer_rejects_misuse(tmp_path: Path) -> None:
    scalar = ScalarRecord(T0, "env", 20.0, 0.0, "temperature_c")
    with open_writer(tmp_path / "rec", format="ros2-sqlite3") as w:
        with pytest.raises(InputError, match="add_topic"):
            w.write("/t", scalar)
        with pytest.raises(InputError, match="start with '/'"):
            w.add_topic("t", "sensor_msgs/msg/Temperature")
        with pytest.raises(InputError, match="cannot write messages of type"):
            w.add_topic("/s", "std_msgs/msg/String")
        w.add_topic("/t", "sensor_msgs/msg/Temperature")
        w.add_topic("/h", "sensor_msgs/msg/RelativeHumidity")
        with pytest.raises(InputError, match="added twice"):
            w.add_topic("/t", "sensor_msgs/msg/Temperature")
        w.add_topic("/imu", "sensor_msgs/msg/Imu")
        with pytest.raises(InputError, match=r"ScalarRecord cannot be written as .*Imu"):
            w.write("/imu", scalar)
        with pytest.raises(InputError, match="temperature_c reading cannot be written as"):
            w.write("/h", scalar)
    with pytest.raises(InputError, match="closed"):
        w.write("/t", scalar)
    with pytest.raises(InputError, match="unknown recording format"):
        open_writer(tmp_path / "x", format="zip")  # type: ignore[arg-type]


def test_encode_checks_images_and_fields() -> None:
    ts = typestore_for("ros2")
    bad = ImageRecord(T0, "cam", "rgb8", np.zeros((4, 4), np.uint8))
    with pytest.raises(InputError, match="rgb8 needs 3 channel"):
        encode_record(bad, typestore=ts)
    cloud = PointCloud(np.zeros((3, 3)), {"stamp": np.zeros(3, np.int64)})
    with pytest.raises(InputError, match="64-bit integers"):
        generic_layout(cloud)
    image = ImageRecord(T0, "cam", "16UC1", np.arange(12, dtype=">u2").reshape(3, 4))
    msg: Any = encode_record(image, typestore=ts)
    assert msg.step == 8 and msg.is_bigendian == 0
    assert np.array_equal(msg.data.view("<u2"), np.arange(12))
    odom: Any = encode_record(
        TransformRecord(T0, "odom", "base_link", np.eye(4)), typestore=ts, as_odometry=True
    )
    assert odom.child_frame_id == "base_link" and odom.header.frame_id == "odom"
    imu: Any = encode_record(ImuRecord(T0, "imu", np.zeros(3), np.zeros(3), None), typestore=ts)
    assert imu.orientation_covariance[0] == -1.0
