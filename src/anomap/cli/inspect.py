"""``anomap inspect``: the main job, a recording to a map with every fault on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import RecordingArg, RigOpt, StageProgress, guard_output, read_settings
from anomap.jobs.inspect import InspectConfig, run_inspection

#: The options' help, by option name.
_HELP = {
    "--out": "Output folder: trajectory.tum, map.ply, findings.json/.csv, report.html, "
    "quality.json, config.resolved.yaml.",
    "--config": "YAML with inspection settings (mapping, labeling, fusion, report), e.g. a "
    "config.resolved.yaml.",
    "--masks": "Folder of defect masks named by image stamp (PNG, COCO json, YOLO-seg txt): "
    "labelled onto the map, measured, reported as defect findings.",
    "--model": "Your ONNX segmentation model's yaml, run on each image.",
    "--detect": "A built-in defect detector instead: cracks or spalls.",
    "--classes": "Class names of the mask ids 1, 2, ...: spall,crack.",
    "--defect-camera": "The rig camera the defects are seen in (default: first rgb).",
    "--baseline": "An earlier `anomap inspect` output of the same site (repeatable): changed "
    "objects (moved, wet, new) become findings; change_map.ply against the first.",
    "--change-model": "A model of `anomap change train` deciding the change (default: threshold "
    "rules, docs/change-in-inspect.md).",
}


def _opt(*names: str) -> Any:
    return typer.Option(*names, help=_HELP[names[0]])


def inspect(
    recording: RecordingArg,
    rig: RigOpt,
    out: Annotated[Path, _opt("--out", "-o")],
    config: Annotated[Path | None, _opt("--config")] = None,
    masks: Annotated[Path | None, _opt("--masks")] = None,
    model: Annotated[Path | None, _opt("--model")] = None,
    detect: Annotated[str | None, _opt("--detect")] = None,
    classes: Annotated[str | None, _opt("--classes")] = None,
    defect_camera: Annotated[str | None, _opt("--defect-camera")] = None,
    baseline: Annotated[list[Path] | None, _opt("--baseline")] = None,
    change_model: Annotated[Path | None, _opt("--change-model")] = None,
) -> None:
    """Inspect RECORDING: map it, project the thermal and acoustic images onto the map, raise
    alarms, tell reflections from sources, measure the defects of --masks/--model/--detect,
    compare with --baseline inspections, and write the findings and report.html."""
    inputs = [recording, rig, config, masks, model, change_model, *(baseline or [])]
    guard_output(out, inputs=inputs, folder=True)
    data, source = read_settings(config, what="inspection", default_source="anomap inspect")
    job = InspectConfig.from_options(
        data, source=source, masks=masks, model=model, detect=detect, classes=classes,
        defect_camera=defect_camera, baseline=baseline, change_model=change_model,
    )  # fmt: skip
    stages = StageProgress()
    try:
        result = run_inspection(recording, rig, out, config=job, progress=stages)
    finally:
        stages.close()
    typer.echo(result.text())
