"""Benchmark: ``anomap map`` end to end against KISS-ICP alone, same data, same process.

The issue's goals: faster than the recording (real-time factor >= 1) for a VLP-16 at 10 Hz on a
2-core machine, end to end including refinement, and ATE RMSE <= 5 cm on a 25 m loop in a room.
This simulates the machine room (TA-Mapping's lab) walked by the ground robot at walking pace,
``--loop-m`` metres around its route (the second lap revisits the first), with the full VLP-16
(``--scale 1``) and the IMU, then times

- ``anomap``: ``run_mapping`` (odometry, loop closures, pose graph, the dense map, quality),
- ``kiss_icp``: ``KissICP.register_frame`` over the same sweeps with its own defaults (its
  per-point deskewing included) and, beside it, with our site-scale settings,

and reports wall and CPU seconds, real-time factors and the ATE of each against the truth.

    .venv/bin/python bench/bench_mapping.py --loop-m 25
prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from anomap.sim.platforms import laps


def simulate_loop(out: Path, *, loop_m: float, speed_m_s: float, scale: float) -> Path:
    import anomap.sim.scenes.machine_room as machine_room
    from anomap.sim.platforms import PlatformConfig
    from anomap.sim.simulate import SimConfig, simulate

    route = machine_room.route_waypoints
    machine_room.route_waypoints = lambda scene: laps(route(scene), loop_m)  # type: ignore[assignment]
    try:
        simulate(
            SimConfig(
                scene="machine_room",
                sensors=("lidar_vlp16", "imu"),
                scale=scale,
                platform_params=PlatformConfig(ground_speed_m_s=speed_m_s),
            ),
            out,
        )
    finally:
        machine_room.route_waypoints = route  # type: ignore[assignment]
    return out


def kiss_icp_alone(recording: Path, truth: Path, *, site_scale: bool) -> dict[str, Any]:
    """KISS-ICP's own loop over the sweeps: its defaults, or our resolved site-scale voxel."""
    from kiss_icp.config import KISSConfig
    from kiss_icp.kiss_icp import KissICP

    from anomap.core.records import ScanRecord
    from anomap.core.trajectory import Trajectory
    from anomap.io.recording import open_recording
    from anomap.io.trajectory import read_tum
    from anomap.mapping.metrics import ate
    from anomap.mapping.odometry import resolve_lidar_config, ring_count

    wall, cpu = time.perf_counter(), time.process_time()
    odometry: Any = None
    stamps, poses = [], []
    config: dict[str, Any] = {}
    with open_recording(recording) as rec:
        for message in rec.messages(["/velodyne_points"]):
            scan = message.record
            if not isinstance(scan, ScanRecord):
                continue
            points = scan.cloud.positions
            times = np.asarray(scan.cloud.fields["time_offset_s"], dtype=np.float64)
            if odometry is None:
                kiss = KISSConfig()
                if site_scale:
                    from anomap.mapping.config import LidarOdometryConfig

                    ours = resolve_lidar_config(
                        LidarOdometryConfig(), points, rings=ring_count(scan)
                    )
                    kiss.data.max_range = ours.max_range_m
                    kiss.mapping.voxel_size = ours.voxel_size_m
                    kiss.mapping.max_points_per_voxel = ours.max_points_per_voxel
                    kiss.adaptive_threshold.initial_threshold = ours.initial_threshold_m
                else:
                    kiss.mapping.voxel_size = kiss.data.max_range / 100.0  # its load_config rule
                config = {
                    "voxel_size_m": kiss.mapping.voxel_size,
                    "max_range_m": kiss.data.max_range,
                    "max_points_per_voxel": kiss.mapping.max_points_per_voxel,
                }
                odometry = KissICP(kiss)
            odometry.register_frame(points, times)
            # KISS-ICP's pose is the sensor at the sweep's last point
            stamps.append(scan.stamp_ns + round(float(times.max()) * 1e9))
            poses.append(odometry.last_pose.copy())
    seconds, cpu_s = time.perf_counter() - wall, time.process_time() - cpu
    T_base_lidar = _lidar_extrinsics(recording)
    T = np.stack(poses) @ np.linalg.inv(T_base_lidar)
    duration_s = (stamps[-1] - stamps[0]) / 1e9 + 0.1
    result = ate(Trajectory(np.asarray(stamps), T, "odom"), read_tum(truth), align="se3")
    return {
        "config": config,
        "seconds": round(seconds, 2),
        "cpu_seconds": round(cpu_s, 2),
        "real_time_factor": round(duration_s / seconds, 3),
        "ate_m": round(result.translation.rmse, 4),
    }


def _lidar_extrinsics(recording: Path) -> np.ndarray:
    from anomap.core.records import TransformsRecord
    from anomap.core.tf import TfTree
    from anomap.io.recording import open_recording

    tree = TfTree()
    with open_recording(recording) as rec:
        for message in rec.messages(["/tf_static"]):
            if isinstance(message.record, TransformsRecord):
                tree.add(message.record)
    return tree.lookup("base_link", "velodyne")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loop-m", type=float, default=25.0, help="path length (m)")
    parser.add_argument("--speed", type=float, default=0.4, help="walking speed (m/s)")
    parser.add_argument("--scale", type=float, default=1.0, help="LiDAR azimuth samples factor")
    parser.add_argument("--workdir", type=Path, default=None, help="keep the data here")
    args = parser.parse_args()
    warnings.simplefilter("ignore")

    from anomap.jobs.map import run_mapping

    work = args.workdir or Path(tempfile.mkdtemp(prefix="bench_mapping."))
    sim = work / "sim"
    started = time.perf_counter()
    if not (sim / "recording").exists():
        simulate_loop(sim, loop_m=args.loop_m, speed_m_s=args.speed, scale=args.scale)
    sim_s = time.perf_counter() - started
    truth = sim / "truth" / "trajectory.tum"

    wall, cpu = time.perf_counter(), time.process_time()
    result = run_mapping(sim / "recording", sim / "rig.yaml", work / "map", truth_path=truth)
    ours_s, ours_cpu = time.perf_counter() - wall, time.process_time() - cpu
    run = result.quality["run"]
    report = {
        "data": {
            "scene": "machine_room",
            "lidar": "VLP-16 10 Hz" + (f" x{args.scale} azimuth" if args.scale != 1 else ""),
            "path_m": round(
                float(
                    np.linalg.norm(
                        np.diff(result.trajectory.T_ref_body[:, :3, 3], axis=0), axis=1
                    ).sum()
                ),
                2,
            ),
            "recording_s": round(result.recording_duration_s, 2),
            "scans": run["odometry"]["scans"],
            "simulated_in_s": round(sim_s, 1),
        },
        "machine": {"cpus": os.cpu_count(), "load_avg_1m": round(os.getloadavg()[0], 2)},
        "anomap": {
            "seconds": round(ours_s, 2),
            "cpu_seconds": round(ours_cpu, 2),
            "real_time_factor": round(result.recording_duration_s / ours_s, 3),
            "ate_m": round(result.quality["trajectory"]["ate"]["ate_m"], 4),
            "rpe_m_per_m": round(result.quality["trajectory"]["rpe"]["translation_m"]["rmse"], 4),
            "surface_thickness_m": round(result.quality["map"]["surface_thickness"]["mean_m"], 4),
            "map_points": result.map_points,
            "loop_closures": run["refinement"].get("loop_closures", 0),
            "stage_seconds": run["stage_seconds"],
        },
        "kiss_icp": kiss_icp_alone(sim / "recording", truth, site_scale=False),
        "kiss_icp_site_scale": kiss_icp_alone(sim / "recording", truth, site_scale=True),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
