"""``anomap sim``: simulate an inspection into a recording, its rig and the ground truth."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float, guard_output, progress_bar


def sim(
    scene: Annotated[
        str,
        typer.Argument(
            help="Scene: plenum, machine_room, furnace, facade or soffit (docs/simulator.md)."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder (must not exist).")],
    seed: Annotated[int, typer.Option(help="The site; the same seed gives the same bytes.")] = 0,
    faults: Annotated[
        str | None,
        typer.Option(help="Comma-separated fault kinds of the scene (e.g. hot_spot,air_leak)."),
    ] = None,
    series: Annotated[
        int,
        typer.Option(help="Inspections of the same site: inspection_00 (baseline) ... K-1."),
    ] = 1,
    fmt: Annotated[
        str,
        typer.Option("--format", help="ros2-sqlite3 (default), ros1, ros2-mcap (mcap), folder."),
    ] = "ros2-sqlite3",
    duration: Annotated[
        float | None,
        typer.Option(
            "--duration",
            help="Seconds to record (default: the scene's default run, else the whole route).",
            parser=finite_float,
        ),
    ] = None,
    scale: Annotated[
        float,
        typer.Option(
            help="Image resolution factor in (0, 1], for quick runs.", parser=finite_float
        ),
    ] = 1.0,
    platform: Annotated[
        str | None,
        typer.Option(
            help="ground_route, drone_lawnmower, handheld_walk, stop_and_capture "
            "(default: the scene's)."
        ),
    ] = None,
    sensors: Annotated[
        str | None,
        typer.Option(help="Comma-separated sensor keys (default: the scene's), e.g. rgb,imu."),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace an existing output folder.")
    ] = False,
) -> None:
    """Simulate SCENE: write OUT/recording, OUT/rig.yaml, OUT/truth/ and
    OUT/config.resolved.yaml (with --series K: OUT/inspection_00 ... each with the same)."""
    from anomap.sim.simulate import SimConfig, simulate

    config = SimConfig.from_options(
        scene, seed=seed, faults=faults, series=series, format=fmt, duration_s=duration,
        scale=scale, platform=platform, sensors=sensors,
    )  # fmt: skip
    guard_output(out, inputs=[], folder=True)
    with progress_bar("simulating") as progress:
        result = simulate(config, out, progress=progress, overwrite=overwrite)
    sys.stdout.write("".join(line + "\n" for line in result.lines()))
