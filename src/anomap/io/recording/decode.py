"""Deserialised ROS messages to anomap's typed records.

Every function takes a message object as ``rosbags`` deserialises it (attribute access; ROS 1 and
ROS 2 messages look the same there, except that ROS 1 ``CameraInfo`` spells its matrices
``D, K, R, P``) and returns a record of :mod:`anomap.core.records`. The returned arrays never share
memory with the message, so a record does not keep the bag's read buffer alive.

Message types are named in ROS 2 spelling (``sensor_msgs/msg/Image``) whatever the recording;
rosbags normalises ROS 1 names to it. Frame ids lose a leading ``/`` (tf2 strips it too, so
``/base_link`` from an old ROS 1 driver matches ``base_link`` from tf).
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, Literal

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
from anomap.errors import DecodeError
from anomap.io.images import decode_image as _decode_image_bytes

__all__ = [
    "DECODERS",
    "IMAGE_ENCODINGS",
    "POINT_TIME_FIELDS",
    "count_nonfinite",
    "decode_camera_info",
    "decode_compressed_image",
    "decode_image",
    "decode_imu",
    "decode_message",
    "decode_odometry",
    "decode_pointcloud2",
    "decode_pose_stamped",
    "decode_pose_with_covariance_stamped",
    "decode_relative_humidity",
    "decode_temperature",
    "decode_tf_message",
    "decode_transform_stamped",
    "is_supported",
    "stamp_ns",
]

# --------------------------------------------------------------------------------------------
# shared helpers


def stamp_ns(header: Any) -> int:
    """Integer nanoseconds of a ``std_msgs/Header`` stamp (``sec``/``nanosec`` in rosbags for both
    ROS 1 ``secs/nsecs`` and ROS 2)."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _frame(frame_id: str) -> str:
    return str(frame_id).lstrip("/")


def _transform_matrices(
    translations: NDArray[np.float64], quats_xyzw: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N, 4, 4) transforms from (N, 3) translations and (N, 4) xyzw quaternions."""
    from scipy.spatial.transform import Rotation

    if not (np.isfinite(translations).all() and np.isfinite(quats_xyzw).all()):
        msg = "transform has NaN or infinite values; fix the publisher or drop the topic"
        raise DecodeError(msg)
    norms = np.linalg.norm(quats_xyzw, axis=1)
    if bool((norms < 1e-9).any()):
        msg = (
            "transform has a zero quaternion (all of x, y, z, w are 0); the publisher sent an "
            "uninitialised rotation — fix it or drop the topic"
        )
        raise DecodeError(msg)
    T = np.zeros((translations.shape[0], 4, 4), dtype=np.float64)
    T[:, :3, :3] = Rotation.from_quat(quats_xyzw).as_matrix()
    T[:, :3, 3] = translations
    T[:, 3, 3] = 1.0
    return T


def _pose_matrix(position: Any, orientation: Any) -> NDArray[np.float64]:
    """One pose as a (4, 4) matrix: the arithmetic of _transform_matrices on Python floats
    (a scipy Rotation per message cost more than reading the message; odometry runs at
    hundreds of Hz)."""
    px, py, pz = float(position.x), float(position.y), float(position.z)
    x, y, z = float(orientation.x), float(orientation.y), float(orientation.z)
    w = float(orientation.w)
    n2 = x * x + y * y + z * z + w * w
    if not (math.isfinite(n2) and math.isfinite(px + py + pz)) or n2 < 1e-18:
        # the batch path raises the precise error
        result: NDArray[np.float64] = _transform_matrices(
            np.array([[px, py, pz]]), np.array([[x, y, z, w]])
        )[0]
        return result
    s = 2.0 / n2
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w), px],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w), py],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y), pz],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _vector3(v: Any) -> NDArray[np.float64]:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def _raw_bytes(data: Any) -> NDArray[np.uint8]:
    """The message's byte payload as a flat uint8 array (no copy)."""
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(np.uint8)
    return np.frombuffer(bytes(data), dtype=np.uint8)


