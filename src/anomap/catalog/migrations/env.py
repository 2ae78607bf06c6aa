"""alembic's environment for the catalog: the engine comes from the caller (migrate.py)."""

from __future__ import annotations

from alembic import context
from sqlalchemy import text

from anomap.catalog.db import PG_LOCK_KEY
from anomap.catalog.models import Base

engine = context.config.attributes.get("engine")
if engine is None:  # pragma: no cover - only migrate.py runs this
    msg = "the catalog's migrations run through anomap.catalog.migrate"
    raise RuntimeError(msg)

with engine.connect() as connection:
    context.configure(
        connection=connection,
        target_metadata=Base.metadata,
        render_as_batch=connection.dialect.name == "sqlite",
        compare_type=True,
    )
    with context.begin_transaction():
        if connection.dialect.name == "postgresql":
            connection.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": PG_LOCK_KEY})
        context.run_migrations()
