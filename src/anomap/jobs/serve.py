"""``anomap serve``: the catalog's HTTP API under uvicorn, with the webhook delivery worker in
a thread beside it (docs/api.md).

    run_serve(create_app, "sqlite:///anomap.db", host="127.0.0.1", port=8000)   # until Ctrl-C

api/ sits above jobs/ (it may use them), so the job takes the app factory (api/app.py's
``create_app``; cli/serve.py passes it) instead of importing it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from anomap.catalog.db import resolve_url
from anomap.errors import InputError


@dataclass(frozen=True)
class ServeResult:
    url: str
    db: str

    def text(self) -> str:
        return f"stopped serving {self.db} at {self.url}\n"

    def to_json(self) -> dict[str, Any]:
        return {"url": self.url, "db": self.db}


def check_serve(host: str, port: int) -> None:
    if not 0 < port < 65536:
        msg = f"--port {port} is not a TCP port; give 1-65535"
        raise InputError(msg)
    if not host.strip():
        msg = "--host must not be empty; give 127.0.0.1 or an address of this machine"
        raise InputError(msg)


def run_serve(
    app_factory: Callable[..., Any],
    db: str | None = None,
    *,
    host: str = "127.0.0.1",
    port: int = 8000,
    announce: Callable[[str], None] | None = None,
    log_level: str = "info",
) -> ServeResult:
    """Serve ``app_factory(db, webhooks=True)`` (the catalog at ``db``) on ``host:port``
    until stopped."""
    import uvicorn  # the server: only this command needs it

    check_serve(host, port)
    display = resolve_url(db).render_as_string(hide_password=True)
    app = app_factory(db, webhooks=True)
    url = f"http://{host}:{port}"
    if announce is not None:
        announce(f"serving {display} at {url} (API docs: {url}/docs); Ctrl-C stops it")
    uvicorn.run(app, host=host, port=port, log_level=log_level, server_header=False)
    return ServeResult(url, display)
