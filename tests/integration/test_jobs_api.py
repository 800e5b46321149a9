"""Jobs REST API + SSE against the real app and a real SQLite database."""

from __future__ import annotations

import json
import threading

from fastapi.testclient import TestClient

from app.worker.runner import Worker
from db.models import TrainingJob
from tests.integration.worker_helpers import (
    SLEEPY_KIND,
    auth,
    count_rows,
    get_job,
    insert_job,
    make_app,
    make_context,
    seed_dataset,
)


def test_retrain_needs_admin_and_enough_pairs(tmp_path):
    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=2, pairs_per_capture=2)
    admin, op = seeded["tokens"]["alice"], seeded["tokens"]["bob"]
    with TestClient(make_app(ctx)) as client:
        r = client.post("/api/v1/jobs", json={"kind": "retrain"}, headers=auth(op))
        assert r.status_code == 403 and "admin" in r.json()["detail"]
        r = client.post("/api/v1/jobs", json={"kind": "retrain"})
        assert r.status_code == 401
        r = client.post("/api/v1/jobs", json={"kind": "retrain"}, headers=auth(admin))
        assert r.status_code == 409
        assert "too few pairs" in r.json()["detail"] and "4 pairs" in r.json()["detail"]
        r = client.post("/api/v1/jobs", json={"kind": "retrain", "config": {"epochs": 0}},
                        headers=auth(admin))
        assert r.status_code == 422 and "config.epochs" in r.json()["detail"]
        r = client.post("/api/v1/jobs", json={"config": {"rot_mode": "euler"}},
                        headers=auth(admin))
        assert r.status_code == 422 and "config.rot_mode" in r.json()["detail"]
        r = client.post("/api/v1/jobs", json={"config": {"patience": -1}}, headers=auth(admin))
        assert r.status_code == 422 and "config.patience" in r.json()["detail"]
        assert count_rows(ctx, TrainingJob) == 0  # nothing written


def test_second_retrain_is_queued_and_cancel(tmp_path):
    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=4, pairs_per_capture=3)
    admin, op = seeded["tokens"]["alice"], seeded["tokens"]["bob"]
    with TestClient(make_app(ctx)) as client:
        a = client.post("/api/v1/jobs", json={"config": {"epochs": 5}}, headers=auth(admin))
        b = client.post("/api/v1/jobs", json={"config": {"epochs": 5}}, headers=auth(admin))
        assert a.status_code == b.status_code == 201
        assert a.json()["state"] == b.json()["state"] == "queued"
        assert (a.json()["queue_position"], b.json()["queue_position"]) == (0, 1)
        assert a.json()["config"]["rot_mode"] == "quat_lerp"  # defaults filled in
        jobs = client.get("/api/v1/jobs", headers=auth(op)).json()
        assert [j["id"] for j in jobs] == [b.json()["id"], a.json()["id"]]
        r = client.post(f"/api/v1/jobs/{a.json()['id']}/cancel", headers=auth(op))
        assert r.status_code == 403
        r = client.post(f"/api/v1/jobs/{a.json()['id']}/cancel", headers=auth(admin))
        assert r.status_code == 200 and r.json()["state"] == "cancelled"
        r = client.post(f"/api/v1/jobs/{a.json()['id']}/cancel", headers=auth(admin))
        assert r.status_code == 409 and "already cancelled" in r.json()["detail"]
        assert client.get(f"/api/v1/jobs/{b.json()['id']}",
                          headers=auth(op)).json()["queue_position"] == 0
        assert client.get("/api/v1/jobs/9999", headers=auth(op)).status_code == 404
        assert client.get("/api/v1/jobs?state=bogus", headers=auth(op)).status_code == 422


def test_sse_streams_progress_until_the_end(tmp_path):
    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=1, pairs_per_capture=1)
    token = seeded["tokens"]["bob"]
    job = insert_job(ctx, kind=SLEEPY_KIND, config={"epochs": 12, "epoch_s": 0.06})
    worker = Worker(ctx, poll_s=0.05, heartbeat_s=0.2, kinds=[SLEEPY_KIND])
    t = threading.Thread(target=worker.run, kwargs={"once": True})
    events: list[tuple[str, dict]] = []
    with TestClient(make_app(ctx)) as client:
        t.start()
        with client.stream("GET", f"/api/v1/jobs/{job}/events?poll_s=0.1",
                           headers=auth(token)) as r:
            assert r.status_code == 200
            assert r.headers["content-type"].startswith("text/event-stream")
            name = None
            for line in r.iter_lines():
                if line.startswith("event: "):
                    name = line[7:]
                elif line.startswith("data: "):
                    events.append((name, json.loads(line[6:])))
                    if name == "end":
                        break
        assert client.get("/api/v1/jobs/9999/events", headers=auth(token)).status_code == 404
    t.join(timeout=10)
    progress = [d for n, d in events if n == "progress"]
    assert events[-1] == ("end", {"state": "succeeded", "message": "slept 12 epochs"})
    epochs = [d["job"]["progress"].get("epoch") for d in progress if d["job"]["progress"]]
    epochs = [e for e in epochs if e is not None]
    assert len(set(epochs)) >= 3 and epochs == sorted(epochs)  # progress moved, in order
    # the history arrives once in full, then only the new points: reassemble it
    history: list[dict] = []
    for d in progress:
        history = list(d["history"]) if d["history_reset"] else history + d["history"]
    assert history == get_job(ctx, job).loss_history
    assert [p["epoch"] for p in history] == list(range(1, 13))
