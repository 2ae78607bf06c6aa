"""The catalog tests' fixtures: every test runs on SQLite and on PostgreSQL (when set)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from tests.catalog.helpers import db_url

from anomap.catalog.db import Catalog, open_catalog

__all__ = ["catalog", "db_url"]


@pytest.fixture
def catalog(db_url: str, tmp_path: Path) -> Iterator[Catalog]:
    """An open, empty catalog with its store in ``tmp_path/store``."""
    with open_catalog(db_url, store_dir=tmp_path / "store") as c:
        yield c
