"""``anomap catalog merge|split``: correct which findings are one asset (docs/catalog.md)."""

from __future__ import annotations

from typing import Annotated

import typer

from anomap.cli.catalog import DbOption, JsonOption, emit

UserOption = Annotated[str, typer.Option("--user", help="Who changes it (recorded).")]
CommentOption = Annotated[str, typer.Option("--comment", help="Why.")]


def merge(
    target: Annotated[str, typer.Argument(help="The asset that stays (A4).")],
    sources: Annotated[list[str], typer.Argument(help="The assets merged into it (A5 A6).")],
    user: UserOption,
    comment: CommentOption = "",
    db: DbOption = None,
    as_json: JsonOption = False,
) -> None:
    """Merge assets that are one place on the site; their findings move to TARGET."""
    from anomap.jobs.catalog import run_catalog_merge

    emit(run_catalog_merge(target, sources, user=user, comment=comment, db=db), as_json)


def split(
    source: Annotated[str, typer.Argument(help="The asset to split (A4).")],
    findings: Annotated[list[str], typer.Argument(help="Its findings that go (F12 F13).")],
    user: UserOption,
    comment: CommentOption = "",
    db: DbOption = None,
    as_json: JsonOption = False,
) -> None:
    """Move FINDINGS of SOURCE onto a new asset (they are another place)."""
    from anomap.jobs.catalog import run_catalog_split

    emit(run_catalog_split(source, findings, user=user, comment=comment, db=db), as_json)
