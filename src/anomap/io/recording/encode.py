"""Typed records -> rosbags message objects, the inverse of ``decode.py``.

Used by the recording writers and the simulator. One function, :func:`encode_record`, turns a
record into the message class of a typestore (``ROS1_NOETIC`` for ROS 1 bags, ``ROS2_HUMBLE``
for ROS 2 bags); field names that differ between the two (``CameraInfo.D`` vs ``.d``, the ROS 1
``Header.seq``) are looked up in the typestore's field definitions, not assumed.

PointCloud2 byte layouts are chosen by the caller: :data:`VELODYNE_LAYOUT` and
:data:`OUSTER_LAYOUT` reproduce what the real drivers publish, ``"generic"`` packs the cloud's
fields as they are (:func:`generic_layout`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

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
from anomap.core.transforms import R_to_quat_xyzw
from anomap.errors import InputError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

RosVersion = Literal["ros1", "ros2"]
PointDatatype = Literal["int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"]
FieldFill = Literal["zero", "time", "range_mm"]
LayoutName = Literal["generic", "velodyne", "ouster"]

#: sensor_msgs/PointField datatype constants.
POINTFIELD_DATATYPE: Mapping[str, int] = {
    "int8": 1,
    "uint8": 2,
    "int16": 3,
    "uint16": 4,
    "int32": 5,
    "uint32": 6,
    "float32": 7,
    "float64": 8,
}

#: Image encodings anomap checks: encoding -> (channels, numpy dtype). Others pass as they are.
IMAGE_ENCODINGS: Mapping[str, tuple[int, str]] = {
    "mono8": (1, "uint8"),
    "mono16": (1, "uint16"),
    "8UC1": (1, "uint8"),
    "8SC1": (1, "int8"),
    "16UC1": (1, "uint16"),
    "16SC1": (1, "int16"),
    "32SC1": (1, "int32"),
    "32FC1": (1, "float32"),
    "64FC1": (1, "float64"),
    "8UC3": (3, "uint8"),
    "8UC4": (4, "uint8"),
    "16UC3": (3, "uint16"),
    "32FC3": (3, "float32"),
    "rgb8": (3, "uint8"),
    "bgr8": (3, "uint8"),
    "rgba8": (4, "uint8"),
    "bgra8": (4, "uint8"),
    "rgb16": (3, "uint16"),
    "bgr16": (3, "uint16"),
    "rgba16": (4, "uint16"),
    "bgra16": (4, "uint16"),
}

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
IMU = "sensor_msgs/msg/Imu"
TEMPERATURE = "sensor_msgs/msg/Temperature"
RELATIVE_HUMIDITY = "sensor_msgs/msg/RelativeHumidity"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
ODOMETRY = "nav_msgs/msg/Odometry"

#: What each message type is made from.
RECORD_FOR_MSGTYPE: Mapping[str, tuple[type, ...]] = {
    IMAGE: (ImageRecord,),
    CAMERA_INFO: (CameraInfoRecord,),
    POINTCLOUD2: (ScanRecord,),
    IMU: (ImuRecord,),
    TEMPERATURE: (ScalarRecord,),
    RELATIVE_HUMIDITY: (ScalarRecord,),
    TRANSFORM_STAMPED: (TransformRecord,),
    TF_MESSAGE: (TransformsRecord, TransformRecord),
    ODOMETRY: (TransformRecord,),
}

# ROS 1 Noetic's store in rosbags lacks tf2_msgs; this is the upstream definition (md5
# 94810edda583a504dfda3829e70d7eec, the same as rosbag record writes).
_TF_MESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms"


@dataclass(frozen=True, slots=True)
class PointFieldSpec:
    """One PointField of a layout.

    name: the field name in the message; values come from the cloud's positions for
        ``x``/``y``/``z``, else from the cloud field of the same name.
    fill: what to write when the cloud has no such field: zeros, the per-point time
        (``time_offset_s`` divided by ``unit_s``), or the range in millimetres (Ouster).
    unit_s: seconds per unit of a time field (1.0 for Velodyne ``time``, 1e-9 for Ouster ``t``).
    """

    name: str
    offset: int
    dtype: PointDatatype
    count: int = 1
    fill: FieldFill = "zero"
    unit_s: float = 1.0


@dataclass(frozen=True, slots=True)
class PointLayout:
    """The byte layout of one PointCloud2 point: fields at offsets within ``point_step`` bytes."""

    name: str
    fields: tuple[PointFieldSpec, ...]
    point_step: int

    def __post_init__(self) -> None:
        for spec in self.fields:
            end = spec.offset + np.dtype(spec.dtype).itemsize * spec.count
            if spec.offset < 0 or end > self.point_step:
                msg = (
                    f"point layout {self.name!r}: field {spec.name!r} at offset {spec.offset} "
                    f"does not fit in point_step {self.point_step}; fix the offsets"
                )
                raise InputError(msg)

    def numpy_dtype(self) -> np.dtype[Any]:
        """The structured little-endian dtype of one point (itemsize = point_step)."""
        return np.dtype(
            {
                "names": [f.name for f in self.fields],
                "formats": [
                    np.dtype(f.dtype).newbyteorder("<")
                    if f.count == 1
                    else (np.dtype(f.dtype).newbyteorder("<"), (f.count,))
                    for f in self.fields
                ],
                "offsets": [f.offset for f in self.fields],
                "itemsize": self.point_step,
            }
        )


#: velodyne_pointcloud's PointXYZIRT: packed, unaligned, 22 bytes; ``time`` in seconds from the
#: header stamp.
VELODYNE_LAYOUT = PointLayout(
    "velodyne",
    (
        PointFieldSpec("x", 0, "float32"),
        PointFieldSpec("y", 4, "float32"),
        PointFieldSpec("z", 8, "float32"),
        PointFieldSpec("intensity", 12, "float32"),
        PointFieldSpec("ring", 16, "uint16"),
        PointFieldSpec("time", 18, "float32", fill="time", unit_s=1.0),
    ),
    22,
)

#: ouster_ros's PointOS (legacy/original profile): PCL-aligned, 48 bytes; ``t`` in nanoseconds
#: from the header stamp, ``range`` in millimetres.
OUSTER_LAYOUT = PointLayout(
    "ouster",
    (
        PointFieldSpec("x", 0, "float32"),
        PointFieldSpec("y", 4, "float32"),
        PointFieldSpec("z", 8, "float32"),
        PointFieldSpec("intensity", 16, "float32"),
        PointFieldSpec("t", 20, "uint32", fill="time", unit_s=1e-9),
        PointFieldSpec("reflectivity", 24, "uint16"),
        PointFieldSpec("ring", 26, "uint16"),
        PointFieldSpec("ambient", 28, "uint16"),
        PointFieldSpec("range", 32, "uint32", fill="range_mm"),
    ),
    48,
)

_GENERIC_DTYPES: Mapping[str, PointDatatype] = {
    "bool": "uint8",
    "int8": "int8",
    "uint8": "uint8",
    "int16": "int16",
    "uint16": "uint16",
    "int32": "int32",
    "uint32": "uint32",
    "float16": "float32",
    "float32": "float32",
    "float64": "float64",
}


def velodyne_layout() -> PointLayout:
    """The Velodyne driver's x,y,z,intensity float32, ring uint16, time float32 (22 bytes)."""
    return VELODYNE_LAYOUT


