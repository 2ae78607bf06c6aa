"""Benchmark: recording size and wall time of ``anomap sim`` per scene.

For each scene, simulates ``--duration`` seconds of its default platform and sensors at
``--scale`` (1 = the sensors' native resolution) and reports the recording's size, the wall
time, both per simulated second, and the route's full length with the size and time a whole
route would take at those rates (linear extrapolation: every sensor streams at a constant rate).

    .venv/bin/python bench/bench_sim.py --duration 10 --scale 1
prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def bench_scene(
    scene: str, *, duration_s: float, scale: float, fmt: str, root: Path
) -> dict[str, Any]:
    """One scene: simulate, measure, extrapolate to the whole route."""
    from anomap.sim.simulate import SimConfig, plan_inspection, resolve_config, simulate

    config = SimConfig(scene=scene, duration_s=duration_s, scale=scale, format=fmt)  # type: ignore[arg-type]
    out = root / scene
    start = time.perf_counter()
    result = simulate(config, out)
    wall_s = time.perf_counter() - start
    insp = result.inspections[0]
    truth_bytes = sum(p.stat().st_size for p in insp.truth.rglob("*") if p.is_file())
    # the whole route's length, from a plan without a duration
    full = resolve_config(config.model_copy(update={"duration_s": None}))
    route_s = plan_inspection(full, 0, ()).duration_ns / 1e9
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
        "mb_per_sim_s": round(per_s_bytes / 1e6, 2),
        "wall_per_sim_s": round(per_s_wall, 3),
        "route_s": round(route_s, 1),
        "route_recording_gb_est": round(per_s_bytes * route_s / 1e9, 3),
        "route_wall_s_est": round(per_s_wall * route_s, 1),
    }


def main() -> None:
    from anomap.sim.scenes import scene_names

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per scene")
    parser.add_argument("--scale", type=float, default=1.0, help="image resolution factor")
    parser.add_argument("--format", default="ros2-sqlite3")
    parser.add_argument("--scenes", default=",".join(scene_names()))
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="anomap-bench-sim-"))
    try:
        rows = [
            bench_scene(s, duration_s=args.duration, scale=args.scale, fmt=args.format, root=root)
            for s in args.scenes.split(",")
        ]
    finally:
        shutil.rmtree(root, ignore_errors=True)
    report = {
        "benchmark": "sim",
        "duration_s": args.duration,
        "scale": args.scale,
        "format": args.format,
        "python": sys.version.split()[0],
        "scenes": rows,
    }
    sys.stdout.write(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
