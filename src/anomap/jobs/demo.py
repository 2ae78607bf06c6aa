"""The demo: simulate the default scene, then run the main job on its recording.

``out/sim/`` is an ``anomap sim`` output (recording, rig.yaml, truth/, config.resolved.yaml) of
the machine room (TA-Mapping's quadruped with LiDAR, thermal and acoustic cameras);
``out/info.json`` is ``anomap info`` with the rig; ``out/inspect/`` is ``anomap inspect`` on the
recording: map, findings and ``report.html``, the demo's report; ``out/anomap.db`` is a site
catalog (docs/catalog.md) the inspection is added to (site ``demo``; each rerun adds its new
inspection, its findings linked to the earlier ones), with how to serve it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from anomap.config.loading import load_model
from anomap.core.recording import ProgressCallback
from anomap.errors import InputError
from anomap.io.jsonfile import write_json
from anomap.jobs.catalog import run_catalog_add
from anomap.jobs.info import RecordingReport, describe_path
from anomap.jobs.inspect import InspectProgress, run_inspection
from anomap.sim.scenes import DEFAULT_SCENE
from anomap.sim.simulate import SimConfig, simulate

#: The demo's recording: the machine room's whole route (the radiator, the test board, the
#: loud manipulator and the display are seen), about two minutes for ``make demo``.
DEMO_DURATION_S = 40.0
#: The demo's site catalog, in the demo's folder.
DEMO_CATALOG = "anomap.db"


@dataclass(frozen=True, slots=True)
class DemoResult:
    recording: Path
    rig: Path
    truth: Path
    report: Path
    info: Path
    text: str
    #: what adding the inspection to the demo's catalog said, and how to serve the catalog
    catalog: str = ""


def run_demo(
    out: Path | str,
    *,
    recording_format: str = "ros2-sqlite3",
    seed: int = 0,
    duration_s: float = DEMO_DURATION_S,
    scale: float = 0.5,
    progress: ProgressCallback | None = None,
    inspect_progress: InspectProgress | None = None,
) -> DemoResult:
    """Write ``out/sim/`` (the simulation), ``out/info.json`` and ``out/inspect/`` (the main
    job, with ``report.html``); rerunning replaces them. Raises InputError when ``out/sim``
    holds something that is not a simulator output (the demo never deletes what it did not
    write)."""
    out = Path(out)
    sim_dir = out / "sim"
    if sim_dir.exists() and not (sim_dir / "config.resolved.yaml").is_file():
        msg = f"{sim_dir} exists and is not an anomap sim output; move it or choose another --out"
        raise InputError(msg)
    settings: dict[str, object] = {
        "scene": DEFAULT_SCENE,
        "seed": seed,
        "format": recording_format,
        "duration_s": duration_s,
        "scale": scale,
    }
    config = load_model(SimConfig, settings, source="anomap demo", error=InputError)
    # 1. simulate: a quadruped walking the machine room (sim/simulate.py)
    result = simulate(config, sim_dir, progress=progress, overwrite=True)
    inspection = result.inspections[0]
    # 2. the main job so far: what the recording holds, resolved against the rig
    report = describe_path(inspection.recording, rig_path=inspection.rig)
    assert isinstance(report, RecordingReport)
    data = report.to_json()
    info_path = write_json(out / "info.json", data)
    # 3. the main job: map, labeling, alarms and fusion, findings, report.html

    inspection_result = run_inspection(
        inspection.recording, inspection.rig, out / "inspect", progress=inspect_progress
    )
    # 4. the site catalog: the inspection added, and how to serve it
    db = f"sqlite:///{(out / DEMO_CATALOG).resolve()}"
    added = run_catalog_add(out / "inspect", site="demo", db=db)
    lines = [
        *result.lines(),
        f"recording: {inspection.recording} ({data['format']}, {data['message_count']} "
        f"messages, {data['duration_s']:.1f} s)",
        *(
            f"  {t['name']:<24} {t['msgtype']:<36} {t['count']:>6}  {t['rate_hz']:7.2f} Hz"
            for t in data["topics"]
        ),
        f"rig: {inspection.rig}",
        *(
            f"  {s['name']:<16} {s['intrinsics_text'] or '-'} | {s['extrinsics_text'] or '-'}"
            for s in data["rig"]["sensors"]
        ),
        f"info: {info_path}",
        inspection_result.text().rsplit("\n", 1)[0],
    ]
    catalog = "\n".join([added.text().rstrip("\n"), f"serve it: anomap serve --db {db}"])
    return DemoResult(
        recording=inspection.recording,
        rig=inspection.rig,
        truth=inspection.truth,
        report=inspection_result.report,
        info=info_path,
        text="\n".join(lines),
        catalog=catalog,
    )
