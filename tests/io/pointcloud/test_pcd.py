"""PCD: exact round trips in all three encodings, LZF, real PCL files, Open3D, bad inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from anomap.core.pointcloud import PointCloud
from anomap.errors import FormatError, InputError
from anomap.io.pointcloud import read_point_cloud, write_point_cloud
from anomap.io.pointcloud.pcd import lzf_compress, lzf_decompress

ENCODINGS = ["binary", "ascii", "binary_compressed"]


def _header(path: Path) -> dict[str, str]:
    raw = path.read_bytes()
    text = raw[: raw.index(b"DATA")].decode() + raw[raw.index(b"DATA") :].split(b"\n")[0].decode()
    return {
        line.split(maxsplit=1)[0]: line.split(maxsplit=1)[1]
        for line in text.splitlines()
        if line and not line.startswith("#")
    }


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_round_trip_every_dtype(tmp_path: Path, make_cloud, assert_same, encoding: str) -> None:
    cloud = make_cloud(300, nan_rows=7)
    cloud = cloud.with_fields(
        big=np.arange(300, dtype=np.int64) * 2**40, ubig=np.arange(300, dtype=np.uint64)
    )
    back = read_point_cloud(write_point_cloud(tmp_path / "m.pcd", cloud, encoding=encoding))  # type: ignore[arg-type]
    if encoding == "ascii":  # text carries every value, but not NaN payload bits
        assert np.array_equal(back.positions, cloud.positions, equal_nan=True)
        assert_same(back.finite(), cloud.finite())
    else:
        assert_same(back, cloud)


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_empty_cloud_round_trips(tmp_path: Path, make_cloud, assert_same, encoding: str) -> None:
    cloud = make_cloud(0)
    back = read_point_cloud(write_point_cloud(tmp_path / "e.pcd", cloud, encoding=encoding))  # type: ignore[arg-type]
    assert_same(back, cloud)


def test_header_layout(tmp_path: Path, make_cloud) -> None:
    h = _header(write_point_cloud(tmp_path / "m.pcd", make_cloud(3)))
    assert h["VERSION"] == "0.7"
    fields = h["FIELDS"].split()
    assert fields[:3] == ["x", "y", "z"]
    specs = zip(h["SIZE"].split(), h["TYPE"].split(), h["COUNT"].split(), strict=True)
    spec = dict(zip(fields, specs, strict=True))
    assert spec["x"] == ("8", "F", "1")  # the positions are not float32 values
    assert spec["rgb"] == ("4", "F", "1")
    assert spec["feature"] == ("4", "F", "4")
    assert spec["normal_y"] == ("8", "F", "1")
    assert spec["intensity"] == ("2", "U", "1")
    assert spec["ring"] == ("1", "I", "1")
    assert h["POINTS"] == "3" and h["WIDTH"] == "3" and h["HEIGHT"] == "1"


def test_float32_positions_are_stored_as_float32(tmp_path: Path, assert_same) -> None:
    positions = np.random.default_rng(0).random((10, 3)).astype(np.float32).astype(np.float64)
    cloud = PointCloud(positions)
    path = write_point_cloud(tmp_path / "f.pcd", cloud)
    assert _header(path)["SIZE"] == "4 4 4"
    assert_same(read_point_cloud(path), cloud)


def test_ascii_colour_is_packed_as_uint32(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((1, 3)), {"rgb": np.array([[255, 128, 1]], np.uint8)})
    path = write_point_cloud(tmp_path / "a.pcd", cloud, encoding="ascii")
    h = _header(path)
    assert h["TYPE"].split()[3] == "U"
    assert path.read_text().splitlines()[-1].split()[3] == str(0xFFFF8001)


def test_rgb_with_alpha_round_trips_as_rgba(tmp_path: Path, assert_same) -> None:
    rng = np.random.default_rng(1)
    cloud = PointCloud(
        rng.random((6, 3)),
        {
            "rgb": rng.integers(0, 256, (6, 3)).astype(np.uint8),
            "alpha": np.arange(6, dtype=np.uint8),
        },
    )
    for encoding in ENCODINGS:
        path = write_point_cloud(tmp_path / f"{encoding}.pcd", cloud, encoding=encoding)  # type: ignore[arg-type]
        assert "rgba" in _header(path)["FIELDS"].split()
        assert_same(read_point_cloud(path), cloud)


def test_count_one_column_field_reads_back_flat(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((3, 3)), {"w": np.ones((3, 1), np.float32), "b": np.ones(3, bool)})
    back = read_point_cloud(write_point_cloud(tmp_path / "c.pcd", cloud))
    assert back.fields["w"].shape == (3,)
    assert back.fields["b"].dtype == np.uint8


def test_non_numeric_field_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"name": np.array(["a", "b"])})
    with pytest.raises(InputError, match="name"):
        write_point_cloud(tmp_path / "c.pcd", cloud)


# --- files from other writers -------------------------------------------------------------------


def test_reads_v05_header_without_count_and_width(tmp_path: Path) -> None:
    text = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n"
    path = tmp_path / "v5.pcd"
    path.write_text(text)
    assert np.array_equal(read_point_cloud(path).positions, [[1, 2, 3], [4, 5, 6]])


def test_reads_v06_header_with_width_only(tmp_path: Path) -> None:
    text = (
        "# .PCD v.6\nVERSION .6\nFIELDS x y z i\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
        "WIDTH 2\nHEIGHT 1\nDATA ascii\n1 2 3 0.5\nnan nan nan 1.5\n"
    )
    path = tmp_path / "v6.pcd"
    path.write_text(text)
    cloud = read_point_cloud(path)
    assert len(cloud) == 2 and np.isnan(cloud.positions[1]).all()
    assert np.array_equal(cloud.fields["i"], np.array([0.5, 1.5], np.float32))
    assert len(cloud.finite()) == 1


def test_reads_ascii_packed_rgb_written_as_float(tmp_path: Path) -> None:
    # Older PCL wrote the packed colour as its float value: 0x00FF8001 -> 2.3509692e-38.
    value = np.array([0x00FF8001], np.uint32).view(np.float32)[0]
    text = (
        "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\n"
        f"HEIGHT 1\nPOINTS 2\nDATA ascii\n0 0 0 {value:.9g}\n0 0 0 {0xFF0102FF}\n"
    )
    path = tmp_path / "rgbf.pcd"
    path.write_text(text)
    assert np.array_equal(read_point_cloud(path).fields["rgb"], [[255, 128, 1], [1, 2, 255]])


def test_reads_padded_binary_fields(tmp_path: Path) -> None:
    dt = np.dtype([("x", "<f4"), ("pad", "V3"), ("y", "<f4"), ("z", "<f4"), ("n", "<u2", (2,))])
    rec = np.zeros(4, dt)
    rec["x"], rec["y"], rec["z"] = np.arange(4), 10 + np.arange(4), 20 + np.arange(4)
    rec["n"] = np.arange(8).reshape(4, 2)
    header = (
        "VERSION 0.7\nFIELDS x _ y z n\nSIZE 4 1 4 4 2\nTYPE F U F F U\nCOUNT 1 3 1 1 2\n"
        "WIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA binary\n"
    )
    path = tmp_path / "pad.pcd"
    path.write_bytes(header.encode() + rec.tobytes())
    cloud = read_point_cloud(path)
    assert np.array_equal(cloud.positions[:, 1], 10 + np.arange(4))
    assert list(cloud.fields) == ["n"]
    assert np.array_equal(cloud.fields["n"], np.arange(8).reshape(4, 2))


def test_reads_compressed_padded_fields(tmp_path: Path) -> None:
    n = 5
    columns = [
        np.arange(n, dtype="<f4"),
        np.zeros(n * 2, "u1"),
        np.ones(n, "<f4"),
        np.full(n, 2, "<f4"),
    ]
    body = b"".join(c.tobytes() for c in columns)
    comp = lzf_compress(body)
    header = (
        "VERSION 0.7\nFIELDS x _ y z\nSIZE 4 1 4 4\nTYPE F U F F\nCOUNT 1 2 1 1\nWIDTH 5\n"
        "HEIGHT 1\nPOINTS 5\nDATA binary_compressed\n"
    )
    path = tmp_path / "cpad.pcd"
    path.write_bytes(header.encode() + np.array([len(comp), len(body)], "<u4").tobytes() + comp)
    cloud = read_point_cloud(path)
    assert np.array_equal(cloud.positions, np.stack([np.arange(n), np.ones(n), np.full(n, 2)], 1))


def test_beam_garage_padded_rgb_map(shared_data: Path) -> None:
    path = shared_data / "labeling" / "beam_parking_garage" / "column_occlusion.pcd"
    cloud = read_point_cloud(path)
    assert len(cloud) == 54240
    assert list(cloud.fields) == ["rgb"]
    assert cloud.fields["rgb"].dtype == np.uint8 and cloud.fields["rgb"].shape == (54240, 3)
    assert np.isfinite(cloud.positions).all()
    assert cloud.fields["rgb"].std() > 1  # real colours, not a misread constant


def test_pcl_pairwise_captures_match_their_headers(shared_data: Path) -> None:
    files = sorted((shared_data / "pointclouds" / "pcl_pairwise").glob("*.pcd"))
    assert files
    for path in files:
        h = _header(path)
        cloud = read_point_cloud(path)
        assert len(cloud) == int(h["POINTS"]) == int(h["WIDTH"]) * int(h["HEIGHT"]), path.name
        finite = cloud.finite()
        assert 0 < len(finite) < len(cloud)  # depth cameras mark missing returns with NaN
        assert np.abs(finite.positions).max() < 20  # metres, indoor scene


# --- Open3D interop -----------------------------------------------------------------------------


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_open3d_reads_output(tmp_path: Path, make_cloud, encoding: str) -> None:
    o3d = pytest.importorskip("open3d")
    cloud = make_cloud(50)
    path = write_point_cloud(tmp_path / "m.pcd", cloud, encoding=encoding)  # type: ignore[arg-type]
    pcd = o3d.t.io.read_point_cloud(str(path))
    assert np.array_equal(pcd.point.positions.numpy(), cloud.positions)
    assert np.array_equal(pcd.point.colors.numpy(), cloud.fields["rgb"])
    assert np.array_equal(pcd.point.normals.numpy(), cloud.fields["normals"])
    for name in ("intensity", "temperature_c", "spl_db", "ring", "instance"):
        assert np.array_equal(pcd.point[name].numpy()[:, 0], cloud.fields[name]), name


def test_reads_open3d_compressed_output(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(3)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(rng.random((500, 3))))
    pcd.colors = o3d.utility.Vector3dVector(rng.random((500, 3)))
    path = tmp_path / "o3d.pcd"
    assert o3d.io.write_point_cloud(str(path), pcd, compressed=True)
    cloud = read_point_cloud(path)
    assert np.allclose(cloud.positions, np.asarray(pcd.points), atol=1e-6)
    assert np.abs(cloud.fields["rgb"] / 255.0 - np.asarray(pcd.colors)).max() < 1 / 255 + 1e-9


# --- LZF ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"a",
        b"ab",
        b"abcabcabcabcabcabc",
        bytes(5000),
        bytes(range(256)) * 40,
        np.random.default_rng(0).bytes(3000),
        b"xy" * 700 + np.random.default_rng(1).bytes(100),
    ],
)
def test_lzf_round_trip(data: bytes) -> None:
    packed = lzf_compress(data)
    assert lzf_decompress(packed, len(data)) == data


def test_lzf_compresses_repetitive_data() -> None:
    data = np.repeat(np.arange(1000, dtype="<f4"), 8).tobytes()
    assert len(lzf_compress(data)) < len(data) / 4


def test_lzf_decodes_reference_stream() -> None:
    # literal "abc", then a back-reference of length 7 at offset 3 (overlapping the output)
    stream = bytes([2]) + b"abc" + bytes([(5 << 5) | 0, 2])
    assert lzf_decompress(stream, 10) == b"abcabcabca"


def test_lzf_reference_before_start() -> None:
    # liblzf names no position; the stream is refused as corrupt
    with pytest.raises(ValueError, match="corrupt"):
        lzf_decompress(bytes([0]) + b"a" + bytes([(1 << 5), 5]), 4)


def test_lzf_wrong_size() -> None:
    with pytest.raises(ValueError, match="header says"):
        lzf_decompress(bytes([1]) + b"ab", 3)


def test_lzf_truncated_literal() -> None:
    with pytest.raises(ValueError, match="corrupt"):
        lzf_decompress(bytes([9]) + b"ab", 10)


# --- bad files: one test each -------------------------------------------------------------------

_HEADER = (
    "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\n"
    "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
)


def _bad(tmp_path: Path, data: bytes | str) -> Path:
    path = tmp_path / "bad.pcd"
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def test_no_data_line(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="no 'DATA' line"):
        read_point_cloud(_bad(tmp_path, _HEADER.format(n=1, data="ascii").split("DATA")[0]))


def test_field_spec_lengths_differ(tmp_path: Path) -> None:
    text = _HEADER.format(n=0, data="ascii").replace("SIZE 4 4 4", "SIZE 4 4")
    with pytest.raises(FormatError, match="SIZE/TYPE/COUNT give 2/3/3"):
        read_point_cloud(_bad(tmp_path, text))


def test_unknown_type(tmp_path: Path) -> None:
    text = _HEADER.format(n=0, data="ascii").replace("TYPE F F F", "TYPE F F Q")
    with pytest.raises(FormatError, match="TYPE Q SIZE 4"):
        read_point_cloud(_bad(tmp_path, text))


def test_malformed_number_in_header(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="malformed"):
        read_point_cloud(_bad(tmp_path, _HEADER.format(n="many", data="ascii")))


def test_repeated_field_name(tmp_path: Path) -> None:
    text = _HEADER.format(n=0, data="ascii").replace("FIELDS x y z", "FIELDS x y x")
    with pytest.raises(FormatError, match="repeats"):
        read_point_cloud(_bad(tmp_path, text))


def test_no_position_fields(tmp_path: Path) -> None:
    text = _HEADER.format(n=0, data="ascii").replace("FIELDS x y z", "FIELDS a b c")
    with pytest.raises(FormatError, match="no x/y/z field"):
        read_point_cloud(_bad(tmp_path, text))


def test_unknown_data_kind(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="DATA 'binary_zstd'"):
        read_point_cloud(_bad(tmp_path, _HEADER.format(n=0, data="binary_zstd")))


def test_truncated_binary(tmp_path: Path) -> None:
    body = np.zeros(612 * 3, "<f4").tobytes()
    path = _bad(tmp_path, _HEADER.format(n=1000, data="binary").encode() + body)
    with pytest.raises(
        FormatError, match=r"header says 1000 points \(12000 bytes\), body holds 612"
    ):
        read_point_cloud(path)


def test_truncated_ascii(tmp_path: Path) -> None:
    path = _bad(tmp_path, _HEADER.format(n=3, data="ascii") + "0 0 0\n")
    with pytest.raises(FormatError, match="header says 3 points, body holds 1"):
        read_point_cloud(path)


def test_ascii_row_with_too_many_values(tmp_path: Path) -> None:
    path = _bad(tmp_path, _HEADER.format(n=2, data="ascii") + "0 0 0\n1 1 1 1\n")
    with pytest.raises(FormatError, match=r"point 1 \(line 12\) has 4 values"):
        read_point_cloud(path)


def test_ascii_value_not_a_number(tmp_path: Path) -> None:
    path = _bad(tmp_path, _HEADER.format(n=1, data="ascii") + "0 0 zero\n")
    with pytest.raises(FormatError, match="field 'z'"):
        read_point_cloud(path)


def test_compressed_without_size_words(tmp_path: Path) -> None:
    path = _bad(tmp_path, _HEADER.format(n=2, data="binary_compressed").encode() + b"\x01")
    with pytest.raises(FormatError, match="no size words"):
        read_point_cloud(path)


def test_compressed_size_disagrees_with_points(tmp_path: Path) -> None:
    sizes = np.array([10, 20], "<u4").tobytes()
    path = _bad(tmp_path, _HEADER.format(n=2, data="binary_compressed").encode() + sizes)
    with pytest.raises(FormatError, match=r"header says 2 points \(24 bytes\).* decodes to 20"):
        read_point_cloud(path)


def test_compressed_body_truncated(tmp_path: Path) -> None:
    body = np.arange(24, dtype="<f4").tobytes()
    comp = lzf_compress(body)
    data = np.array([len(comp), len(body)], "<u4").tobytes() + comp[:-5]
    path = _bad(tmp_path, _HEADER.format(n=8, data="binary_compressed").encode() + data)
    with pytest.raises(FormatError, match=f"should be {len(comp)} bytes"):
        read_point_cloud(path)


def test_compressed_body_corrupt(tmp_path: Path) -> None:
    data = np.array([3, 24], "<u4").tobytes() + bytes([(1 << 5) | 31, 255, 0])
    path = _bad(tmp_path, _HEADER.format(n=2, data="binary_compressed").encode() + data)
    with pytest.raises(FormatError, match="LZF-compressed body is corrupt"):
        read_point_cloud(path)


# --- property test ------------------------------------------------------------------------------

_DTYPES = st.sampled_from(["u1", "i1", "u2", "i2", "u4", "i4", "u8", "i8", "f4", "f8"])


@st.composite
def _clouds(draw: st.DrawFn) -> PointCloud:
    n = draw(st.integers(0, 12))
    positions = draw(hnp.arrays(np.float64, (n, 3), elements=st.floats(width=64)))
    fields = {}
    for i in range(draw(st.integers(0, 3))):
        dtype = np.dtype(draw(_DTYPES))
        shape = (n,) if draw(st.booleans()) else (n, draw(st.integers(2, 3)))
        fields[f"f{i}"] = draw(hnp.arrays(dtype, shape))
    return PointCloud(positions, fields)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cloud=_clouds(), encoding=st.sampled_from(["binary", "binary_compressed"]))
def test_property_binary_round_trip_is_exact(
    tmp_path: Path, assert_same, cloud: PointCloud, encoding: str
) -> None:
    path = write_point_cloud(tmp_path / "h.pcd", cloud, encoding=encoding)  # type: ignore[arg-type]
    assert_same(read_point_cloud(path), cloud)


def test_open3d_decodes_our_lzf_on_mixed_data(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(5)
    # Random stretches (the compressor's skip-ahead path), repeats and NaN runs (matches).
    block = rng.random((500, 3)).astype(np.float32)
    positions = np.concatenate([block, rng.random((4000, 3)), block, np.full((800, 3), np.nan)])
    cloud = PointCloud(positions.astype(np.float32).astype(np.float64))
    path = write_point_cloud(tmp_path / "mixed.pcd", cloud, encoding="binary_compressed")
    assert path.stat().st_size < positions.size * 4
    pcd = o3d.t.io.read_point_cloud(str(path))
    assert np.array_equal(
        pcd.point.positions.numpy(), cloud.positions.astype(np.float32), equal_nan=True
    )


def test_ascii_integer_beyond_its_field(tmp_path: Path) -> None:
    header = (
        "VERSION 0.7\nFIELDS x y z ring\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
        "WIDTH 1\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n"
    )
    path = _bad(tmp_path, header + "0 0 0 5284991837\n")
    with pytest.raises(FormatError, match="field 'ring' holds a value that is not U4"):
        read_point_cloud(path)
