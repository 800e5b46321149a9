"""UTC-aware timestamps through SQLite (which stores no time zone)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone

from sqlalchemy import Column, Integer, MetaData, Table, insert, select

from db.engine import make_engine
from db.types import UTCDateTime, as_utc


def _table():
    md = MetaData()
    t = Table("t", md, Column("id", Integer, primary_key=True), Column("ts", UTCDateTime()))
    return md, t


def test_sqlite_returns_aware_utc():
    engine = make_engine("sqlite://")
    md, t = _table()
    md.create_all(engine)
    cet = timezone(timedelta(hours=1))
    values = [datetime(2026, 1, 2, 3, 4, 5, 678901, tzinfo=UTC),
              datetime(2026, 1, 2, 4, 4, 5, tzinfo=cet),  # same instant + 0.678901 s
              datetime(2026, 1, 2, 3, 4, 5)]  # naive = UTC
    with engine.begin() as conn:
        for v in values:
            conn.execute(insert(t).values(ts=v))
        back = [r[0] for r in conn.execute(select(t.c.ts).order_by(t.c.id))]
    assert all(b.tzinfo == UTC for b in back)
    assert back[0] == values[0]
    assert back[1] == datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)
    assert back[2] == datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)
    # stored text sorts by time (always UTC, no offset)
    with engine.begin() as conn:
        raw = [r[0] for r in conn.exec_driver_sql("SELECT ts FROM t ORDER BY ts")]
    assert raw[0].startswith("2026-01-02 03:04:05")


def test_model_defaults_are_aware():
    from db.models import GraspPair, Operator

    op = Operator(name="a", token_hash="0" * 64)
    assert op.created_at.tzinfo == UTC
    assert GraspPair(uid="u", capture_id=1, proposal_id=1, rigid_pose=[], soft_pose=[]
                     ).deleted_at is None


def test_as_utc():
    assert as_utc(datetime(2026, 1, 1)).tzinfo == UTC
    eastern = timezone(timedelta(hours=-5))
    assert as_utc(datetime(2026, 1, 1, tzinfo=eastern)).hour == 5
