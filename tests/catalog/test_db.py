"""Database URLs, SQLite's settings and an unreachable server."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import text

from anomap.catalog.db import Catalog, default_store_dir, open_catalog, resolve_url
from anomap.errors import CatalogError


def test_urls(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("ANOMAP_DB", raising=False)
    assert resolve_url().database == str(tmp_path / "anomap.db")
    assert resolve_url("x/c.db").database == str(tmp_path / "x" / "c.db")
    monkeypatch.setenv("ANOMAP_DB", "postgresql://u@h/db")
    assert resolve_url().drivername == "postgresql+psycopg"
    assert resolve_url("sqlite:///a.db").database == "a.db"
    monkeypatch.delenv("ANOMAP_STORE", raising=False)
    assert default_store_dir(resolve_url("sqlite:////srv/c.db")) == Path("/srv/c.db.store")
    for bad in ("mysql://u@h/db", "sqlite://", "sqlite:///:memory:", "::://"):
        with pytest.raises(CatalogError, match="--db"):
            resolve_url(bad)


def test_sqlite_runs_in_wal_with_foreign_keys(tmp_path: Path) -> None:
    with open_catalog(f"sqlite:///{tmp_path / 'c.db'}") as c, c.engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
        assert int(conn.execute(text("PRAGMA busy_timeout")).scalar() or 0) > 0
    assert c.store.root == tmp_path / "c.db.store"


def test_foreign_keys_are_enforced(catalog: Catalog) -> None:
    from sqlalchemy.exc import IntegrityError

    from anomap.catalog.models import InspectionFile

    with pytest.raises(IntegrityError), catalog.sessions.begin() as s:
        s.add(InspectionFile(inspection_id=999, path="x", sha256="0" * 64))


def test_an_unreachable_server_is_one_clear_error() -> None:
    with pytest.raises(CatalogError, match="cannot open the catalog"):
        open_catalog("postgresql+psycopg://nobody@127.0.0.1:1/nothing")


def test_a_missing_catalog_is_not_made_by_reading(tmp_path: Path) -> None:
    with pytest.raises(CatalogError, match="catalog init"):
        open_catalog(f"sqlite:///{tmp_path / 'c.db'}", create=False)
    assert not (tmp_path / "c.db").exists()


def test_readers_do_not_wait_for_a_writer(catalog: Catalog) -> None:
    from sqlalchemy import select

    from anomap.catalog.db import lock_for_writing
    from anomap.catalog.models import Site

    with catalog.writes.begin() as w:
        lock_for_writing(w)
        w.add(Site(name="being-written"))
        w.flush()
        with catalog.sessions() as r:
            assert list(r.scalars(select(Site.name))) == []  # not committed yet, not blocked
    with catalog.sessions() as r:
        assert list(r.scalars(select(Site.name))) == ["being-written"]
