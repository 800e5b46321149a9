"""The application context: settings + database engine + blob store, built once per process.

``build_context(settings)`` creates the data folders, opens the engine for
``settings.db_url`` (SQLite pragmas, see :mod:`db.engine`) and, unless ``migrate=False``,
brings the schema to the current migration head in place. Everything that reads or writes
data (REST routes, operator station, worker, CLI) goes through an :class:`AppContext`.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy.engine import Engine
from sqlmodel import Session

from app.config import Settings
from db.blobs import BlobStore
from db.engine import make_engine, read_session, transaction
from db.engine import migrate as migrate_engine


@dataclass
class AppContext:
    settings: Settings
    engine: Engine
    blobs: BlobStore
    cache: dict[str, Any] = field(default_factory=dict)  # per-process caches (e.g. objects)

    def session(self) -> Session:
        """A read session (``with ctx.session() as s:``); objects stay usable after commit."""
        return read_session(self.engine)

    @contextmanager
    def transaction(self) -> Iterator[Session]:
        """A write transaction (``BEGIN IMMEDIATE`` on SQLite, see :func:`db.engine.transaction`):
        commit on success, else roll back."""
        with transaction(self.engine) as session:
            yield session

    def close(self) -> None:
        self.engine.dispose()


def build_context(settings: Settings, migrate: bool = True) -> AppContext:
    """Folders, engine, blob store; with ``migrate`` the schema is upgraded to head first."""
    settings.ensure_dirs()
    engine = make_engine(settings.db_url)
    if migrate:
        migrate_engine(engine)
    return AppContext(settings=settings, engine=engine, blobs=BlobStore(settings.blob_dir))
