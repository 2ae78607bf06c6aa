"""PLY: exact round trips, other writers' files, interop with Open3D, one test per bad input."""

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


def _header(path: Path) -> str:
    raw = path.read_bytes()
    return raw[: raw.index(b"end_header")].decode()


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_round_trip_every_dtype(tmp_path: Path, make_cloud, assert_same, encoding: str) -> None:
    cloud = make_cloud(300, nan_rows=5)
    path = write_point_cloud(tmp_path / "map.ply", cloud, encoding=encoding)  # type: ignore[arg-type]
    back = read_point_cloud(path)
    if encoding == "binary":
        assert_same(back, cloud)
    else:  # ascii text carries every value, but not NaN payload bits
        assert np.array_equal(back.positions, cloud.positions, equal_nan=True)
        assert_same(back.finite(), cloud.finite())


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_empty_cloud_round_trips(tmp_path: Path, make_cloud, assert_same, encoding: str) -> None:
    cloud = make_cloud(0)
    back = read_point_cloud(write_point_cloud(tmp_path / "e.ply", cloud, encoding=encoding))  # type: ignore[arg-type]
    assert_same(back, cloud)


def test_header_layout(tmp_path: Path, make_cloud) -> None:
    header = _header(write_point_cloud(tmp_path / "m.ply", make_cloud(4)))
    assert "format binary_little_endian 1.0" in header
    for line in [
        "property double x",
        "property double z",
        "property ushort intensity",
        "property float temperature_c",
        "property double spl_db",
        "property char ring",
        "property uchar label",
        "property short segment",
        "property int instance",
        "property uint frame",
        "property uchar red",
        "property uchar blue",
        "property float feature_0",
        "property float feature_3",
        "property double nx",
    ]:
        assert line + "\n" in header, line


def test_colors_field_is_written_as_rgb(tmp_path: Path) -> None:
    colours = np.array([[1, 2, 3], [250, 251, 252]], dtype=np.uint8)
    cloud = PointCloud(np.zeros((2, 3)), {"colors": colours})
    back = read_point_cloud(write_point_cloud(tmp_path / "c.ply", cloud))
    assert list(back.fields) == ["rgb"]
    assert np.array_equal(back.fields["rgb"], colours)


def test_lossless_conversions(tmp_path: Path) -> None:
    n = 5
    cloud = PointCloud(
        np.zeros((n, 3)),
        {
            "flag": np.array([True, False, True, True, False]),
            "half": np.arange(n, dtype=np.float16),
            "id": np.arange(n, dtype=np.int64) - 2,
            "count": np.arange(n, dtype=np.uint64),
            "column": np.arange(n, dtype=np.float32).reshape(n, 1),
        },
    )
    back = read_point_cloud(write_point_cloud(tmp_path / "c.ply", cloud))
    assert back.fields["flag"].dtype == np.uint8
    assert back.fields["half"].dtype == np.float32
    assert back.fields["id"].dtype == np.int32
    assert back.fields["count"].dtype == np.uint32
    assert back.fields["column"].shape == (n,)
    for name, values in cloud.fields.items():
        assert np.array_equal(back.fields[name], values.reshape(n))


def test_int64_too_large_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"stamp_ns": np.array([0, 2**40], dtype=np.int64)})
    with pytest.raises(InputError, match=r"stamp_ns.*int64"):
        write_point_cloud(tmp_path / "c.ply", cloud)


def test_bad_field_name_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"bad name": np.zeros(2)})
    with pytest.raises(InputError, match="bad name"):
        write_point_cloud(tmp_path / "c.ply", cloud)


def test_field_named_like_a_position_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"x": np.zeros(2)})
    with pytest.raises(InputError, match="collides"):
        write_point_cloud(tmp_path / "c.ply", cloud)


def test_flattened_name_collision_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"a": np.zeros((2, 2)), "a_0": np.zeros(2)})
    with pytest.raises(InputError, match="a_0"):
        write_point_cloud(tmp_path / "c.ply", cloud)


def test_three_dimensional_field_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"patch": np.zeros((2, 2, 2))})
    with pytest.raises(InputError, match="reshape"):
        write_point_cloud(tmp_path / "c.ply", cloud)


def test_rgb_and_colors_together_are_refused(tmp_path: Path) -> None:
    rgb = np.zeros((2, 3), np.uint8)
    cloud = PointCloud(np.zeros((2, 3)), {"rgb": rgb, "colors": rgb})
    with pytest.raises(InputError, match="both"):
        write_point_cloud(tmp_path / "c.ply", cloud)


