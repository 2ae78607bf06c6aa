"""``anomap calibrate``: sensor calibrations from a recording (docs/change-data.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import RigOpt, finite_float, guard_output, progress_bar

app = typer.Typer(help="Calibrate sensors from a recording.", no_args_is_help=True)


def calibrate_thermal_offset(
    recording: Annotated[Path, typer.Argument(help="Recording of a heated target.")],
    rig: RigOpt,
    out: Annotated[Path, typer.Option("--out", "-o", help="offset.yaml to write.")],
    color: Annotated[str, typer.Option("--color", help="Colour camera sensor name.")] = "rgb",
    thermal: Annotated[str, typer.Option("--thermal", help="Thermal camera sensor name.")] = (
        "thermal"
    ),
    depth: Annotated[
        str, typer.Option("--depth", help="Depth camera for the target's distance.")
    ] = "depth",
    distance: Annotated[
        float | None,
        typer.Option(
            "--distance",
            help="Target distance, m (instead of the depth camera).",
            parser=finite_float,
        ),
    ] = None,
    baseline: Annotated[
        str | None,
        typer.Option(
            "--baseline",
            help="L_u,L_v in m: the colour camera in the thermal frame (default: /tf_static).",
        ),
    ] = None,
    fit: Annotated[
        str, typer.Option(help="offset (the seed's Eq. 3) or baseline_and_offset.")
    ] = "offset",
    polarity: Annotated[
        str, typer.Option(help="How the target looks in colour: dark or bright.")
    ] = "dark",
) -> None:
    """Estimate the thermal–colour pixel offset C (STF-Inspector Eq. 1–3) from a heated target
    seen by both cameras, and write it to OUT."""
    from anomap.jobs.calibrate import parse_baseline, run_calibrate

    guard_output(out, inputs=[recording, rig], folder=False, what="offset file")
    L = parse_baseline(baseline)
    with progress_bar("reading the target captures") as progress:
        result = run_calibrate(
            recording,
            rig,
            out,
            color_sensor=color,
            thermal_sensor=thermal,
            depth_sensor=None if distance is not None else depth,
            distance_m=distance,
            baseline_m=L,
            fit=fit,
            color_polarity=polarity,
            progress=progress,
        )
    typer.echo(result.text(), nl=False)


app.command("thermal-offset")(calibrate_thermal_offset)