def ouster_layout() -> PointLayout:
    """The Ouster driver's PointOS layout (48 bytes, ``t`` in ns, ``range`` in mm)."""
    return OUSTER_LAYOUT


def generic_layout(cloud: PointCloud, *, xyz_dtype: PointDatatype = "float32") -> PointLayout:
    """Positions then every cloud field as it is, packed without padding.

    A field of shape (N, k) becomes one PointField with ``count = k``. ``xyz_dtype`` is float32
    because that is what every ROS tool expects; pass ``"float64"`` to keep positions exactly.
    """
    size = np.dtype(xyz_dtype).itemsize
    specs = [PointFieldSpec(axis, i * size, xyz_dtype) for i, axis in enumerate("xyz")]
    offset = 3 * size
    for name, values in cloud.fields.items():
        if name in {"x", "y", "z"}:
            msg = f"point field {name!r} clashes with the position fields; rename the field"
            raise InputError(msg)
        dtype = _GENERIC_DTYPES.get(values.dtype.name)
        if dtype is None:
            msg = (
                f"point field {name!r} has dtype {values.dtype}, which PointCloud2 cannot hold "
                "(no 64-bit integers); cast it to float64 or int32 before writing"
            )
            raise InputError(msg)
        count = 1 if values.ndim == 1 else int(np.prod(values.shape[1:]))
        specs.append(PointFieldSpec(name, offset, dtype, count))
        offset += np.dtype(dtype).itemsize * count
    return PointLayout("generic", tuple(specs), offset)


