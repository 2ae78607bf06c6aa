"""Fuzzing the readers that parse bytes: whatever a file holds, a reader returns a valid result
or raises an AnomapError (one line at the CLI), never another exception, and never hangs.

Each reader starts from a valid file of its format, and hypothesis flips, overwrites, truncates,
inserts and deletes bytes (biased to the header, where the parsing is), or hands it pure random
bytes. A crash found here is fixed in the reader, at its boundary, with a message naming the
file; the example stays reproducible through hypothesis' shrinking.
"""

from __future__ import annotations

import functools
import io
import os
import struct
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from tests.cli.conftest import RIG

from anomap.errors import AnomapError

# ANOMAP_FUZZ_EXAMPLES=5000 for a deeper hunt than the suite's quick pass
FUZZ = settings(
    max_examples=int(os.environ.get("ANOMAP_FUZZ_EXAMPLES", "100")),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# values a lying length or count field likes to hold
_WORDS = (0, 1, 2, 0x7F, 0x80, 0xFF, 0xFFFF, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFF)


def _apply(seed: bytes, ops: list[tuple[Any, ...]]) -> bytes:
    data = bytearray(seed)
    for op in ops:
        kind, where = op[0], op[1]
        where = min(where, len(data))
        if kind == "flip" and where < len(data):
            data[where] ^= op[2]
        elif kind == "word" and where + 4 <= len(data):
            data[where : where + 4] = struct.pack(op[3], op[2])
        elif kind == "cut":
            del data[where:]
        elif kind == "insert":
            data[where:where] = op[2]
        elif kind == "delete":
            del data[where : where + op[2]]
    return bytes(data)


def mutations(seed: bytes, tokens: tuple[bytes, ...] = ()) -> st.SearchStrategy[bytes]:
    """Bytes of ``seed`` mutated a few times, or random bytes."""
    n = max(1, len(seed))
    where = st.one_of(st.integers(0, min(n, 96)), st.integers(0, n))
    inserts = st.binary(min_size=1, max_size=24)
    if tokens:
        inserts = st.one_of(inserts, st.sampled_from(tokens))
    op = st.one_of(
        st.tuples(st.just("flip"), where, st.integers(1, 255)),
        st.tuples(st.just("word"), where, st.sampled_from(_WORDS), st.sampled_from(["<I", ">I"])),
        st.tuples(st.just("cut"), where),
        st.tuples(st.just("insert"), where, inserts),
        st.tuples(st.just("delete"), where, st.integers(1, 32)),
    )
    mutated = st.lists(op, min_size=1, max_size=4).map(lambda ops: _apply(seed, ops))
    return st.one_of(mutated, mutated, mutated, st.binary(max_size=256))


def reads_or_refuses(read: Callable[[], object]) -> None:
    """The property: ``read()`` returns, or raises an AnomapError with a one-line message."""
    try:
        read()
    except AnomapError as err:
        assert "\n" not in str(err), str(err)


@pytest.fixture(scope="module")
def work() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="anomap-fuzz-") as d:
        yield Path(d)


def _written(folder: Path, name: str, data: bytes) -> Path:
    path = folder / name
    path.write_bytes(data)
    return path


# -- seeds -----------------------------------------------------------------------------------


@functools.cache
def _cloud_seed(suffix: str, encoding: str) -> bytes:
    from anomap.core.pointcloud import PointCloud
    from anomap.io.pointcloud import write_point_cloud

    rng = np.random.default_rng(0)
    cloud = PointCloud(
        rng.normal(size=(6, 3)),
        {
            "intensity": rng.integers(0, 1000, 6).astype(np.uint16),
            "rgb": rng.integers(0, 255, (6, 3), dtype=np.uint8),
        },
    )
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"seed{suffix}"
        write_point_cloud(path, cloud, encoding=encoding)  # type: ignore[arg-type]
        return path.read_bytes()


