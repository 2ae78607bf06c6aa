"""Decoding deserialised ROS messages into records: round trips and every bad input."""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anomap.core.records import (
    CameraInfoRecord,
    ImageRecord,
    ImuRecord,
    ScalarRecord,
    ScanRecord,
    TransformRecord,
    TransformsRecord,
)
from anomap.errors import DecodeError
from anomap.io.recording.decode import (
    DECODERS,
    count_nonfinite,
    decode_camera_info,
    decode_compressed_image,
    decode_image,
    decode_imu,
    decode_message,
    decode_odometry,
    decode_pointcloud2,
    decode_pose_stamped,
    decode_relative_humidity,
    decode_temperature,
    decode_tf_message,
    decode_transform_stamped,
    is_supported,
    stamp_ns,
)

if TYPE_CHECKING:
    from conftest import MsgFactory

STAMP = 1_700_000_000_123_456_789
FLOAT32, FLOAT64, UINT16, UINT32, UINT8 = 7, 8, 4, 6, 2


@pytest.fixture(params=["ros1", "ros2"])
def factory(
    request: pytest.FixtureRequest, ros1_factory: MsgFactory, ros2_factory: MsgFactory
) -> MsgFactory:
    return ros1_factory if request.param == "ros1" else ros2_factory


def rt(f: MsgFactory, msg: Any) -> Any:
    return f.roundtrip(msg, msg.__msgtype__)


# ---- stamps, registry ----------------------------------------------------------------------


def test_stamp_is_sec_and_nanosec(factory: MsgFactory) -> None:
    header = rt(factory, factory.imu(STAMP)).header
    assert stamp_ns(header) == STAMP


def test_registry_names_are_ros2_spelling() -> None:
    assert all("/msg/" in name for name in DECODERS)
    assert is_supported("sensor_msgs/msg/Image")
    assert not is_supported("sensor_msgs/Image")


def test_unknown_type_raises_with_supported_list(ros2_factory: MsgFactory) -> None:
    with pytest.raises(
        DecodeError, match=r"std_msgs/msg/String has no decoder.*sensor_msgs/msg/Image"
    ):
        decode_message("std_msgs/msg/String", ros2_factory.string("x"), topic="/chatter")


def test_message_of_wrong_shape_raises_decode_error(ros2_factory: MsgFactory) -> None:
    with pytest.raises(DecodeError, match="/imu: message does not look like sensor_msgs/msg/Imu"):
        decode_message("sensor_msgs/msg/Imu", ros2_factory.string("x"), topic="/imu")


# ---- Image ----------------------------------------------------------------------------------

ENCODINGS: list[tuple[str, str, int]] = [
    ("mono8", "u1", 1),
    ("mono16", "u2", 1),
    ("8UC1", "u1", 1),
    ("8UC3", "u1", 3),
    ("16UC1", "u2", 1),
    ("16SC1", "i2", 1),
    ("32FC1", "f4", 1),
    ("64FC1", "f8", 1),
    ("rgb8", "u1", 3),
    ("bgr8", "u1", 3),
    ("rgba8", "u1", 4),
    ("bgra8", "u1", 4),
    ("bayer_rggb8", "u1", 1),
    ("bayer_gbrg16", "u2", 1),
    ("32FC3", "f4", 3),
]


def _pixels(base: str, channels: int, h: int = 5, w: int = 7) -> np.ndarray:
    rng = np.random.default_rng(1)
    shape = (h, w) if channels == 1 else (h, w, channels)
    if base.startswith("f"):
        return rng.normal(size=shape).astype(base)
    info = np.iinfo(np.dtype(base))
    return rng.integers(info.min, info.max, size=shape, dtype=base)


