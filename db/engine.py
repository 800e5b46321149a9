"""Database engine, connection pragmas, sessions and migrations.

SQLite (the default, ``sqlite:///<data>/softgrasp.db``) gets on **every** connection::

    PRAGMA busy_timeout = 5000      -- wait up to 5 s for a lock instead of failing
    PRAGMA journal_mode = WAL       -- readers never block the writer
    PRAGMA foreign_keys = ON        -- FKs enforced
    PRAGMA synchronous  = FULL      -- a committed label survives power loss (WAL+NORMAL may not)

The driver's own implicit transaction handling is switched off and SQLAlchemy emits
``BEGIN`` itself, so :func:`write_session` can emit ``BEGIN IMMEDIATE``: the write lock
is taken at the start of a read-then-write transaction, which ``busy_timeout`` can wait
for (a deferred transaction that upgrades to a writer can fail with
SQLITE_BUSY_SNAPSHOT, which no timeout waits out).

PostgreSQL (``postgresql://...``, psycopg2) runs the same code: ``write_session`` is a
plain READ COMMITTED transaction there and the services take row locks
(``SELECT ... FOR UPDATE``, a no-op on SQLite) where a write depends on a read.

Migrations live in ``db/migrations`` (Alembic, ``render_as_batch`` on SQLite) and ship
inside the package; :func:`migrate` brings any database to the head revision in place.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import threading
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import event, inspect, text
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.pool import StaticPool
from sqlmodel import Session, SQLModel, create_engine

MIGRATIONS_DIR = Path(__file__).resolve().parent / "migrations"
SQLITE_PRAGMAS = (
    ("busy_timeout", "5000"),
    ("journal_mode", "WAL"),
    ("foreign_keys", "ON"),
    ("synchronous", "FULL"),
)
IMMEDIATE_OPTION = "softgrasp_immediate"
PG_MIGRATE_LOCK = 0x50F7_6A5F  # pg_advisory_lock key for concurrent migrations


class DatabaseError(RuntimeError):
    """The database cannot be opened or brought to the current schema (message says why)."""


def is_sqlite(engine: Engine) -> bool:
    return engine.dialect.name == "sqlite"


def sqlite_path(engine: Engine) -> Path | None:
    """The database file of a file-backed SQLite engine, else None."""
    if not is_sqlite(engine):
        return None
    database = engine.url.database
    if not database or database == ":memory:" or database.startswith("file:"):
        return None
    return Path(database)


def _install_sqlite_hooks(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn, _record) -> None:  # pragma: no cover - trivial
        dbapi_conn.isolation_level = None  # SQLAlchemy emits BEGIN itself (below)
        cur = dbapi_conn.cursor()
        try:
            for name, value in SQLITE_PRAGMAS:
                if name == "journal_mode" and engine.url.database in (None, "", ":memory:"):
                    continue  # in-memory databases have no WAL
                cur.execute(f"PRAGMA {name} = {value}")
        finally:
            cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn) -> None:
        immediate = conn.get_execution_options().get(IMMEDIATE_OPTION, False)
        conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")


def make_engine(url: str, *, echo: bool = False, **kwargs) -> Engine:
    """An engine for ``url`` with the softgrasp connection settings.

    SQLite: pragmas above on every connection, ``check_same_thread=False`` (the web app
    uses a thread pool), parent folder created. In-memory SQLite uses one shared
    connection (``StaticPool``). Other URLs: ``pool_pre_ping`` so a restarted server is
    survived.
    """
    try:
        parsed = make_url(url)
    except Exception as exc:  # noqa: BLE001 - sqlalchemy raises several types
        raise DatabaseError(f"database URL {url!r} is not valid: {exc}") from None
    if parsed.get_backend_name() == "sqlite":
        connect_args = dict(kwargs.pop("connect_args", {}))
        connect_args.setdefault("check_same_thread", False)
        connect_args.setdefault("timeout", 5.0)
        if parsed.database in (None, "", ":memory:"):
            kwargs.setdefault("poolclass", StaticPool)
        else:
            Path(parsed.database).expanduser().parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(parsed, echo=echo, connect_args=connect_args, **kwargs)
        _install_sqlite_hooks(engine)
        return engine
    kwargs.setdefault("pool_pre_ping", True)
    return create_engine(parsed, echo=echo, **kwargs)


def read_session(engine: Engine) -> Session:
    """A session for reads and simple writes (deferred ``BEGIN``); objects stay loaded after commit."""
    return Session(engine, expire_on_commit=False)


def write_session(engine: Engine) -> Session:
    """A session whose transactions start with ``BEGIN IMMEDIATE`` on SQLite.

    Use it for every write that depends on a read (check then insert/update). On other
    databases it is an ordinary transaction; lock rows with ``.with_for_update()``.
    """
    if is_sqlite(engine):
        return Session(engine.execution_options(**{IMMEDIATE_OPTION: True}),
                       expire_on_commit=False)
    return Session(engine, expire_on_commit=False)


_writer_locks: dict[str, threading.Lock] = {}
_writer_locks_guard = threading.Lock()
WRITER_LOCK_TIMEOUT_S = 30.0


class DatabaseBusy(RuntimeError):
    """No write slot within the timeout (the database is overloaded); retry later."""


def _writer_lock(engine: Engine) -> threading.Lock:
    key = engine.url.render_as_string(hide_password=False)
    with _writer_locks_guard:
        return _writer_locks.setdefault(key, threading.Lock())


@contextlib.contextmanager
def transaction(engine: Engine, immediate: bool = True) -> Iterator[Session]:
    """``with transaction(engine) as s:`` — commit on success, roll back on any exception.

    On SQLite, immediate transactions of one process also queue on a per-database
    in-process lock before ``BEGIN IMMEDIATE``: threads then wait their turn instead of
    polling SQLite's busy handler, which under many concurrent writers can starve one past
    ``busy_timeout`` ("database is locked"). Other processes (the worker) still wait via
    ``busy_timeout``.
    """
    lock = _writer_lock(engine) if immediate and is_sqlite(engine) else None
    if lock is not None and not lock.acquire(timeout=WRITER_LOCK_TIMEOUT_S):
        raise DatabaseBusy(f"database: no write slot within {WRITER_LOCK_TIMEOUT_S:g} s")
    try:
        session = write_session(engine) if immediate else read_session(engine)
        try:
            with session.begin():
                yield session
        finally:
            session.close()
    finally:
        if lock is not None:
            lock.release()


# --------------------------------------------------------------------------- migrations


def alembic_config(engine: Engine | None = None):
    """An Alembic ``Config`` pointing at the packaged migrations (no alembic.ini needed)."""
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    if engine is not None:
        cfg.set_main_option("sqlalchemy.url", engine.url.render_as_string(hide_password=False)
                            .replace("%", "%%"))
    return cfg


def head_revision() -> str:
    from alembic.script import ScriptDirectory

    heads = ScriptDirectory.from_config(alembic_config()).get_heads()
    if len(heads) != 1:
        raise DatabaseError(f"migrations have {len(heads)} heads, expected 1: {heads}")
    return heads[0]


def current_revision(engine: Engine) -> str | None:
    """The revision stamped in the database (None for an empty / unmanaged one)."""
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def schema_diff(engine: Engine) -> list:
    """Differences between the live schema and :mod:`db.models` (empty = in sync)."""
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    import db.models  # noqa: F401 - registers the tables

    with engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        return list(compare_metadata(ctx, SQLModel.metadata))


@contextlib.contextmanager
def _migration_lock(engine: Engine) -> Iterator[None]:
    """Serialise concurrent :func:`migrate` calls (``serve`` and ``worker`` start together)."""
    path = sqlite_path(engine)
    if path is not None:
        lock_path = path.with_name(path.name + ".migrate.lock")
        fd = os.open(lock_path, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
    elif engine.dialect.name == "postgresql":
        with engine.connect() as conn:
            conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": PG_MIGRATE_LOCK})
            conn.commit()
            try:
                yield
            finally:
                conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": PG_MIGRATE_LOCK})
                conn.commit()
    else:
        yield


def migrate(engine: Engine, revision: str = "head") -> str:
    """Bring the database to ``revision`` (default head) in place; returns the revision.

    A database whose tables were made by ``SQLModel.metadata.create_all`` (no Alembic
    stamp) and match the models is stamped at head instead of being re-created; one that
    holds tables but neither a stamp nor the current schema raises :class:`DatabaseError`.
    """
    from alembic import command

    import db.models  # noqa: F401

    with _migration_lock(engine):
        cfg = alembic_config(engine)
        with engine.begin() as conn:
            cfg.attributes["connection"] = conn
            current = _current(conn)
            tables = set(inspect(conn).get_table_names()) - {"alembic_version"}
            if current is None and tables:
                known = set(SQLModel.metadata.tables)
                if known <= tables:
                    command.stamp(cfg, "head")
                else:
                    raise DatabaseError(
                        f"database {engine.url.render_as_string()} holds tables "
                        f"{sorted(tables)} but no migration stamp; refusing to touch it"
                    )
            else:
                command.upgrade(cfg, revision)
        return current_revision(engine) or ""


def _current(conn) -> str | None:
    from alembic.runtime.migration import MigrationContext

    return MigrationContext.configure(conn).get_current_revision()


def sqlite_integrity_check(engine: Engine) -> str:
    """``PRAGMA integrity_check`` result (``"ok"`` when healthy); ``"n/a"`` on other databases."""
    if not is_sqlite(engine):
        return "n/a"
    with engine.connect() as conn:
        rows = conn.exec_driver_sql("PRAGMA integrity_check").fetchall()
    return "; ".join(str(r[0]) for r in rows)
