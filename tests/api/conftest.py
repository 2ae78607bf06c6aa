"""The API tests' fixtures: a catalog (SQLite, and PostgreSQL when ANOMAP_TEST_PG_URL is set:
tests/catalog/helpers.py's db_url) with two sites, users with roles on them and their tokens,
and the app over it."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from tests.catalog.helpers import alarm, db_url, defect, make_output

from anomap.api.app import create_app
from anomap.catalog.db import open_catalog
from anomap.catalog.ingest import add_output
from anomap.catalog.users import add_user, make_token

__all__ = ["db_url", "world"]


@dataclass
class World:
    """A catalog with sites ``a`` (2 inspections) and ``b`` (1), its users' tokens (name ->
    token): ``boss`` (admin of every site), ``ana`` (admin of a), ``ivo`` (inspector of a),
    ``vic`` (viewer of a), ``bea`` (inspector of b); ``vic`` also has password ``vic-secret-1``.
    """

    db: str
    store: Path
    root: Path
    tokens: dict[str, str]
    app: FastAPI
    client: TestClient

    def auth(self, name: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.tokens[name]}"}


USERS = (
    ("boss", "admin", None),
    ("ana", "admin", "a"),
    ("ivo", "inspector", "a"),
    ("vic", "viewer", "a"),
    ("bea", "inspector", "b"),
)


def build(db: str, root: Path) -> tuple[Path, dict[str, str]]:
    store = root / "store"
    inputs = root / "inputs"
    with open_catalog(db, store_dir=store) as catalog:
        a1 = make_output(inputs, "a1", [alarm(1, [0.0, 0.0, 1.0]), defect(2, [3.0, 1.0, 0.5])])
        a2 = make_output(
            inputs, "a2", [alarm(1, [0.05, 0.0, 1.0], 80.0), defect(2, [3.0, 1.0, 0.5])], day=7
        )
        b1 = make_output(inputs, "b1", [alarm(1, [10.0, 10.0, 1.0])], day=3)
        add_output(catalog, a1, site="a")
        add_output(catalog, a2, site="a")
        add_output(catalog, b1, site="b")
        tokens = {}
        for name, role, site in USERS:
            pw = "vic-secret-1" if name == "vic" else None
            add_user(catalog, name, role=role, site=site, password=pw)
            tokens[name] = make_token(catalog, name)[0]
    return store, tokens


@pytest.fixture
def world(db_url: str, tmp_path: Path) -> Iterator[World]:
    store, tokens = build(db_url, tmp_path)
    app = create_app(db_url, store)
    with TestClient(app) as client:
        yield World(db_url, store, tmp_path, tokens, app, client)