def resolve_layout(layout: PointLayout | LayoutName, cloud: PointCloud) -> PointLayout:
    """A layout object for a name (``generic`` depends on the cloud's fields)."""
    if isinstance(layout, PointLayout):
        return layout
    if layout == "velodyne":
        return VELODYNE_LAYOUT
    if layout == "ouster":
        return OUSTER_LAYOUT
    if layout == "generic":
        return generic_layout(cloud)
    msg = f"unknown point layout {layout!r}; use 'generic', 'velodyne', 'ouster' or a PointLayout"
    raise InputError(msg)


def normalize_msgtype(msgtype: str) -> str:
    """ROS 2 spelling of a message type: ``sensor_msgs/Image`` -> ``sensor_msgs/msg/Image``."""
    parts = msgtype.strip("/").split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return "/".join(parts)


def default_msgtype(record: SensorRecord, *, as_odometry: bool = False) -> str:
    """The message type a record is written as when the caller names none."""
    if isinstance(record, ImageRecord):
        return IMAGE
    if isinstance(record, CameraInfoRecord):
        return CAMERA_INFO
    if isinstance(record, ScanRecord):
        return POINTCLOUD2
    if isinstance(record, ImuRecord):
        return IMU
    if isinstance(record, ScalarRecord):
        return TEMPERATURE if record.quantity == "temperature_c" else RELATIVE_HUMIDITY
    if isinstance(record, TransformRecord):
        return ODOMETRY if as_odometry else TRANSFORM_STAMPED
    return TF_MESSAGE


@functools.cache
def typestore_for(ros: RosVersion) -> Typestore:
    """The typestore bags of this ROS version are written with (ROS 1 Noetic, ROS 2 Humble).

    The ROS 1 store gets tf2_msgs/TFMessage registered, which rosbags does not ship for Noetic.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if ros == "ros1":
        store = get_typestore(Stores.ROS1_NOETIC)
        if TF_MESSAGE not in store.fielddefs:
            store.register(get_types_from_msg(_TF_MESSAGE_MSG, TF_MESSAGE))
        return store
    return get_typestore(Stores.ROS2_HUMBLE)


def is_ros1(typestore: Typestore) -> bool:
    """True for a ROS 1 typestore (its Header has ``seq``)."""
    return any(name == "seq" for name, _ in typestore.fielddefs["std_msgs/msg/Header"][1])


def serialize(msg: object, msgtype: str, typestore: Typestore) -> bytes:
    """Message bytes as stored in a bag: ROS 1 serialization or CDR, by the typestore's kind."""
    if is_ros1(typestore):
        return bytes(typestore.serialize_ros1(msg, msgtype))
    return bytes(typestore.serialize_cdr(msg, msgtype))


def check_msgtype(msgtype: str) -> str:
    """The ROS 2 spelling of a message type anomap can write; InputError for others."""
    mt = normalize_msgtype(msgtype)
    if mt not in RECORD_FOR_MSGTYPE:
        msg = (
            f"cannot write messages of type {mt}; anomap writes "
            f"{', '.join(sorted(RECORD_FOR_MSGTYPE))}"
        )
        raise InputError(msg)
    return mt


