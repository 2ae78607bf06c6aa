"""The public entry points: format by extension, errors, atomic writes, inputs left alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud
from anomap.errors import FormatError, InputError
from anomap.io.pointcloud import (
    POINT_CLOUD_FORMATS,
    format_for_path,
    read_point_cloud,
    write_point_cloud,
)


def test_registry_covers_every_suffix() -> None:
    assert set(POINT_CLOUD_FORMATS) == {".ply", ".pcd", ".las", ".laz", ".e57"}
    for suffix, fmt in POINT_CLOUD_FORMATS.items():
        assert suffix in fmt.suffixes
        assert "binary" in fmt.encodings


def test_suffix_is_case_insensitive(tmp_path: Path, make_cloud, assert_same) -> None:
    cloud = make_cloud(20)
    path = write_point_cloud(tmp_path / "MAP.PLY", cloud)
    assert path == tmp_path / "MAP.PLY"
    assert format_for_path("x.Pcd") is POINT_CLOUD_FORMATS[".pcd"]
    assert_same(read_point_cloud(str(path)), cloud)


def test_unknown_extension_names_supported_ones(tmp_path: Path) -> None:
    (tmp_path / "cloud.xyz").write_text("1 2 3\n")
    with pytest.raises(FormatError, match=r"\.ply.*\.pcd.*\.las.*\.laz.*\.e57"):
        read_point_cloud(tmp_path / "cloud.xyz")


def test_unknown_extension_on_write(tmp_path: Path, make_cloud) -> None:
    with pytest.raises(FormatError, match="unknown point-cloud extension"):
        write_point_cloud(tmp_path / "cloud.obj", make_cloud(3))


def test_no_extension(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="none"):
        read_point_cloud(tmp_path / "cloud")


def test_missing_file_is_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist") as info:
        read_point_cloud(tmp_path / "nope.pcd")
    assert not isinstance(info.value, FormatError)


def test_folder_is_input_error(tmp_path: Path) -> None:
    (tmp_path / "dir.ply").mkdir()
    with pytest.raises(InputError, match="folder"):
        read_point_cloud(tmp_path / "dir.ply")


def test_write_into_missing_folder(tmp_path: Path, make_cloud) -> None:
    with pytest.raises(InputError, match="does not exist"):
        write_point_cloud(tmp_path / "missing" / "map.ply", make_cloud(3))


def test_encoding_the_format_lacks(tmp_path: Path, make_cloud) -> None:
    with pytest.raises(InputError, match="binary_compressed"):
        write_point_cloud(tmp_path / "map.ply", make_cloud(3), encoding="binary_compressed")
    with pytest.raises(InputError, match="ascii"):
        write_point_cloud(tmp_path / "map.las", make_cloud(3), encoding="ascii")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_old_file_and_no_temp(
    tmp_path: Path, make_cloud, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "map.ply"
    target.write_bytes(b"old")
    fmt = POINT_CLOUD_FORMATS[".ply"]

    def half_write(path: Path, cloud: PointCloud, *, encoding: str) -> None:
        path.write_bytes(b"partial")
        raise RuntimeError("disk gone")

    monkeypatch.setattr(fmt, "write", half_write)
    with pytest.raises(RuntimeError):
        write_point_cloud(target, make_cloud(3))
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.ply"]


@pytest.mark.parametrize("suffix", [".ply", ".pcd", ".las", ".laz", ".e57"])
def test_write_replaces_and_leaves_no_temp(tmp_path: Path, suffix: str) -> None:
    target = tmp_path / f"map{suffix}"
    target.write_bytes(b"old")
    cloud = PointCloud(np.arange(12, dtype=np.float64).reshape(4, 3))
    write_point_cloud(target, cloud)
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]
    np.testing.assert_allclose(read_point_cloud(target).positions, cloud.positions, atol=1e-4)


@pytest.mark.parametrize(
    ("name", "encoding"),
    [
        ("a.ply", "binary"),
        ("a.ply", "ascii"),
        ("a.pcd", "binary"),
        ("a.pcd", "ascii"),
        ("a.pcd", "binary_compressed"),
        ("a.laz", "binary"),
    ],
)
def test_inputs_are_not_modified(tmp_path: Path, make_cloud, name: str, encoding: str) -> None:
    cloud = make_cloud(50, nan_rows=0)
    if name.endswith(".laz"):
        cloud = PointCloud(cloud.positions, {"intensity": cloud.fields["intensity"]})
    before = {k: v.copy() for k, v in cloud.fields.items()}
    positions = cloud.positions.copy()
    write_point_cloud(tmp_path / name, cloud, encoding=encoding)  # type: ignore[arg-type]
    assert np.array_equal(cloud.positions, positions)
    for k, v in before.items():
        assert np.array_equal(cloud.fields[k], v)
        assert cloud.fields[k].dtype == v.dtype