# --------------------------------------------------------------------------------------------
# sensor_msgs/Image

#: Named encodings of ``sensor_msgs/image_encodings.h``: encoding -> (numpy base type, channels).
#: Bayer images stay raw (H, W) mosaics; demosaic them where the colour filter matters.
IMAGE_ENCODINGS: Mapping[str, tuple[str, int]] = MappingProxyType(
    {
        "mono8": ("u1", 1),
        "mono16": ("u2", 1),
        "rgb8": ("u1", 3),
        "bgr8": ("u1", 3),
        "rgba8": ("u1", 4),
        "bgra8": ("u1", 4),
        "rgb16": ("u2", 3),
        "bgr16": ("u2", 3),
        "rgba16": ("u2", 4),
        "bgra16": ("u2", 4),
        **{f"bayer_{p}8": ("u1", 1) for p in ("rggb", "bggr", "gbrg", "grbg")},
        **{f"bayer_{p}16": ("u2", 1) for p in ("rggb", "bggr", "gbrg", "grbg")},
    }
)

# OpenCV-style encodings (8UC1, 16SC1, 32FC1, 64FC3, ...), as image_encodings.h defines them.
_CV_ENCODING = re.compile(r"^(8|16|32|64)(U|S|F)C([1-4])$")
_CV_DEPTHS = {
    ("8", "U"): "u1",
    ("8", "S"): "i1",
    ("16", "U"): "u2",
    ("16", "S"): "i2",
    ("32", "S"): "i4",
    ("32", "F"): "f4",
    ("64", "F"): "f8",
}
_SUPPORTED_IMAGE_TEXT = (
    ", ".join(sorted(k for k in IMAGE_ENCODINGS if not k.startswith("bayer")))
    + ", bayer_{rggb,bggr,gbrg,grbg}{8,16}, and <8|16|32|64><U|S|F>C<1-4> "
    "(8UC1, 8UC3, 16UC1, 16SC1, 32FC1, 64FC1, ...)"
)


def _image_layout(encoding: str) -> tuple[np.dtype[Any], int]:
    if encoding in IMAGE_ENCODINGS:
        base, channels = IMAGE_ENCODINGS[encoding]
        return np.dtype(base), channels
    match = _CV_ENCODING.match(encoding)
    if match and (match.group(1), match.group(2)) in _CV_DEPTHS:
        return np.dtype(_CV_DEPTHS[(match.group(1), match.group(2))]), int(match.group(3))
    msg = (
        f"image encoding {encoding!r} is not supported; anomap reads {_SUPPORTED_IMAGE_TEXT}. "
        "Convert the topic (e.g. with image_proc) or leave it out of the rig"
    )
    raise DecodeError(msg)


def decode_image(msg: Any) -> ImageRecord:
    """sensor_msgs/Image -> ImageRecord.

    Honours ``is_bigendian`` (pixels come out in native byte order) and ``step`` (row padding is
    dropped). NaN/inf in float images are kept: depth drivers use them for "no reading"; see
    :func:`count_nonfinite`.

    Returns pixels (H, W) for one channel, (H, W, C) otherwise, in the encoding's dtype.
    """
    encoding = str(msg.encoding)
    dtype, channels = _image_layout(encoding)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if msg.is_bigendian and dtype.itemsize > 1:
        dtype = dtype.newbyteorder(">")
    elif dtype.itemsize > 1:
        dtype = dtype.newbyteorder("<")
    row_bytes = width * channels * dtype.itemsize
    data = _raw_bytes(msg.data)
    if step < row_bytes:
        msg_ = (
            f"image step {step} is smaller than width*channels*bytes = {row_bytes} "
            f"({width}x{channels}x{dtype.itemsize}, {encoding}); the message is malformed"
        )
        raise DecodeError(msg_)
    if data.size != height * step:
        msg_ = (
            f"image data has {data.size} bytes but height*step = {height}*{step} = "
            f"{height * step} ({encoding}); the message is malformed or truncated"
        )
        raise DecodeError(msg_)
    view: NDArray[Any] = np.ndarray(
        (height, width, channels),
        dtype=dtype,
        buffer=data,
        strides=(step, channels * dtype.itemsize, dtype.itemsize),
    )
    pixels = view.astype(dtype.newbyteorder("="), copy=True)
    if channels == 1:
        pixels = pixels.reshape(height, width)
    return ImageRecord(
        stamp_ns=stamp_ns(msg.header),
        frame_id=_frame(msg.header.frame_id),
        encoding=encoding,
        pixels=pixels,
    )