@pytest.mark.parametrize(("encoding", "base", "channels"), ENCODINGS)
@pytest.mark.parametrize("bigendian", [False, True])
@pytest.mark.parametrize("padding", [0, 3])
def test_image_round_trip(
    factory: MsgFactory, encoding: str, base: str, channels: int, bigendian: bool, padding: int
) -> None:
    pixels = _pixels(base, channels)
    h, w = pixels.shape[:2]
    wire = pixels.astype(np.dtype(base).newbyteorder(">" if bigendian else "<"))
    rows = wire.reshape(h, -1).view(np.uint8)
    padded = np.zeros((h, rows.shape[1] + padding), np.uint8)
    padded[:, : rows.shape[1]] = rows
    msg = factory.image(
        STAMP,
        padded,
        height=h,
        width=w,
        encoding=encoding,
        step=padded.shape[1],
        bigendian=bigendian,
    )
    rec = decode_image(rt(factory, msg))
    assert isinstance(rec, ImageRecord)
    assert (rec.stamp_ns, rec.frame_id, rec.encoding) == (STAMP, "camera", encoding)
    assert rec.pixels.dtype == np.dtype(base)
    assert rec.pixels.dtype.isnative
    np.testing.assert_array_equal(rec.pixels, pixels)
    assert (rec.height, rec.width) == (h, w)


def test_image_does_not_share_memory_with_message(ros2_factory: MsgFactory) -> None:
    msg = rt(ros2_factory, ros2_factory.image_from_pixels(STAMP, _pixels("u1", 1), "mono8"))
    rec = decode_image(msg)
    assert not np.shares_memory(rec.pixels, msg.data)


def test_float_image_keeps_nan_and_counts_it(ros2_factory: MsgFactory) -> None:
    depth = np.ones((4, 4), np.float32)
    depth[0, 0] = np.nan
    depth[1, 1] = np.inf
    rec = decode_image(rt(ros2_factory, ros2_factory.image_from_pixels(STAMP, depth, "32FC1")))
    assert np.isnan(rec.pixels[0, 0])
    assert count_nonfinite(rec.pixels) == 2
    assert count_nonfinite(np.zeros((2, 2), np.uint16)) == 0


