"""The demo: a sample recording from the simulator, then the main job on it.

Until the mapping pipeline exists the main job is ``anomap info`` with the rig; the demo grows
as the pipeline grows.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import get_args

from anomap.errors import InputError
from anomap.io.recording.base import RecordingFormat


@dataclass(frozen=True, slots=True)
class DemoResult:
    recording: Path
    rig: Path
    report: Path
    text: str


def run_demo(
    out: Path | str, *, recording_format: str = "ros2-sqlite3", seed: int = 0
) -> DemoResult:
    """Write ``out/recording``, ``out/rig.yaml`` and ``out/info.json``; rerunning replaces them."""
    from anomap.config.loading import save_yaml
    from anomap.info import RecordingReport, describe_path
    from anomap.io.atomic import atomic_write_text
    from anomap.sim.sample import SAMPLE_RIG, write_sample_recording

    formats = get_args(RecordingFormat)
    if recording_format not in formats:
        msg = f"unknown recording format {recording_format!r}; use one of {', '.join(formats)}"
        raise InputError(msg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    recording = out / ("recording.bag" if recording_format == "ros1" else "recording")
    for old in (out / "recording.bag", out / "recording"):
        # the demo's own output from an earlier run: replace it
        if old.is_dir():
            shutil.rmtree(old)
        elif old.exists():
            old.unlink()
    # 1. simulate: a quadruped rig walking through a room (sim/sample.py)
    write_sample_recording(recording, format=recording_format, seed=seed)  # type: ignore[arg-type]
    # 2. the rig that names its sensors
    rig = save_yaml(out / "rig.yaml", SAMPLE_RIG, header="# anomap demo rig (docs/rig.md)")
    # 3. the main job so far: what the recording holds, resolved against the rig
    report = describe_path(recording, rig_path=rig)
    assert isinstance(report, RecordingReport)
    data = report.to_json()
    report_path = atomic_write_text(out / "info.json", json.dumps(data, indent=2) + "\n")
    lines = [
        f"recording: {recording} ({data['format']}, {data['message_count']} messages, "
        f"{data['duration_s']:.1f} s)",
        *(
            f"  {t['name']:<24} {t['msgtype']:<36} {t['count']:>6}  {t['rate_hz']:7.2f} Hz"
            for t in data["topics"]
        ),
        f"rig: {rig}",
        *(
            f"  {s['name']:<16} {s['intrinsics_text'] or '-'} | {s['extrinsics_text'] or '-'}"
            for s in data["rig"]["sensors"]
        ),
    ]
    return DemoResult(recording=recording, rig=rig, report=report_path, text="\n".join(lines))