def count_nonfinite(pixels: NDArray[np.generic]) -> int:
    """Number of NaN/inf values in an image (0 for integer images): depth "no reading" pixels."""
    if not np.issubdtype(pixels.dtype, np.floating):
        return 0
    return int(np.count_nonzero(~np.isfinite(pixels)))


# --------------------------------------------------------------------------------------------
# sensor_msgs/CompressedImage

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# compressed_depth_image_transport prepends a ConfigHeader {int32 format; float depthParam[2]}
# (12 bytes) to the PNG; see image_transport_plugins, compressed_depth_image_transport/codec.cpp.
_DEPTH_HEADER = struct.Struct("<iff")


def _imdecode(buffer: NDArray[np.uint8], what: str) -> NDArray[Any]:
    return _decode_image_bytes(
        buffer,
        name=f"{what} ({buffer.size} bytes)",
        error=DecodeError,
        hint="the data is corrupt or not an image OpenCV can read (jpeg, png)",
    )


def _decoded_encoding(pixels: NDArray[Any], original: str) -> str:
    channels = 1 if pixels.ndim == 2 else int(pixels.shape[2])
    if pixels.dtype == np.uint8:
        names = {1: "mono8", 3: "bgr8", 4: "bgra8"}
    elif pixels.dtype == np.uint16:
        names = {1: "mono16" if original == "mono16" else "16UC1", 3: "bgr16", 4: "bgra16"}
    else:
        names = {}
    if channels not in names:
        msg = f"compressed image decoded to {channels} channel(s) of {pixels.dtype}, unsupported"
        raise DecodeError(msg)
    return names[channels]


def decode_compressed_image(msg: Any) -> ImageRecord:
    """sensor_msgs/CompressedImage (jpeg, png, compressedDepth png) -> ImageRecord.

    ``format`` is what image_transport writes: ``"jpeg"``, ``"bgr8; jpeg compressed bgr8"``,
    ``"16UC1; compressedDepth png"``, ``"32FC1; compressedDepth"``. Images are decoded with
    ``cv2.IMREAD_UNCHANGED`` so 16-bit PNGs stay 16-bit; colour comes out as OpenCV gives it
    (``bgr8``/``bgra8``), the encoding names it. compressedDepth: the 12-byte config header is
    skipped; 16UC1 depth is the PNG itself, 32FC1 depth is stored quantised as inverse depth and
    restored as ``depthQuantA / (v - depthQuantB)``, with 0 meaning no reading (NaN), as in
    compressed_depth_image_transport's codec.cpp.
    """
    fmt = str(msg.format)
    data = _raw_bytes(msg.data)
    parts = [p.strip() for p in fmt.split(";")]
    original = parts[0] if len(parts) > 1 else ""
    codec = parts[-1].lower()
    if "compresseddepth" in codec:
        pixels, encoding = _decode_compressed_depth(data, original, fmt)
    else:
        pixels = _imdecode(data, f"compressed image ({fmt!r})")
        encoding = _decoded_encoding(pixels, original)
    return ImageRecord(
        stamp_ns=stamp_ns(msg.header),
        frame_id=_frame(msg.header.frame_id),
        encoding=encoding,
        pixels=np.ascontiguousarray(pixels),
    )


