"""A map pass split over two processes: the parts merged are the map of all the sweeps."""

from __future__ import annotations

import numpy as np

from anomap.core.background import Worker
from anomap.mapping.config import MapConfig
from anomap.mapping.map_builder import VoxelMap


def _sweeps(n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(3)
    base = rng.uniform(-2.0, 2.0, (4000, 3))
    out = []
    for i in range(n):
        points = base[rng.integers(0, len(base), 1500)] + rng.normal(0.0, 0.004, (1500, 3))
        out.append((points, np.array([0.1 * i, 0.0, 0.5]), rng.uniform(0.0, 100.0, 1500)))
    return out


def test_merged_parts_are_the_whole_map() -> None:
    sweeps = _sweeps(70)  # more than one merge of pending sweeps on each side
    whole = VoxelMap(0.05)
    first, second = VoxelMap(0.05), VoxelMap(0.05)
    for i, (points, origin, intensity) in enumerate(sweeps):
        whole.add(points, origin, intensity)
        (first if i < 40 else second).add(points, origin, intensity if i < 40 else None)
    first.merge(second.part())
    assert first.sweeps == whole.sweeps == 70
    config = MapConfig(voxel_size_m=0.05)
    a, b = whole.to_cloud(config), first.to_cloud(config)
    assert len(a) == len(b) > 0
    np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(b.fields["scan_count"], a.fields["scan_count"])


def test_merge_of_an_empty_part() -> None:
    voxels = VoxelMap(0.05)
    points, origin, _ = _sweeps(1)[0]
    voxels.add(points, origin)
    before = len(voxels)
    voxels.merge(VoxelMap(0.05).part())
    assert len(voxels) == before
    assert voxels.sweeps == 1


def _twice(x: int) -> int:
    return 2 * x


def test_worker_runs_calls_in_order_serial_or_not() -> None:
    for parallel in (False, True):
        with Worker("anomap.mapping.map_builder", parallel=parallel) as worker:
            first, second = worker.submit(_twice, 2), worker.submit(_twice, 5)
            assert (first(), second()) == (4, 10)
