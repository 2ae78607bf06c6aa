"""``anomap info``: what a recording (or a point-cloud file) holds, and how a rig resolves on it."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import print_warning, progress_bar
from anomap.io.jsonfile import json_text


def info(
    recording: Annotated[
        Path,
        typer.Argument(
            help="Bag (.bag, ROS 2 folder, .mcap, .db3), "
            "anomap folder recording, or point-cloud file."
        ),
    ],
    rig: Annotated[
        Path | None,
        typer.Option("--rig", help="Rig file: check its sensors against the recording."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")] = False,
) -> None:
    """List every topic with its type, count, rate and sensor-time range; with --rig, which
    sensors were found, their intrinsics and extrinsics, and what is missing."""
    from anomap.errors import RigError
    from anomap.jobs.info import describe_path

    with progress_bar("scanning") as progress:
        report = describe_path(recording, rig_path=rig, progress=progress)
    sys.stdout.write(json_text(report.to_json()) if as_json else report.text())
    errors = report.errors()
    if errors:
        # the report above shows everything; the one line says what stops the run
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise RigError(errors[0] + more)
    if report.damaged:
        print_warning(report.damage_line())


__all__ = ["info"]
