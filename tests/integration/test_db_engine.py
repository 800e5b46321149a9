"""Engine pragmas, immediate transactions and in-place migrations on real databases."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest
from alembic import command
from sqlalchemy import text
from sqlmodel import Session, SQLModel

from db.engine import (
    alembic_config,
    current_revision,
    head_revision,
    make_engine,
    migrate,
    schema_diff,
    sqlite_integrity_check,
    transaction,
    write_session,
)
from db.models import Operator
from tests.integration.pg_helpers import pg_server_fixture, pg_url_fixture  # noqa: F401

CLI = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"
ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def _pragmas(conn) -> dict:
    return {p: conn.exec_driver_sql(f"PRAGMA {p}").scalar()
            for p in ("busy_timeout", "journal_mode", "foreign_keys", "synchronous")}


def test_pragmas_on_every_connection(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path}/a.db")
    expected = {"busy_timeout": 5000, "journal_mode": "wal", "foreign_keys": 1, "synchronous": 2}
    conns = [engine.connect() for _ in range(3)]  # three distinct pooled connections
    try:
        assert [_pragmas(c) for c in conns] == [expected] * 3
    finally:
        for c in conns:
            c.close()
    seen = []
    t = threading.Thread(target=lambda: seen.append(_pragmas(engine.connect())))
    t.start()
    t.join()
    assert seen == [expected]
    engine.dispose()


def test_foreign_keys_are_enforced(tmp_path):
    from sqlalchemy.exc import IntegrityError

    from db.models import Proposal

    engine = make_engine(f"sqlite:///{tmp_path}/fk.db")
    migrate(engine)
    with pytest.raises(IntegrityError), Session(engine) as s:
        s.add(Proposal(capture_id=12345, rank=0, score=1, width=0.05, height=0.02, depth=0.02,
                       pose=[1, 0, 0, 0, 0, 0, 0]))
        s.commit()


def test_write_session_begins_immediate(tmp_path):
    """A write_session holds the write lock from BEGIN: a second writer waits, no BUSY."""
    engine = make_engine(f"sqlite:///{tmp_path}/imm.db")
    migrate(engine)
    statements = []

    from sqlalchemy import event

    @event.listens_for(engine, "before_cursor_execute")
    def _log(conn, cursor, statement, *a):
        statements.append(statement)

    with write_session(engine) as s, s.begin():
        s.exec(text("SELECT 1"))
    # BEGIN is issued by the begin hook via exec_driver_sql, so it is logged too
    assert "BEGIN IMMEDIATE" in statements

    # read-then-write increments from 4 threads: none lost, none failed
    with transaction(engine) as s:
        s.add(Operator(name="counter", role="operator", token_hash="0" * 64))
    errors = []

    def bump():
        for _ in range(10):
            try:
                with transaction(engine) as s:
                    op = s.query(Operator).filter_by(name="counter").one()
                    n = int(op.token_hash)
                    time.sleep(0.001)
                    op.token_hash = f"{n + 1:064d}"
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)

    threads = [threading.Thread(target=bump) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    with Session(engine) as s:
        assert int(s.query(Operator).filter_by(name="counter").one().token_hash) == 40
    engine.dispose()


def test_downgrade_upgrade_and_cli_upgrade_keeps_existing_rows(tmp_path):
    url = f"sqlite:///{tmp_path}/old.db"
    engine = make_engine(url)
    migrate(engine)
    with transaction(engine) as s:
        s.add(Operator(name="keep", role="admin", token_hash="a" * 64))
    cfg = alembic_config(engine)
    with engine.begin() as conn:  # simulate an old database: back to base then up again
        cfg.attributes["connection"] = conn
        command.downgrade(cfg, "base")
    assert current_revision(engine) is None
    migrate(engine)
    with transaction(engine) as s:
        s.add(Operator(name="keep", role="admin", token_hash="a" * 64))
    # the CLI upgrades an existing database in place and is idempotent
    env = {"SOFTGRASP_DATABASE_URL": url, "SOFTGRASP_DATA_DIR": str(tmp_path / "d"),
           "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-c", CLI, "db", "upgrade"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert f"{head_revision()} → {head_revision()}" in out.stdout
    with Session(engine) as s:
        assert [o.name for o in s.query(Operator).all()] == ["keep"]
    assert sqlite_integrity_check(engine) == "ok"
    engine.dispose()


def test_create_all_database_is_stamped_not_recreated(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path}/ca.db")
    import db.models  # noqa: F401

    SQLModel.metadata.create_all(engine)
    with transaction(engine) as s:
        s.add(Operator(name="pre", role="operator", token_hash="b" * 64))
    assert migrate(engine) == head_revision()
    with Session(engine) as s:
        assert s.query(Operator).count() == 1
    engine.dispose()


def test_foreign_tables_without_stamp_are_refused(tmp_path):
    from db.engine import DatabaseError

    engine = make_engine(f"sqlite:///{tmp_path}/other.db")
    with engine.begin() as conn:
        conn.exec_driver_sql("CREATE TABLE something_else (x INTEGER)")
    with pytest.raises(DatabaseError, match="no migration stamp"):
        migrate(engine)
    engine.dispose()


def test_concurrent_migrations_from_two_processes(tmp_path):
    url = f"sqlite:///{tmp_path}/race.db"
    code = "import sys; from db.engine import make_engine, migrate; print(migrate(make_engine(sys.argv[1])))"
    procs = [subprocess.Popen([sys.executable, "-c", code, url], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-500:] for o in outs]
    assert {o[0].strip() for o in outs} == {head_revision()}
    engine = make_engine(url)
    assert schema_diff(engine) == []
    engine.dispose()


@pytest.mark.postgres
def test_postgres_migrate_downgrade_upgrade(pg_url):
    engine = make_engine(pg_url)
    assert migrate(engine) == head_revision()
    assert schema_diff(engine) == []
    cfg = alembic_config(engine)
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.downgrade(cfg, "base")
    assert current_revision(engine) is None
    assert migrate(engine) == head_revision()
    assert schema_diff(engine) == []
    with transaction(engine) as s:  # write_session on PostgreSQL: a plain transaction
        s.add(Operator(name="pg", role="admin", token_hash="c" * 64))
    with Session(engine) as s:
        assert s.query(Operator).one().name == "pg"
    engine.dispose()


def test_db_write_boundary_rejects_bad_poses(tmp_path):
    """Even a direct ORM write (importer, scripts) cannot store a non-unit quaternion."""
    from collector.geometry import PoseError
    from db.models import Capture, Proposal

    engine = make_engine(f"sqlite:///{tmp_path}/poses.db")
    migrate(engine)
    with Session(engine) as s:
        cap = Capture(depth_blob="0" * 64, width=4, height=4, intrinsics={},
                      T_base_camera=[1, 0, 0, 0, 0, 0, 0])
        s.add(cap)
        s.commit()
        s.add(Proposal(capture_id=cap.id, rank=0, score=1, width=0.05, height=0.02, depth=0.02,
                       pose=[1, 0, 0, 0.5, 0, 0, 0]))
        with pytest.raises(PoseError) as exc:
            s.commit()
        assert exc.value.field == "proposal.pose"
        s.rollback()
        cap.object_pose = [float("nan")] * 7
        with pytest.raises(PoseError) as exc:
            s.commit()
        assert exc.value.field == "capture.object_pose"
        s.rollback()
        assert s.query(Proposal).count() == 0
    engine.dispose()
