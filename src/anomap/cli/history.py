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
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from anomap.change.history import history_rows, site_history, write_history
    from anomap.errors import InputError

    if tolerance_m <= 0:
        msg = f"--tolerance-m must be > 0 metres, got {tolerance_m}"
        raise InputError(msg)
    if out is not None:
        html_out = out if out.suffix == ".html" else out / "history.html"
        guard_output(html_out, inputs=inspections, folder=False, what="history page")
        guard_output(html_out.with_suffix(".json"), inputs=inspections, folder=False)
    result = site_history(inspections, tolerance_m=tolerance_m)
    table = Table(title=f"site history: {len(result.inspections)} inspections")
    table.add_column("object")
    table.add_column("measure")
    for k, ins in enumerate(result.inspections):
        table.add_column(f"{k + 1} {ins.out_dir.name}")
    for row in history_rows(result, all_tracks=all_objects):
        table.add_row(*(escape(c) for c in row))
    Console(width=200).print(table)
    if out is not None:
        html_path = out if out.suffix == ".html" else out / "history.html"
        json_path = html_path.with_suffix(".json")
        for path in write_history(
            result, json_path=json_path, html_path=html_path, all_tracks=all_objects
        ):
            typer.echo(f"wrote {path}")
