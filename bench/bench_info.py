"""Benchmark: time and peak memory of ``anomap info`` on a large recording.

The issue's goal: ``anomap info`` on a 30 GB bag runs in well under 2 GB of RAM. This writes a
sample robot-rig recording of about ``--size-gb`` (streamed, so the writer's memory is flat too),
then runs ``anomap info --json`` on it in a child process and reads the child's peak RSS from
``getrusage``. Beside it, in the same run, the naive way: plain rosbags iterating every message
with full deserialisation, on the first ``--naive-mb`` of the bag's messages, extrapolated.

    .venv/bin/python bench/bench_info.py --size-gb 2 --format ros2-sqlite3
prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path


def _sample_seconds_for(size_bytes: float, fmt: str, workdir: Path) -> float:
    """Recording seconds that give ``size_bytes``, from the size of a 5 s sample."""
    from anomap.sim.sample import write_sample_recording

    probe = workdir / ("probe.bag" if fmt == "ros1" else "probe")
    write_sample_recording(probe, format=fmt, duration_s=5.0, seed=0, overwrite=True)
    size = (
        sum(p.stat().st_size for p in probe.rglob("*")) if probe.is_dir() else probe.stat().st_size
    )
    shutil.rmtree(probe) if probe.is_dir() else probe.unlink()
    return 5.0 * size_bytes / size


def _naive_rate(path: Path, budget_bytes: int) -> float:
    """Bytes per second of plain rosbags deserialising every message (the naive `info`)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    done = 0
    start = time.perf_counter()
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            done += len(raw)
            if done >= budget_bytes:
                break
    return done / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size-gb", type=float, default=1.0)
    parser.add_argument(
        "--format", default="ros2-sqlite3", choices=["ros1", "ros2-sqlite3", "ros2-mcap"]
    )
    parser.add_argument("--workdir", type=Path, default=Path("build/bench_info"))
    parser.add_argument("--keep", action="store_true", help="keep the recording afterwards")
    parser.add_argument("--naive-mb", type=float, default=200.0)
    args = parser.parse_args()

    from anomap.sim.sample import write_sample_recording

    args.workdir.mkdir(parents=True, exist_ok=True)
    rec = args.workdir / ("big.bag" if args.format == "ros1" else "big")
    if rec.exists():
        shutil.rmtree(rec) if rec.is_dir() else rec.unlink()
    duration_s = _sample_seconds_for(args.size_gb * 1e9, args.format, args.workdir)
    t0 = time.perf_counter()
    write_sample_recording(rec, format=args.format, duration_s=duration_s, seed=0)
    write_s = time.perf_counter() - t0
    size = sum(p.stat().st_size for p in rec.rglob("*")) if rec.is_dir() else rec.stat().st_size

    anomap = Path(sys.executable).with_name("anomap")
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    out = subprocess.run(
        [str(anomap), "info", str(rec), "--json"], check=True, capture_output=True, text=True
    )
    info_s = time.perf_counter() - t0
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    report = json.loads(out.stdout)
    naive_bps = _naive_rate(rec, int(args.naive_mb * 1e6))

    result = {
        "benchmark": "anomap info on a large recording",
        "machine": f"{os.cpu_count()} cores",
        "format": args.format,
        "recording_bytes": size,
        "recording_duration_s": round(duration_s, 1),
        "messages": report["message_count"],
        "write_s": round(write_s, 1),
        "info_wall_s": round(info_s, 2),
        "info_throughput_mb_s": round(size / info_s / 1e6, 1),
        "info_peak_rss_mb": round(max(peak_kb, before) / 1024, 1),
        "goal_peak_rss_mb": 2048,
        "naive_full_deserialise_mb_s": round(naive_bps / 1e6, 1),
        "naive_estimated_s": round(size / naive_bps, 1),
    }
    print(json.dumps(result, indent=2))
    if not args.keep:
        shutil.rmtree(rec) if rec.is_dir() else rec.unlink()


if __name__ == "__main__":
    main()
