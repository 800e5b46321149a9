"""Worker machinery on a real SQLite database: atomic claim, exclusive retrain, reaping,
cancel within one epoch, progress + loss history."""

from __future__ import annotations

import threading

from app.worker import claim
from app.worker.runner import Worker
from db.engine import make_engine
from tests.integration.worker_helpers import (
    SLEEPY_KIND,
    get_job,
    insert_job,
    make_context,
    wait_for,
)


def test_concurrent_claims_never_share_a_job(tmp_path):
    ctx = make_context(tmp_path)
    ids = {insert_job(ctx) for _ in range(40)}
    claimed: dict[str, list[int]] = {}

    def grab(name: str) -> None:
        engine = make_engine(ctx.settings.db_url)  # own engine = own connections
        mine = claimed.setdefault(name, [])
        while True:
            got = claim.claim_next_job(engine, f"host:{name}", [SLEEPY_KIND], pid=1)
            if got is None:
                break
            mine.append(got)
        engine.dispose()

    threads = [threading.Thread(target=grab, args=(f"w{i}",)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    every = [j for lst in claimed.values() for j in lst]
    assert len(every) == len(set(every)) == 40
    assert set(every) == ids
    for name, lst in claimed.items():  # the row records who holds it
        for j in lst[:3]:
            assert get_job(ctx, j).worker_id == f"host:{name}"
            assert get_job(ctx, j).state == "running"


def test_second_retrain_waits_until_first_finishes(tmp_path):
    ctx = make_context(tmp_path)
    first = insert_job(ctx, kind="retrain")
    second = insert_job(ctx, kind="retrain")
    other = insert_job(ctx, kind=SLEEPY_KIND)
    e = ctx.engine
    assert claim.claim_next_job(e, "h:1", ["retrain"]) == first
    assert claim.claim_next_job(e, "h:2", ["retrain"]) is None  # not in parallel
    assert claim.claim_next_job(e, "h:2", ["retrain", SLEEPY_KIND]) == other  # other kinds run
    assert claim.claim_next_job(e, "h:3", ["retrain"], parallel=True) == second
    claim.finish_job(e, second, "h:3", "succeeded", "ok")
    claim.finish_job(e, first, "h:1", "succeeded", "ok")
    assert get_job(ctx, first).state == "succeeded"
    assert get_job(ctx, first).finished_at is not None


def test_reap_marks_dead_and_silent_workers_failed(tmp_path):
    import socket
    import subprocess
    import sys
    from datetime import timedelta

    ctx = make_context(tmp_path)
    host = socket.gethostname()
    dead = subprocess.run([sys.executable, "-c", "import os;print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    now = claim.utcnow()
    dead_job = insert_job(ctx, state="running", worker_id=f"{host}:{dead}", pid=int(dead),
                          heartbeat_at=now)
    silent_job = insert_job(ctx, state="running", worker_id="elsewhere:42", pid=42,
                            heartbeat_at=now - timedelta(seconds=120))
    alive_job = insert_job(ctx, state="running", worker_id="elsewhere:43", pid=43,
                           heartbeat_at=now)
    queued = insert_job(ctx)
    reaped = claim.reap_stale_jobs(ctx.engine, stale_after_s=30)
    assert sorted(reaped) == sorted([dead_job, silent_job])
    for j in (dead_job, silent_job):
        row = get_job(ctx, j)
        assert row.state == "failed"
        assert "not retried" in row.message and "worker" in row.message
    assert get_job(ctx, alive_job).state == "running"
    assert get_job(ctx, queued).state == "queued"  # never re-queued / touched


def test_cancel_queued_and_running_job(tmp_path):
    ctx = make_context(tmp_path)
    queued = insert_job(ctx)
    assert claim.request_cancel(ctx.engine, queued) == "cancelled"
    assert claim.request_cancel(ctx.engine, 999_999) is None

    job = insert_job(ctx, config={"epochs": 200, "epoch_s": 0.05})
    worker = Worker(ctx, poll_s=0.05, heartbeat_s=0.2, kinds=[SLEEPY_KIND])
    t = threading.Thread(target=worker.run, kwargs={"once": True})
    t.start()
    wait_for(lambda: (get_job(ctx, job).progress or {}).get("epoch", 0) >= 3,
             what="epoch 3")
    assert claim.request_cancel(ctx.engine, job) == "running"
    seen = get_job(ctx, job).progress["epoch"]
    t.join(timeout=10)
    row = get_job(ctx, job)
    assert row.state == "cancelled", row.message
    # stopped within one epoch of cancel_poll_s (0.25 s = 5 epochs of 0.05 s) + the current
    assert row.progress["epoch"] <= seen + 7
    assert row.progress["epoch"] < 200
    hist = row.loss_history
    assert [p["epoch"] for p in hist] == list(range(1, len(hist) + 1))
    assert hist[0]["train_loss"] == 1.0 and hist[0]["stage"] == "sleep"


def test_worker_runs_jobs_and_records_failures(tmp_path):
    ctx = make_context(tmp_path)
    ok = insert_job(ctx, config={"epochs": 3, "epoch_s": 0.01})
    bad = insert_job(ctx, config={"epochs": 1, "epoch_s": 0.01, "fail": True})
    unknown = insert_job(ctx, kind="nosuchkind")
    worker = Worker(ctx, poll_s=0.05, heartbeat_s=0.2)
    assert worker.run(once=True) == 2
    a, b = get_job(ctx, ok), get_job(ctx, bad)
    assert a.state == "succeeded" and a.message == "slept 3 epochs"
    assert a.progress["stage"] == "done" and a.progress["epoch"] == 3
    assert len(a.loss_history) == 3
    assert b.state == "failed" and "asked to fail" in b.message
    assert get_job(ctx, unknown).state == "queued"  # no handler here: left for another worker
