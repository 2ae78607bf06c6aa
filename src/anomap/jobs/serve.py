"""``anomap serve``: the catalog's HTTP API under uvicorn, with the webhook delivery worker in
a thread beside it (docs/api.md).

    run_serve(create_app, "sqlite:///anomap.db", host="127.0.0.1", port=8000)   # until Ctrl-C

api/ sits above jobs/ (it may use them), so the job takes the app factory (api/app.py's
``create_app``; cli/serve.py passes it) instead of importing it. ``workers`` > 1: uvicorn's
worker processes, each building the app from ``factory_path`` (an import string of a
no-argument factory reading the database URL from ``$ANOMAP_SERVE_DB`` and the session key
from ``$ANOMAP_SERVE_SESSION_KEY``: api/app.py's ``app_from_env``). uvicorn runs on httptools
and uvloop when they are installed.
"""

from __future__ import annotations

import importlib.util
import os
import secrets
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from anomap.catalog.db import open_catalog, resolve_url
from anomap.errors import InputError

#: The environment variables the worker processes read the database URL and the session
#: cookies' signing key (hex, random per start: every worker accepts every worker's cookies)
#: from.
SERVE_DB_ENV = "ANOMAP_SERVE_DB"
SERVE_KEY_ENV = "ANOMAP_SERVE_SESSION_KEY"


@dataclass(frozen=True)
class ServeResult:
    url: str
    db: str

    def text(self) -> str:
        return f"stopped serving {self.db} at {self.url}\n"

    def to_json(self) -> dict[str, Any]:
        return {"url": self.url, "db": self.db}


def check_serve(host: str, port: int, workers: int = 1) -> None:
    if not 1 <= workers <= 64:
        msg = f"--workers {workers}: give 1-64 (one per core is plenty)"
        raise InputError(msg)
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
    workers: int = 1,
    factory_path: str | None = None,
) -> ServeResult:
    """Serve ``app_factory(db, webhooks=True)`` (the catalog at ``db``) on ``host:port``
    until stopped; ``workers`` > 1 (with ``factory_path``): that many processes."""
    import uvicorn  # the server: only this command needs it

    check_serve(host, port, workers)
    if workers > 1 and factory_path is None:
        msg = "--workers > 1 needs the app factory's import string"
        raise InputError(msg)
    display = resolve_url(db).render_as_string(hide_password=True)
    url = f"http://{host}:{port}"
    fast: dict[str, Any] = {
        "http": "httptools" if importlib.util.find_spec("httptools") else "auto",
        "loop": "uvloop" if importlib.util.find_spec("uvloop") else "auto",
    }
    if workers > 1:
        open_catalog(db).close()  # a bad --db fails here, once, not in every worker
        os.environ[SERVE_DB_ENV] = resolve_url(db).render_as_string(hide_password=False)
        os.environ[SERVE_KEY_ENV] = secrets.token_hex(32)
        app: Any = factory_path
        fast.update(factory=True, workers=workers)
    else:
        app = app_factory(db, webhooks=True)
    if announce is not None:
        each = f", {workers} worker processes" if workers > 1 else ""
        announce(f"serving {display} at {url}{each} (API docs: {url}/docs); Ctrl-C stops it")
    uvicorn.run(app, host=host, port=port, log_level=log_level, server_header=False, **fast)
    return ServeResult(url, display)
