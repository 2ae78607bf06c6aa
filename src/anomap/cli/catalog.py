"""``anomap catalog init|add|verify``: the site catalog (docs/catalog.md); list/show/export are
cli/catalog_query.py, status is cli/catalog_status.py."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from anomap.cli.common import finite_float

app = typer.Typer(
    help="The site catalog: every inspection of every site in one database.",
    no_args_is_help=True,
)

DbOption = Annotated[
    str | None,
    typer.Option(
        "--db",
        help="Database URL: sqlite:///FILE or postgresql+psycopg://USER@HOST/DB "
        "(default $ANOMAP_DB, else anomap.db here).",
    ),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print the result as JSON.")]


def emit(result: object, as_json: bool) -> None:
    """Print a job's result: its text, or its JSON with ``--json``."""
    from anomap.jobs.catalog import dumps

    sys.stdout.write(dumps(result) if as_json else result.text())  # type: ignore[attr-defined]


@app.command("init")
def init(db: DbOption = None, as_json: JsonOption = False) -> None:
    """Make the catalog (or bring it to the newest schema)."""
    from anomap.jobs.catalog import run_catalog_init

    emit(run_catalog_init(db), as_json)


@app.command("add")
def add(
    out: Annotated[Path, typer.Argument(help="An `anomap inspect` output folder.")],
    site: Annotated[str | None, typer.Option("--site", help="The site's name.")] = None,
    tolerance_m: Annotated[
        float,
        typer.Option(
            "--tolerance-m",
            help="A finding within this of an earlier one of the site is that one (m).",
            parser=finite_float,
        ),
    ] = 0.25,
    db: DbOption = None,
    as_json: JsonOption = False,
) -> None:
    """Add an inspect output folder: its files into the store, its findings linked to the
    site's earlier ones. Adding the same folder twice changes nothing."""
    from anomap.jobs.catalog import run_catalog_add

    emit(run_catalog_add(out, site=site, db=db, tolerance_m=tolerance_m), as_json)


@app.command("verify")
def verify(db: DbOption = None, as_json: JsonOption = False) -> None:
    """Re-hash every file of the store; exit 3 naming each one that is missing or damaged."""
    from anomap.jobs.catalog import run_catalog_verify

    emit(run_catalog_verify(db=db), as_json)
