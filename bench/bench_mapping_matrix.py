"""Benchmark matrix: ``anomap map`` against KISS-ICP alone over sensors, speeds, scenes and
driver realism (sim/realism.py), each case simulated and mapped in this process.

Per case (LiDAR ``vlp16`` / ``os1_32``; walk 0.4 m/s and 1 m/s; the machine room, walked
around its route and on, and the bridge soffit / garage ceiling with the LiDAR level: few
features, a flat ceiling and a few piers;
realism ``ideal`` and ``randomised`` with several seeds) it prints the ATE RMSE and RPE (per
metre) of ``run_mapping`` and of ``KissICP.register_frame`` with KISS-ICP's defaults over the
same sweeps, and their ratio, as one JSON object.

    .venv/bin/python bench/bench_mapping_matrix.py            # the whole matrix (~10 min, 2 cores)
    .venv/bin/python bench/bench_mapping_matrix.py --quick    # 3 cases
    .venv/bin/python bench/bench_mapping_matrix.py --seeds 3,7,31   # held-out driver seeds
    .venv/bin/python bench/bench_mapping_matrix.py --lidars livox --seeds 22,3   # the rosette
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import resource
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from anomap.sim.platforms import laps

LIDARS = {
    "vlp16": ("lidar_vlp16", "/velodyne_points"),
    "os1_32": ("lidar_os1_32", "/ouster/points"),
    "livox": ("lidar_livox_mid70", "/livox/lidar"),
}


def simulate_case(
    out: Path,
    *,
    scene: str,
    lidar: str,
    speed: float,
    realism: str,
    seed: int,
    duration: float,
    scale: float,
) -> dict[str, Any]:
    import anomap.sim.scenes.machine_room as machine_room
    from anomap.sim.platforms import PlatformConfig
    from anomap.sim.realism import DriverRealism
    from anomap.sim.rigs import RigConfig
    from anomap.sim.simulate import SimConfig, plan_inspection, resolve_config, simulate

    config = SimConfig(
        scene=scene,
        seed=seed,
        sensors=(LIDARS[lidar][0], "imu"),
        scale=scale,
        duration_s=duration,
        platform_params=PlatformConfig(ground_speed_m_s=speed),
        realism=DriverRealism(mode="randomised" if realism == "randomised" else "ideal"),
        # the soffit's LiDAR level (its scene default spins it upwards across the track: a 2-D
        # slice of a flat ceiling, where no LiDAR odometry can see motion along the track)
        rig=RigConfig(lidar_pitch_deg=0.0) if scene == "soffit" else RigConfig(),
    )
    route = machine_room.route_waypoints
    if scene == "machine_room":
        machine_room.route_waypoints = lambda s: laps(route(s), speed * duration + 10)  # type: ignore[assignment]
    try:
        simulate(config, out)
        profile = plan_inspection(resolve_config(config), 0, ()).profile
    finally:
        machine_room.route_waypoints = route  # type: ignore[assignment]
    return {
        "stamp_at": profile.stamp_at,
        "time_field": profile.time_field,
        "point_order": profile.point_order,
        "nan_rows": profile.nan_rows,
        "imu_rate_hz": profile.imu_rate_hz,
        "imu_gyro_bias_deg_s": None
        if profile.imu_gyro_bias_rad_s is None
        else [round(float(np.degrees(b)), 3) for b in profile.imu_gyro_bias_rad_s],
        "imu_clock_offset_ms": profile.imu_clock_offset_ns / 1e6,
    }


def kiss_icp_alone(recording: Path, truth: Path, topic: str) -> dict[str, Any]:
    """KISS-ICP's own loop over the sweeps with its defaults (1 m voxels, 100 m range)."""
    from kiss_icp.config import KISSConfig
    from kiss_icp.kiss_icp import KissICP

    from anomap.core.records import ScanRecord, TransformsRecord
    from anomap.core.tf import TfTree
    from anomap.core.trajectory import Trajectory
    from anomap.io.recording import open_recording
    from anomap.io.trajectory import read_tum
    from anomap.mapping.metrics import ate, rpe

    cpu = time.process_time()
    kiss = KISSConfig()
    kiss.mapping.voxel_size = kiss.data.max_range / 100.0  # its load_config rule
    odometry = KissICP(kiss)
    stamps, poses, frame = [], [], ""
    tree = TfTree()
    with open_recording(recording) as rec:
        for message in rec.messages(["/tf_static"]):
            if isinstance(message.record, TransformsRecord):
                tree.add(message.record)
        for message in rec.messages([topic]):
            scan = message.record
            if not isinstance(scan, ScanRecord):
                continue
            frame = scan.frame_id
            points = scan.cloud.positions
            times = np.asarray(scan.cloud.fields["time_offset_s"], dtype=np.float64)
            odometry.register_frame(points, times)
            stamps.append(scan.stamp_ns + round(float(times.max()) * 1e9))
            poses.append(odometry.last_pose.copy())
    T = np.stack(poses) @ np.linalg.inv(tree.lookup("base_link", frame))
    traj = Trajectory(np.asarray(stamps), T, "odom")
    truth_traj = read_tum(truth)
    result = ate(traj, truth_traj, align="se3")
    return {
        "ate_m": round(result.translation.rmse, 4),
        "rpe_m_per_m": round(_rpe(rpe, traj, truth_traj), 4),
        "cpu_s": round(time.process_time() - cpu, 1),
    }