@functools.cache
def _bag_seed(fmt: str, compression: str) -> bytes:
    """A tiny bag (two String messages) whose storage file's bytes are the seed."""
    from rosbags.typesys import Stores, get_typestore

    with tempfile.TemporaryDirectory() as d:
        if fmt == "ros1":
            from rosbags.rosbag1 import Writer as Writer1

            ts = get_typestore(Stores.ROS1_NOETIC)
            path = Path(d) / "seed.bag"
            w1 = Writer1(path)
            if compression != "none":
                w1.set_compression(Writer1.CompressionFormat[compression.upper()])
            with w1:
                conn = w1.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
                for i in range(2):
                    msg = ts.types["std_msgs/msg/String"](data=f"hello {i}")
                    w1.write(conn, 1_000 + i, ts.serialize_ros1(msg, "std_msgs/msg/String"))
            return path.read_bytes()
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

        ts = get_typestore(Stores.ROS2_HUMBLE)
        folder = Path(d) / "seed"
        w2 = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
        if compression == "zstd":
            w2.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with w2:
            conn = w2.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
            for i in range(2):
                msg = ts.types["std_msgs/msg/String"](data=f"hello {i}")
                w2.write(conn, 1_000 + i, ts.serialize_cdr(msg, "std_msgs/msg/String"))
        return next(folder.glob("*.mcap")).read_bytes()


def _fff_blob(width: int = 4, height: int = 3) -> bytes:
    """A FLIR FFF frame: RawData (little-endian raw16) and a CameraInfo, big-endian header."""
    raw = struct.pack("<HHH", 2, width, height).ljust(32, b"\0")
    raw += np.full(width * height, 15000, dtype="<u2").tobytes()
    info = bytearray(0x340)
    struct.pack_into("<H", info, 0, 2)
    for off, value in {
        0x20: 0.95, 0x24: 1.0, 0x28: 293.15, 0x2C: 293.15, 0x30: 293.15, 0x34: 1.0,
        0x3C: 0.5, 0x58: 21106.77, 0x5C: 1501.0, 0x60: 1.0, 0x70: 0.006569, 0x74: 0.01262,
        0x78: -0.002276, 0x7C: -0.00667, 0x80: 1.9, 0x90: 423.15, 0x94: 253.15, 0x30C: 0.0125,
    }.items():  # fmt: skip
        struct.pack_into("<f", info, off, value)
    struct.pack_into("<i", info, 0x308, -7340)
    info[0xD4 : 0xD4 + 8] = b"FUZZ cam"
    records = [(0x01, 2, raw), (0x20, 1, bytes(info))]
    head = bytearray(64)
    head[:4] = b"FFF\0"
    struct.pack_into(">III", head, 0x14, 100, 64, len(records))
    directory = b""
    body = b""
    offset = 64 + 32 * len(records)
    for rtype, subtype, rec in records:
        directory += struct.pack(">HHIIII", rtype, subtype, 100, 1, offset + len(body), len(rec))
        directory += b"\0" * 12
        body += rec
    return bytes(head) + directory + body


def _flir_jpeg() -> bytes:
    """The FFF blob split over two FLIR APP1 segments of a JPEG."""
    import cv2

    blob = _fff_blob()
    half = len(blob) // 2
    segments = b""
    for index, part in enumerate((blob[:half], blob[half:])):
        payload = b"FLIR\0\x01" + bytes([index, 1]) + part
        segments += b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload
    ok, jpeg = cv2.imencode(".jpg", np.zeros((8, 8), np.uint8))
    assert ok
    return b"\xff\xd8" + segments + bytes(jpeg)[2:]


