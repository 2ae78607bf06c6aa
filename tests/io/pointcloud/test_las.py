"""LAS/LAZ: round trips to the 0.1 mm grid, standard and extra dimensions, bad inputs."""

from __future__ import annotations

from pathlib import Path

import laspy
import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud
from anomap.errors import FormatError, InputError
from anomap.io.pointcloud import read_point_cloud, write_point_cloud
from anomap.io.pointcloud.las import SCALE_M

# LAS positions are integers times SCALE_M, so a round trip moves each coordinate by at most
# half a step (plus float64 rounding of the scaled value).
TOLERANCE_M = SCALE_M / 2 * (1 + 1e-6)


def _las_cloud(n: int, *, seed: int = 0, offset: float = 0.0) -> PointCloud:
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-300, 300, (n, 3)) + offset
    return PointCloud(
        positions,
        {
            "intensity": rng.integers(1, 65535, n).astype(np.uint16),
            "classification": rng.integers(1, 255, n).astype(np.uint8),
            "gps_time": rng.uniform(1, 1e6, n),
            "rgb": rng.integers(1, 256, (n, 3)).astype(np.uint8),
            "temperature_c": rng.normal(20, 5, n).astype(np.float32),
            "spl_db": rng.normal(60, 10, n),
            "ring": rng.integers(-128, 127, n).astype(np.int8),
            "segment": rng.integers(0, 65535, n).astype(np.uint16),
            "instance": rng.integers(-(2**31), 2**31 - 1, n).astype(np.int32),
            "stamp_ns": rng.integers(0, 2**62, n).astype(np.int64),
            "frame": rng.integers(0, 2**63, n).astype(np.uint64),
            "feature": rng.normal(size=(n, 3)).astype(np.float32),
        },
    )


def _assert_fields_equal(back: PointCloud, cloud: PointCloud) -> None:
    assert set(back.fields) == set(cloud.fields)
    for name, values in cloud.fields.items():
        assert back.fields[name].dtype == values.dtype, name
        assert np.array_equal(back.fields[name], values), name


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_round_trip(tmp_path: Path, suffix: str) -> None:
    cloud = _las_cloud(500)
    back = read_point_cloud(write_point_cloud(tmp_path / f"m{suffix}", cloud))
    assert np.abs(back.positions - cloud.positions).max() <= TOLERANCE_M
    _assert_fields_equal(back, cloud)


def test_laz_is_compressed(tmp_path: Path) -> None:
    cloud = _las_cloud(2000)
    las = write_point_cloud(tmp_path / "m.las", cloud).stat().st_size
    laz = write_point_cloud(tmp_path / "m.laz", cloud).stat().st_size
    assert laz < las
    with laspy.open(tmp_path / "m.laz") as reader:
        assert reader.header.are_points_compressed


def test_positions_lie_on_the_grid(tmp_path: Path) -> None:
    cloud = _las_cloud(200, offset=4.5e6)  # UTM-sized coordinates
    path = write_point_cloud(tmp_path / "utm.las", cloud)
    back = read_point_cloud(path)
    assert np.abs(back.positions - cloud.positions).max() <= TOLERANCE_M
    with laspy.open(path) as reader:
        assert np.allclose(reader.header.scales, SCALE_M)
        offsets = reader.header.offsets
    steps = (back.positions - offsets) / SCALE_M
    assert np.abs(steps - np.round(steps)).max() < 1e-3


def test_empty_cloud_round_trips(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((0, 3)), {"temperature_c": np.zeros(0, np.float32)})
    back = read_point_cloud(write_point_cloud(tmp_path / "e.laz", cloud))
    assert back.positions.shape == (0, 3)
    _assert_fields_equal(back, cloud)


def test_zero_standard_dims_are_left_out(tmp_path: Path) -> None:
    cloud = PointCloud(np.ones((4, 3)), {"spl_db": np.arange(4.0)})
    back = read_point_cloud(write_point_cloud(tmp_path / "z.las", cloud))
    assert list(back.fields) == ["spl_db"]


def test_lossless_casts_to_standard_dims(tmp_path: Path) -> None:
    cloud = PointCloud(
        np.zeros((3, 3)),
        {
            "intensity": np.array([1.0, 2.0, 65535.0], np.float32),
            "classification": np.array([2, 6, 9], np.int64),
            "rgb": np.array([[1, 2, 3], [4, 5, 6], [65535, 0, 7]], np.uint16),
        },
    )
    back = read_point_cloud(write_point_cloud(tmp_path / "c.las", cloud))
    assert back.fields["intensity"].dtype == np.uint16
    assert back.fields["classification"].dtype == np.uint8
    assert back.fields["rgb"].dtype == np.uint16  # not all multiples of 257: kept as 16 bit
    for name, values in cloud.fields.items():
        assert np.array_equal(back.fields[name], values), name