def test_reads_big_endian(tmp_path: Path) -> None:
    dt = np.dtype([("x", ">f4"), ("y", ">f4"), ("z", ">f4"), ("quality", ">u2")])
    rec = np.zeros(3, dtype=dt)
    rec["x"], rec["y"], rec["z"], rec["quality"] = [1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 300, 60000]
    header = (
        "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n"
        "property float y\nproperty float z\nproperty ushort quality\nend_header\n"
    )
    path = tmp_path / "be.ply"
    path.write_bytes(header.encode() + rec.tobytes())
    cloud = read_point_cloud(path)
    assert np.array_equal(cloud.positions[:, 2], [7, 8, 9])
    assert cloud.fields["quality"].dtype == np.uint16
    assert np.array_equal(cloud.fields["quality"], [10, 300, 60000])


def test_ascii_with_faces_and_crlf(tmp_path: Path) -> None:
    text = (
        "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nelement vertex 3\r\n"
        "property float x\r\nproperty float y\r\nproperty float z\r\nproperty uchar red\r\n"
        "property uchar green\r\nproperty uchar blue\r\nelement face 1\r\n"
        "property list uchar int vertex_indices\r\nend_header\r\n"
        "0 0 0 255 0 0\r\n1 0 0 0 255 0\r\n0 1 0 0 0 255\r\n3 0 1 2\r\n"
    )
    path = tmp_path / "tri.ply"
    path.write_bytes(text.encode())
    cloud = read_point_cloud(path)
    assert len(cloud) == 3
    assert list(cloud.fields) == ["rgb"]
    assert np.array_equal(cloud.fields["rgb"], np.eye(3, dtype=np.uint8) * 255)


def test_binary_with_faces_before_vertices(tmp_path: Path) -> None:
    faces = bytes([3]) + np.array([0, 1, 2], "<i4").tobytes() + bytes([4]) + bytes(16)
    verts = np.arange(9, dtype="<f8").tobytes()
    header = (
        "ply\nformat binary_little_endian 1.0\nelement face 2\n"
        "property list uchar int vertex_indices\nelement vertex 3\nproperty double x\n"
        "property double y\nproperty double z\nend_header\n"
    )
    path = tmp_path / "fb.ply"
    path.write_bytes(header.encode() + faces + verts)
    cloud = read_point_cloud(path)
    assert np.array_equal(cloud.positions.ravel(), np.arange(9))
    assert dict(cloud.fields) == {}


