"""``anomap catalog status FINDING STATUS --user NAME``: move a finding through its lifecycle."""

from __future__ import annotations

from typing import Annotated

import typer

from anomap.cli.catalog import DbOption, JsonOption, emit


def status(
    finding: Annotated[str, typer.Argument(help="The finding's ID (F12 or 12).")],
    to: Annotated[
        str,
        typer.Argument(help="acknowledged, in_work, resolved or false_alarm (or back)."),
    ],
    user: Annotated[str, typer.Option("--user", help="Who changes it (the audit log's).")],
    comment: Annotated[str, typer.Option("--comment", help="Why.")] = "",
    version: Annotated[
        int | None,
        typer.Option("--version", help="Refuse unless the finding is at this version."),
    ] = None,
    db: DbOption = None,
    as_json: JsonOption = False,
) -> None:
    """new -> acknowledged -> in_work -> resolved | false_alarm; an illegal step is refused."""
    from anomap.jobs.catalog import run_catalog_status

    result = run_catalog_status(
        finding, to, user=user, comment=comment, expected_version=version, db=db
    )
    emit(result, as_json)
