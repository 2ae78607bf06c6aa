"""Benchmark: ``anomap inspect`` end to end on a simulated machine-room recording.

The issue's goal: the main job (map, labeling, alarms and fusion, findings, report) finishes
faster than the recording on a 2-core machine, for "a 60 s machine-room recording (VLP-16 10 Hz,
thermal 640x480 and acoustic at 2 Hz)". This simulates that room (``--lidar vlp16``, the default;
``os1_32`` is the scene's own default LiDAR), the A70 thermal camera at 640 x 480 / 5 Hz and the
acoustic camera at 2 Hz, ``--scale 1``, runs
:func:`anomap.jobs.inspect.run_inspection` on it and prints one JSON object: wall time, recording
duration, real-time factor (recording / wall, > 1 is faster than the recording), CPU seconds
(this process and its worker), the 1-minute load average before and after, per-stage seconds,
map points and the findings. ``--compare`` runs the serial path first (``parallel: false``: every
stage one after the other in one process, the code path before the second core was used), then
the parallel one, and prints their ratio and whether the findings are the same.

    .venv/bin/python bench/bench_inspect.py --duration 60 --compare
    .venv/bin/python bench/bench_inspect.py --sim build/mr60 --compare   # reuse a simulation
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--scale", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sim", type=Path, default=None, help="An existing anomap sim output.")
    parser.add_argument("--lidar", choices=("vlp16", "os1_32"), default="vlp16")
    parser.add_argument("--serial", action="store_true", help="Only the serial path (one core).")
    parser.add_argument(
        "--compare",
        action="store_true",
        help="Run the serial path (every stage one after the other) and then the parallel one.",
    )
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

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
    # the heavy libraries imported before any run times, so that neither run pays for them
    import kiss_icp.kiss_icp  # noqa: F401
    import open3d  # noqa: F401

    runs = {}
    modes = ("serial", "parallel") if args.compare else ("serial",) if args.serial else ()
    modes = modes or ("parallel",)
    for mode in modes:
        runs[mode] = _run(sim, (args.out or work / "out") / mode, parallel=mode == "parallel")
    report: dict[str, Any] = {
        "benchmark": "inspect",
        "scene": "machine_room",
        "scale": args.scale,
        "lidar": args.lidar if args.sim is None else "from --sim",
        "cpus": os.cpu_count(),
        "simulate_s": None if sim_s is None else round(sim_s, 2),
        **runs,
    }
    if len(runs) == 2:
        serial, parallel = runs["serial"], runs["parallel"]
        report["parallel_vs_serial"] = {
            "wall_speedup": round(serial["wall_s"] / parallel["wall_s"], 3),
            "cpu_ratio": round(parallel["cpu_s"] / serial["cpu_s"], 3),
            "same_findings": serial["findings"] == parallel["findings"]
            and serial["reflections"] == parallel["reflections"],
        }
    print(json.dumps(report, indent=2))


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished workers (user + system)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _run(sim: Path, out: Path, *, parallel: bool) -> dict[str, Any]:
    from anomap.jobs.inspect import InspectConfig, run_inspection

    load_before = os.getloadavg()[0]
    started, cpu = time.perf_counter(), _cpu_s()
    result = run_inspection(
        sim / "recording", sim / "rig.yaml", out, config=InspectConfig(parallel=parallel)
    )
    wall, cpu = time.perf_counter() - started, _cpu_s() - cpu
    quality = json.loads((out / "quality.json").read_text())
    return {
        "parallel": parallel,
        "load_average_1min_before": round(load_before, 2),
        "load_average_1min_after": round(os.getloadavg()[0], 2),
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "recording_duration_s": round(result.recording_duration_s, 2),
        "real_time_factor": round(result.recording_duration_s / wall, 3),
        "recording_per_cpu_s": round(result.recording_duration_s / cpu, 3),
        "stage_s": result.stage_seconds,
        "mapping_stage_s": quality["run"]["stage_seconds"],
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
    }


if __name__ == "__main__":
    main()
