"""``anomap inspect``: the main job, a recording to a map with every fault on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import RecordingArg, RigOpt, StageProgress, guard_output, read_settings
from anomap.jobs.inspect import InspectConfig, run_inspection


def inspect(
    recording: RecordingArg,
    rig: RigOpt,
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            "-o",
            help="Output folder: trajectory.tum, map.ply, findings.json/.csv, report.html, "
            "quality.json, config.resolved.yaml.",
        ),
    ],
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="YAML with inspection settings (mapping, labeling, fusion, report), e.g. a "
            "config.resolved.yaml.",
        ),
    ] = None,
    masks: Annotated[
        Path | None,
        typer.Option(
            "--masks",
            help="Folder of defect masks named by image stamp (PNG, COCO json, YOLO-seg txt): "
            "labelled onto the map, measured, reported as defect findings.",
        ),
    ] = None,
    model: Annotated[
        Path | None,
        typer.Option("--model", help="Your ONNX segmentation model's yaml, run on each image."),
    ] = None,
    detect: Annotated[
        str | None,
        typer.Option("--detect", help="A built-in defect detector instead: cracks or spalls."),
    ] = None,
    classes: Annotated[
        str | None,
        typer.Option("--classes", help="Class names of the mask ids 1, 2, ...: spall,crack."),
    ] = None,
    defect_camera: Annotated[
        str | None,
        typer.Option(
            "--defect-camera", help="The rig camera the defects are seen in (default: first rgb)."
        ),
    ] = None,
    baseline: Annotated[
        list[Path] | None,
        typer.Option(
            "--baseline",
            help="An earlier `anomap inspect` output of the same site (repeatable): changed "
            "objects (moved, wet, new) become findings; change_map.ply against the first.",
        ),
    ] = None,
    change_model: Annotated[
        Path | None,
        typer.Option(
            "--change-model",
            help="A model of `anomap change train` deciding the change (default: threshold "
            "rules, docs/change-in-inspect.md).",
        ),
    ] = None,
) -> None:
    """Inspect RECORDING: map it, project the thermal and acoustic images onto the map, raise
    alarms, tell reflections from sources, measure the defects of --masks/--model/--detect,
    compare with --baseline inspections, and write the findings and report.html."""
    inputs = [recording, rig, config, masks, model, change_model, *(baseline or [])]
    guard_output(out, inputs=inputs, folder=True)
    data, source = read_settings(config, what="inspection", default_source="anomap inspect")
    job = InspectConfig.from_options(
        data,
        source=source,
        masks=masks,
        model=model,
        detect=detect,
        classes=classes,
        defect_camera=defect_camera,
        baseline=baseline,
        change_model=change_model,
    )
    stages = StageProgress()
    try:
        result = run_inspection(recording, rig, out, config=job, progress=stages)
    finally:
        stages.close()
    typer.echo(result.text())
