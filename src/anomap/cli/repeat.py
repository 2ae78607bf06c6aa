"""``anomap repeat``: how repeatable the findings of repeated runs of one route are (TA-Mapping
Sec. 5.4)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float, guard_output
from anomap.io.jsonfile import json_text


def repeat(
    inspections: Annotated[
        list[Path],
        typer.Argument(
            help="Two or more runs of the same route: output folders with findings.json "
            "(or the findings.json files)."
        ),
    ],
    radius_m: Annotated[
        float | None,
        typer.Option(
            "--radius-m",
            help="Findings of different runs closer than this (centers, m) are one place "
            "(default 0.5).",
            parser=finite_float,
        ),
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the report as JSON instead of a table.")
    ] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help="Also write the report as JSON to this file.")
    ] = None,
) -> None:
    """Associate the findings of repeated runs by their centers and report, per finding, how
    often it was found and the spread (std, max deviation in m) of its peak location and value
    per modality, and which finding held each run's maximum."""
    from anomap.jobs.repeat import run_repeat

    guard_output(out, inputs=inspections, folder=False, what="report")
    result = run_repeat(inspections, radius_m=radius_m, out=out)
    sys.stdout.write(json_text(result.to_json()) if as_json else result.text())
