"""``anomap inspect``: the main job, a recording to a map with every fault on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import StageProgress


def inspect(
    recording: Annotated[
        Path, typer.Argument(help="Bag (.bag, ROS 2 folder, .mcap, .db3) or folder recording.")
    ],
    rig: Annotated[Path, typer.Option("--rig", help="Rig file (sensors, topics, units).")],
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
) -> None:
    """Inspect RECORDING: map it, project the thermal and acoustic images onto the map, raise
    alarms, tell reflections from sources, and write the findings and report.html."""
    from anomap.config.loading import load_model, read_yaml
    from anomap.errors import InputError
    from anomap.pipeline import InspectConfig, run_inspection

    data: dict[str, Any] = {}
    source = "anomap inspect"
    if config is not None:
        loaded = read_yaml(config)
        if loaded is not None and not isinstance(loaded, dict):
            msg = f"{config}: expected a mapping of inspection settings at the top level"
            raise InputError(msg)
        data = dict(loaded or {})
        source = str(config)
    job = load_model(InspectConfig, data, source=source, error=InputError)
    stages = StageProgress()
    try:
        result = run_inspection(recording, rig, out, config=job, progress=stages)
    finally:
        stages.close()
    typer.echo(result.text())