def test_image_unknown_encoding_names_it_and_supported(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.image(
        STAMP, np.zeros(8, np.uint8), height=2, width=2, encoding="yuv422", step=4
    )
    with pytest.raises(DecodeError, match=r"'yuv422' is not supported.*mono8.*16UC1"):
        decode_image(msg)


def test_image_data_shorter_than_height_times_step(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.image(
        STAMP, np.zeros(7, np.uint8), height=2, width=4, encoding="mono8", step=4
    )
    with pytest.raises(DecodeError, match="7 bytes but height\\*step = 2\\*4 = 8"):
        decode_image(msg)


def test_image_data_longer_than_height_times_step(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.image(
        STAMP, np.zeros(9, np.uint8), height=2, width=4, encoding="mono8", step=4
    )
    with pytest.raises(DecodeError, match="9 bytes"):
        decode_image(msg)


def test_image_step_smaller_than_row(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.image(
        STAMP, np.zeros(12, np.uint8), height=2, width=4, encoding="mono16", step=6
    )
    with pytest.raises(DecodeError, match="step 6 is smaller than"):
        decode_image(msg)


def test_frame_id_leading_slash_is_stripped(ros1_factory: MsgFactory) -> None:
    msg = ros1_factory.image_from_pixels(STAMP, _pixels("u1", 1), "mono8", frame_id="/camera")
    assert decode_image(rt(ros1_factory, msg)).frame_id == "camera"


# ---- CompressedImage ------------------------------------------------------------------------


def _encode(ext: str, pixels: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(ext, pixels)
    assert ok
    return buf.tobytes()


def test_compressed_jpeg_colour(factory: MsgFactory) -> None:
    bgr = np.zeros((16, 24, 3), np.uint8)
    bgr[:, :, 0] = 200  # blue
    msg = factory.compressed(STAMP, _encode(".jpg", bgr), "bgr8; jpeg compressed bgr8")
    rec = decode_compressed_image(rt(factory, msg))
    assert rec.encoding == "bgr8"
    assert rec.pixels.shape == (16, 24, 3)
    assert abs(int(rec.pixels[..., 0].mean()) - 200) < 4
    assert rec.stamp_ns == STAMP


def test_compressed_plain_jpeg_format_and_grey(ros2_factory: MsgFactory) -> None:
    grey = np.full((8, 8), 77, np.uint8)
    rec = decode_compressed_image(ros2_factory.compressed(STAMP, _encode(".jpg", grey), "jpeg"))
    assert rec.encoding == "mono8"
    assert rec.pixels.shape == (8, 8)


def test_compressed_png_16bit_stays_16bit(ros2_factory: MsgFactory) -> None:
    depth = np.arange(48, dtype=np.uint16).reshape(6, 8) * 1000
    msg = ros2_factory.compressed(STAMP, _encode(".png", depth), "16UC1; png compressed")
    rec = decode_compressed_image(msg)
    assert rec.encoding == "16UC1"
    np.testing.assert_array_equal(rec.pixels, depth)


def test_compressed_depth_16uc1_skips_config_header(ros2_factory: MsgFactory) -> None:
    depth = np.arange(48, dtype=np.uint16).reshape(6, 8) * 11
    data = struct.pack("<iff", 0, 0.0, 0.0) + _encode(".png", depth)
    rec = decode_compressed_image(
        ros2_factory.compressed(STAMP, data, "16UC1; compressedDepth png")
    )
    assert rec.encoding == "16UC1"
    np.testing.assert_array_equal(rec.pixels, depth)


def test_compressed_depth_32fc1_inverse_depth(ros2_factory: MsgFactory) -> None:
    # quantisation as in compressed_depth_image_transport: A = q*(q+d_max)/d_max ... any A, B work
    quant_a, quant_b = 1000.0, -10.0
    depth = np.array([[1.0, 2.0], [4.0, np.nan]], np.float32)
    inv = np.zeros(depth.shape, np.uint16)
    ok = np.isfinite(depth)
    inv[ok] = np.round(quant_a / depth[ok] + quant_b).astype(np.uint16)
    data = struct.pack("<iff", 0, quant_a, quant_b) + _encode(".png", inv)
    rec = decode_compressed_image(ros2_factory.compressed(STAMP, data, "32FC1; compressedDepth"))
    assert rec.encoding == "32FC1"
    assert rec.pixels.dtype == np.float32
    np.testing.assert_allclose(rec.pixels[ok], depth[ok], rtol=1e-3)
    assert np.isnan(rec.pixels[1, 1])


def test_compressed_corrupt_data(ros2_factory: MsgFactory) -> None:
    data = _encode(".jpg", np.zeros((8, 8, 3), np.uint8))[:20] + b"\x00" * 50
    with pytest.raises(DecodeError, match="corrupt"):
        decode_compressed_image(ros2_factory.compressed(STAMP, data, "jpeg"))


def test_compressed_empty_data(ros2_factory: MsgFactory) -> None:
    with pytest.raises(DecodeError, match="cannot decode"):
        decode_compressed_image(ros2_factory.compressed(STAMP, b"", "jpeg"))


def test_compressed_depth_without_png(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.compressed(STAMP, b"\x00" * 40, "16UC1; compressedDepth png")
    with pytest.raises(DecodeError, match="holds no PNG data"):
        decode_compressed_image(msg)


def test_compressed_depth_rvl_unsupported(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.compressed(STAMP, b"\x00" * 40, "16UC1; compressedDepth rvl")
    with pytest.raises(DecodeError, match="RVL"):
        decode_compressed_image(msg)


# ---- CameraInfo -----------------------------------------------------------------------------


def test_camera_info_round_trip_both_spellings(factory: MsgFactory) -> None:
    K = np.array([[500.0, 0, 320.5], [0, 505.0, 240.5], [0, 0, 1]])
    D = np.array([0.1, -0.2, 0.001, 0.002, 0.03])
    rec = decode_camera_info(
        rt(factory, factory.camera_info(STAMP, K=K, D=D, width=640, height=480))
    )
    assert isinstance(rec, CameraInfoRecord)
    np.testing.assert_array_equal(rec.K, K)
    np.testing.assert_array_equal(rec.D, D)
    np.testing.assert_array_equal(rec.R, np.eye(3))
    assert rec.P.shape == (3, 4)
    np.testing.assert_array_equal(rec.P[:, :3], K)
    assert (rec.width, rec.height, rec.distortion_model) == (640, 480, "plumb_bob")


# ---- PointCloud2 ----------------------------------------------------------------------------


def _structured(
    fields: list[tuple[str, str, int, int]], point_step: int, n: int, order: str = "<"
) -> np.ndarray:
    """fields: (name, numpy base, offset, count)."""
    dt = np.dtype(
        {
            "names": [f[0] for f in fields],
            "formats": [
                np.dtype(f[1]).newbyteorder(order)
                if f[3] == 1
                else (np.dtype(f[1]).newbyteorder(order), (f[3],))
                for f in fields
            ],
            "offsets": [f[2] for f in fields],
            "itemsize": point_step,
        }
    )
    return np.zeros(n, dtype=dt)


def test_velodyne_point_step_22(factory: MsgFactory) -> None:
    layout = [
        ("x", "f4", 0, 1),
        ("y", "f4", 4, 1),
        ("z", "f4", 8, 1),
        ("intensity", "f4", 12, 1),
        ("ring", "u2", 16, 1),
        ("time", "f4", 18, 1),
    ]
    arr = _structured(layout, 22, 50)
    rng = np.random.default_rng(2)
    xyz = rng.normal(size=(50, 3)).astype(np.float32)
    arr["x"], arr["y"], arr["z"] = xyz.T
    arr["intensity"] = rng.uniform(0, 255, 50)
    arr["ring"] = np.arange(50) % 16
    arr["time"] = np.linspace(-0.1, 0.0, 50)
    pf = [
        factory.pointfield("x", 0, FLOAT32),
        factory.pointfield("y", 4, FLOAT32),
        factory.pointfield("z", 8, FLOAT32),
        factory.pointfield("intensity", 12, FLOAT32),
        factory.pointfield("ring", 16, UINT16),
        factory.pointfield("time", 18, FLOAT32),
    ]
    msg = factory.pointcloud2(STAMP, pf, arr.tobytes(), width=50, point_step=22)
    rec = decode_pointcloud2(rt(factory, msg))
    assert isinstance(rec, ScanRecord)
    assert (rec.stamp_ns, rec.frame_id) == (STAMP, "lidar")
    cloud = rec.cloud
    np.testing.assert_array_equal(cloud.positions, xyz.astype(np.float64))
    assert cloud.positions.dtype == np.float64
    assert cloud.fields["ring"].dtype == np.uint16
    np.testing.assert_array_equal(cloud.fields["ring"], arr["ring"])
    np.testing.assert_array_equal(cloud.fields["intensity"], arr["intensity"])
    np.testing.assert_allclose(cloud.fields["time_offset_s"], arr["time"].astype(np.float64))


def test_ouster_t_uint32_ns(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    layout = [
        ("x", "f4", 0, 1),
        ("y", "f4", 4, 1),
        ("z", "f4", 8, 1),
        ("intensity", "f4", 16, 1),
        ("t", "u4", 20, 1),
        ("reflectivity", "u2", 24, 1),
        ("ring", "u2", 26, 1),
        ("ambient", "u2", 28, 1),
        ("range", "u4", 32, 1),
    ]
    arr = _structured(layout, 48, 10)
    arr["x"] = np.arange(10)
    arr["t"] = np.arange(10) * 5_000_000  # 5 ms apart
    pf = [
        f.pointfield(n, o, {"f4": FLOAT32, "u4": UINT32, "u2": UINT16}[b], c)
        for n, b, o, c in layout
    ]
    rec = decode_pointcloud2(f.pointcloud2(STAMP, pf, arr.tobytes(), width=10, point_step=48))
    assert rec.cloud.fields["t"].dtype == np.uint32
    np.testing.assert_allclose(rec.cloud.fields["time_offset_s"], np.arange(10) * 0.005)


def test_hesai_absolute_timestamp_float64(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    layout = [("x", "f4", 0, 1), ("y", "f4", 4, 1), ("z", "f4", 8, 1), ("timestamp", "f8", 16, 1)]
    arr = _structured(layout, 24, 4)
    arr["timestamp"] = STAMP / 1e9 + np.array([0.0, 0.01, 0.02, 0.03])
    pf = [f.pointfield(n, o, {"f4": FLOAT32, "f8": FLOAT64}[b]) for n, b, o, _ in layout]
    rec = decode_pointcloud2(f.pointcloud2(STAMP, pf, arr.tobytes(), width=4, point_step=24))
    np.testing.assert_allclose(
        rec.cloud.fields["time_offset_s"], [0.0, 0.01, 0.02, 0.03], atol=1e-6
    )


def test_absolute_timestamp_in_ns(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    layout = [("x", "f4", 0, 1), ("y", "f4", 4, 1), ("z", "f4", 8, 1), ("timestamp", "f8", 16, 1)]
    arr = _structured(layout, 24, 3)
    arr["timestamp"] = float(STAMP) + np.array([0.0, 1e6, 2e6])
    pf = [f.pointfield(n, o, {"f4": FLOAT32, "f8": FLOAT64}[b]) for n, b, o, _ in layout]
    rec = decode_pointcloud2(f.pointcloud2(STAMP, pf, arr.tobytes(), width=3, point_step=24))
    np.testing.assert_allclose(rec.cloud.fields["time_offset_s"], [0.0, 1e-3, 2e-3], atol=1e-6)


def test_livox_offset_time(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    layout = [("x", "f4", 0, 1), ("y", "f4", 4, 1), ("z", "f4", 8, 1), ("offset_time", "u4", 12, 1)]
    arr = _structured(layout, 16, 3)
    arr["offset_time"] = [0, 1000, 2000]
    pf = [f.pointfield(n, o, {"f4": FLOAT32, "u4": UINT32}[b]) for n, b, o, _ in layout]
    rec = decode_pointcloud2(f.pointcloud2(STAMP, pf, arr.tobytes(), width=3, point_step=16))
    np.testing.assert_allclose(rec.cloud.fields["time_offset_s"], [0, 1e-6, 2e-6])


def test_no_time_field_no_time_offset(ros2_factory: MsgFactory) -> None:
    rec = decode_pointcloud2(ros2_factory.xyz_cloud(STAMP, np.ones((3, 3))))
    assert "time_offset_s" not in rec.cloud.fields


def test_big_endian_cloud(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    layout = [("x", "f8", 0, 1), ("y", "f8", 8, 1), ("z", "f8", 16, 1), ("ring", "u2", 24, 1)]
    arr = _structured(layout, 26, 5, order=">")
    arr["x"] = np.arange(5) * 1.5
    arr["y"] = -1.0
    arr["z"] = 2.0
    arr["ring"] = [1, 2, 3, 258, 65535]
    pf = [f.pointfield(n, o, {"f8": FLOAT64, "u2": UINT16}[b]) for n, b, o, _ in layout]
    rec = decode_pointcloud2(
        rt(f, f.pointcloud2(STAMP, pf, arr.tobytes(), width=5, point_step=26, bigendian=True))
    )
    np.testing.assert_array_equal(rec.cloud.positions[:, 0], np.arange(5) * 1.5)
    assert rec.cloud.fields["ring"].dtype.isnative
    np.testing.assert_array_equal(rec.cloud.fields["ring"], [1, 2, 3, 258, 65535])


def test_row_step_padding_and_organised_cloud(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    height, width, point_step, row_step = 3, 4, 12, 12 * 4 + 8
    xyz = np.arange(height * width * 3, dtype=np.float32).reshape(height, width, 3)
    buf = np.zeros((height, row_step), np.uint8)
    buf[:, : width * point_step] = xyz.reshape(height, -1).view(np.uint8)
    pf = [f.pointfield(n, 4 * i, FLOAT32) for i, n in enumerate("xyz")]
    msg = f.pointcloud2(
        STAMP,
        pf,
        buf.tobytes(),
        width=width,
        height=height,
        point_step=point_step,
        row_step=row_step,
    )
    rec = decode_pointcloud2(rt(f, msg))
    np.testing.assert_array_equal(rec.cloud.positions, xyz.reshape(-1, 3))


def test_count_greater_than_one_field(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    layout = [("x", "f4", 0, 1), ("y", "f4", 4, 1), ("z", "f4", 8, 1), ("normal", "f4", 12, 3)]
    arr = _structured(layout, 24, 4)
    arr["normal"] = np.arange(12, dtype=np.float32).reshape(4, 3)
    pf = [
        f.pointfield("x", 0, FLOAT32),
        f.pointfield("y", 4, FLOAT32),
        f.pointfield("z", 8, FLOAT32),
        f.pointfield("normal", 12, FLOAT32, 3),
    ]
    rec = decode_pointcloud2(f.pointcloud2(STAMP, pf, arr.tobytes(), width=4, point_step=24))
    assert rec.cloud.fields["normal"].shape == (4, 3)
    np.testing.assert_array_equal(rec.cloud.fields["normal"], arr["normal"])


def test_nan_points_are_dropped_with_their_fields(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    layout = [("x", "f4", 0, 1), ("y", "f4", 4, 1), ("z", "f4", 8, 1), ("intensity", "u1", 12, 1)]
    arr = _structured(layout, 16, 5)
    arr["x"] = [0, np.nan, 2, 3, np.inf]
    arr["intensity"] = [10, 11, 12, 13, 14]
    pf = [f.pointfield(n, o, {"f4": FLOAT32, "u1": UINT8}[b]) for n, b, o, _ in layout]
    msg = f.pointcloud2(STAMP, pf, arr.tobytes(), width=5, point_step=16)
    rec = decode_pointcloud2(msg)
    assert len(rec.cloud) == 3
    np.testing.assert_array_equal(rec.cloud.fields["intensity"], [10, 12, 13])
    assert len(decode_pointcloud2(msg, drop_nonfinite=False).cloud) == 5


def test_padding_field_without_name_is_ignored(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    pf = [f.pointfield(n, 4 * i, FLOAT32) for i, n in enumerate("xyz")] + [
        f.pointfield("", 12, FLOAT32)
    ]
    rec = decode_pointcloud2(f.pointcloud2(STAMP, pf, bytes(16 * 2), width=2, point_step=16))
    assert set(rec.cloud.fields) == set()


def test_cloud_missing_z(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    pf = [f.pointfield("x", 0, FLOAT32), f.pointfield("y", 4, FLOAT32)]
    with pytest.raises(DecodeError, match="no 'z' field"):
        decode_pointcloud2(f.pointcloud2(STAMP, pf, bytes(16), width=2, point_step=8))


def test_cloud_field_past_point_step(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    pf = [f.pointfield(n, 4 * i, FLOAT32) for i, n in enumerate("xyz")]
    with pytest.raises(DecodeError, match="runs past point_step 10"):
        decode_pointcloud2(f.pointcloud2(STAMP, pf, bytes(20), width=2, point_step=10))


def test_cloud_data_size_mismatch(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    pf = [f.pointfield(n, 4 * i, FLOAT32) for i, n in enumerate("xyz")]
    with pytest.raises(DecodeError, match="23 bytes but height\\*row_step"):
        decode_pointcloud2(f.pointcloud2(STAMP, pf, bytes(23), width=2, point_step=12))


def test_cloud_row_step_too_small(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    pf = [f.pointfield(n, 4 * i, FLOAT32) for i, n in enumerate("xyz")]
    with pytest.raises(DecodeError, match="row_step 20 is smaller"):
        decode_pointcloud2(f.pointcloud2(STAMP, pf, bytes(20), width=2, point_step=12, row_step=20))


def test_cloud_unknown_datatype(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    pf = [f.pointfield(n, 4 * i, FLOAT32) for i, n in enumerate("xy")] + [f.pointfield("z", 8, 9)]
    with pytest.raises(DecodeError, match="datatype 9"):
        decode_pointcloud2(f.pointcloud2(STAMP, pf, bytes(24), width=2, point_step=12))


def test_cloud_zero_point_step(ros2_factory: MsgFactory) -> None:
    f = ros2_factory
    with pytest.raises(DecodeError, match="point_step is 0"):
        decode_pointcloud2(f.pointcloud2(STAMP, [], b"", width=0, point_step=0))


_NUMPY_OF = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


@settings(max_examples=40, deadline=None)
@given(
    extra=st.lists(st.sampled_from([1, 2, 3, 4, 5, 6, 7, 8]), max_size=4),
    xyz_type=st.sampled_from([7, 8]),
    bigendian=st.booleans(),
    gap=st.integers(0, 5),
    tail=st.integers(0, 7),
    n=st.integers(0, 20),
    shuffle_seed=st.integers(0, 1000),
)
def test_any_layout_round_trips(
    ros2_factory: MsgFactory,
    extra: list[int],
    xyz_type: int,
    bigendian: bool,
    gap: int,
    tail: int,
    n: int,
    shuffle_seed: int,
) -> None:
    """Random field sets, types, gaps and byte orders: every value comes back."""
    f = ros2_factory
    names = ["x", "y", "z", *[f"f{i}" for i in range(len(extra))]]
    types = [xyz_type] * 3 + extra
    order = np.random.default_rng(shuffle_seed).permutation(len(names))
    layout: list[tuple[str, str, int, int]] = []
    offset = 0
    for i in order:
        layout.append((names[i], _NUMPY_OF[types[i]], offset, 1))
        offset += np.dtype(_NUMPY_OF[types[i]]).itemsize + gap
    point_step = offset + tail
    arr = _structured(layout, max(point_step, 1), n, order=">" if bigendian else "<")
    rng = np.random.default_rng(shuffle_seed)
    for name, base, _, _ in layout:
        arr[name] = rng.integers(0, 100, n).astype(base)
    pf = [
        f.pointfield(name, off, next(k for k, v in _NUMPY_OF.items() if v == base))
        for name, base, off, _ in layout
    ]
    msg = f.pointcloud2(
        STAMP, pf, arr.tobytes(), width=n, point_step=max(point_step, 1), bigendian=bigendian
    )
    rec = decode_pointcloud2(rt(f, msg))
    assert len(rec.cloud) == n
    for k, axis in enumerate("xyz"):
        np.testing.assert_array_equal(rec.cloud.positions[:, k], arr[axis].astype(np.float64))
    for name, base, _, _ in layout:
        if name not in "xyz":
            assert rec.cloud.fields[name].dtype == np.dtype(base)
            np.testing.assert_array_equal(rec.cloud.fields[name], arr[name])


# ---- IMU, ambient ---------------------------------------------------------------------------


def test_imu_with_orientation(factory: MsgFactory) -> None:
    rec = decode_imu(
        rt(
            factory,
            factory.imu(STAMP, gyro=(1, 2, 3), accel=(4, 5, 6), orientation=(0, 0, 0.6, 0.8)),
        )
    )
    assert isinstance(rec, ImuRecord)
    np.testing.assert_array_equal(rec.angular_velocity_rad_s, [1, 2, 3])
    np.testing.assert_array_equal(rec.linear_acceleration_m_s2, [4, 5, 6])
    assert rec.orientation_xyzw is not None
    np.testing.assert_array_equal(rec.orientation_xyzw, [0, 0, 0.6, 0.8])
    assert (rec.stamp_ns, rec.frame_id) == (STAMP, "imu")


def test_imu_without_orientation(factory: MsgFactory) -> None:
    rec = decode_imu(rt(factory, factory.imu(STAMP, orientation=None)))
    assert rec.orientation_xyzw is None


def test_temperature(factory: MsgFactory) -> None:
    rec = decode_temperature(rt(factory, factory.temperature(STAMP, 23.25, 0.5)))
    assert rec == ScalarRecord(STAMP, "env", 23.25, 0.5, "temperature_c")


def test_relative_humidity(factory: MsgFactory) -> None:
    rec = decode_relative_humidity(rt(factory, factory.humidity(STAMP, 0.55, 0.01)))
    assert rec == ScalarRecord(STAMP, "env", 0.55, 0.01, "relative_humidity")


# ---- poses and transforms -------------------------------------------------------------------

Q90Z = (0.0, 0.0, float(np.sqrt(0.5)), float(np.sqrt(0.5)))  # 90° about z
R90Z = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])


def _assert_T(T: np.ndarray, t: tuple[float, float, float]) -> None:
    assert T.shape == (4, 4)
    np.testing.assert_allclose(T[:3, :3], R90Z, atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], t)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


def test_odometry(factory: MsgFactory) -> None:
    rec = decode_odometry(rt(factory, factory.odometry(STAMP, (1, 2, 3), Q90Z)))
    assert isinstance(rec, TransformRecord)
    assert (rec.parent_frame, rec.child_frame, rec.stamp_ns) == ("odom", "base_link", STAMP)
    _assert_T(rec.T_parent_child, (1, 2, 3))


def test_pose_stamped_child_frame_parameter(factory: MsgFactory) -> None:
    msg = rt(factory, factory.pose_stamped(STAMP, (4, 5, 6), Q90Z))
    assert decode_pose_stamped(msg).child_frame == ""
    rec = decode_pose_stamped(msg, child_frame="base_link")
    assert (rec.parent_frame, rec.child_frame) == ("map", "base_link")
    _assert_T(rec.T_parent_child, (4, 5, 6))


def test_transform_stamped(factory: MsgFactory) -> None:
    msg = rt(factory, factory.transform_stamped(STAMP, "/odom", "base_link", (1, 0, 0), Q90Z))
    rec = decode_transform_stamped(msg)
    assert (rec.parent_frame, rec.child_frame, rec.static) == ("odom", "base_link", False)
    _assert_T(rec.T_parent_child, (1, 0, 0))


def test_tf_message_static_from_topic(factory: MsgFactory) -> None:
    a = factory.transform_stamped(STAMP, "base_link", "lidar", (0, 0, 1), Q90Z)
    b = factory.transform_stamped(STAMP + 5, "base_link", "camera", (0, 1, 0), (0, 0, 0, 1))
    msg = rt(factory, factory.tf_message([a, b]))
    rec = decode_message("tf2_msgs/msg/TFMessage", msg, topic="/tf_static")
    assert isinstance(rec, TransformsRecord)
    assert rec.stamp_ns == STAMP
    assert [t.child_frame for t in rec.transforms] == ["lidar", "camera"]
    assert all(t.static for t in rec.transforms)
    _assert_T(rec.transforms[0].T_parent_child, (0, 0, 1))
    np.testing.assert_allclose(
        rec.transforms[1].T_parent_child,
        np.array([[1, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
    )
    dynamic = decode_message("tf2_msgs/msg/TFMessage", msg, topic="/tf")
    assert isinstance(dynamic, TransformsRecord)
    assert not any(t.static for t in dynamic.transforms)


def test_empty_tf_message_takes_log_time(ros2_factory: MsgFactory) -> None:
    rec = decode_tf_message(ros2_factory.tf_message([]), log_ns=42)
    assert rec == TransformsRecord(42, ())


def test_zero_quaternion(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.transform_stamped(STAMP, "a", "b", (0, 0, 0), (0, 0, 0, 0))
    with pytest.raises(DecodeError, match="zero quaternion"):
        decode_transform_stamped(msg)


def test_nan_translation(ros2_factory: MsgFactory) -> None:
    msg = ros2_factory.odometry(STAMP, (float("nan"), 0, 0), (0, 0, 0, 1))
    with pytest.raises(DecodeError, match="NaN"):
        decode_odometry(msg)


def test_every_registered_type_decodes_a_sample(
    ros2_factory: MsgFactory, ros1_factory: MsgFactory
) -> None:
    for f in (ros1_factory, ros2_factory):
        seen = set()
        for item in f.sample_items(1):
            if not is_supported(item.msgtype):
                continue
            record = decode_message(
                item.msgtype, rt(f, item.msg), topic=item.topic, log_ns=item.log_ns
            )
            assert record.stamp_ns == item.log_ns - 100_000_000
            seen.add(item.msgtype)
        assert len(seen) >= 9


def test_relative_time_units_checked_against_the_sweep(ros2_factory: MsgFactory) -> None:
    # a float ``time`` field in milliseconds and an integer one in microseconds over a 0.1 s
    # sweep: the conventional unit would make the sweep 100 s or 0.1 ms long
    f = ros2_factory
    n = 3000
    for dtype, unit, code in (("f4", 1e3, FLOAT32), ("u4", 1e6, UINT32)):
        layout = [("x", "f4", 0, 1), ("y", "f4", 4, 1), ("z", "f4", 8, 1), ("time", dtype, 12, 1)]
        arr = _structured(layout, 16, n)
        arr["x"] = 1.0
        t = np.linspace(0.0, 0.1, n)
        arr["time"] = t * unit
        pf = [f.pointfield(name, o, {"f4": FLOAT32}.get(b, code)) for name, b, o, _ in layout]
        msg = f.pointcloud2(STAMP, pf, arr.tobytes(), width=n, point_step=16)
        rec = decode_pointcloud2(msg)
        np.testing.assert_allclose(rec.cloud.fields["time_offset_s"], t, atol=2e-6)
