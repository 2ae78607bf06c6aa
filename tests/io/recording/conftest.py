"""Fixtures that build ROS messages and write small bags with rosbags' own writers.

Messages are built with rosbags typestores (ROS 1 Noetic, ROS 2 Humble), so the tests do not
depend on anomap's bag writer. Every sample message is logged 100 ms after its header stamp, so
a test can tell header time from log time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pytest

BagFormat = Literal["ros1", "ros2-sqlite3", "ros2-mcap"]
FORMATS: tuple[BagFormat, ...] = ("ros1", "ros2-sqlite3", "ros2-mcap")

#: log time - header stamp of every sample message
LOG_DELAY_NS = 100_000_000
T0_NS = 1_700_000_000_123_456_789


@dataclass(frozen=True)
class Item:
    """One message to write: topic, type (ROS 2 spelling), log time, message object."""

    topic: str
    msgtype: str
    log_ns: int
    msg: Any


class MsgFactory:
    """Builds messages of one typestore (ROS 1 or ROS 2 field spellings)."""

    Item = Item

    def __init__(self, ros1: bool) -> None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self.ros1 = ros1
        self.ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if ros1 and "tf2_msgs/msg/TFMessage" not in self.ts.fielddefs:
            self.ts.register(
                get_types_from_msg(
                    "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
                )
            )
        self.T = self.ts.types

    # ---- serialisation ----

    def serialize(self, msg: Any, msgtype: str, *, little_endian: bool = True) -> bytes:
        if self.ros1:
            return bytes(self.ts.serialize_ros1(msg, msgtype))
        return bytes(self.ts.serialize_cdr(msg, msgtype, little_endian=little_endian))

    def roundtrip(self, msg: Any, msgtype: str) -> Any:
        """The message as a reader sees it: serialised, then deserialised."""
        raw = self.serialize(msg, msgtype)
        if self.ros1:
            return self.ts.deserialize_ros1(raw, msgtype)
        return self.ts.deserialize_cdr(raw, msgtype)

    # ---- message builders ----

    def time(self, stamp_ns: int) -> Any:
        return self.T["builtin_interfaces/msg/Time"](stamp_ns // 10**9, stamp_ns % 10**9)

    def header(self, stamp_ns: int, frame_id: str = "base_link") -> Any:
        H = self.T["std_msgs/msg/Header"]
        if self.ros1:
            return H(0, self.time(stamp_ns), frame_id)
        return H(self.time(stamp_ns), frame_id)

    def image(
        self,
        stamp_ns: int,
        data: np.ndarray,
        *,
        height: int,
        width: int,
        encoding: str,
        step: int,
        bigendian: bool = False,
        frame_id: str = "camera",
    ) -> Any:
        return self.T["sensor_msgs/msg/Image"](
            self.header(stamp_ns, frame_id),
            height,
            width,
            encoding,
            int(bigendian),
            step,
            np.ascontiguousarray(data, dtype=np.uint8).reshape(-1),
        )

    def image_from_pixels(self, stamp_ns: int, pixels: np.ndarray, encoding: str, **kw: Any) -> Any:
        h, w = pixels.shape[:2]
        return self.image(
            stamp_ns,
            np.frombuffer(np.ascontiguousarray(pixels).tobytes(), np.uint8),
            height=h,
            width=w,
            encoding=encoding,
            step=pixels.strides[0] if pixels.ndim > 1 else pixels.itemsize,
            **kw,
        )

    def compressed(self, stamp_ns: int, data: bytes, fmt: str, frame_id: str = "camera") -> Any:
        return self.T["sensor_msgs/msg/CompressedImage"](
            self.header(stamp_ns, frame_id), fmt, np.frombuffer(data, dtype=np.uint8).copy()
        )

    def camera_info(
        self,
        stamp_ns: int,
        *,
        K: np.ndarray,
        D: np.ndarray,
        width: int = 640,
        height: int = 480,
        model: str = "plumb_bob",
        frame_id: str = "camera",
    ) -> Any:
        P = np.zeros((3, 4))
        P[:, :3] = K
        roi = self.T["sensor_msgs/msg/RegionOfInterest"](0, 0, 0, 0, False)
        return self.T["sensor_msgs/msg/CameraInfo"](
            self.header(stamp_ns, frame_id),
            height,
            width,
            model,
            np.asarray(D, dtype=np.float64),
            np.asarray(K, dtype=np.float64).ravel(),
            np.eye(3).ravel(),
            P.ravel(),
            0,
            0,
            roi,
        )

    def pointfield(self, name: str, offset: int, datatype: int, count: int = 1) -> Any:
        return self.T["sensor_msgs/msg/PointField"](name, offset, datatype, count)

    def pointcloud2(
        self,
        stamp_ns: int,
        fields: list[Any],
        data: bytes,
        *,
        width: int,
        height: int = 1,
        point_step: int,
        row_step: int | None = None,
        bigendian: bool = False,
        frame_id: str = "lidar",
    ) -> Any:
        return self.T["sensor_msgs/msg/PointCloud2"](
            self.header(stamp_ns, frame_id),
            height,
            width,
            fields,
            bigendian,
            point_step,
            width * point_step if row_step is None else row_step,
            np.frombuffer(data, dtype=np.uint8).copy(),
            True,
        )

    def xyz_cloud(self, stamp_ns: int, xyz: np.ndarray, frame_id: str = "lidar") -> Any:
        pts = np.ascontiguousarray(xyz, dtype="<f4")
        fields = [self.pointfield(n, 4 * i, 7) for i, n in enumerate("xyz")]
        return self.pointcloud2(
            stamp_ns, fields, pts.tobytes(), width=len(pts), point_step=12, frame_id=frame_id
        )

    def vector3(self, x: float, y: float, z: float) -> Any:
        return self.T["geometry_msgs/msg/Vector3"](x, y, z)

    def quaternion(self, x: float, y: float, z: float, w: float) -> Any:
        return self.T["geometry_msgs/msg/Quaternion"](x, y, z, w)

    def imu(
        self,
        stamp_ns: int,
        *,
        gyro: tuple[float, float, float] = (0.1, 0.2, 0.3),
        accel: tuple[float, float, float] = (0.0, 0.0, 9.81),
        orientation: tuple[float, float, float, float] | None = (0.0, 0.0, 0.0, 1.0),
        frame_id: str = "imu",
    ) -> Any:
        cov = np.zeros(9)
        q = orientation or (0.0, 0.0, 0.0, 0.0)
        if orientation is None:
            cov[0] = -1.0
        return self.T["sensor_msgs/msg/Imu"](
            self.header(stamp_ns, frame_id),
            self.quaternion(*q),
            cov,
            self.vector3(*gyro),
            np.zeros(9),
            self.vector3(*accel),
            np.zeros(9),
        )

    def temperature(self, stamp_ns: int, value: float, variance: float = 0.01) -> Any:
        return self.T["sensor_msgs/msg/Temperature"](self.header(stamp_ns, "env"), value, variance)

    def humidity(self, stamp_ns: int, value: float, variance: float = 0.001) -> Any:
        return self.T["sensor_msgs/msg/RelativeHumidity"](
            self.header(stamp_ns, "env"), value, variance
        )

    def pose(self, t: tuple[float, float, float], q: tuple[float, float, float, float]) -> Any:
        return self.T["geometry_msgs/msg/Pose"](
            self.T["geometry_msgs/msg/Point"](*t), self.quaternion(*q)
        )

    def pose_stamped(self, stamp_ns: int, t: Any, q: Any, frame_id: str = "map") -> Any:
        return self.T["geometry_msgs/msg/PoseStamped"](
            self.header(stamp_ns, frame_id), self.pose(t, q)
        )

    def odometry(
        self, stamp_ns: int, t: Any, q: Any, frame_id: str = "odom", child: str = "base_link"
    ) -> Any:
        T = self.T
        pose = T["geometry_msgs/msg/PoseWithCovariance"](self.pose(t, q), np.zeros(36))
        twist = T["geometry_msgs/msg/TwistWithCovariance"](
            T["geometry_msgs/msg/Twist"](self.vector3(0, 0, 0), self.vector3(0, 0, 0)), np.zeros(36)
        )
        return T["nav_msgs/msg/Odometry"](self.header(stamp_ns, frame_id), child, pose, twist)

    def transform_stamped(self, stamp_ns: int, parent: str, child: str, t: Any, q: Any) -> Any:
        T = self.T
        tf = T["geometry_msgs/msg/Transform"](self.vector3(*t), self.quaternion(*q))
        return T["geometry_msgs/msg/TransformStamped"](self.header(stamp_ns, parent), child, tf)

    def tf_message(self, transforms: list[Any]) -> Any:
        return self.T["tf2_msgs/msg/TFMessage"](transforms)

    def string(self, text: str) -> Any:
        return self.T["std_msgs/msg/String"](text)

    # ---- a sample recording ----

    def sample_items(self, n: int = 5, *, image_size: tuple[int, int] = (8, 10)) -> list[Item]:
        """n messages on each of the sample topics; message k of round i has header stamp
        T0 + i*50 ms + k ns and log time = header stamp + 100 ms.

        Topics: /camera/image (mono8), /camera/info, /lidar/points, /imu, /env/temperature,
        /env/humidity, /odom, /pose, /tf, /chatter (std_msgs/String: no header, its "stamp" is
        the log time), and /tf_static once.
        """
        items: list[Item] = []
        h, w = image_size
        rng = np.random.default_rng(0)
        K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
        for i in range(n):
            base = T0_NS + i * 50_000_000
            xyz = rng.normal(size=(20, 3)).astype(np.float32)
            pixels = rng.integers(0, 255, (h, w), dtype=np.uint8)
            builders: list[tuple[str, str, Callable[[int], Any]]] = [
                (
                    "/camera/image",
                    "sensor_msgs/msg/Image",
                    lambda s, p=pixels: self.image_from_pixels(s, p, "mono8"),
                ),
                (
                    "/camera/info",
                    "sensor_msgs/msg/CameraInfo",
                    lambda s: self.camera_info(s, K=K, D=np.zeros(5)),
                ),
                (
                    "/lidar/points",
                    "sensor_msgs/msg/PointCloud2",
                    lambda s, p=xyz: self.xyz_cloud(s, p),
                ),
                ("/imu", "sensor_msgs/msg/Imu", self.imu),
                (
                    "/env/temperature",
                    "sensor_msgs/msg/Temperature",
                    lambda s, i=i: self.temperature(s, 21.5 + i),
                ),
                (
                    "/env/humidity",
                    "sensor_msgs/msg/RelativeHumidity",
                    lambda s: self.humidity(s, 0.4),
                ),
                (
                    "/odom",
                    "nav_msgs/msg/Odometry",
                    lambda s, i=i: self.odometry(s, (i, 0, 0), (0, 0, 0, 1)),
                ),
                (
                    "/pose",
                    "geometry_msgs/msg/PoseStamped",
                    lambda s, i=i: self.pose_stamped(s, (0, i, 0), (0, 0, 0, 1)),
                ),
                (
                    "/tf",
                    "tf2_msgs/msg/TFMessage",
                    lambda s, i=i: self.tf_message(
                        [self.transform_stamped(s, "odom", "base_link", (i, 0, 0), (0, 0, 0, 1))]
                    ),
                ),
                ("/chatter", "std_msgs/msg/String", lambda s, i=i: self.string(f"hello {i}")),
            ]
            if i == 0:
                builders.append(
                    (
                        "/tf_static",
                        "tf2_msgs/msg/TFMessage",
                        lambda s: self.tf_message(
                            [
                                self.transform_stamped(
                                    s, "base_link", "lidar", (0, 0, 0.5), (0, 0, 0, 1)
                                )
                            ]
                        ),
                    )
                )
            for k, (topic, msgtype, build) in enumerate(builders):
                stamp = base + k
                items.append(Item(topic, msgtype, stamp + LOG_DELAY_NS, build(stamp)))
        return items


def write_bag(
    path: Path,
    fmt: BagFormat,
    factory: MsgFactory,
    items: Iterable[Item],
    *,
    compression: Literal["none", "bz2", "lz4", "zstd", "zstd-file"] = "none",
    chunk_threshold: int | None = None,
    with_msgdefs: bool = True,
) -> Path:
    """Write ``items`` as a bag of ``fmt`` at ``path`` (a .bag file, or a ROS 2 folder).

    compression: ROS 1 bz2/lz4 chunks; ROS 2 "zstd" is per-chunk for mcap, per-message for
    sqlite3; "zstd-file" compresses each storage file whole."""
    items = list(items)
    if fmt == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        w1 = Writer1(path)
        if compression in ("bz2", "lz4"):
            w1.set_compression(Writer1.CompressionFormat[compression.upper()])
        if chunk_threshold is not None:
            w1.chunk_threshold = chunk_threshold
        with w1:
            conns: dict[str, Any] = {}
            for it in items:
                if it.topic not in conns:
                    conns[it.topic] = w1.add_connection(it.topic, it.msgtype, typestore=factory.ts)
                data = (
                    it.msg if isinstance(it.msg, bytes) else factory.serialize(it.msg, it.msgtype)
                )
                w1.write(conns[it.topic], it.log_ns, data)
        return path
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if fmt == "ros2-mcap" else StoragePlugin.SQLITE3
    w2 = Writer(path, version=9, storage_plugin=plugin)
    if compression == "zstd":
        mode = CompressionMode.STORAGE if fmt == "ros2-mcap" else CompressionMode.MESSAGE
        w2.set_compression(mode, CompressionFormat.ZSTD)
    elif compression == "zstd-file":
        w2.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
    with w2:
        conns = {}
        for it in items:
            if it.topic not in conns:
                if with_msgdefs:
                    conns[it.topic] = w2.add_connection(it.topic, it.msgtype, typestore=factory.ts)
                else:
                    conns[it.topic] = w2.add_connection(
                        it.topic, it.msgtype, msgdef="", rihs01="none"
                    )
            data = it.msg if isinstance(it.msg, bytes) else factory.serialize(it.msg, it.msgtype)
            w2.write(conns[it.topic], it.log_ns, data)
    return path


def bag_name(fmt: BagFormat) -> str:
    return "sample.bag" if fmt == "ros1" else f"sample_{fmt.split('-')[1]}"


def storage_file(bag: Path) -> Path:
    """The file holding the messages: the .bag itself, or the folder's .db3/.mcap."""
    if bag.is_file():
        return bag
    return next(p for p in sorted(bag.iterdir()) if p.suffix in (".db3", ".mcap"))


