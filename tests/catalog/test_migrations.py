"""The migration's schema is the models' metadata, on both databases."""

from __future__ import annotations

from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext

from anomap.catalog.db import Catalog, open_catalog
from anomap.catalog.migrate import current_revision, head_revision
from anomap.catalog.models import Base


def test_migrated_schema_equals_the_models(catalog: Catalog) -> None:
    with catalog.engine.connect() as conn:
        context = MigrationContext.configure(conn, opts={"compare_type": True})
        assert compare_metadata(context, Base.metadata) == []
    assert current_revision(catalog.engine) == head_revision()


def test_opening_again_migrates_nothing(db_url: str, tmp_path: Path) -> None:
    for _ in range(2):
        with open_catalog(db_url, store_dir=tmp_path / "s") as c:
            assert current_revision(c.engine) == head_revision() == "0001"
