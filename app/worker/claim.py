"""Job-table operations of the training worker: claim, heartbeat, progress, finish, reap.

Semantics (after Rails' Solid Queue)
------------------------------------
* **Claim** is atomic: two workers never take the same job.
  - SQLite: one statement, ``UPDATE trainingjob SET state='running', ... WHERE id =
    (SELECT id ... WHERE state='queued' ... ORDER BY id LIMIT 1) AND state='queued'
    RETURNING id``. SQLite runs a write statement under the database write lock, so the
    sub-select and the update see the same snapshot and a second worker finds no row.
  - PostgreSQL: the sub-select carries ``FOR UPDATE SKIP LOCKED`` so concurrent workers
    skip a row another transaction is claiming; the claim transaction also takes
    ``pg_advisory_xact_lock`` so the "one exclusive job at a time" check below cannot race.
* **Exclusive kinds** (``retrain``): such a job is only claimed while no job of the same
  kind is running, so a second retrain waits in the queue instead of running in parallel
  (set ``parallel=True`` to lift this).
* **Heartbeat**: the running worker updates ``heartbeat_at`` every few seconds.
* **Reaping**: a ``running`` job whose worker is gone — same host and its pid no longer
  exists, or its heartbeat is older than ``stale_after_s`` — is marked ``failed`` with a
  message. It is *not* re-queued: the job may be what killed the worker.
* Timestamps are UTC; SQLite returns them naive, :func:`as_utc` restores the zone.
"""

from __future__ import annotations

import os
import socket
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import and_, bindparam, exists, func, select, text, update
from sqlalchemy.engine import Engine

from db.models import TrainingJob

JOBS = TrainingJob.__table__
EXCLUSIVE_KINDS: frozenset[str] = frozenset({"retrain"})
TERMINAL_STATES: frozenset[str] = frozenset({"succeeded", "failed", "cancelled"})
_PG_CLAIM_LOCK = 815_002_317  # arbitrary advisory-lock key for job claims


def _begin(engine: Engine):
    """A write transaction: ``BEGIN IMMEDIATE`` on SQLite (see :mod:`db.engine`)."""
    from db.engine import IMMEDIATE_OPTION, is_sqlite

    if is_sqlite(engine):
        return engine.execution_options(**{IMMEDIATE_OPTION: True}).begin()
    return engine.begin()


def utcnow() -> datetime:
    return datetime.now(UTC)


def as_utc(dt: datetime | None) -> datetime | None:
    """A naive datetime (SQLite) is UTC by convention; return it zone-aware."""
    if dt is None:
        return None
    return dt if dt.tzinfo is not None else dt.replace(tzinfo=UTC)


def make_worker_id(pid: int | None = None) -> str:
    """``"<hostname>:<pid>"`` — identifies the worker that holds a job."""
    return f"{socket.gethostname()}:{pid if pid is not None else os.getpid()}"


def pid_alive(pid: int) -> bool:
    """True when a process with this pid exists on this host (zombies count as gone)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
        return state != "Z"
    except (OSError, IndexError):
        return True


def claim_next_job(
    engine: Engine,
    worker_id: str,
    kinds: list[str] | tuple[str, ...],
    *,
    pid: int | None = None,
    parallel: bool = False,
) -> int | None:
    """Atomically move the oldest queued job of one of ``kinds`` to ``running``; its id or None."""
    kinds = list(kinds)
    if not kinds:
        return None
    now = utcnow()
    pid = os.getpid() if pid is None else pid
    is_pg = engine.dialect.name == "postgresql"

    cand = JOBS.alias("cand")
    other = JOBS.alias("other")
    conds = [cand.c.state == "queued", cand.c.kind.in_(kinds)]
    if not parallel:
        busy = (
            exists()
            .where(and_(other.c.state == "running", other.c.kind == cand.c.kind))
            .correlate(cand)
        )
        conds.append(~(cand.c.kind.in_(sorted(EXCLUSIVE_KINDS)) & busy))
    inner = select(cand.c.id).where(*conds).order_by(cand.c.id).limit(1).correlate(None)
    if is_pg:
        inner = inner.with_for_update(skip_locked=True, of=cand)
    stmt = (
        update(JOBS)
        .where(JOBS.c.id == inner.scalar_subquery(), JOBS.c.state == "queued")
        .values(
            state="running",
            worker_id=worker_id,
            pid=pid,
            heartbeat_at=now,
            started_at=now,
            message="running",
        )
        .returning(JOBS.c.id)
    )
    with _begin(engine) as conn:
        if is_pg:
            conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_CLAIM_LOCK})
        row = conn.execute(stmt).first()
    return int(row[0]) if row else None


def heartbeat(engine: Engine, job_id: int, worker_id: str) -> bool:
    """Refresh the heartbeat; returns the job's ``cancel_requested`` flag."""
    with _begin(engine) as conn:
        conn.execute(
            update(JOBS)
            .where(JOBS.c.id == job_id, JOBS.c.worker_id == worker_id, JOBS.c.state == "running")
            .values(heartbeat_at=utcnow())
        )
        flag = conn.execute(select(JOBS.c.cancel_requested).where(JOBS.c.id == job_id)).scalar()
    return bool(flag)


