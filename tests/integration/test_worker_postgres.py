"""The claim on a real PostgreSQL server (FOR UPDATE SKIP LOCKED + advisory lock): four
workers claiming concurrently never share a job; a second retrain is not run in parallel;
a worker subprocess runs a job end to end against PostgreSQL."""

from __future__ import annotations

import subprocess
import threading

import pytest

from app.worker import claim
from db.engine import make_engine
from tests.integration.pg_helpers import pg_server_fixture, pg_url_fixture  # noqa: F401
from tests.integration.worker_helpers import (
    SLEEPY_KIND,
    get_job,
    insert_job,
    make_context,
    worker_cmd,
    worker_env,
)

pytestmark = pytest.mark.postgres


def test_concurrent_claims_on_postgres(tmp_path, pg_url):
    ctx = make_context(tmp_path, database_url=pg_url)
    ids = {insert_job(ctx) for _ in range(60)}
    claimed: dict[str, list[int]] = {}
    barrier = threading.Barrier(4)

    def grab(name: str) -> None:
        engine = make_engine(pg_url)
        mine = claimed.setdefault(name, [])
        barrier.wait()
        while (got := claim.claim_next_job(engine, f"host:{name}", [SLEEPY_KIND], pid=1)):
            mine.append(got)
        engine.dispose()

    threads = [threading.Thread(target=grab, args=(f"w{i}",)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    every = [j for lst in claimed.values() for j in lst]
    assert len(every) == len(set(every)) == 60 and set(every) == ids
    assert sum(1 for lst in claimed.values() if lst) >= 2  # really concurrent


def test_exclusive_retrain_and_reap_on_postgres(tmp_path, pg_url):
    from datetime import timedelta

    ctx = make_context(tmp_path, database_url=pg_url)
    a, b = insert_job(ctx, kind="retrain"), insert_job(ctx, kind="retrain")
    results: list[int | None] = []

    def grab(i: int) -> None:
        engine = make_engine(pg_url)
        results.append(claim.claim_next_job(engine, f"h:{i}", ["retrain"]))
        engine.dispose()

    threads = [threading.Thread(target=grab, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(r for r in results if r is not None) == [a]  # one retrain at a time
    assert get_job(ctx, b).state == "queued"
    # the holder stops heartbeating: reaped as failed, and the next retrain can run
    with ctx.engine.begin() as conn:
        conn.execute(claim.JOBS.update().where(claim.JOBS.c.id == a).values(
            heartbeat_at=claim.utcnow() - timedelta(seconds=300), worker_id="elsewhere:1"))
    assert claim.reap_stale_jobs(ctx.engine, stale_after_s=30) == [a]
    assert get_job(ctx, a).state == "failed"
    assert claim.claim_next_job(ctx.engine, "h:9", ["retrain"]) == b


def test_worker_process_on_postgres(tmp_path, pg_url):
    ctx = make_context(tmp_path, database_url=pg_url)
    job = insert_job(ctx, config={"epochs": 3, "epoch_s": 0.01})
    out = subprocess.run(worker_cmd("--once"), env=worker_env(tmp_path / "data", pg_url),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    row = get_job(ctx, job)
    assert row.state == "succeeded" and row.progress["epoch"] == 3
    assert row.worker_id.endswith(":" + str(row.pid))