def check_record(record: SensorRecord, msgtype: str) -> None:
    """InputError unless the record can be written as ``msgtype`` (ROS 2 spelling)."""
    allowed = RECORD_FOR_MSGTYPE[check_msgtype(msgtype)]
    if not isinstance(record, allowed):
        msg = (
            f"a {type(record).__name__} cannot be written as {msgtype}; write it to a topic of "
            f"type {default_msgtype(record)}"
        )
        raise InputError(msg)
    if isinstance(record, ScalarRecord):
        wanted = "temperature_c" if msgtype == TEMPERATURE else "relative_humidity"
        if record.quantity != wanted:
            right = TEMPERATURE if record.quantity == "temperature_c" else RELATIVE_HUMIDITY
            msg = (
                f"a {record.quantity} reading cannot be written as {msgtype}; write it to a "
                f"topic of type {right}"
            )
            raise InputError(msg)


def encode_record(
    record: SensorRecord,
    *,
    typestore: Typestore,
    msgtype: str | None = None,
    as_odometry: bool = False,
    seq: int = 0,
    layout: PointLayout | LayoutName = "generic",
) -> object:
    """The rosbags message object for a record.

    msgtype: the message type to produce (either spelling); default from the record's type
        (``as_odometry=True`` makes a TransformRecord a nav_msgs/Odometry).
    seq: the ROS 1 header sequence number (ignored for ROS 2).
    layout: PointCloud2 layout for a ScanRecord.
    Raises InputError when the record cannot become that message type.
    """
    mt = normalize_msgtype(msgtype) if msgtype else default_msgtype(record, as_odometry=as_odometry)
    check_record(record, mt)
    enc = _Encoder(typestore)
    if isinstance(record, ImageRecord):
        return enc.image(record, seq)
    if isinstance(record, CameraInfoRecord):
        return enc.camera_info(record, seq)
    if isinstance(record, ScanRecord):
        return enc.pointcloud2(record, seq, resolve_layout(layout, record.cloud))
    if isinstance(record, ImuRecord):
        return enc.imu(record, seq)
    if isinstance(record, ScalarRecord):
        return enc.scalar(record, seq, mt)
    if isinstance(record, TransformsRecord):
        return enc.tf_message(record.transforms, seq)
    if mt == TF_MESSAGE:
        return enc.tf_message((record,), seq)
    if mt == ODOMETRY:
        return enc.odometry(record, seq)
    return enc.transform_stamped(record, seq)