def _png(pixels: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", pixels)
    assert ok
    return bytes(buf)


def _tiff(pixels: np.ndarray) -> bytes:
    import tifffile

    out = io.BytesIO()
    tifffile.imwrite(out, pixels)
    return out.getvalue()


# -- the readers -----------------------------------------------------------------------------


_YAML_TOKENS = (
    b"!!python/object:os.system", b"*a", b"&a ", b"{", b"[", b": ", b"\n  ", b".nan", b"1e999",
    b"\t", b"sensors:", b"kind: ", b"- ",
)  # fmt: skip
_PLY_TOKENS = (b"\nelement face 3\n", b" list ", b"property ", b"end_header\n")
_PCD_TOKENS = (b"\nSIZE 0", b"\nCOUNT 0 ", b" _", b"\nPOINTS 99999999999\n")
_SEG_TOKENS = (
    b"width -1\n", b"height 99999999999\n", b" 9999999999", b"format binary\n", b"data\n", b"-",
)  # fmt: skip
_YOLO_TOKENS = (b" nan", b" -5", b" 1e309", b"\n7", b" inf")
_JSON_TOKENS = (b"-1", b"1e309", b"null", b"[]", b"{}", b'"x"', b"99999999")


@FUZZ
@given(data=mutations(RIG.encode(), tokens=_YAML_TOKENS))
def test_rig_yaml(work: Path, data: bytes) -> None:
    from anomap.rig.model import load_rig

    path = _written(work, "rig.yaml", data)
    reads_or_refuses(lambda: load_rig(path))


@FUZZ
@given(
    data=st.sampled_from(["binary", "ascii"]).flatmap(
        lambda enc: mutations(_cloud_seed(".ply", enc), tokens=_PLY_TOKENS)
    )
)
def test_ply(work: Path, data: bytes) -> None:
    from anomap.io.pointcloud import read_point_cloud

    path = _written(work, "cloud.ply", data)
    reads_or_refuses(lambda: read_point_cloud(path))


@FUZZ
@given(
    data=st.sampled_from(["binary", "ascii", "binary_compressed"]).flatmap(
        lambda enc: mutations(_cloud_seed(".pcd", enc), tokens=_PCD_TOKENS)
    )
)
def test_pcd(work: Path, data: bytes) -> None:
    from anomap.io.pointcloud import read_point_cloud

    path = _written(work, "cloud.pcd", data)
    reads_or_refuses(lambda: read_point_cloud(path))


@FUZZ
@given(
    suffix_data=st.sampled_from([".las", ".laz"]).flatmap(
        lambda suffix: mutations(_cloud_seed(suffix, "binary")).map(lambda d: (suffix, d))
    )
)
def test_las(work: Path, suffix_data: tuple[str, bytes]) -> None:
    from anomap.io.pointcloud import read_point_cloud

    suffix, data = suffix_data
    path = _written(work, f"cloud{suffix}", data)
    reads_or_refuses(lambda: read_point_cloud(path))


@FUZZ
@given(
    data=st.sampled_from(["none", "bz2", "lz4"]).flatmap(
        lambda comp: mutations(_bag_seed("ros1", comp))
    )
)
def test_ros1_scanner(work: Path, data: bytes) -> None:
    from anomap.io.recording.ros1scan import Ros1Scanner, read_index_pos

    path = _written(work, "scan.bag", data)

    def scan() -> None:
        read_index_pos(path)
        scanner = Ros1Scanner(path)
        for message in scanner.messages():
            assert message.connection.conn_id in scanner.connections

    reads_or_refuses(scan)


@FUZZ
@given(data=st.sampled_from(["none", "zstd"]).flatmap(lambda c: mutations(_bag_seed("mcap", c))))
def test_mcap_scanner(work: Path, data: bytes) -> None:
    from anomap.io.recording.rosbag import _McapScanner

    path = _written(work, "scan.mcap", data)

    def scan() -> None:
        for _conn, log_ns, _body in _McapScanner(path).messages(lambda _done: None):
            assert isinstance(log_ns, int)

    reads_or_refuses(scan)


@FUZZ
@given(
    name_data=st.sampled_from([("flir.jpg", _flir_jpeg()), ("frame.fff", _fff_blob())]).flatmap(
        lambda nd: mutations(nd[1], tokens=(b"FLIR\0", b"FFF\0", b"\xff\xe1")).map(
            lambda d: (nd[0], d)
        )
    )
)
def test_flir(work: Path, name_data: tuple[str, bytes]) -> None:
    from anomap.io.thermal import read_thermal

    name, data = name_data
    path = _written(work, name, data)

    def read() -> None:
        image = read_thermal(path)
        assert image.temperature_c.shape == image.raw.shape[:2]

    reads_or_refuses(read)


@FUZZ
@given(
    name_data=st.sampled_from(
        [
            ("tlinear.png", _png(np.full((5, 7), 29315, np.uint16))),
            ("tlinear.tiff", _tiff(np.full((5, 7), 29315, np.uint16))),
            ("float.tiff", _tiff(np.full((5, 7), 21.5, np.float32))),
        ]
    ).flatmap(lambda nd: mutations(nd[1]).map(lambda d: (nd[0], d)))
)
def test_thermal_images(work: Path, name_data: tuple[str, bytes]) -> None:
    from anomap.io.thermal import read_thermal

    name, data = name_data
    path = _written(work, name, data)
    reads_or_refuses(lambda: read_thermal(path))


_SEG = b"""format ascii cr
width 6
height 4
segments 2
data
0 0 0 5
1 1 2 3
0 2 4 5
"""


@FUZZ
@given(data=mutations(_SEG, tokens=_SEG_TOKENS))
def test_seg(work: Path, data: bytes) -> None:
    from anomap.io.crackforest import read_seg

    path = _written(work, "labels.seg", data)

    def read() -> None:
        labels = read_seg(path)
        assert labels.ndim == 2

    reads_or_refuses(read)


_MASK_SEEDS = (
    _png(np.array([[0, 1, 2], [2, 1, 0]], np.uint8)),
    _png(np.array([[0, 300], [7, 0]], np.uint16)),
)


@FUZZ
@given(
    mode=st.sampled_from(["class", "instance", "binary"]),
    data=st.sampled_from(_MASK_SEEDS).flatmap(mutations),
)
def test_mask_png(work: Path, mode: str, data: bytes) -> None:
    from anomap.io.masks import read_mask_png

    path = _written(work, "1700000000000000000.png", data)
    reads_or_refuses(lambda: read_mask_png(path, mode=mode))  # type: ignore[arg-type]


_COCO = (
    b'{"images": [{"id": 1, "file_name": "a.png", "height": 4, "width": 5}],'
    b' "categories": [{"id": 3, "name": "crack"}],'
    b' "annotations": [{"image_id": 1, "category_id": 3, "segmentation": [[0, 0, 4, 0, 4, 3]]},'
    b' {"image_id": 1, "category_id": 3, "segmentation": {"size": [4, 5], "counts": [3, 4, 13]}}]}'
)


@FUZZ
@given(data=mutations(_COCO, tokens=_JSON_TOKENS))
def test_coco(work: Path, data: bytes) -> None:
    from anomap.io.masks import read_coco

    path = _written(work, "coco.json", data)
    reads_or_refuses(lambda: read_coco(path))


@FUZZ
@given(data=mutations(b"0 0.1 0.1 0.9 0.1 0.5 0.8\n1 0.5 0.5 0.2 0.2\n", tokens=_YOLO_TOKENS))
def test_yolo(work: Path, data: bytes) -> None:
    from anomap.io.masks import read_yolo_seg

    path = _written(work, "labels.txt", data)
    reads_or_refuses(
        lambda: read_yolo_seg(path, image_size=(16, 12), class_names=("crack", "spall"))
    )


def test_the_seeds_are_valid(work: Path) -> None:
    """The fuzzers start from files the readers accept, so mutations probe the real parsing."""
    from anomap.io.crackforest import read_seg
    from anomap.io.masks import read_mask_png
    from anomap.io.pointcloud import read_point_cloud
    from anomap.io.recording.ros1scan import Ros1Scanner
    from anomap.io.recording.rosbag import _McapScanner
    from anomap.io.thermal import read_thermal
    from anomap.rig.model import load_rig

    assert load_rig(_written(work, "rig.yaml", RIG.encode())).sensors
    encodings = {
        ".ply": ("binary", "ascii"),
        ".pcd": ("binary", "ascii", "binary_compressed"),
        ".las": ("binary",),
        ".laz": ("binary",),
    }
    for suffix, encs in encodings.items():
        for enc in encs:
            assert (
                len(read_point_cloud(_written(work, f"c{suffix}", _cloud_seed(suffix, enc)))) == 6
            )
    for comp in ("none", "bz2", "lz4"):
        scanner = Ros1Scanner(_written(work, "s.bag", _bag_seed("ros1", comp)))
        assert len(list(scanner.messages())) == 2
    for comp in ("none", "zstd"):
        scanned = _McapScanner(_written(work, "s.mcap", _bag_seed("mcap", comp)))
        assert len(list(scanned.messages(lambda _done: None))) == 2
    assert read_thermal(_written(work, "f.jpg", _flir_jpeg())).temperature_c.shape == (3, 4)
    assert read_thermal(_written(work, "f.fff", _fff_blob())).source == "flir-fff"
    for seed in _MASK_SEEDS:
        assert read_mask_png(_written(work, "m.png", seed), mode="instance").n_instances >= 2
    assert read_seg(_written(work, "s.seg", _SEG)).shape == (4, 6)
