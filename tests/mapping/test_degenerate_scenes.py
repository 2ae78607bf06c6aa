"""LiDAR odometry where KISS-ICP's point-to-point ICP alone fails or drifts (docs/mapping.md,
the matrix): a level LiDAR under a flat ceiling with few piers (the soffit, ideal drivers),
a rocking gait at 1 m/s, and a non-repetitive (Livox-like rosette) scanner; plus the kernels
behind the fixes (point-to-plane refinement, sweep accumulation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from anomap.core.pointcloud import PointCloud
from anomap.core.records import ScanRecord
from anomap.jobs.map import run_mapping
from anomap.mapping.config import LidarOdometryConfig, MapJobConfig
from anomap.mapping.odometry import (
    NON_REPETITIVE_ACCUMULATE_S,
    merge_sweeps,
    plane_target,
    refine_point_to_plane,
    resolve_lidar_config,
    surface_share,
)


def _simulate(
    out: Path,
    *,
    scene: str,
    lidar: str,
    speed: float,
    duration: float,
    roll_pitch_deg: float = 0.0,
) -> Path:
    from anomap.sim.platforms import PlatformConfig
    from anomap.sim.rigs import RigConfig
    from anomap.sim.simulate import SimConfig, simulate

    config = SimConfig(
        scene=scene,
        seed=0,
        sensors=(lidar, "imu"),
        scale=0.25,
        duration_s=duration,
        platform_params=PlatformConfig(
            ground_speed_m_s=speed, gait_roll_deg=roll_pitch_deg, gait_pitch_deg=roll_pitch_deg
        ),
        rig=RigConfig(lidar_pitch_deg=0.0) if scene == "soffit" else RigConfig(),
    )
    simulate(config, out)
    return out


def _ate_m(sim: Path, out: Path, config: MapJobConfig | None = None) -> float:
    truth = sim / "truth" / "trajectory.tum"
    result = run_mapping(
        sim / "recording", sim / "rig.yaml", out, config=config, truth_path=truth, parallel=False
    )
    return float(result.quality["trajectory"]["ate"]["ate_m"])


def test_level_lidar_under_a_flat_ceiling_keeps_the_motion_along_the_route(
    tmp_path: Path,
) -> None:
    # ideal drivers, a level robot, a garage ceiling with a few columns: point-to-point ICP
    # under-estimated the motion along the route (10 cm ATE in 16 s); point-to-plane does not
    sim = _simulate(tmp_path / "sim", scene="soffit", lidar="lidar_vlp16", speed=0.4, duration=10)
    assert _ate_m(sim, tmp_path / "map") <= 0.03


def test_a_rocking_gait_at_1_m_s_stays_within_2_cm(tmp_path: Path) -> None:
    sim = _simulate(
        tmp_path / "sim",
        scene="machine_room",
        lidar="lidar_vlp16",
        speed=1.0,
        duration=10,
        roll_pitch_deg=2.0,
    )
    assert _ate_m(sim, tmp_path / "map") <= 0.02


def test_a_rosette_scanner_is_accumulated_and_keeps_track(tmp_path: Path) -> None:
    # a 0.1 s Livox Mid-70 frame registered alone lost track at scan 1
    sim = _simulate(
        tmp_path / "sim", scene="machine_room", lidar="lidar_livox_mid70", speed=0.4, duration=6
    )
    assert _ate_m(sim, tmp_path / "map") <= 0.15


def test_single_beam_sweeps_are_accumulated_spinning_ones_are_not() -> None:
    rng = np.random.default_rng(0)
    points = rng.normal(size=(2000, 3)) * 5.0
    config = LidarOdometryConfig()
    assert resolve_lidar_config(config, points, rings=1).accumulate_s == pytest.approx(
        NON_REPETITIVE_ACCUMULATE_S
    )
    assert resolve_lidar_config(config, points, rings=16).accumulate_s == 0.0
    assert resolve_lidar_config(config, points, rings=None).accumulate_s == 0.0
    explicit = LidarOdometryConfig(accumulate_s=0.2)
    assert resolve_lidar_config(explicit, points, rings=16).accumulate_s == pytest.approx(0.2)


def test_merged_sweeps_keep_their_point_times_relative_to_the_first_stamp() -> None:
    def sweep(stamp_ns: int, n: int, ring: bool = True) -> ScanRecord:
        fields = {"time_offset_s": np.linspace(0.0, 0.099, n)}
        if ring:
            fields["ring"] = np.zeros(n, dtype=np.uint16)
        return ScanRecord(stamp_ns, "lidar", PointCloud(np.ones((n, 3)) * stamp_ns, fields))

    a, b = sweep(1_000_000_000, 3), sweep(1_100_000_000, 2)
    merged = merge_sweeps([a, b])
    assert merged.stamp_ns == a.stamp_ns
    assert len(merged.cloud) == 5
    times = np.asarray(merged.cloud.fields["time_offset_s"])
    np.testing.assert_allclose(times, [0.0, 0.0495, 0.099, 0.1, 0.199])
    assert "ring" in merged.cloud.fields
    assert "ring" not in merge_sweeps([a, sweep(1_100_000_000, 2, ring=False)]).cloud.fields


def test_point_to_plane_does_not_pull_along_a_plane_towards_its_samples() -> None:
    # a floor sampled on a grid plus two walls across x: a source shifted by 0.3 m along x,
    # started at 0.2 m (where point-to-point pulls towards the floor's own grid), ends at 0.3 m
    rng = np.random.default_rng(1)
    g = np.arange(-5.0, 5.0, 0.1)
    xx, yy = np.meshgrid(g, g)
    floor = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    wall_yz = rng.uniform(-5, 5, size=(3000, 2))
    walls = np.vstack(
        [
            np.column_stack([np.full(3000, x), wall_yz[:, 0], wall_yz[:, 1] * 0.3 + 1.5])
            for x in (-4.0, 4.0)
        ]
    )
    world = np.vstack([floor, walls])
    T_true = np.eye(4)
    T_true[0, 3] = 0.3
    source = world[::3] - T_true[:3, 3]  # the sensor moved by +0.3 m along x
    guess = np.eye(4)
    guess[0, 3] = 0.2
    T = refine_point_to_plane(
        source,
        plane_target(world, normals_radius_m=0.3, T_odom_lidar=guess),
        guess,
        max_distance_m=0.5,
        kernel_m=0.2,
        max_iterations=30,
    )
    assert abs(T[0, 3] - 0.3) < 0.01
    assert np.linalg.norm(T[1:3, 3]) < 0.01


def test_surface_share_finds_the_direction_no_surface_faces() -> None:
    # two walls facing x and one facing y: nothing faces z
    rng = np.random.default_rng(2)
    u = rng.uniform(-2, 2, size=(500, 2))
    walls = [
        np.column_stack([np.full(500, -3.0), u[:, 0], u[:, 1]]),
        np.column_stack([np.full(500, 3.0), u[:, 0], u[:, 1]]),
        np.column_stack([u[:, 0], np.full(500, 3.0), u[:, 1]]),
    ]
    normals = np.vstack([np.tile([1.0, 0.0, 0.0], (1000, 1)), np.tile([0.0, 1.0, 0.0], (500, 1))])
    points = np.vstack(walls)
    share = surface_share(points + 0.01, points, normals, max_distance_m=0.2)
    assert share is not None
    w, v = share
    assert w[0] < 1e-9 and abs(v[2, 0]) > 0.999
    assert w[1] == pytest.approx(1 / 3, abs=1e-6) and w[2] == pytest.approx(2 / 3, abs=1e-6)
