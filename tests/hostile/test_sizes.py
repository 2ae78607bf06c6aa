"""Family 6: headers that declare huge sizes are refused before anything is allocated.

Each hostile file is a valid header and a few bytes of body: a PNG IHDR claiming 100000 x 100000
(with a correct CRC), a JPEG SOF of 65000 x 65000, a PLY of 4e9 vertices, PCD/LAS/LAZ/E57 whose
point counts lie. The command fails with one line (exit 2), and neither OpenCV nor libpng says
anything on stderr: libpng writes to the C-level fd 2, which capsys does not see, so the image
cases also run once as a subprocess (``python -m anomap.cli.main``) whose whole stderr is checked.
"""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pytest
from tests.hostile.harness import Case, cases_param, run_case

from anomap.errors import FormatError

_PIXELS_ENV = "ANOMAP_MAX_IMAGE_PIXELS"

# -- hostile files ---------------------------------------------------------------------------


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def png_header(width: int, height: int, *, bits: int = 16, colour: int = 0) -> bytes:
    """A PNG whose IHDR (correct CRC) declares ``width x height``, with a few bytes of IDAT."""
    ihdr = struct.pack(">IIBBBBB", width, height, bits, colour, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    return (
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")
    )


def jpeg_header(width: int, height: int) -> bytes:
    """A JPEG whose baseline SOF declares ``width x height`` (one grey component)."""
    sof = struct.pack(">BHHB", 8, height, width, 1) + bytes([1, 0x11, 0])
    return b"\xff\xd8\xff\xc0" + struct.pack(">H", len(sof) + 2) + sof + b"\xff\xd9"


def tiff_header(width: int, height: int) -> bytes:
    """A little-endian uncompressed 16-bit grey TIFF declaring ``width x height``, 8 body bytes."""
    tags = [
        (256, 4, 1, width),  # ImageWidth, LONG
        (257, 4, 1, height),  # ImageLength
        (258, 3, 1, 16),  # BitsPerSample
        (259, 3, 1, 1),  # Compression: none
        (262, 3, 1, 1),  # Photometric: min-is-black
        (273, 4, 1, 8),  # StripOffsets: right after the 8-byte header
        (277, 3, 1, 1),  # SamplesPerPixel
        (278, 4, 1, height),  # RowsPerStrip
        (279, 4, 1, width * height * 2 & 0xFFFFFFFF),  # StripByteCounts
    ]
    ifd_offset = 16
    ifd = struct.pack("<H", len(tags))
    for tag, kind, count, value in tags:
        packed = struct.pack("<I", value) if kind == 4 else struct.pack("<HH", value, 0)
        ifd += struct.pack("<HHI", tag, kind, count) + packed
    ifd += struct.pack("<I", 0)
    return b"II*\x00" + struct.pack("<I", ifd_offset) + b"\0" * 8 + ifd


def _ply_header(count: int) -> bytes:
    return (
        b"ply\nformat binary_little_endian 1.0\n"
        + f"element vertex {count}\n".encode()
        + b"property double x\nproperty double y\nproperty double z\nproperty float intensity\n"
        b"end_header\n" + b"\0" * 100
    )


def _pcd_header(count: int, data: str = "binary") -> bytes:
    return (
        f"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {count}\n"
        f"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {count}\nDATA {data}\n"
    ).encode() + b"\0" * 120


def _small_cloud(path: Path, n: int = 1000) -> Path:
    from anomap.core.pointcloud import PointCloud
    from anomap.io.pointcloud import write_point_cloud

    rng = np.random.default_rng(6)
    return write_point_cloud(path, PointCloud(rng.normal(size=(n, 3))))


def _las_lying(path: Path) -> Path:
    """A LAS/LAZ of 1000 points whose LAS 1.4 header says 4e9 (the legacy count 0, as allowed)."""
    data = bytearray(_small_cloud(path).read_bytes())
    data[107:111] = struct.pack("<I", 0)
    data[247:255] = struct.pack("<Q", 4_000_000_000)
    path.write_bytes(bytes(data))
    return path


def _crc32c(data: bytes) -> int:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    crc = 0xFFFFFFFF
    for b in data:
        crc = table[(crc ^ b) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def _e57_lying(path: Path) -> Path:
    """An E57 of 1000 points whose XML says 9999: the XML rewritten and its pages re-checksummed
    (E57 pages are 1020 bytes of data and a big-endian CRC-32C)."""
    raw = _small_cloud(path).read_bytes()
    logical = bytearray(b"".join(raw[i : i + 1020] for i in range(0, len(raw), 1024)))
    _, _, _, _, xml_physical, xml_length, _ = struct.unpack("<8sIIQQQQ", logical[:48])
    start = xml_physical // 1024 * 1020 + xml_physical % 1024
    xml = bytes(logical[start : start + xml_length])
    assert xml.count(b'recordCount="1000"') == 1
    logical[start : start + xml_length] = xml.replace(b'recordCount="1000"', b'recordCount="9999"')
    pages = [bytes(logical[i : i + 1020]) for i in range(0, len(logical), 1020)]
    path.write_bytes(b"".join(p + struct.pack(">I", _crc32c(p)) for p in pages))
    return path


def _writer(name: str, data: bytes) -> Callable:
    def prepare(tmp: Path, _places: Mapping[str, Path]) -> None:
        (tmp / name).write_bytes(data)

    return prepare


def _made(name: str, make: Callable[[Path], Path]) -> Callable:
    def prepare(tmp: Path, _places: Mapping[str, Path]) -> None:
        make(tmp / name)

    return prepare


THERMAL_OUT = "{tmp}/celsius.tiff"

IMAGE_CASES = [
    Case(
        "thermal-png-100000x100000",
        ("thermal", "{tmp}/huge.png", "--out", THERMAL_OUT),
        message="declares 100000 x 100000 pixels",
        prepare=_writer("huge.png", png_header(100_000, 100_000)),
    ),
    Case(
        "thermal-png-2^31-1",
        ("thermal", "{tmp}/huge.png", "--out", THERMAL_OUT),
        message="declares 2147483647 x 2147483647 pixels",
        prepare=_writer("huge.png", png_header(2**31 - 1, 2**31 - 1)),
    ),
    Case(
        "thermal-jpeg-65000x65000",
        ("thermal", "{tmp}/huge.jpg", "--out", THERMAL_OUT),
        message="declares 65000 x 65000 pixels",
        prepare=_writer("huge.jpg", jpeg_header(65_000, 65_000)),
    ),
    Case(
        "thermal-png-too-big-for-its-file",
        ("thermal", "{tmp}/lying.png", "--out", THERMAL_OUT),
        message="but the file holds only",
        prepare=_writer("lying.png", png_header(12_000, 12_000)),
    ),
    Case(
        "thermal-tiff-too-big-for-its-file",
        ("thermal", "{tmp}/lying.tiff", "--out", THERMAL_OUT),
        message="too little for that uncompressed",
        prepare=_writer("lying.tiff", tiff_header(10_000, 10_000)),
    ),
    Case(
        "thermal-tiff-100000x100000",
        ("thermal", "{tmp}/huge.tiff", "--out", THERMAL_OUT),
        message="declares 100000 x 100000 pixels",
        prepare=_writer("huge.tiff", tiff_header(100_000, 100_000)),
    ),
]

CLOUD_CASES = [
    Case(
        "ply-4e9-vertices",
        ("info", "{tmp}/cloud.ply"),
        message="header says 4000000000 vertices",
        prepare=_writer("cloud.ply", _ply_header(4_000_000_000)),
    ),
    Case(
        "pcd-binary-lying-count",
        ("info", "{tmp}/cloud.pcd"),
        message="header says 4000000000 points",
        prepare=_writer("cloud.pcd", _pcd_header(4_000_000_000)),
    ),
    Case(
        "pcd-ascii-lying-count",
        ("info", "{tmp}/cloud.pcd"),
        message="header says 4000000000 points",
        prepare=_writer("cloud.pcd", _pcd_header(4_000_000_000, "ascii")),
    ),
    Case(
        "las-lying-count",
        ("info", "{tmp}/cloud.las"),
        message="header says 4000000000 points",
        prepare=_made("cloud.las", _las_lying),
    ),
    Case(
        "laz-lying-count",
        ("info", "{tmp}/cloud.laz"),
        message="header says 4000000000 points",
        prepare=_made("cloud.laz", _las_lying),
    ),
    Case(
        "e57-lying-count",
        ("info", "{tmp}/cloud.e57"),
        message="says it holds 9999 points",
        prepare=_made("cloud.e57", _e57_lying),
    ),
]


@cases_param(IMAGE_CASES + CLOUD_CASES)
def test_huge_header(
    case: Case, tmp_path: Path, hostile_places: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run_case(case, tmp_path, hostile_places, capsys)


@pytest.mark.parametrize("case", IMAGE_CASES, ids=[c.id for c in IMAGE_CASES])
def test_no_decoder_noise_on_the_real_stderr(case: Case, tmp_path: Path) -> None:
    """libpng and OpenCV write to fd 2 directly: the process's whole stderr is one line."""
    assert case.prepare is not None
    case.prepare(tmp_path, {})
    argv = [a.format(tmp=tmp_path) for a in case.argv]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    env.pop(_PIXELS_ENV, None)
    done = subprocess.run(
        [sys.executable, "-m", "anomap.cli.main", *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("anomap: error: "), done.stderr
    assert case.message.lower() in lines[0].lower()


def test_a_damaged_png_body_is_one_line_with_libpngs_reason(tmp_path: Path) -> None:
    """A decoder's own complaint (here libpng's, on fd 2) comes back inside the error."""
    import cv2

    good = bytes(cv2.imencode(".png", np.full((8, 8), 29315, np.uint16))[1])
    idat = good.index(b"IDAT")
    (tmp_path / "bad.png").write_bytes(good[: idat + 4] + b"\x00garbage" + good[idat + 12 :])
    done = subprocess.run(
        [sys.executable, "-m", "anomap.cli.main", "thermal", str(tmp_path / "bad.png")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.splitlines()) == 1, done.stderr
    assert re.search(r"cannot decode .*bad\.png \(libpng error: ", done.stderr), done.stderr


def test_the_pixel_limit_is_configurable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from anomap.io.images import DEFAULT_MAX_IMAGE_PIXELS, decode_image, max_image_pixels

    image = png_header(100_000, 100_000)
    assert max_image_pixels() == DEFAULT_MAX_IMAGE_PIXELS
    # within a raised limit, the file-size check still refuses a header the body cannot fill
    monkeypatch.setenv(_PIXELS_ENV, str(10**11))
    with pytest.raises(FormatError, match="but the file holds only"):
        decode_image(image, name="huge.png")
    monkeypatch.setenv(_PIXELS_ENV, "50")
    with pytest.raises(FormatError, match="more than the limit of 50 pixels"):
        decode_image(bytes(png_header(8, 8)), name="small.png")
    # the keyword wins over the environment
    with pytest.raises(FormatError, match="limit of 10 pixels"):
        decode_image(bytes(png_header(8, 8)), name="small.png", max_pixels=10)
    monkeypatch.setenv(_PIXELS_ENV, "many")
    with pytest.raises(Exception, match=f"{_PIXELS_ENV}='many' is not a positive whole number"):
        max_image_pixels()


def test_a_mask_with_a_huge_header_is_refused_before_pillow(tmp_path: Path) -> None:
    from anomap.io.masks import read_mask_png

    path = tmp_path / "1700000000000000000.png"
    path.write_bytes(png_header(100_000, 100_000, bits=8))
    with pytest.raises(FormatError, match="declares 100000 x 100000 pixels"):
        read_mask_png(path)


def test_an_npy_image_with_a_lying_shape_is_refused(tmp_path: Path) -> None:
    from anomap.io.images import check_npy_header

    path = tmp_path / "frame.npy"
    np.save(path, np.zeros((4, 5), np.float32))
    assert check_npy_header(path) == ((4, 5), np.dtype(np.float32))

    def lying(shape: tuple[int, int]) -> None:
        with path.open("wb") as f:
            header = {"descr": "<f4", "fortran_order": False, "shape": shape}
            np.lib.format.write_array_header_1_0(f, header)
            f.write(b"\0" * 80)  # the 20 float32 of a 4 x 5 image

    lying((9, 5))
    with pytest.raises(FormatError, match=r"declares shape \(9, 5\) of float32"):
        check_npy_header(path)
    lying((99999, 99999))
    with pytest.raises(FormatError, match="more than the limit of 250 megapixels"):
        check_npy_header(path)
