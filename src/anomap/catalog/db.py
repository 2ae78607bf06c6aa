"""Opening a catalog: a database URL (or ``ANOMAP_DB``, or ``anomap.db`` in the working folder)
-> an engine with the schema at the newest migration, and the store folder beside it.

SQLite: WAL journal (readers never wait for the writer), foreign keys on, a busy timeout, and
every writing transaction (``Catalog.writes``) ``BEGIN IMMEDIATE``: a writer takes the lock at
its start, so two processes adding at once queue instead of failing on a lock upgrade; reading
transactions (``Catalog.sessions``) are plain deferred ones. PostgreSQL: ``postgresql+psycopg://``
(``postgresql://`` is read as that); adds are serialised by a transaction-level advisory lock.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, text
from sqlalchemy.engine import URL, make_url
from sqlalchemy.exc import ArgumentError, DBAPIError, NoSuchModuleError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

from anomap.catalog.migrate import WRITE_OPTION, upgrade, writer
from anomap.catalog.store import BlobStore
from anomap.errors import CatalogError

#: The environment variable naming the catalog's database URL.
DB_ENV = "ANOMAP_DB"
#: The environment variable naming the store folder (default: beside the database).
STORE_ENV = "ANOMAP_STORE"
DEFAULT_DB_FILE = "anomap.db"
#: How long a SQLite writer waits for another one (s).
SQLITE_BUSY_TIMEOUT_S = 60.0
#: The advisory lock every PostgreSQL add and migration takes (an arbitrary constant).
PG_LOCK_KEY = 0x616E6F6D  # "anom"


def resolve_url(url: str | None = None) -> URL:
    """The database URL: ``url``, else ``$ANOMAP_DB``, else ``sqlite:///anomap.db`` in the
    working folder. A plain path (no ``://``) is a SQLite file. Raises CatalogError for a URL
    that is not SQLite or PostgreSQL."""
    raw = url or os.environ.get(DB_ENV) or ""
    if not raw:
        raw = f"sqlite:///{Path.cwd() / DEFAULT_DB_FILE}"
    elif "://" not in raw:
        raw = f"sqlite:///{Path(raw).resolve()}"
    try:
        parsed = make_url(raw)
    except ArgumentError as err:
        msg = f"--db {raw!r} is not a database URL ({err}); give sqlite:///FILE or postgresql+psycopg://USER@HOST/DB"
        raise CatalogError(msg) from err
    backend, _, driver = parsed.drivername.partition("+")
    if backend == "postgresql" and driver in ("", "psycopg"):
        return parsed.set(drivername="postgresql+psycopg")
    if backend == "sqlite" and driver in ("", "pysqlite"):
        if not parsed.database or parsed.database == ":memory:":
            msg = f"--db {raw!r}: a catalog is a file; give sqlite:///FILE"
            raise CatalogError(msg)
        return parsed.set(drivername="sqlite")
    msg = (
        f"--db {parsed.render_as_string(hide_password=True)!r}: the catalog runs on SQLite "
        "(sqlite:///FILE) or PostgreSQL (postgresql+psycopg://USER@HOST/DB)"
    )
    raise CatalogError(msg)


def is_sqlite(url: URL) -> bool:
    return url.get_backend_name() == "sqlite"


def _sqlite_pragmas(dbapi_connection: Any, _record: Any) -> None:
    # the driver's own transaction handling off: BEGIN IMMEDIATE is ours (_sqlite_begin)
    dbapi_connection.isolation_level = None
    cursor = dbapi_connection.cursor()
    cursor.execute(f"PRAGMA busy_timeout = {int(SQLITE_BUSY_TIMEOUT_S * 1000)}")
    cursor.execute("PRAGMA journal_mode = WAL")
    cursor.execute("PRAGMA foreign_keys = ON")
    cursor.close()


def _sqlite_begin(conn: Any) -> None:
    immediate = conn.get_execution_options().get(WRITE_OPTION, False)
    conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")


def make_engine(url: URL) -> Engine:
    """An engine for ``url`` (from :func:`resolve_url`) with the settings of the module
    docstring; the SQLite file's folder must exist."""
    if is_sqlite(url):
        folder = Path(str(url.database)).resolve().parent
        if not folder.is_dir():
            msg = f"--db {url.render_as_string()}: folder {folder} does not exist; make it first"
            raise CatalogError(msg)
        engine = create_engine(url, connect_args={"timeout": SQLITE_BUSY_TIMEOUT_S})
        event.listen(engine, "connect", _sqlite_pragmas)
        event.listen(engine, "begin", _sqlite_begin)
        return engine
    try:
        return create_engine(url, pool_pre_ping=True, connect_args={"connect_timeout": 10})
    except NoSuchModuleError as err:  # pragma: no cover - psycopg is a dependency
        msg = f"--db {url.render_as_string()}: no driver for it ({err})"
        raise CatalogError(msg) from err


def lock_for_writing(session: Session) -> None:
    """Serialise writers (a session of ``Catalog.writes``): on PostgreSQL a transaction-level
    advisory lock (released at commit or rollback); on SQLite the transaction's BEGIN
    IMMEDIATE, taken here at the latest, holds the write lock."""
    session.connection()  # begins the transaction
    if session.get_bind().dialect.name == "postgresql":
        session.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": PG_LOCK_KEY})


def default_store_dir(url: URL) -> Path:
    """``$ANOMAP_STORE``, else ``<database file>.store`` beside a SQLite file, else
    ``anomap.store`` in the working folder (PostgreSQL)."""
    env = os.environ.get(STORE_ENV)
    if env:
        return Path(env).resolve()
    if is_sqlite(url):
        db = Path(str(url.database)).resolve()
        return db.with_name(db.name + ".store")
    return Path.cwd() / "anomap.store"


@dataclass
class Catalog:
    """An open catalog: its URL, engine, session factories (``sessions`` to read, ``writes``
    to write) and store. Use with ``with`` (or call :meth:`close`): the engine's connections
    are closed at the end."""

    url: URL
    engine: Engine
    sessions: sessionmaker[Session]
    writes: sessionmaker[Session]
    store: BlobStore

    @property
    def display_url(self) -> str:
        """The URL with its password hidden (for messages and printing)."""
        return self.url.render_as_string(hide_password=True)

    def close(self) -> None:
        self.engine.dispose()

    def __enter__(self) -> Catalog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def unreachable(url: URL, err: Exception) -> CatalogError:
    """The one-line error for a database that cannot be reached or opened."""
    reason = " ".join(str(getattr(err, "orig", None) or err).split())[:200]
    msg = (
        f"cannot open the catalog {url.render_as_string(hide_password=True)} ({reason}); "
        "check the URL, that the server runs and that you may connect"
    )
    return CatalogError(msg)


def open_catalog(
    url: str | None = None, *, store_dir: Path | None = None, create: bool = True
) -> Catalog:
    """Open (and, with ``create``, make) the catalog at ``url`` (:func:`resolve_url`) and bring
    its schema to the newest migration. ``create=False`` refuses a SQLite file that does not
    exist yet (``anomap catalog init`` makes it). Raises CatalogError when the database cannot
    be reached."""
    resolved = resolve_url(url)
    if not create and is_sqlite(resolved) and not Path(str(resolved.database)).is_file():
        msg = f"no catalog at {resolved.database}; make it with `anomap catalog init --db ...`"
        raise CatalogError(msg)
    engine = make_engine(resolved)
    try:
        upgrade(engine)
    except (OperationalError, DBAPIError) as err:
        engine.dispose()
        raise unreachable(resolved, err) from err
    except BaseException:
        engine.dispose()
        raise
    store = BlobStore(store_dir if store_dir is not None else default_store_dir(resolved))
    return Catalog(
        resolved,
        engine,
        sessionmaker(engine, expire_on_commit=False),
        sessionmaker(writer(engine), expire_on_commit=False),
        store,
    )
