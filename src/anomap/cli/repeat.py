"""``anomap repeat``: how repeatable the findings of repeated runs of one route are (TA-Mapping
Sec. 5.4)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float, guard_output
from anomap.io.jsonfile import json_text, write_json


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
    from anomap.core.findings import Finding
    from anomap.errors import InputError
    from anomap.fusion.config import RepeatConfig
    from anomap.fusion.repeat import format_repeat_table, repeatability
    from anomap.io.findings import read_findings

    if len(inspections) < 2:
        msg = "give at least two runs of the route (output folders with findings.json)"
        raise InputError(msg)
    if radius_m is not None and radius_m <= 0:
        msg = f"--radius-m must be > 0 metres, got {radius_m}"
        raise InputError(msg)
    guard_output(out, inputs=inspections, folder=False, what="report")
    config = RepeatConfig() if radius_m is None else RepeatConfig(association_radius_m=radius_m)
    docs = [read_findings(p) for p in inspections]
    runs = [[Finding.from_json(d) for d in doc.findings] for doc in docs]
    report = repeatability(
        runs, names=[str(p) for p in inspections], radius_m=config.association_radius_m
    )
    data = report.to_json()
    if out is not None:
        write_json(out, data)
    if as_json:
        sys.stdout.write(json_text(data))
    else:
        sys.stdout.write(format_repeat_table(report))