def _quat_xyzw(R: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(R_to_quat_xyzw(R), dtype=np.float64)


class _Encoder:
    """Builds message objects from one typestore's classes."""

    def __init__(self, typestore: Typestore) -> None:
        self.ts = typestore
        # Message classes are built generically here; their constructors are checked by rosbags.
        self.types: Mapping[str, Any] = typestore.types
        self.ros1 = is_ros1(typestore)

    def _names(self, msgtype: str) -> list[str]:
        return [name for name, _ in self.ts.fielddefs[msgtype][1]]

    def header(self, stamp_ns: int, frame_id: str, seq: int) -> object:
        if stamp_ns < 0:
            msg = f"stamp {stamp_ns} ns is before 1970; ROS time cannot hold it, shift the stamps"
            raise InputError(msg)
        stamp = self.types["builtin_interfaces/msg/Time"](
            sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
        )
        Header = self.types["std_msgs/msg/Header"]
        if self.ros1:
            return Header(seq=seq & 0xFFFFFFFF, stamp=stamp, frame_id=frame_id)
        return Header(stamp=stamp, frame_id=frame_id)

    def image(self, rec: ImageRecord, seq: int) -> object:
        pixels = np.asarray(rec.pixels)
        if pixels.ndim not in (2, 3):
            msg = f"image pixels must be (H, W) or (H, W, C), got shape {pixels.shape}"
            raise InputError(msg)
        channels = 1 if pixels.ndim == 2 else int(pixels.shape[2])
        expected = IMAGE_ENCODINGS.get(rec.encoding)
        if expected is not None and (channels, pixels.dtype.name) != expected:
            msg = (
                f"image encoding {rec.encoding} needs {expected[0]} channel(s) of {expected[1]}, "
                f"got {channels} of {pixels.dtype}; convert the pixels or fix the encoding"
            )
            raise InputError(msg)
        data = np.ascontiguousarray(pixels, dtype=pixels.dtype.newbyteorder("<"))
        height, width = int(pixels.shape[0]), int(pixels.shape[1])
        return self.types[IMAGE](
            header=self.header(rec.stamp_ns, rec.frame_id, seq),
            height=height,
            width=width,
            encoding=rec.encoding,
            is_bigendian=0,
            step=width * channels * pixels.dtype.itemsize,
            data=data.reshape(-1).view(np.uint8),
        )

    def camera_info(self, rec: CameraInfoRecord, seq: int) -> object:
        # ROS 1 spells the matrices D, K, R, P; ROS 2 d, k, r, p.
        names = {n.lower(): n for n in self._names(CAMERA_INFO)}
        roi = self.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        values: dict[str, object] = {
            "header": self.header(rec.stamp_ns, rec.frame_id, seq),
            "height": int(rec.height),
            "width": int(rec.width),
            "distortion_model": rec.distortion_model,
            names["d"]: np.asarray(rec.D, dtype=np.float64).reshape(-1).copy(),
            names["k"]: _fixed(rec.K, 9, "K"),
            names["r"]: _fixed(rec.R, 9, "R"),
            names["p"]: _fixed(rec.P, 12, "P"),
            "binning_x": 0,
            "binning_y": 0,
            "roi": roi,
        }
        return self.types[CAMERA_INFO](**values)

    def pointcloud2(self, rec: ScanRecord, seq: int, layout: PointLayout) -> object:
        cloud = rec.cloud
        n = len(cloud)
        points = np.zeros(n, dtype=layout.numpy_dtype())
        for spec in layout.fields:
            points[spec.name] = _field_values(cloud, spec).reshape(points[spec.name].shape)
        PointField = self.types["sensor_msgs/msg/PointField"]
        fields = [
            PointField(
                name=s.name, offset=s.offset, datatype=POINTFIELD_DATATYPE[s.dtype], count=s.count
            )
            for s in layout.fields
        ]
        return self.types[POINTCLOUD2](
            header=self.header(rec.stamp_ns, rec.frame_id, seq),
            height=1,
            width=n,
            fields=fields,
            is_bigendian=False,
            point_step=layout.point_step,
            row_step=layout.point_step * n,
            data=points.view(np.uint8).reshape(-1),
            is_dense=bool(np.isfinite(cloud.positions).all()),
        )

    def imu(self, rec: ImuRecord, seq: int) -> object:
        orientation_cov = np.zeros(9)
        if rec.orientation_xyzw is None:
            # REP 145: covariance[0] = -1 says "no orientation estimate".
            orientation_cov[0] = -1.0
            q = np.array([0.0, 0.0, 0.0, 1.0])
        else:
            q = np.asarray(rec.orientation_xyzw, dtype=np.float64)
        return self.types[IMU](
            header=self.header(rec.stamp_ns, rec.frame_id, seq),
            orientation=self._quaternion(q),
            orientation_covariance=orientation_cov,
            angular_velocity=self._vector3(rec.angular_velocity_rad_s),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=self._vector3(rec.linear_acceleration_m_s2),
            linear_acceleration_covariance=np.zeros(9),
        )

    def scalar(self, rec: ScalarRecord, seq: int, msgtype: str) -> object:
        value_field = "temperature" if msgtype == TEMPERATURE else "relative_humidity"
        values: dict[str, object] = {
            "header": self.header(rec.stamp_ns, rec.frame_id, seq),
            value_field: float(rec.value),
            "variance": float(rec.variance),
        }
        return self.types[msgtype](**values)

    def transform_stamped(self, rec: TransformRecord, seq: int) -> object:
        T = _check_T(rec.T_parent_child)
        transform = self.types["geometry_msgs/msg/Transform"](
            translation=self._vector3(T[:3, 3]), rotation=self._quaternion(_quat_xyzw(T[:3, :3]))
        )
        return self.types[TRANSFORM_STAMPED](
            header=self.header(rec.stamp_ns, rec.parent_frame, seq),
            child_frame_id=rec.child_frame,
            transform=transform,
        )

    def tf_message(self, transforms: tuple[TransformRecord, ...], seq: int) -> object:
        # Every transform of a TFMessage carries its own header; ROS 1 tf leaves seq at 0.
        return self.types[TF_MESSAGE](transforms=[self.transform_stamped(t, 0) for t in transforms])

    def odometry(self, rec: TransformRecord, seq: int) -> object:
        T = _check_T(rec.T_parent_child)
        types = self.types
        pose = types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](
                x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])
            ),
            orientation=self._quaternion(_quat_xyzw(T[:3, :3])),
        )
        # The record carries no velocity: the twist is zero with unknown (zero) covariance.
        twist = types["geometry_msgs/msg/Twist"](
            linear=self._vector3(np.zeros(3)), angular=self._vector3(np.zeros(3))
        )
        return types[ODOMETRY](
            header=self.header(rec.stamp_ns, rec.parent_frame, seq),
            child_frame_id=rec.child_frame,
            pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=types["geometry_msgs/msg/TwistWithCovariance"](
                twist=twist, covariance=np.zeros(36)
            ),
        )

    def _vector3(self, v: NDArray[np.float64]) -> object:
        a = np.asarray(v, dtype=np.float64).reshape(3)
        return self.types["geometry_msgs/msg/Vector3"](x=float(a[0]), y=float(a[1]), z=float(a[2]))

    def _quaternion(self, q: NDArray[np.float64]) -> object:
        a = np.asarray(q, dtype=np.float64).reshape(4)
        return self.types["geometry_msgs/msg/Quaternion"](
            x=float(a[0]), y=float(a[1]), z=float(a[2]), w=float(a[3])
        )


