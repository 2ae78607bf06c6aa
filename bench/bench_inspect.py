"""Benchmark: ``anomap inspect`` end to end on a simulated machine-room recording.

The issue's goal: the main job (map, labeling, alarms and fusion, findings, report) finishes
faster than the recording on a 2-core machine, for "a 60 s machine-room recording (VLP-16 10 Hz,
thermal 640x480 and acoustic at 2 Hz)". This simulates that room (``--lidar vlp16``, the default;
``os1_32`` is the scene's own default LiDAR), the A70 thermal camera at 640 x 480 / 5 Hz and the
acoustic camera at 2 Hz, ``--scale 1``, runs
:func:`anomap.jobs.inspect.run_inspection` on it and prints one JSON object: wall time, recording
duration, real-time factor (recording / wall, > 1 is faster than the recording), per-stage
seconds, map points and the findings.

    .venv/bin/python bench/bench_inspect.py --duration 60
    .venv/bin/python bench/bench_inspect.py --sim build/mr60   # reuse a simulation
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--scale", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sim", type=Path, default=None, help="An existing anomap sim output.")
    parser.add_argument("--lidar", choices=("vlp16", "os1_32"), default="vlp16")
    parser.add_argument("--serial", action="store_true", help="No labeling worker process.")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    from anomap.jobs.inspect import InspectConfig, run_inspection
    from anomap.sim.simulate import SimConfig, simulate

    work = Path(tempfile.mkdtemp(prefix="bench_inspect-"))
    sim = args.sim
    sim_s = None
    if sim is None:
        sim = work / "sim"
        started = time.perf_counter()
        simulate(
            SimConfig(
                scene="machine_room",
                seed=args.seed,
                duration_s=args.duration,
                scale=args.scale,
                sensors=(f"lidar_{args.lidar}", "thermal_a70", "acoustic", "imu"),
            ),
            sim,
        )
        sim_s = time.perf_counter() - started
    load_before = os.getloadavg()[0]
    started = time.perf_counter()
    result = run_inspection(
        sim / "recording",
        sim / "rig.yaml",
        args.out or work / "out",
        config=InspectConfig(parallel=not args.serial),
    )
    wall = time.perf_counter() - started
    print(
        json.dumps(
            {
                "benchmark": "inspect",
                "scene": "machine_room",
                "scale": args.scale,
                "lidar": args.lidar if args.sim is None else "from --sim",
                "parallel_labeling": not args.serial,
                "load_average_1min_before": round(load_before, 2),
                "cpus": os.cpu_count(),
                "simulate_s": None if sim_s is None else round(sim_s, 2),
                "wall_s": round(wall, 2),
                "recording_duration_s": round(result.recording_duration_s, 2),
                "real_time_factor": round(result.recording_duration_s / wall, 3),
                "stage_s": result.stage_seconds,
                "map_points": result.map_points,
                "findings": [
                    {
                        "id": f.id,
                        "level": f.level,
                        "modalities": list(f.modalities),
                        "low_confidence": f.low_confidence,
                        "center_m": [round(x, 3) for x in f.center_m],
                    }
                    for f in result.findings.findings
                ],
                "reflections": len(result.findings.reflections),
                "out": str(result.out_dir),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
