"""The catalog's migrations (alembic, package data under ``migrations/``), run from code:
``anomap catalog init`` and every open bring a database to the newest revision, so no
alembic.ini is needed. Concurrent openers serialise on the write lock (db.py)."""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine

MIGRATIONS = Path(__file__).with_name("migrations")
#: The execution option that marks a writer's connection (db.py: BEGIN IMMEDIATE on SQLite).
WRITE_OPTION = "anomap_write"


def writer(engine: Engine) -> Engine:
    """``engine`` for writing transactions (the same pool and events)."""
    return engine.execution_options(**{WRITE_OPTION: True})


def alembic_config(engine: Engine | None = None) -> Config:
    """An alembic Config over the package's migrations; ``engine``'s connection is used by
    env.py when given."""
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.attributes["engine"] = engine
    return cfg


def head_revision() -> str:
    """The newest revision of the package's migrations."""
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    assert head is not None
    return head


def current_revision(engine: Engine) -> str | None:
    """The revision the database is at (None: not a catalog yet)."""
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def upgrade(engine: Engine) -> None:
    """Bring the database to the newest revision (nothing when it is there: a read only).
    The migration runs in a writing transaction, so concurrent openers take turns and the
    later ones find it done."""
    if current_revision(engine) == head_revision():
        return
    command.upgrade(alembic_config(writer(engine)), "head")