@pytest.fixture(scope="session")
def ros1_factory() -> MsgFactory:
    return MsgFactory(ros1=True)


@pytest.fixture(scope="session")
def ros2_factory() -> MsgFactory:
    return MsgFactory(ros1=False)


def factory_for(fmt: BagFormat, ros1: MsgFactory, ros2: MsgFactory) -> MsgFactory:
    return ros1 if fmt == "ros1" else ros2


@pytest.fixture(scope="session")
def bag_writer(
    tmp_path_factory: pytest.TempPathFactory, ros1_factory: MsgFactory, ros2_factory: MsgFactory
) -> Callable[..., Path]:
    """``bag_writer(fmt, items_fn, name=..., **write_bag_kwargs)``: a fresh bag in a new dir.

    items_fn(factory) -> items, so one test body serves ROS 1 and ROS 2 spellings."""

    def make(fmt: BagFormat, items_fn: Callable[[MsgFactory], Iterable[Item]], **kw: Any) -> Path:
        factory = factory_for(fmt, ros1_factory, ros2_factory)
        folder = tmp_path_factory.mktemp(fmt)
        return write_bag(folder / bag_name(fmt), fmt, factory, items_fn(factory), **kw)

    return make


@pytest.fixture(scope="session", params=FORMATS)
def sample_bag(
    request: pytest.FixtureRequest, bag_writer: Callable[..., Path]
) -> tuple[BagFormat, Path, list[Item]]:
    """(format, path, items) of the sample recording in each format. Read it, never change it."""
    fmt: BagFormat = request.param
    captured: list[Item] = []

    def items(f: MsgFactory) -> list[Item]:
        captured.extend(f.sample_items())
        return captured

    path = bag_writer(fmt, items)
    return fmt, path, captured
