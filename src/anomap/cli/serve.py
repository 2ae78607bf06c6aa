"""``anomap serve``: the catalog's HTTP API (docs/api.md)."""

from __future__ import annotations

import sys
from typing import Annotated

import typer

from anomap.cli.catalog import DbOption


def serve(
    db: DbOption = None,
    host: Annotated[str, typer.Option("--host", help="Address to listen on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="TCP port.")] = 8000,
    workers: Annotated[int, typer.Option("--workers", help="Server processes.")] = 1,
) -> None:
    """Serve the catalog's API (OpenAPI docs at /docs) and deliver its webhooks."""
    from anomap.api.app import create_app
    from anomap.jobs.serve import run_serve

    def announce(line: str) -> None:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()

    result = run_serve(
        create_app,
        db,
        host=host,
        port=port,
        announce=announce,
        workers=workers,
        factory_path="anomap.api.app:app_from_env",
    )
    sys.stdout.write(result.text())
