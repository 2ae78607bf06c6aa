"""``anomap repeat``: how repeatable the findings of repeated runs of one route are (seed 001
Sec. 5.4)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer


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
    from anomap.errors import InputError
    from anomap.fusion.config import RepeatConfig
    from anomap.fusion.findings import Finding
    from anomap.fusion.repeat import format_repeat_table, repeatability
    from anomap.io.atomic import atomic_write_text
    from anomap.io.findings import read_findings

    if len(inspections) < 2:
        msg = "give at least two runs of the route (output folders with findings.json)"
        raise InputError(msg)
    if radius_m is not None and radius_m <= 0:
        msg = f"--radius-m must be > 0 metres, got {radius_m}"
        raise InputError(msg)
    config = RepeatConfig() if radius_m is None else RepeatConfig(association_radius_m=radius_m)
    docs = [read_findings(p) for p in inspections]
    runs = [[Finding.from_json(d) for d in doc.findings] for doc in docs]
    report = repeatability(
        runs, names=[str(p) for p in inspections], radius_m=config.association_radius_m
    )
    data = report.to_json()
    if out is not None:
        atomic_write_text(out, json.dumps(data, indent=2) + "\n")
    if as_json:
        sys.stdout.write(json.dumps(data, indent=2) + "\n")
    else:
        sys.stdout.write(format_repeat_table(report))
