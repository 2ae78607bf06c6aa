"""E57: standard fields round-trip exactly, other fields are dropped loudly, scans merge."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud
from anomap.errors import DataQualityWarning, FormatError, InputError
from anomap.io.pointcloud import read_point_cloud, write_point_cloud
from anomap.io.pointcloud.e57 import write_e57_scans


def _e57_cloud(n: int, *, seed: int = 0) -> PointCloud:
    rng = np.random.default_rng(seed)
    return PointCloud(
        rng.normal(scale=100, size=(n, 3)) + np.array([5e5, 5e6, 300.0]),
        {
            "intensity": rng.random(n).astype(np.float32),
            "rgb": rng.integers(0, 256, (n, 3)).astype(np.uint8),
        },
    )


def test_round_trip_standard_fields(tmp_path: Path, assert_same) -> None:
    cloud = _e57_cloud(400)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing to drop: no warning
        path = write_point_cloud(tmp_path / "m.e57", cloud)
    # Double-precision coordinates: exact even far from the origin.
    assert_same(read_point_cloud(path), cloud)


def test_positions_only(tmp_path: Path, assert_same) -> None:
    cloud = PointCloud(np.random.default_rng(1).random((10, 3)))
    assert_same(read_point_cloud(write_point_cloud(tmp_path / "p.e57", cloud)), cloud)


def test_empty_cloud_round_trips(tmp_path: Path, assert_same) -> None:
    cloud = _e57_cloud(0)
    assert_same(read_point_cloud(write_point_cloud(tmp_path / "e.e57", cloud)), cloud)


def test_other_fields_are_dropped_with_a_warning(tmp_path: Path, assert_same) -> None:
    cloud = _e57_cloud(20).with_fields(
        temperature_c=np.zeros(20, np.float32), rgb_float=np.zeros((20, 3))
    )
    with pytest.warns(DataQualityWarning, match="temperature_c, rgb_float"):
        path = write_point_cloud(tmp_path / "d.e57", cloud)
    back = read_point_cloud(path)
    assert set(back.fields) == {"intensity", "rgb"}


def test_integer_intensity_comes_back_as_float32(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((3, 3)), {"intensity": np.array([1, 200, 4000], np.uint16)})
    back = read_point_cloud(write_point_cloud(tmp_path / "i.e57", cloud))
    assert back.fields["intensity"].dtype == np.float32
    assert np.array_equal(back.fields["intensity"], [1, 200, 4000])


def test_scans_are_merged_with_their_poses(tmp_path: Path) -> None:
    a, b = _e57_cloud(30, seed=1), _e57_cloud(50, seed=2)
    T_file_b = np.eye(4)
    T_file_b[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    T_file_b[:3, 3] = [10.0, -20.0, 3.0]
    path = tmp_path / "two.e57"
    write_e57_scans(path, [(a, np.eye(4)), (b, T_file_b)])
    cloud = read_point_cloud(path)
    assert len(cloud) == 80
    assert np.array_equal(cloud.fields["scan"], np.repeat(np.array([0, 1], np.uint32), [30, 50]))
    assert np.array_equal(cloud.positions[:30], a.positions)
    assert np.allclose(cloud.positions[30:], b.transformed(T_file_b).positions, atol=1e-6)
    assert np.array_equal(cloud.fields["rgb"][30:], b.fields["rgb"])


def test_nan_positions_are_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.array([[np.nan, 0.0, 0.0]]))
    with pytest.raises(InputError, match="finite"):
        write_point_cloud(tmp_path / "n.e57", cloud)


def test_not_an_e57_file(tmp_path: Path) -> None:
    path = tmp_path / "x.e57"
    path.write_bytes(b"not e57 " * 200)
    with pytest.raises(FormatError, match="not a readable E57 file"):
        read_point_cloud(path)


def test_truncated_e57(tmp_path: Path) -> None:
    path = write_point_cloud(tmp_path / "t.e57", _e57_cloud(2000))
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(FormatError, match=r"t\.e57"):
        read_point_cloud(path)