def _decode_compressed_depth(
    data: NDArray[np.uint8], original: str, fmt: str
) -> tuple[NDArray[Any], str]:
    if "rvl" in fmt.lower():
        msg = (
            f"compressedDepth format {fmt!r} (RVL) is not supported; record the depth topic "
            "raw or with png compressedDepth"
        )
        raise DecodeError(msg)
    head = data[: _DEPTH_HEADER.size + len(_PNG_MAGIC)].tobytes()
    if head[_DEPTH_HEADER.size :].startswith(_PNG_MAGIC):
        _, quant_a, quant_b = _DEPTH_HEADER.unpack(head[: _DEPTH_HEADER.size])
        png = data[_DEPTH_HEADER.size :]
    elif head.startswith(_PNG_MAGIC):  # very old publishers sent the PNG without a header
        quant_a, quant_b = 0.0, 0.0
        png = data
    else:
        msg = f"compressedDepth image ({fmt!r}) holds no PNG data; the message is corrupt"
        raise DecodeError(msg)
    raw = _imdecode(png, f"compressedDepth PNG ({fmt!r})")
    if raw.ndim != 2 or raw.dtype != np.uint16:
        msg = f"compressedDepth PNG decoded to {raw.shape} {raw.dtype}, expected (H, W) uint16"
        raise DecodeError(msg)
    if original == "32FC1":
        if quant_a == 0.0:
            msg = f"compressedDepth 32FC1 image ({fmt!r}) has no quantisation header"
            raise DecodeError(msg)
        inv = raw.astype(np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = np.float32(quant_a) / (inv - np.float32(quant_b))
        depth[raw == 0] = np.nan
        return depth.astype(np.float32), "32FC1"
    return raw, "mono16" if original == "mono16" else "16UC1"


# --------------------------------------------------------------------------------------------
# sensor_msgs/CameraInfo


def _either(msg: Any, ros2_name: str, ros1_name: str) -> Any:
    return getattr(msg, ros2_name) if hasattr(msg, ros2_name) else getattr(msg, ros1_name)


def _matrix(values: Any, shape: tuple[int, int], name: str) -> NDArray[np.float64]:
    arr = np.array(values, dtype=np.float64).reshape(-1)
    if arr.size != shape[0] * shape[1]:
        msg = f"CameraInfo {name} has {arr.size} values, expected {shape[0] * shape[1]}"
        raise DecodeError(msg)
    return arr.reshape(shape)


def decode_camera_info(msg: Any) -> CameraInfoRecord:
    """sensor_msgs/CameraInfo -> CameraInfoRecord (ROS 2 ``d,k,r,p`` or ROS 1 ``D,K,R,P``)."""
    return CameraInfoRecord(
        stamp_ns=stamp_ns(msg.header),
        frame_id=_frame(msg.header.frame_id),
        width=int(msg.width),
        height=int(msg.height),
        distortion_model=str(msg.distortion_model),
        D=np.array(_either(msg, "d", "D"), dtype=np.float64).reshape(-1),
        K=_matrix(_either(msg, "k", "K"), (3, 3), "K"),
        R=_matrix(_either(msg, "r", "R"), (3, 3), "R"),
        P=_matrix(_either(msg, "p", "P"), (3, 4), "P"),
    )


# --------------------------------------------------------------------------------------------
# sensor_msgs/PointCloud2

# sensor_msgs/PointField datatype constants.
_POINTFIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}

#: Per-point time fields, in the order they are looked for: Velodyne ``time`` (float32 s,
#: relative), Ouster ``t`` (uint32 ns, relative), Hesai/Livox/Robosense ``timestamp`` (float64
#: absolute s, or ns), Livox ``offset_time`` (uint32 ns, relative).
POINT_TIME_FIELDS = ("time", "t", "timestamp", "offset_time")

# Above these magnitudes a time value cannot be an offset within one sweep: it is absolute.
_ABS_NS = 1e14  # ~1.2 days in ns; epoch ns are ~1.7e18
_ABS_S = 1e6  # ~11.6 days in s; epoch s are ~1.7e9