def _rpe(rpe: Any, traj: Any, truth: Any) -> float:
    try:
        return float(rpe(traj, truth, delta=1.0, delta_unit="m").translation.rmse)
    except Exception:  # too short a path for a 1 m RPE
        return float("nan")


def run_case(work: Path, case: dict[str, Any], *, duration: float, scale: float) -> dict[str, Any]:
    from anomap.errors import MappingError
    from anomap.jobs.map import run_mapping

    name = "_".join(str(v) for v in case.values())
    sim = work / name
    profile = simulate_case(sim, duration=duration, scale=scale, **case)
    truth = sim / "truth" / "trajectory.tum"
    cpu = time.process_time()
    out: dict[str, Any] = {**case, "driver": profile}
    try:
        result = run_mapping(
            sim / "recording", sim / "rig.yaml", work / f"{name}_map", truth_path=truth
        )
        q = result.quality
        out["anomap"] = {
            "ate_m": round(q["trajectory"]["ate"]["ate_m"], 4),
            "rpe_m_per_m": round(q["trajectory"]["rpe"]["translation_m"]["rmse"], 4),
            "cpu_s": round(time.process_time() - cpu, 1),
        }
    except MappingError as exc:
        out["anomap"] = {"error": str(exc)[:200]}
    try:
        out["kiss_icp"] = kiss_icp_alone(sim / "recording", truth, LIDARS[str(case["lidar"])][1])
    except Exception as exc:  # report, go on with the matrix
        out["kiss_icp"] = {"error": str(exc)[:200]}
    a, k = out["anomap"].get("ate_m"), out["kiss_icp"].get("ate_m")
    out["ate_ratio_anomap_over_kiss"] = round(a / k, 3) if a and k else None
    return out


def _children_cpu() -> float:
    """CPU seconds of finished worker processes (the map pass runs beside the main process)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return float(usage.ru_utime + usage.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 cases")
    parser.add_argument("--duration", type=float, default=16.0, help="seconds per case")
    parser.add_argument("--scale", type=float, default=0.25, help="LiDAR azimuth samples factor")
    parser.add_argument(
        "--seeds",
        default="1,12,22",
        help="randomised seeds (1: Hesai absolute time, packets scrambled; 12: Hesai stamped at "
        "the end, organised NaN rows; 22: Velodyne float32 time stamped at the end, 400 Hz IMU)",
    )
    parser.add_argument(
        "--lidars",
        default="vlp16,os1_32",
        help=f"LiDARs of the matrix, of {', '.join(LIDARS)} (livox: the Mid-70 rosette)",
    )
    parser.add_argument("--workdir", type=Path, default=None)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    work = args.workdir or Path(tempfile.mkdtemp(prefix="bench_matrix."))
    seeds = [int(v) for v in str(args.seeds).split(",") if v.strip()]
    realisms = [("ideal", 0)] + [("randomised", s) for s in seeds]
    cases = [
        {"scene": sc, "lidar": li, "speed": sp, "realism": re, "seed": se}
        for sc, li, sp, (re, se) in itertools.product(
            ("machine_room", "soffit"), args.lidars.split(","), (0.4, 1.0), realisms
        )
    ]
    if args.quick:
        cases = [
            {
                "scene": "machine_room",
                "lidar": "vlp16",
                "speed": 1.0,
                "realism": "ideal",
                "seed": 0,
            },
            {
                "scene": "machine_room",
                "lidar": "vlp16",
                "speed": 1.0,
                "realism": "randomised",
                "seed": 22,
            },
            {
                "scene": "soffit",
                "lidar": "os1_32",
                "speed": 0.4,
                "realism": "randomised",
                "seed": 12,
            },
        ]
    wall, cpu, children = time.perf_counter(), time.process_time(), _children_cpu()
    results = [run_case(work, c, duration=args.duration, scale=args.scale) for c in cases]
    ok = [r["anomap"]["ate_m"] for r in results if "ate_m" in r["anomap"]]
    report = {
        "command": "bench/bench_mapping_matrix.py" + (" --quick" if args.quick else ""),
        "settings": {"duration_s": args.duration, "scale": args.scale, "seeds": args.seeds},
        "machine": {"cpus": os.cpu_count(), "load_avg_1m": round(os.getloadavg()[0], 2)},
        "wall_s": round(time.perf_counter() - wall, 1),
        "cpu_s": round(time.process_time() - cpu, 1),
        "worker_cpu_s": round(_children_cpu() - children, 1),
        "anomap_ate_max_m": max(ok) if ok else None,
        "anomap_failures": sum("error" in r["anomap"] for r in results),
        "cases": results,
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
