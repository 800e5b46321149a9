"""A real PostgreSQL server for the storage tests, started in a temp dir on a free port.

Uses Debian's binaries (``/usr/lib/postgresql/<ver>/bin``: initdb, pg_ctl). As root, the
server runs as the ``postgres`` user (``runuser``), since PostgreSQL refuses to run as
root. It listens on 127.0.0.1 only, trust auth, and is stopped (and its directory
removed) at the end of the session. Each test gets a fresh schema (:func:`pg_url`).
Tests are skipped — with the reason — only when no PostgreSQL binaries exist.

Usage in a test module::

    from tests.integration.pg_helpers import pg_server_fixture, pg_url_fixture  # noqa: F401
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path

import pytest

PG_USER = "softgrasp"


def pg_bin_dir() -> Path | None:
    env = os.environ.get("SOFTGRASP_PG_BIN")
    candidates = [Path(env)] if env else []
    candidates.append(Path("/usr/lib/postgresql/15/bin"))
    candidates += sorted(Path("/usr/lib/postgresql").glob("*/bin"), reverse=True)
    for c in candidates:
        if (c / "initdb").is_file() and (c / "pg_ctl").is_file():
            return c
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class PostgresServer:
    bin_dir: Path
    root: Path
    port: int
    prefix: list[str]

    @property
    def data_dir(self) -> Path:
        return self.root / "data"

    def url(self, database: str = "postgres") -> str:
        return f"postgresql+psycopg2://{PG_USER}@127.0.0.1:{self.port}/{database}"

    def _run(self, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run(self.prefix + list(args), capture_output=True, text=True,
                              timeout=timeout, check=False)

    def start(self) -> None:
        init = self._run(str(self.bin_dir / "initdb"), "-D", str(self.data_dir), "-U", PG_USER,
                         "--auth=trust", "-E", "UTF8", "--no-sync", "--locale=C.UTF-8")
        if init.returncode != 0:
            raise RuntimeError(f"initdb failed: {init.stderr or init.stdout}")
        opts = (f"-p {self.port} -k {self.root} -c listen_addresses=127.0.0.1 "
                "-c fsync=off -c full_page_writes=off -c max_connections=100")
        start = self._run(str(self.bin_dir / "pg_ctl"), "-D", str(self.data_dir), "-o", opts,
                          "-l", str(self.root / "server.log"), "-w", "-t", "60", "start")
        if start.returncode != 0:
            log = (self.root / "server.log").read_text() if (self.root / "server.log").exists() \
                else ""
            raise RuntimeError(f"pg_ctl start failed: {start.stderr}\n{log[-2000:]}")

    def stop(self) -> None:
        self._run(str(self.bin_dir / "pg_ctl"), "-D", str(self.data_dir), "-m", "immediate",
                  "-w", "stop", timeout=30)
        shutil.rmtree(self.root, ignore_errors=True)

    def create_schema(self) -> str:
        """A new empty schema in the ``postgres`` database; returns a URL whose connections
        use it (``options=-csearch_path=<schema>``). Much cheaper than a database (no
        template copy), so every test can have its own."""
        import psycopg2

        name = f"t_{uuid.uuid4().hex[:12]}"
        conn = psycopg2.connect(host="127.0.0.1", port=self.port, user=PG_USER, dbname="postgres")
        try:
            conn.autocommit = True
            with conn.cursor() as cur:
                cur.execute(f'CREATE SCHEMA "{name}"')
        finally:
            conn.close()
        return f"{self.url('postgres')}?options=-csearch_path%3D{name}"

    def create_database(self) -> str:
        """A new empty database; returns its SQLAlchemy URL."""
        import psycopg2

        name = f"t_{uuid.uuid4().hex[:12]}"
        conn = psycopg2.connect(host="127.0.0.1", port=self.port, user=PG_USER, dbname="postgres")
        try:
            conn.autocommit = True
            with conn.cursor() as cur:
                cur.execute(f'CREATE DATABASE "{name}"')
        finally:
            conn.close()
        return self.url(name)


_lock = threading.Lock()
_server: PostgresServer | None = None


def start_postgres() -> PostgresServer:
    """The session's server (started on first use)."""
    global _server
    with _lock:
        if _server is not None:
            return _server
        bin_dir = pg_bin_dir()
        if bin_dir is None:
            pytest.skip("PostgreSQL server binaries not found (/usr/lib/postgresql/*/bin; "
                        "Debian package postgresql)")
        root = Path(tempfile.mkdtemp(prefix="softgrasp-pg-"))
        prefix: list[str] = []
        if os.geteuid() == 0:
            shutil.chown(root, user="postgres", group="postgres")
            os.chmod(root, 0o700)
            prefix = ["runuser", "-u", "postgres", "--"]
        server = PostgresServer(bin_dir=bin_dir, root=root, port=free_port(), prefix=prefix)
        server.start()
        _server = server
        return server


def stop_postgres() -> None:
    global _server
    with _lock:
        if _server is not None:
            _server.stop()
            _server = None


@pytest.fixture(scope="session", name="pg_server")
def pg_server_fixture():
    server = start_postgres()
    yield server
    stop_postgres()


@pytest.fixture(name="pg_url")
def pg_url_fixture(pg_server) -> str:
    """URL of a fresh, empty schema (its own namespace: tables, alembic_version) on the
    session's PostgreSQL server."""
    return pg_server.create_schema()