def test_reads_open3d_mesh_and_skips_faces(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    mesh = o3d.geometry.TriangleMesh.create_box()
    path = tmp_path / "box.ply"
    assert o3d.io.write_triangle_mesh(str(path), mesh, write_ascii=False)
    cloud = read_point_cloud(path)
    assert np.allclose(cloud.positions, np.asarray(mesh.vertices))


def test_open3d_sees_scalar_fields(tmp_path: Path, make_cloud) -> None:
    o3d = pytest.importorskip("open3d")
    cloud = make_cloud(40)
    path = write_point_cloud(tmp_path / "m.ply", cloud)
    pcd = o3d.t.io.read_point_cloud(str(path))
    assert np.array_equal(pcd.point.positions.numpy(), cloud.positions)
    assert np.array_equal(pcd.point.colors.numpy(), cloud.fields["rgb"])
    assert np.array_equal(pcd.point.normals.numpy(), cloud.fields["normals"])
    # Open3D's PLY reader skips (u)short properties; float, double, uchar and int come through.
    for name in ("temperature_c", "spl_db", "label", "instance"):
        assert np.array_equal(pcd.point[name].numpy()[:, 0], cloud.fields[name]), name
    assert np.array_equal(pcd.point["feature_2"].numpy()[:, 0], cloud.fields["feature"][:, 2])


def test_reads_open3d_written_attributes(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    pcd = o3d.t.geometry.PointCloud()
    pcd.point.positions = o3d.core.Tensor(np.random.default_rng(0).random((10, 3)))
    pcd.point["temperature_c"] = o3d.core.Tensor(np.arange(10, dtype=np.float32).reshape(10, 1))
    path = tmp_path / "o3d.ply"
    assert o3d.t.io.write_point_cloud(str(path), pcd)
    cloud = read_point_cloud(path)
    assert np.array_equal(cloud.positions, pcd.point.positions.numpy())
    assert np.array_equal(cloud.fields["temperature_c"], np.arange(10, dtype=np.float32))


# --- bad files: one test each -------------------------------------------------------------------

_GOOD_HEADER = (
    "ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
    "property float z\nend_header\n"
)


def _write(tmp_path: Path, data: bytes | str) -> Path:
    path = tmp_path / "bad.ply"
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def test_not_a_ply(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="not a PLY file"):
        read_point_cloud(_write(tmp_path, "solid cube\n"))


def test_header_without_end(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="end_header"):
        read_point_cloud(_write(tmp_path, "ply\nformat ascii 1.0\nelement vertex 1\n"))


def test_unknown_format(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="unknown PLY format"):
        read_point_cloud(_write(tmp_path, _GOOD_HEADER.format(fmt="binary_middle_endian", n=0)))


def test_unknown_property_type(tmp_path: Path) -> None:
    text = _GOOD_HEADER.format(fmt="ascii", n=0).replace("float z", "quad z")
    with pytest.raises(FormatError, match="header line 6"):
        read_point_cloud(_write(tmp_path, text))


def test_no_vertex_element(tmp_path: Path) -> None:
    text = "ply\nformat ascii 1.0\nelement face 0\nend_header\n"
    with pytest.raises(FormatError, match="no 'element vertex'"):
        read_point_cloud(_write(tmp_path, text))


def test_missing_z(tmp_path: Path) -> None:
    text = _GOOD_HEADER.format(fmt="ascii", n=0).replace("property float z\n", "")
    with pytest.raises(FormatError, match="no z property"):
        read_point_cloud(_write(tmp_path, text))


def test_list_property_on_vertices(tmp_path: Path) -> None:
    text = _GOOD_HEADER.format(fmt="ascii", n=0).replace(
        "end_header", "property list uchar int idx\nend_header"
    )
    with pytest.raises(FormatError, match="list properties"):
        read_point_cloud(_write(tmp_path, text))


def test_truncated_binary(tmp_path: Path) -> None:
    body = np.zeros(612 * 3, "<f4").tobytes()
    path = _write(tmp_path, _GOOD_HEADER.format(fmt="binary_little_endian", n=1000).encode() + body)
    with pytest.raises(FormatError, match=r"header says 1000 vertices .* body holds 612"):
        read_point_cloud(path)


def test_truncated_ascii(tmp_path: Path) -> None:
    path = _write(tmp_path, _GOOD_HEADER.format(fmt="ascii", n=3) + "0 0 0\n1 1 1\n")
    with pytest.raises(FormatError, match="header says 3 vertices, body holds 2"):
        read_point_cloud(path)


def test_ascii_row_with_too_few_values(tmp_path: Path) -> None:
    path = _write(tmp_path, _GOOD_HEADER.format(fmt="ascii", n=2) + "0 0 0\n1 1\n3 0 1 2\n")
    with pytest.raises(FormatError, match=r"vertex 1 \(line 9\) has 2 values"):
        read_point_cloud(path)


def test_ascii_value_not_a_number(tmp_path: Path) -> None:
    path = _write(tmp_path, _GOOD_HEADER.format(fmt="ascii", n=1) + "0 zero 0\n")
    with pytest.raises(FormatError, match="property 'y'"):
        read_point_cloud(path)


def test_negative_element_count(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="malformed"):
        read_point_cloud(_write(tmp_path, _GOOD_HEADER.format(fmt="ascii", n=-1)))


# --- property test ------------------------------------------------------------------------------

_DTYPES = st.sampled_from(["u1", "i1", "u2", "i2", "u4", "i4", "f4", "f8"])


@st.composite
def _clouds(draw: st.DrawFn) -> PointCloud:
    n = draw(st.integers(0, 12))
    floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
    positions = draw(hnp.arrays(np.float64, (n, 3), elements=floats))
    fields = {}
    for i in range(draw(st.integers(0, 3))):
        dtype = np.dtype(draw(_DTYPES))
        shape = (n,) if draw(st.booleans()) else (n, draw(st.integers(2, 3)))
        fields[f"f{i}"] = draw(hnp.arrays(dtype, shape))
    return PointCloud(positions, fields)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(cloud=_clouds())
def test_property_binary_round_trip_is_exact(
    tmp_path: Path, assert_same, cloud: PointCloud
) -> None:
    assert_same(read_point_cloud(write_point_cloud(tmp_path / "h.ply", cloud)), cloud)
