"""The real retrain job end to end in a worker (tiny epochs): snapshot, AE train then
reuse, CFM with baselines on held-out pairs and objects, blob-backed ModelVersions,
the documented auto-activation rule, cancel within one epoch."""

from __future__ import annotations

import threading

import torch

from app.registry import active_model_id
from app.worker.enqueue import enqueue_job
from app.worker.runner import Worker
from db.models import ModelVersion
from tests.integration.worker_helpers import get_job, make_context, seed_dataset, wait_for


def _models(ctx):
    from sqlalchemy import select

    with ctx.session() as s:
        return s.execute(select(ModelVersion).order_by(ModelVersion.id)).scalars().all()


def test_retrain_registers_activates_then_reuses_the_autoencoder(tmp_path):
    torch.set_num_threads(1)
    import app.worker.retrain  # noqa: F401 - registers the handler

    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=8, pairs_per_capture=4)
    admin = seeded["operators"]["alice"]
    first = enqueue_job(ctx, "retrain", {"epochs": 20, "ae_epochs": 2}, admin)
    worker = Worker(ctx, poll_s=0.05, kinds=["retrain"])
    assert worker.run(once=True) == 1
    job = get_job(ctx, first.id)
    assert job.state == "succeeded", job.message
    ae, cfm = _models(ctx)
    assert (ae.kind, cfm.kind) == ("autoencoder", "cfm")
    assert cfm.parent_ae_id == ae.id and cfm.job_id == first.id == ae.job_id
    assert job.result_model_id == cfm.id and active_model_id(ctx.engine) == cfm.id
    for mv in (ae, cfm):  # checkpoints are whole, content-addressed blobs
        assert ctx.blobs.verify(mv.artifact_blob)
    m = cfm.metrics
    assert m["n_pairs"] == 32 and "auto-activated: no model was active" in m["activation"]
    assert set(m["heldout"]) == {"pairs", "objects"}
    assert m["heldout"]["objects"]["objects"] == cfm.config["unseen_objects"]
    assert len(cfm.config["unseen_objects"]) == 1  # one object held out ("unseen")
    assert set(cfm.config["train_objects"]) | set(cfm.config["unseen_objects"]) == {
        "can", "box", "ball", "plate"}
    methods = m["heldout"]["pairs"]["methods"]
    assert {"cfm", "identity", "mean_offset", "delta", "cfm_shuffled"} <= set(methods)
    assert len(cfm.dataset_fingerprint) == 64
    stages = {p["stage"] for p in job.loss_history}
    assert {"autoencoder", "cfm"} <= stages

    second = enqueue_job(ctx, "retrain", {"epochs": 20, "seed": 3}, admin)
    assert worker.run(once=True) == 1
    job2 = get_job(ctx, second.id)
    assert job2.state == "succeeded", job2.message
    models = _models(ctx)
    assert len(models) == 3  # no new autoencoder: reused
    new = models[-1]
    assert new.parent_ae_id == ae.id and "reused autoencoder" in new.metrics["autoencoder"]
    # the documented rule: active iff its held-out score beats the old model's on the same pairs
    m2 = new.metrics
    assert m2["active_model_id"] == cfm.id
    beats = m2["score"] < m2["active_score"]
    assert (active_model_id(ctx.engine) == new.id) == beats
    assert m2["activation"].startswith("auto-activated" if beats else "not activated")
    assert "active" in m2["heldout"]["pairs"]["methods"]  # old model beside the baselines

    third = enqueue_job(ctx, "retrain", {"epochs": 5, "ae_epochs": 1, "retrain_ae": True}, admin)
    assert worker.run(once=True) == 1
    assert get_job(ctx, third.id).state == "succeeded"
    kinds = [mv.kind for mv in _models(ctx)]
    assert kinds.count("autoencoder") == 2  # retrain_ae forces a new one


def test_cancel_stops_a_real_retrain_within_one_epoch(tmp_path):
    torch.set_num_threads(1)
    import app.worker.retrain  # noqa: F401
    from app.worker.claim import request_cancel

    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=6, pairs_per_capture=3)
    # patience 0: no early stopping, so the CFM stage lasts until the cancel on any CPU
    job = enqueue_job(ctx, "retrain", {"epochs": 100_000, "ae_epochs": 1, "patience": 0},
                      seeded["operators"]["alice"])
    worker = Worker(ctx, poll_s=0.05, kinds=["retrain"])
    t = threading.Thread(target=worker.run, kwargs={"once": True})
    t.start()
    wait_for(lambda: (get_job(ctx, job.id).progress or {}).get("stage") == "cfm"
             and get_job(ctx, job.id).progress.get("epoch", 0) >= 5, timeout=60,
             what="CFM epoch 5")
    request_cancel(ctx.engine, job.id)
    t.join(timeout=20)
    assert not t.is_alive()
    row = get_job(ctx, job.id)
    assert row.state == "cancelled" and "cancelled" in row.message
    assert row.progress["epoch"] < 100_000
    assert [mv.kind for mv in _models(ctx)] == ["autoencoder"]  # no CFM registered
    assert active_model_id(ctx.engine) is None
