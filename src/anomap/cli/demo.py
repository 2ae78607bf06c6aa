"""``anomap demo``: simulate a recording and run the main job on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float, guard_output, progress_bar


def demo(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for everything the demo writes.")
    ] = Path("build/demo"),
    fmt: Annotated[
        str, typer.Option("--format", help="ros2-sqlite3, ros1, ros2-mcap (mcap) or folder.")
    ] = "ros2-sqlite3",
    seed: Annotated[
        int, typer.Option(help="Simulator seed; the same seed gives the same data.")
    ] = 0,
    duration: Annotated[
        float,
        typer.Option("--duration", help="Seconds of recording to simulate.", parser=finite_float),
    ] = 40.0,
    scale: Annotated[
        float,
        typer.Option(
            "--scale", help="Image resolution factor (0-1], for quick runs.", parser=finite_float
        ),
    ] = 0.5,
) -> None:
    """Simulate the machine room (a quadruped with LiDAR, thermal and acoustic cameras), then
    run ``anomap inspect`` on the recording and print where its report.html is."""
    from anomap.cli.common import StageProgress
    from anomap.jobs.demo import run_demo

    guard_output(out, inputs=[], folder=True)
    stages = StageProgress()
    try:
        with progress_bar("simulating") as progress:
            result = run_demo(
                out,
                recording_format=fmt,
                seed=seed,
                duration_s=duration,
                scale=scale,
                progress=progress,
                inspect_progress=stages,
            )
    finally:
        stages.close()
    typer.echo(result.text)
    typer.echo(f"report: {result.report}")
    typer.echo(result.catalog)
