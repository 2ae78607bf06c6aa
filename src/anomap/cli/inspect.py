"""``anomap inspect``: the main job, a recording to a map with every fault on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import RecordingArg, RigOpt, StageProgress, guard_output, read_settings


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
    from anomap.config.loading import load_model
    from anomap.errors import InputError
    from anomap.pipeline import InspectConfig, run_inspection

    inputs = [recording, rig, config, masks, model, change_model, *(baseline or [])]
    guard_output(out, inputs=inputs, folder=True)
    data, source = read_settings(config, what="inspection", default_source="anomap inspect")
    chosen = [(k, v) for k, v in (("masks", masks), ("model", model), ("detect", detect)) if v]
    if len(chosen) > 1:
        msg = f"give one of --masks, --model, --detect (got {', '.join(k for k, _ in chosen)})"
        raise InputError(msg)
    if chosen or defect_camera is not None or classes is not None:
        defects = dict(data.get("defects") or {})
        if masks is not None:
            defects.update(detector="masks", masks_path=str(masks))
        if model is not None:
            defects.update(detector="model", model_path=str(model))
        if detect is not None:
            if detect not in ("cracks", "spalls"):
                msg = f"--detect {detect!r}: use cracks or spalls"
                raise InputError(msg)
            defects["detector"] = detect
        if defect_camera is not None:
            defects["camera"] = defect_camera
        if classes is not None:
            defects["class_names"] = [c.strip() for c in classes.split(",") if c.strip()]
        data["defects"] = defects
    if baseline or change_model is not None:
        change = dict(data.get("change") or {})
        if baseline:
            change["baselines"] = [str(b) for b in baseline]
        if change_model is not None:
            if not baseline and not change.get("baselines"):
                msg = "--change-model needs at least one --baseline PREVIOUS_OUT"
                raise InputError(msg)
            change["model_path"] = str(change_model)
        data["change"] = change
    job = load_model(InspectConfig, data, source=source, error=InputError)
    stages = StageProgress()
    try:
        result = run_inspection(recording, rig, out, config=job, progress=stages)
    finally:
        stages.close()
    typer.echo(result.text())
