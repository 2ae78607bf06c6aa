"""``anomap catalog list|show|export``: read the site catalog."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.catalog import DbOption, JsonOption, emit

SiteOption = Annotated[str | None, typer.Option("--site", help="Only this site.")]
StatusOption = Annotated[
    str | None,
    typer.Option("--status", help="new, acknowledged, in_work, resolved or false_alarm."),
]
KindOption = Annotated[str | None, typer.Option("--kind", help="alarm, defect or change.")]


def list_(
    what: Annotated[str, typer.Argument(help="sites, inspections or findings.")] = "findings",
    site: SiteOption = None,
    status: StatusOption = None,
    kind: KindOption = None,
    db: DbOption = None,
    as_json: JsonOption = False,
) -> None:
    """List the sites, inspections or findings (filtered by site, status and kind)."""
    from anomap.jobs.catalog import run_catalog_list

    emit(run_catalog_list(what, site=site, status=status, kind=kind, db=db), as_json)


def show(
    ident: Annotated[str, typer.Argument(help="F12 (finding), I3 (inspection) or S1 (site).")],
    db: DbOption = None,
) -> None:
    """Show one finding (observations, audit log), inspection (files) or site."""
    from anomap.jobs.catalog import run_catalog_show

    emit(run_catalog_show(ident, db=db), False)


def export(
    format: Annotated[str, typer.Option("--format", help="json or csv.")] = "json",
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write here (default: stdout).")
    ] = None,
    site: SiteOption = None,
    status: StatusOption = None,
    kind: KindOption = None,
    db: DbOption = None,
) -> None:
    """Export the inspections and their findings (as findings.json had them, with status)."""
    from anomap.cli.common import guard_output
    from anomap.jobs.catalog import run_catalog_export

    if out is not None:
        guard_output(out, inputs=[], folder=False, what="export")
    result = run_catalog_export(format=format, out=out, site=site, status=status, kind=kind, db=db)
    emit(result, False)