def test_uint8_colours_use_the_16_bit_range(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"colors": np.array([[255, 0, 1], [2, 3, 4]], np.uint8)})
    path = write_point_cloud(tmp_path / "c.las", cloud)
    las = laspy.read(path)
    assert np.array_equal(las.red, [65535, 514])
    assert np.array_equal(read_point_cloud(path).fields["rgb"], cloud.fields["colors"])


def test_reads_foreign_standard_dims(tmp_path: Path) -> None:
    header = laspy.LasHeader(point_format=3, version="1.2")
    header.add_extra_dims(
        [
            laspy.ExtraBytesParams(name="width_0", type=np.float32),
            laspy.ExtraBytesParams(name="width_1", type=np.float32),
        ]
    )
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.arange(3.0), np.arange(3.0), np.arange(3.0)
    las.return_number = np.array([1, 2, 1])
    las.classification = np.array([2, 2, 5])
    las.width_0 = np.array([0.5, 1, 2], np.float32)
    las.width_1 = np.array([3, 4, 5], np.float32)
    path = tmp_path / "foreign.las"
    las.write(path)
    cloud = read_point_cloud(path)
    assert np.array_equal(cloud.fields["return_number"], [1, 2, 1])
    assert np.array_equal(cloud.fields["classification"], [2, 2, 5])
    assert cloud.fields["width"].shape == (3, 2)
    assert "intensity" not in cloud.fields


# --- bad inputs: one test each ------------------------------------------------------------------


def test_fractional_intensity_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"intensity": np.array([0.1, 0.9], np.float32)})
    with pytest.raises(InputError, match=r"uint16.*scale and round"):
        write_point_cloud(tmp_path / "i.las", cloud)


def test_nan_positions_are_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.array([[0.0, 0, 0], [np.nan, 0, 0]]))
    with pytest.raises(InputError, match=r"1 NaN/inf.*finite\(\)"):
        write_point_cloud(tmp_path / "n.las", cloud)


def test_too_large_extent_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.array([[0.0, 0, 0], [1e6, 0, 0]]))
    with pytest.raises(InputError, match="tiles"):
        write_point_cloud(tmp_path / "big.las", cloud)


def test_float_colours_are_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"rgb": np.zeros((2, 3), np.float32)})
    with pytest.raises(InputError, match="uint8 or uint16"):
        write_point_cloud(tmp_path / "c.las", cloud)


def test_two_dimensional_standard_field_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"gps_time": np.zeros((2, 2))})
    with pytest.raises(InputError, match="one value per point"):
        write_point_cloud(tmp_path / "c.las", cloud)


def test_field_named_like_a_standard_dim_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"user_data": np.zeros(2, np.float32)})
    with pytest.raises(InputError, match="collides"):
        write_point_cloud(tmp_path / "c.las", cloud)


def test_long_extra_name_is_refused(tmp_path: Path) -> None:
    cloud = PointCloud(np.zeros((2, 3)), {"a" * 33: np.zeros(2)})
    with pytest.raises(InputError, match="32 characters"):
        write_point_cloud(tmp_path / "c.las", cloud)


def test_truncated_las(tmp_path: Path) -> None:
    path = write_point_cloud(tmp_path / "t.las", _las_cloud(1000))
    with laspy.open(path) as reader:
        end = reader.header.offset_to_point_data + 612 * reader.header.point_format.size
    path.write_bytes(path.read_bytes()[: end + 10])
    with pytest.raises(FormatError, match=r"header says 1000 points .* body holds 612"):
        read_point_cloud(path)


def test_truncated_laz(tmp_path: Path) -> None:
    path = write_point_cloud(tmp_path / "t.laz", _las_cloud(1000))
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(FormatError, match=r"t\.laz"):
        read_point_cloud(path)


def test_not_a_las_file(tmp_path: Path) -> None:
    path = tmp_path / "x.las"
    path.write_bytes(b"PLY? no" * 100)
    with pytest.raises(FormatError, match="not a readable LAS/LAZ file"):
        read_point_cloud(path)
