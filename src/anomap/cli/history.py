"""``anomap history``: a site's objects and findings through many inspections."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float, guard_output


def history(
    inspections: Annotated[
        list[Path],
        typer.Argument(help="`anomap inspect` output folders of one site, in any order."),
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Write this history.html (and history.json beside it)."),
    ] = None,
    tolerance_m: Annotated[
        float,
        typer.Option(
            "--tolerance-m",
            help="Map findings of different inspections within this are one place.",
            parser=finite_float,
        ),
    ] = 0.25,
    all_objects: Annotated[
        bool, typer.Option("--all", help="Every compared object, not only the reported ones.")
    ] = False,
) -> None:
    """Order the inspections by recording start, follow each object (by id) and each map
    finding (by position) through them, and print each one's trend: D (mm), ΔT (°C) and the
    change model's probability per inspection."""
    import sys

    from anomap.jobs.history import history_paths, run_history

    if out is not None:
        html_out, json_out = history_paths(out)
        guard_output(html_out, inputs=inspections, folder=False, what="history page")
        guard_output(json_out, inputs=inspections, folder=False)
    result = run_history(inspections, out=out, tolerance_m=tolerance_m, all_tracks=all_objects)
    sys.stdout.write(result.text())
