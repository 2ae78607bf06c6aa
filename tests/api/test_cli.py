"""``anomap user add|token`` and ``anomap serve``'s wiring: the token is printed once and works;
``anomap --help`` imports neither the web stack nor the database."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from fastapi.testclient import TestClient
from sqlalchemy import select
from typer.testing import CliRunner

from anomap.api.app import create_app
from anomap.catalog.db import open_catalog
from anomap.catalog.models import ApiToken
from anomap.catalog.users import token_hash
from anomap.cli.main import app


def test_user_add_and_token(tmp_path: Path) -> None:
    db = f"sqlite:///{tmp_path / 'c.db'}"
    runner = CliRunner()
    r = runner.invoke(app, ["user", "add", "root", "--role", "admin", "--db", db])
    assert r.exit_code == 0, r.output
    assert "admin on every site" in r.output
    r = runner.invoke(
        app,
        ["user", "add", "vic", "--role", "viewer", "--site", "s1", "--password-stdin", "--db", db],
        input="correct-horse\n",
    )
    assert r.exit_code == 0 and "with a password" in r.output
    r = runner.invoke(app, ["user", "token", "root", "--db", db])
    assert r.exit_code == 0, r.output
    token = r.output.splitlines()[0]
    assert token.startswith("anm_")
    with open_catalog(db) as c, c.sessions() as s:
        hashes = list(s.scalars(select(ApiToken.token_hash)))
    assert hashes == [token_hash(token)]
    with TestClient(create_app(db)) as client:
        me = client.get("/api/me", headers={"Authorization": f"Bearer {token}"}).json()
        assert me["name"] == "root" and me["is_admin"]
        login = client.post("/api/login", json={"name": "vic", "password": "correct-horse"})
        assert login.status_code == 200


def test_help_imports_no_web_stack() -> None:
    code = (
        "import sys\n"
        "from anomap.cli.main import app\n"
        "from typer.main import get_command\n"
        "get_command(app)\n"
        "heavy = [m for m in ('fastapi', 'uvicorn', 'sqlalchemy', 'argon2', 'starlette') if m in sys.modules]\n"
        "print(heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