def _time_offset_s(values: NDArray[Any], stamp: int) -> NDArray[np.float64]:
    """Seconds of each point relative to the header stamp, whatever the driver's convention.

    Floats are seconds and integers nanoseconds, except floats above 1e14, which are absolute
    nanoseconds (Livox driver 2). Values above 1e14 ns or 1e6 s are absolute epoch times (Hesai,
    Livox, Robosense ``timestamp``), anything smaller an offset from the header stamp (Velodyne
    ``time``, Ouster ``t``, Livox ``offset_time``). The magnitude test is exact in practice: an
    offset within one sweep is well under a second, an epoch time is above 1e9 s.

    The reference needs no setting: offsets are taken from the header stamp, so a stamp at the
    sweep's start gives offsets in [0, T], one at its end (the Velodyne driver's default) offsets
    in [-T, 0]. The units of a relative field are checked against the sweep: when the
    conventional unit makes the sweep's span implausible (outside [0.5 ms, 2 s]; a spinning
    LiDAR turns at 5-20 Hz), the unit that makes it plausible is taken (a float field in ms or
    us, an integer one in us or ms).
    """
    if values.size == 0:
        return np.zeros(0, dtype=np.float64)
    finite = values[np.isfinite(values)] if values.dtype.kind == "f" else values
    magnitude = float(np.abs(finite.astype(np.float64)).max()) if finite.size else 0.0
    if values.dtype.kind == "f":
        if magnitude > _ABS_NS:
            return (values.astype(np.float64) - float(stamp)) * 1e-9
        if magnitude > _ABS_S:
            # split the stamp so the subtraction keeps float64's precision at 1.7e9 s
            sec, nsec = divmod(stamp, 1_000_000_000)
            return (values.astype(np.float64) - float(sec)) - nsec * 1e-9
        return values.astype(np.float64) * _relative_unit(finite, (1.0, 1e-3, 1e-6, 1e-9))
    if magnitude > _ABS_NS:
        return (values.astype(np.int64) - np.int64(stamp)).astype(np.float64) * 1e-9
    return values.astype(np.float64) * _relative_unit(finite, (1e-9, 1e-6, 1e-3))


#: A sweep's span of point times, in seconds, that a unit must give to be believed.
_SPAN_S = (5e-4, 2.0)
#: Fewer points may span less than _SPAN_S[0] in any unit (a partial sweep): trusted as they are.
_MIN_POINTS_FOR_SHORT_SPAN = 2000


def _relative_unit(values: NDArray[Any], units: tuple[float, ...]) -> float:
    """Seconds per unit of a relative time field: the first of ``units`` (the convention) whose
    span of ``values`` is a plausible sweep (:data:`_SPAN_S`); the first when none is, or when
    a short span comes from a few points (a partial sweep, a test cloud)."""
    if values.size < 2:
        return units[0]
    span = float(values.max()) - float(values.min())
    if span <= 0 or _SPAN_S[0] <= span * units[0] <= _SPAN_S[1]:
        return units[0]
    if span * units[0] < _SPAN_S[0] and values.size < _MIN_POINTS_FOR_SHORT_SPAN:
        return units[0]
    for unit in units:
        if _SPAN_S[0] <= span * unit <= _SPAN_S[1]:
            return unit
    return units[0]


