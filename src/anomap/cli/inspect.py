"""``anomap inspect``: the main job, a recording to a map with every fault on it."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from anomap.cli.common import progress_bar

_STAGE_TEXT = {
    "rig": "reading the rig's calibration",
    "odometry": "odometry",
    "refinement": "loop closures",
    "map": "building the map",
    "thermal": "thermal images onto the map",
    "acoustic": "acoustic images onto the map",
}


class _StageProgress:
    """One progress bar per stage, for the library's ``(stage, done, total)``."""

    def __init__(self) -> None:
        self._stage: str | None = None
        self._stack = contextlib.ExitStack()
        self._update: Callable[[int, int | None], None] | None = None

    def __call__(self, stage: str, done: int, total: int | None) -> None:
        if stage != self._stage:
            self.close()
            self._stage = stage
            self._update = self._stack.enter_context(progress_bar(_STAGE_TEXT.get(stage, stage)))
        if self._update is not None:
            self._update(done, total)

    def close(self) -> None:
        self._stack.close()
        self._stack = contextlib.ExitStack()
        self._update = None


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
    stages = _StageProgress()
    try:
        result = run_inspection(recording, rig, out, config=job, progress=stages)
    finally:
        stages.close()
    typer.echo(result.text())
