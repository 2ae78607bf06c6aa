"""The dense map: deskewing at per-point time, voxel averages, scan counts, filters, normals."""

from __future__ import annotations

import numpy as np

from anomap.core.trajectory import Trajectory
from anomap.mapping.config import MapConfig
from anomap.mapping.map_builder import VoxelMap, crop_mask, deskew_points, range_mask

S = 1_000_000_000


def moving_sensor(speed_m_s: float = 1.0) -> Trajectory:
    """A sensor moving along +x at constant speed, 10 poses over 1 s."""
    stamps = np.arange(0, S + 1, S // 10, dtype=np.int64)
    T = np.tile(np.eye(4), (stamps.size, 1, 1))
    T[:, 0, 3] = speed_m_s * stamps / S
    return Trajectory(stamps, T, "map", "sensor")


def test_each_point_moves_with_the_pose_at_its_time() -> None:
    # a wall at x = 5 m, sampled by a sensor moving 1 m/s during a 0.1 s sweep
    times = np.linspace(0.3 * S, 0.4 * S, 1000).astype(np.int64)
    x_sensor = times / S
    points = np.column_stack([5.0 - x_sensor, np.linspace(-1, 1, 1000), np.zeros(1000)])
    world, ok, origin = deskew_points(points, times, moving_sensor(), bin_ns=S // 1000)
    assert ok.all()
    assert np.allclose(world[:, 0], 5.0, atol=1.5e-3)  # half a 1 ms bin at 1 m/s
    assert np.allclose(origin, [0.35, 0.0, 0.0], atol=2e-3)
    # outside the trajectory: not ok
    _, ok, _ = deskew_points(points, times + 2 * S, moving_sensor(), bin_ns=S // 1000)
    assert not ok.any()


def test_voxels_average_points_and_count_scans() -> None:
    config = MapConfig(voxel_size_m=0.1, min_scans_per_voxel=2)
    voxels = VoxelMap(0.1)
    rng = np.random.default_rng(0)
    plane = np.column_stack(
        [rng.uniform(0, 2, 20000), rng.uniform(0, 2, 20000), np.full(20000, 0.05)]
    )
    for k in range(3):
        noisy = plane + rng.normal(0, 0.005, plane.shape) * [0, 0, 1]
        voxels.add(noisy, np.array([1.0, 1.0, 2.0]), np.full(20000, 10.0 * (k + 1)))
    # a stray point one scan saw
    voxels.add(np.array([[5.0, 5.0, 5.0]]), np.array([1.0, 1.0, 2.0]), np.array([1.0]))
    cloud = voxels.to_cloud(config)
    assert len(cloud) == 400  # 20 x 20 voxels of the plane; the stray is dropped
    assert np.all(cloud.fields["scan_count"] == 3)
    assert np.allclose(cloud.fields["intensity"], 20.0)
    assert np.allclose(cloud.positions[:, 2], 0.05, atol=0.002)
    normals = cloud.fields["normals"]
    assert np.all(normals[:, 2] > 0.99)  # up, towards the sensor above the plane
    # the voxel means come from every sweep, incrementally merged
    assert voxels.sweeps == 4


def test_range_and_crop_filters() -> None:
    points = np.array([[0.1, 0, 0], [1.0, 0, 0], [30.0, 0, 0], [np.nan, 0, 0]])
    assert range_mask(points, min_m=0.5, max_m=20.0).tolist() == [False, True, False, False]
    assert crop_mask(points[:3], (0, -1, -1), (2, 1, 1)).tolist() == [True, True, False]
