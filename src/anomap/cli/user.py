"""``anomap user add|token``: the catalog API's users (docs/api.md)."""

from __future__ import annotations

import sys
from typing import Annotated

import typer

from anomap.cli.catalog import DbOption, JsonOption, emit

app = typer.Typer(help="The API's users: add one, make a token.", no_args_is_help=True)


@app.command("add")
def add(
    name: Annotated[str, typer.Argument(help="The user's name.")],
    role: Annotated[str, typer.Option("--role", help="viewer, inspector or admin.")],
    site: Annotated[
        str | None, typer.Option("--site", help="The site (none: admin of every site).")
    ] = None,
    password_stdin: Annotated[
        bool, typer.Option("--password-stdin", help="Read a password from the first stdin line.")
    ] = False,
    db: DbOption = None,
    as_json: JsonOption = False,
) -> None:
    """Make a user (or give one a role on another site); without a password it signs in by
    token only."""
    from anomap.jobs.user import run_user_add

    password = sys.stdin.readline().rstrip("\r\n") if password_stdin else None
    emit(run_user_add(name, role=role, site=site, password=password, db=db), as_json)


@app.command("token")
def token(
    name: Annotated[str, typer.Argument(help="The user's name.")],
    label: Annotated[str, typer.Option("--label", help="What the token is for.")] = "",
    expires_days: Annotated[
        float | None, typer.Option("--expires-days", help="Valid for this many days.")
    ] = None,
    db: DbOption = None,
    as_json: JsonOption = False,
) -> None:
    """Make an API token for the user and print it (this once; only its hash is kept)."""
    from anomap.jobs.user import run_user_token

    emit(run_user_token(name, label=label, expires_days=expires_days, db=db), as_json)
