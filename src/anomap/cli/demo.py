"""``anomap demo``: simulate a recording and run the main job on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def demo(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for everything the demo writes.")
    ] = Path("build/demo"),
    fmt: Annotated[
        str, typer.Option("--format", help="ros1, ros2-sqlite3, ros2-mcap or folder.")
    ] = "ros2-sqlite3",
    seed: Annotated[
        int, typer.Option(help="Simulator seed; the same seed gives the same data.")
    ] = 0,
) -> None:
    """Write a sample robot-rig recording, then report on it (grows with the pipeline)."""
    from anomap.demo import run_demo

    result = run_demo(out, recording_format=fmt, seed=seed)
    typer.echo(result.text)
    typer.echo(f"report: {result.report}")