def _fixed(values: NDArray[np.float64], size: int, name: str) -> NDArray[np.float64]:
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    if flat.size != size:
        msg = f"CameraInfo {name} needs {size} values, got {flat.size}; check the calibration"
        raise InputError(msg)
    return flat.copy()


def _check_T(T: NDArray[np.float64]) -> NDArray[np.float64]:
    arr = np.asarray(T, dtype=np.float64)
    if arr.shape != (4, 4):
        msg = f"a transform must be a 4x4 matrix, got shape {arr.shape}"
        raise InputError(msg)
    return arr


def _field_values(cloud: PointCloud, spec: PointFieldSpec) -> NDArray[np.generic]:
    """Values of one PointField for every point, from the cloud or the field's fill rule."""
    n = len(cloud)
    if spec.name in ("x", "y", "z"):
        return cloud.positions[:, "xyz".index(spec.name)]
    values = cloud.fields.get(spec.name)
    if values is not None:
        if values.size != n * spec.count:
            msg = (
                f"point field {spec.name!r} has {values.size // max(n, 1)} values per point, "
                f"the layout wants {spec.count}"
            )
            raise InputError(msg)
        return _cast(values, spec.dtype)
    if spec.fill == "time":
        offsets = cloud.fields.get("time_offset_s")
        if offsets is None:
            return np.zeros(n)
        return _cast(np.asarray(offsets, dtype=np.float64) / spec.unit_s, spec.dtype)
    if spec.fill == "range_mm":
        return _cast(np.linalg.norm(cloud.positions, axis=1) * 1000.0, spec.dtype)
    return np.zeros(n)


def _cast(values: NDArray[np.generic], dtype: str) -> NDArray[np.generic]:
    target = np.dtype(dtype)
    if np.issubdtype(target, np.integer) and not np.issubdtype(values.dtype, np.integer):
        info = np.iinfo(target)
        result: NDArray[np.generic] = np.clip(np.rint(values), info.min, info.max).astype(target)
        return result
    return np.asarray(values).astype(target)
