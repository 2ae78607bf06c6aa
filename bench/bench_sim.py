"""Benchmark: recording size and wall time of ``anomap sim`` per scene.

For each scene, simulates ``--duration`` seconds of its default platform and sensors at
``--scale`` (1 = the sensors' native resolution) and reports the recording's size, the wall
and CPU time, both per simulated second, the length of the scene's default run and of its
platform's whole route, and the size and time those would take at these rates (linear
extrapolation: every sensor streams at a constant rate). ``--repeat`` runs each scene that
many times and keeps the fastest (the machine is shared: see ``loadavg``); ``--baseline
SRC`` runs the same in a subprocess with ``PYTHONPATH=SRC`` (e.g. an export of an older
commit's ``src``) and reports its figures beside ours.

    .venv/bin/python bench/bench_sim.py --duration 5 --scale 1 [--baseline SRC]
prints one JSON object; ``default_runs`` sums the per-scene default-run estimates (wall and
CPU) beside the goals (soffit <= 120 s, the five scenes <= 300 s).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def bench_scene(
    scene: str, *, duration_s: float, scale: float, fmt: str, root: Path, repeat: int = 1
) -> dict[str, Any]:
    """One scene: simulate (fastest of ``repeat`` runs), measure, extrapolate to the default
    run and the whole route."""
    from anomap.sim.simulate import SimConfig, plan_inspection, resolve_config, simulate

    config = SimConfig(scene=scene, duration_s=duration_s, scale=scale, format=fmt)
    out = root / scene
    runs = []
    for _ in range(max(1, repeat)):
        shutil.rmtree(out, ignore_errors=True)
        start, cpu = time.perf_counter(), time.process_time()
        result = simulate(config, out)
        runs.append((time.perf_counter() - start, time.process_time() - cpu))
    wall_s, cpu_s = min(runs)
    load = os.getloadavg()[0]
    insp = result.inspections[0]
    truth_bytes = sum(p.stat().st_size for p in insp.truth.rglob("*") if p.is_file())
    # the default run (the scene's default duration, else the whole route) and the route
    default = plan_inspection(resolve_config(config.model_copy(update={"duration_s": None})), 0, ())
    default_s = default.duration_ns / 1e9
    route_s = default.platform.duration_s
    per_s_bytes = insp.recording_bytes / insp.duration_s
    per_s_wall = wall_s / insp.duration_s
    shutil.rmtree(out, ignore_errors=True)
    return {
        "scene": scene,
        "platform": result.config.platform,
        "sensors": list(result.config.sensors or ()),
        "simulated_s": insp.duration_s,
        "messages": sum(insp.message_counts.values()),
        "recording_mb": round(insp.recording_bytes / 1e6, 2),
        "truth_mb": round(truth_bytes / 1e6, 2),
        "wall_s": round(wall_s, 2),
        "cpu_s": round(cpu_s, 2),
        "mb_per_sim_s": round(per_s_bytes / 1e6, 2),
        "wall_per_sim_s": round(per_s_wall, 3),
        "cpu_per_sim_s": round(cpu_s / insp.duration_s, 3),
        "default_run_s": round(default_s, 1),
        "default_run_gb_est": round(per_s_bytes * default_s / 1e9, 3),
        "default_run_wall_s_est": round(per_s_wall * default_s, 1),
        "default_run_cpu_s_est": round(cpu_s / insp.duration_s * default_s, 1),
        "loadavg_1min_at_end": round(load, 2),
        "route_s": round(route_s, 1),
        "route_recording_gb_est": round(per_s_bytes * route_s / 1e9, 3),
        "route_wall_s_est": round(per_s_wall * route_s, 1),
    }


#: The issue's goals for the default runs (wall s, this 2-core machine): the soffit's, and the
#: five scenes' together.
GOAL_SOFFIT_S = 120.0
GOAL_TOTAL_S = 300.0


def _totals(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Default-run estimates per scene and summed, beside the goals."""
    per = {r["scene"]: r["default_run_wall_s_est"] for r in rows}
    total = round(sum(per.values()), 1)
    out: dict[str, Any] = {
        "wall_s_est": per,
        "cpu_s_est": {r["scene"]: r["default_run_cpu_s_est"] for r in rows},
        "total_wall_s_est": total,
        "total_cpu_s_est": round(sum(r["default_run_cpu_s_est"] for r in rows), 1),
        "goal_total_wall_s": GOAL_TOTAL_S,
    }
    if len(rows) == 5:
        out["total_goal_met"] = total <= GOAL_TOTAL_S
    if "soffit" in per:
        out["goal_soffit_wall_s"] = GOAL_SOFFIT_S
        out["soffit_goal_met"] = per["soffit"] <= GOAL_SOFFIT_S
    return out


def _baseline(src: str, args: argparse.Namespace) -> Any:
    """This benchmark's report for the code under ``src``, run in a subprocess."""
    cmd = [
        sys.executable,
        __file__,
        f"--duration={args.duration}",
        f"--scale={args.scale}",
        f"--format={args.format}",
        f"--scenes={args.scenes}",
        f"--repeat={args.repeat}",
    ]
    env = {**os.environ, "PYTHONPATH": src}
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def main() -> None:
    from anomap.sim.scenes import scene_names

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per scene")
    parser.add_argument("--scale", type=float, default=1.0, help="image resolution factor")
    parser.add_argument("--format", default="ros2-sqlite3")
    parser.add_argument("--scenes", default=",".join(scene_names()))
    parser.add_argument("--repeat", type=int, default=1, help="runs per scene, fastest kept")
    parser.add_argument("--baseline", metavar="SRC", help="also run the code under SRC")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    root = Path(tempfile.mkdtemp(prefix="anomap-bench-sim-"))
    try:
        rows = [
            bench_scene(
                s,
                duration_s=args.duration,
                scale=args.scale,
                fmt=args.format,
                root=root,
                repeat=args.repeat,
            )
            for s in args.scenes.split(",")
        ]
    finally:
        shutil.rmtree(root, ignore_errors=True)
    report: dict[str, Any] = {
        "benchmark": "sim",
        "duration_s": args.duration,
        "scale": args.scale,
        "format": args.format,
        "repeat": args.repeat,
        "python": sys.version.split()[0],
        "machine": {
            "cpus": os.cpu_count(),
            "loadavg_1min_at_start": round(load_start, 2),
            "loadavg_1min_at_end": round(os.getloadavg()[0], 2),
            "blas_env": {k: v for k, v in os.environ.items() if k.startswith("OPENBLAS_")},
        },
        "scenes": rows,
        "default_runs": _totals(rows),
    }
    if args.baseline:
        base = _baseline(args.baseline, args)
        report["baseline"] = {"src": args.baseline, "machine": base["machine"]}
        by_scene = {r["scene"]: r for r in base["scenes"]}
        report["comparison"] = {
            r["scene"]: {
                "wall_per_sim_s": r["wall_per_sim_s"],
                "baseline_wall_per_sim_s": by_scene[r["scene"]]["wall_per_sim_s"],
                "speedup": round(by_scene[r["scene"]]["wall_per_sim_s"] / r["wall_per_sim_s"], 1),
            }
            for r in rows
            if r["scene"] in by_scene
        }
        report["baseline_default_runs"] = base["default_runs"]
    sys.stdout.write(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