def _cloud_dtype(msg: Any) -> np.dtype[np.void]:
    point_step = int(msg.point_step)
    order: Literal["<", ">"] = ">" if msg.is_bigendian else "<"
    names: list[str] = []
    formats: list[Any] = []
    offsets: list[int] = []
    for field in msg.fields:
        name, offset, count = str(field.name), int(field.offset), int(field.count)
        datatype = int(field.datatype)
        if not name or count == 0 or name in names:
            continue  # unnamed padding fields and repeated names carry nothing usable
        if datatype not in _POINTFIELD_TYPES:
            msg_ = (
                f"PointCloud2 field {name!r} has datatype {datatype}, not one of the "
                "sensor_msgs/PointField types 1..8; the message is malformed"
            )
            raise DecodeError(msg_)
        base = np.dtype(_POINTFIELD_TYPES[datatype]).newbyteorder(order)
        if offset + base.itemsize * count > point_step:
            msg_ = (
                f"PointCloud2 field {name!r} (offset {offset}, {count}x{base.itemsize} bytes) "
                f"runs past point_step {point_step}; the message is malformed"
            )
            raise DecodeError(msg_)
        names.append(name)
        formats.append(base if count == 1 else (base, (count,)))
        offsets.append(offset)
    if point_step <= 0:
        msg_ = f"PointCloud2 point_step is {point_step}; the message is malformed"
        raise DecodeError(msg_)
    return np.dtype(
        {"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step}
    )


def decode_pointcloud2(msg: Any, *, drop_nonfinite: bool = True) -> ScanRecord:
    """sensor_msgs/PointCloud2 with any field layout -> ScanRecord.

    The layout is read as a numpy structured dtype with the message's offsets and
    ``itemsize=point_step``, so unaligned layouts (Velodyne x,y,z,intensity f4, ring u2, time f4
    at point_step 22), padded ones, big-endian data, ``row_step`` padding, organised clouds
    (height > 1, flattened row by row) and ``count`` > 1 fields all read directly.

    Positions: x, y, z (any numeric type) -> (N, 3) float64. Every other field is kept with its
    dtype (native byte order), (N,) or (N, count). When a per-point time field exists (see
    :data:`POINT_TIME_FIELDS`) a field ``time_offset_s`` (N,) float64 is added: seconds relative
    to the header stamp.

    drop_nonfinite: drivers mark "no return" with NaN x/y/z; those points are dropped (silently:
    they are not a data error), so the record holds only measured points. Pass False to keep
    every point, e.g. to keep an organised cloud's row-major index.
    """
    dtype = _cloud_dtype(msg)
    for axis in ("x", "y", "z"):
        if axis not in (dtype.names or ()):
            have = ", ".join(dtype.names or ()) or "none"
            msg_ = (
                f"PointCloud2 has no {axis!r} field (fields: {have}); anomap needs x, y, z "
                "positions — this topic is not a point cloud it can map"
            )
            raise DecodeError(msg_)
        if dtype.fields is not None and dtype.fields[axis][0].shape != ():
            msg_ = f"PointCloud2 field {axis!r} has count > 1; expected one value per point"
            raise DecodeError(msg_)
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    data = _raw_bytes(msg.data)
    if width > 0 and row_step < width * point_step:
        msg_ = (
            f"PointCloud2 row_step {row_step} is smaller than width*point_step = "
            f"{width}*{point_step}; the message is malformed"
        )
        raise DecodeError(msg_)
    if data.size != height * row_step:
        msg_ = (
            f"PointCloud2 data has {data.size} bytes but height*row_step = {height}*{row_step}"
            f" = {height * row_step}; the message is malformed or truncated"
        )
        raise DecodeError(msg_)
    points: NDArray[np.void] = np.ndarray(
        (height, width), dtype=dtype, buffer=data, strides=(row_step, point_step)
    ).reshape(-1)
    positions = np.stack(
        [
            points["x"].astype(np.float64),
            points["y"].astype(np.float64),
            points["z"].astype(np.float64),
        ],
        axis=1,
    )
    fields: dict[str, NDArray[np.generic]] = {}
    for name in dtype.names or ():
        if name in ("x", "y", "z"):
            continue
        column = points[name]
        fields[name] = column.astype(column.dtype.newbyteorder("="), copy=True)
    if drop_nonfinite:
        keep = np.isfinite(positions).all(axis=1)
        if not bool(keep.all()):
            positions = positions[keep]
            fields = {k: v[keep] for k, v in fields.items()}
    stamp = stamp_ns(msg.header)
    time_name = next((n for n in POINT_TIME_FIELDS if n in fields), None)
    if time_name is not None and fields[time_name].ndim == 1:
        fields["time_offset_s"] = _time_offset_s(fields[time_name], stamp)
    return ScanRecord(
        stamp_ns=stamp,
        frame_id=_frame(msg.header.frame_id),
        cloud=PointCloud(positions, fields),
    )


# --------------------------------------------------------------------------------------------
# IMU, ambient sensors


def decode_imu(msg: Any) -> ImuRecord:
    """sensor_msgs/Imu -> ImuRecord; no orientation when ``orientation_covariance[0] == -1``
    (the REP 145 / sensor_msgs convention for "this IMU gives none")."""
    covariance = np.asarray(msg.orientation_covariance, dtype=np.float64).reshape(-1)
    has_orientation = not (covariance.size and covariance[0] == -1.0)
    q = msg.orientation
    return ImuRecord(
        stamp_ns=stamp_ns(msg.header),
        frame_id=_frame(msg.header.frame_id),
        angular_velocity_rad_s=_vector3(msg.angular_velocity),
        linear_acceleration_m_s2=_vector3(msg.linear_acceleration),
        orientation_xyzw=(
            np.array([q.x, q.y, q.z, q.w], dtype=np.float64) if has_orientation else None
        ),
    )


def decode_temperature(msg: Any) -> ScalarRecord:
    """sensor_msgs/Temperature (``temperature`` in °C) -> ScalarRecord(quantity="temperature_c")."""
    return ScalarRecord(
        stamp_ns=stamp_ns(msg.header),
        frame_id=_frame(msg.header.frame_id),
        value=float(msg.temperature),
        variance=float(msg.variance),
        quantity="temperature_c",
    )


def decode_relative_humidity(msg: Any) -> ScalarRecord:
    """sensor_msgs/RelativeHumidity (0..1) -> ScalarRecord(quantity="relative_humidity")."""
    return ScalarRecord(
        stamp_ns=stamp_ns(msg.header),
        frame_id=_frame(msg.header.frame_id),
        value=float(msg.relative_humidity),
        variance=float(msg.variance),
        quantity="relative_humidity",
    )


# --------------------------------------------------------------------------------------------
# poses and transforms


def decode_odometry(msg: Any) -> TransformRecord:
    """nav_msgs/Odometry -> TransformRecord ``T_<header.frame_id>_<child_frame_id>`` (the pose;
    twist and covariances are not kept)."""
    return TransformRecord(
        stamp_ns=stamp_ns(msg.header),
        parent_frame=_frame(msg.header.frame_id),
        child_frame=_frame(msg.child_frame_id),
        T_parent_child=_pose_matrix(msg.pose.pose.position, msg.pose.pose.orientation),
    )


def decode_pose_stamped(msg: Any, *, child_frame: str = "") -> TransformRecord:
    """geometry_msgs/PoseStamped -> TransformRecord in ``header.frame_id``.

    A pose does not name the body it places; ``child_frame`` does (the rig knows it).
    """
    return TransformRecord(
        stamp_ns=stamp_ns(msg.header),
        parent_frame=_frame(msg.header.frame_id),
        child_frame=child_frame,
        T_parent_child=_pose_matrix(msg.pose.position, msg.pose.orientation),
    )


def decode_pose_with_covariance_stamped(msg: Any, *, child_frame: str = "") -> TransformRecord:
    """geometry_msgs/PoseWithCovarianceStamped -> TransformRecord (covariance not kept)."""
    return TransformRecord(
        stamp_ns=stamp_ns(msg.header),
        parent_frame=_frame(msg.header.frame_id),
        child_frame=child_frame,
        T_parent_child=_pose_matrix(msg.pose.pose.position, msg.pose.pose.orientation),
    )


def decode_transform_stamped(msg: Any, *, static: bool = False) -> TransformRecord:
    """geometry_msgs/TransformStamped -> TransformRecord
    ``T_<header.frame_id>_<child_frame_id>``."""
    return _transforms([msg], static=static)[0]


def _transforms(items: list[Any], *, static: bool) -> list[TransformRecord]:
    if not items:
        return []
    t = np.array(
        [
            [m.transform.translation.x, m.transform.translation.y, m.transform.translation.z]
            for m in items
        ],
        dtype=np.float64,
    )
    q = np.array(
        [
            [
                m.transform.rotation.x,
                m.transform.rotation.y,
                m.transform.rotation.z,
                m.transform.rotation.w,
            ]
            for m in items
        ],
        dtype=np.float64,
    )
    matrices = _transform_matrices(t, q)
    return [
        TransformRecord(
            stamp_ns=stamp_ns(m.header),
            parent_frame=_frame(m.header.frame_id),
            child_frame=_frame(m.child_frame_id),
            T_parent_child=matrices[i],
            static=static,
        )
        for i, m in enumerate(items)
    ]


def decode_tf_message(msg: Any, *, static: bool = False, log_ns: int = 0) -> TransformsRecord:
    """tf2_msgs/TFMessage -> TransformsRecord.

    static: True for /tf_static (the caller knows the topic). The record's stamp is the first
    transform's stamp (what a stamp scan reports too); ``log_ns`` for an empty message.
    """
    records = _transforms(list(msg.transforms), static=static)
    return TransformsRecord(
        stamp_ns=records[0].stamp_ns if records else int(log_ns),
        transforms=tuple(records),
    )


# --------------------------------------------------------------------------------------------
# registry

#: A decoder: (message, topic, log time ns) -> record.
Decoder = Callable[[Any, str, int], SensorRecord]


def _is_static_topic(topic: str) -> bool:
    return topic.rstrip("/").endswith("tf_static")


DECODERS: Mapping[str, Decoder] = MappingProxyType(
    {
        "sensor_msgs/msg/Image": lambda m, _t, _l: decode_image(m),
        "sensor_msgs/msg/CompressedImage": lambda m, _t, _l: decode_compressed_image(m),
        "sensor_msgs/msg/CameraInfo": lambda m, _t, _l: decode_camera_info(m),
        "sensor_msgs/msg/PointCloud2": lambda m, _t, _l: decode_pointcloud2(m),
        "sensor_msgs/msg/Imu": lambda m, _t, _l: decode_imu(m),
        "sensor_msgs/msg/Temperature": lambda m, _t, _l: decode_temperature(m),
        "sensor_msgs/msg/RelativeHumidity": lambda m, _t, _l: decode_relative_humidity(m),
        "nav_msgs/msg/Odometry": lambda m, _t, _l: decode_odometry(m),
        "geometry_msgs/msg/PoseStamped": lambda m, _t, _l: decode_pose_stamped(m),
        "geometry_msgs/msg/PoseWithCovarianceStamped": (
            lambda m, _t, _l: decode_pose_with_covariance_stamped(m)
        ),
        "geometry_msgs/msg/TransformStamped": (
            lambda m, t, _l: decode_transform_stamped(m, static=_is_static_topic(t))
        ),
        "tf2_msgs/msg/TFMessage": (
            lambda m, t, log: decode_tf_message(m, static=_is_static_topic(t), log_ns=log)
        ),
    }
)


def is_supported(msgtype: str) -> bool:
    """Whether :func:`decode_message` has a decoder for ``msgtype`` (ROS 2 spelling)."""
    return msgtype in DECODERS


def decode_message(msgtype: str, msg: object, *, topic: str, log_ns: int = 0) -> SensorRecord:
    """Decode a deserialised message of ``msgtype`` (ROS 2 spelling) into its record.

    topic: the topic it came on (``/tf_static`` makes transforms static; named in errors).
    log_ns: recorder log time, the stamp of messages that carry none (an empty TFMessage).
    Raises DecodeError for types without a decoder (callers may skip those; see
    :func:`is_supported`) and for malformed messages.
    """
    decoder = DECODERS.get(msgtype)
    if decoder is None:
        supported = ", ".join(sorted(DECODERS))
        err_msg = (
            f"topic {topic}: message type {msgtype} has no decoder; anomap decodes {supported}. "
            "Leave the topic out, or convert it to one of these types"
        )
        raise DecodeError(err_msg)
    try:
        return decoder(msg, topic, log_ns)
    except AttributeError as err:
        err_msg = (
            f"topic {topic}: message does not look like {msgtype} ({err}); the bag's message "
            "definition differs from the standard one"
        )
        raise DecodeError(err_msg) from err