def cancel_requested(engine: Engine, job_id: int) -> bool:
    with engine.connect() as conn:
        return bool(
            conn.execute(select(JOBS.c.cancel_requested).where(JOBS.c.id == job_id)).scalar()
        )


def write_progress(
    engine: Engine,
    job_id: int,
    worker_id: str,
    progress: dict[str, Any],
    loss_history: list[dict[str, Any]] | None = None,
    message: str | None = None,
) -> None:
    """Store the latest progress dict (and the loss history when given); refreshes heartbeat."""
    values: dict[str, Any] = {"progress": progress, "heartbeat_at": utcnow()}
    if loss_history is not None:
        values["loss_history"] = loss_history
    if message is not None:
        values["message"] = message[:2000]
    with _begin(engine) as conn:
        conn.execute(
            update(JOBS)
            .where(JOBS.c.id == job_id, JOBS.c.worker_id == worker_id, JOBS.c.state == "running")
            .values(**values)
        )


def finish_job(
    engine: Engine,
    job_id: int,
    worker_id: str,
    state: str,
    message: str,
    *,
    result_model_id: int | None = None,
    progress: dict[str, Any] | None = None,
    loss_history: list[dict[str, Any]] | None = None,
) -> bool:
    """Move a job this worker holds to a terminal state; False if it no longer holds it."""
    if state not in TERMINAL_STATES:
        raise ValueError(f"state: {state!r} is not one of {sorted(TERMINAL_STATES)}")
    values: dict[str, Any] = {
        "state": state,
        "message": message[:2000],
        "finished_at": utcnow(),
        "heartbeat_at": utcnow(),
    }
    if result_model_id is not None:
        values["result_model_id"] = result_model_id
    if progress is not None:
        values["progress"] = progress
    if loss_history is not None:
        values["loss_history"] = loss_history
    with _begin(engine) as conn:
        res = conn.execute(
            update(JOBS)
            .where(JOBS.c.id == job_id, JOBS.c.worker_id == worker_id, JOBS.c.state == "running")
            .values(**values)
        )
    return res.rowcount == 1


def request_cancel(engine: Engine, job_id: int) -> str | None:
    """Cancel a job: a queued one becomes ``cancelled`` at once, a running one gets the flag
    (its worker stops within one epoch). Returns the state after the call, None if unknown."""
    now = utcnow()
    with _begin(engine) as conn:
        conn.execute(
            update(JOBS)
            .where(JOBS.c.id == job_id, JOBS.c.state == "queued")
            .values(state="cancelled", cancel_requested=True, finished_at=now,
                    message="cancelled before it started")
        )
        conn.execute(
            update(JOBS)
            .where(JOBS.c.id == job_id, JOBS.c.state == "running")
            .values(cancel_requested=True, message="cancel requested")
        )
        state = conn.execute(select(JOBS.c.state).where(JOBS.c.id == job_id)).scalar()
    return state


def reap_stale_jobs(
    engine: Engine,
    *,
    stale_after_s: float = 30.0,
    hostname: str | None = None,
    own_worker_id: str | None = None,
) -> list[int]:
    """Mark ``running`` jobs whose worker is gone as ``failed``; returns their ids.

    Gone = (worker on this host and its pid does not exist) or (heartbeat older than
    ``stale_after_s``). A job held by ``own_worker_id`` is never reaped.
    """
    hostname = hostname or socket.gethostname()
    now = utcnow()
    with engine.connect() as conn:
        rows = conn.execute(
            select(JOBS.c.id, JOBS.c.worker_id, JOBS.c.pid, JOBS.c.heartbeat_at).where(
                JOBS.c.state == "running"
            )
        ).all()
    reaped: list[int] = []
    for job_id, worker_id, pid, hb in rows:
        if own_worker_id is not None and worker_id == own_worker_id:
            continue
        host = (worker_id or "").rsplit(":", 1)[0]
        reason = None
        if host == hostname and pid is not None and not pid_alive(int(pid)):
            reason = f"worker {worker_id} is gone (process {pid} no longer exists)"
        else:
            last = as_utc(hb)
            age = (now - last).total_seconds() if last else float("inf")
            if age > stale_after_s:
                reason = f"worker {worker_id} stopped heartbeating {age:.0f} s ago"
        if reason is None:
            continue
        with _begin(engine) as conn:
            res = conn.execute(
                update(JOBS)
                .where(
                    JOBS.c.id == job_id,
                    JOBS.c.state == "running",
                    JOBS.c.worker_id == bindparam("wid"),
                )
                .values(state="failed", finished_at=now,
                        message=f"failed: {reason}; the job was not retried")
                , {"wid": worker_id},
            )
        if res.rowcount == 1:
            reaped.append(int(job_id))
    return reaped


def queue_position(engine: Engine, job_id: int) -> int:
    """0-based number of queued jobs ahead of this one."""
    with engine.connect() as conn:
        return int(
            conn.execute(
                select(func.count()).select_from(JOBS).where(
                    JOBS.c.state == "queued", JOBS.c.id < job_id
                )
            ).scalar()
            or 0
        )
