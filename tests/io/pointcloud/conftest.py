"""Random clouds with fields of many dtypes, and an exact comparison of clouds."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud

MakeCloud = Callable[..., PointCloud]


def random_cloud(n: int, *, seed: int = 0, nan_rows: int = 0) -> PointCloud:
    """A cloud whose fields cover every dtype PLY and PCD hold, plus colours and an (N, k)."""
    rng = np.random.default_rng(seed)
    positions = rng.normal(scale=50.0, size=(n, 3)) + np.array([1000.0, -2000.0, 30.0])
    if nan_rows and n:
        positions[rng.choice(n, size=min(n, nan_rows), replace=False)] = np.nan
    fields = {
        "intensity": rng.integers(0, 65535, n).astype(np.uint16),
        "temperature_c": rng.normal(20, 5, n).astype(np.float32),
        "spl_db": rng.normal(60, 10, n),
        "ring": rng.integers(-128, 127, n).astype(np.int8),
        "label": rng.integers(0, 255, n).astype(np.uint8),
        "segment": rng.integers(-30000, 30000, n).astype(np.int16),
        "instance": rng.integers(-(2**31), 2**31 - 1, n).astype(np.int32),
        "frame": rng.integers(0, 2**32 - 1, n).astype(np.uint32),
        "rgb": rng.integers(0, 256, (n, 3)).astype(np.uint8),
        "feature": rng.normal(size=(n, 4)).astype(np.float32),
        "normals": rng.normal(size=(n, 3)),
    }
    return PointCloud(positions, fields)


def assert_same_cloud(a: PointCloud, b: PointCloud) -> None:
    """Bit-for-bit equal positions and fields (names, dtypes, shapes, values)."""
    assert a.positions.shape == b.positions.shape
    assert np.array_equal(a.positions.view(np.uint64), b.positions.view(np.uint64))
    assert set(a.fields) == set(b.fields)
    for name, values in a.fields.items():
        other = b.fields[name]
        assert other.dtype == values.dtype, name
        assert other.shape == values.shape, name
        assert np.array_equal(
            np.ascontiguousarray(other).view(np.uint8), np.ascontiguousarray(values).view(np.uint8)
        ), name


@pytest.fixture
def make_cloud() -> MakeCloud:
    return random_cloud


@pytest.fixture
def assert_same() -> Callable[[PointCloud, PointCloud], None]:
    return assert_same_cloud
