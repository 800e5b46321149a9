"""Crash safety of the worker process: SIGKILL mid-training → the job is marked failed when
a worker starts again, the active model is unchanged, no row references a half-written
checkpoint. The supervisor restarts a killed child."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import torch
from sqlalchemy import select

from app.config import load_settings
from app.registry import active_model_id
from app.worker.enqueue import enqueue_job
from app.worker.supervisor import WorkerSupervisor
from db.models import ModelVersion
from tests.integration.worker_helpers import (
    get_job,
    insert_job,
    make_context,
    register_tiny_models,
    seed_dataset,
    wait_for,
    worker_cmd,
    worker_env,
)


def test_sigkill_mid_training_marks_the_job_failed(tmp_path):
    torch.set_num_threads(1)
    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=6, pairs_per_capture=3)
    (active,) = register_tiny_models(ctx, n=1)
    # patience 0: no early stopping, so the CFM stage is still running when it is killed
    job = enqueue_job(ctx, "retrain", {"epochs": 100_000, "patience": 0}, seeded["operators"]["alice"])
    env = worker_env(tmp_path / "data")
    proc = subprocess.Popen(worker_cmd(), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (get_job(ctx, job.id).progress or {}).get("stage") == "cfm"
                 and get_job(ctx, job.id).progress.get("epoch", 0) >= 20, timeout=120,
                 what="the worker to be mid-way through CFM training")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    row = get_job(ctx, job.id)
    assert row.state == "running" and row.pid == proc.pid  # nobody knows yet
    out = subprocess.run(worker_cmd("--once"), env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    row = get_job(ctx, job.id)
    assert row.state == "failed"
    assert f"process {proc.pid} no longer exists" in row.message and "not retried" in row.message
    assert row.finished_at is not None
    assert active_model_id(ctx.engine) == active  # unchanged
    with ctx.session() as s:
        models = s.execute(select(ModelVersion)).scalars().all()
    assert all(mv.job_id != job.id or mv.kind == "autoencoder" for mv in models)
    for mv in models:  # every referenced checkpoint is whole
        assert ctx.blobs.verify(mv.artifact_blob), mv.id
    assert not any(mv.job_id == job.id and mv.kind == "cfm" for mv in models)


def test_supervisor_restarts_a_killed_worker(tmp_path):
    ctx = make_context(tmp_path)
    settings = load_settings(data_dir=tmp_path / "data")
    env = worker_env(tmp_path / "data")
    sup = WorkerSupervisor(settings, extra_args=["--poll", "0.1"],
                           env={k: env[k] for k in ("SOFTGRASP_WORKER_HANDLERS", "PYTHONPATH")})
    sup.start()
    try:
        first = sup.pid
        job = insert_job(ctx, config={"epochs": 500, "epoch_s": 0.05})
        wait_for(lambda: get_job(ctx, job).state == "running", timeout=60, what="job start")
        os.kill(first, signal.SIGKILL)
        wait_for(lambda: sup.pid != first and sup.alive(), timeout=30, what="restart")
        assert sup.restarts == 1
        # the restarted worker reaps the job the dead one held
        wait_for(lambda: get_job(ctx, job).state == "failed", timeout=60, what="reap")
        follow = insert_job(ctx, config={"epochs": 2, "epoch_s": 0.01})
        wait_for(lambda: get_job(ctx, follow).state == "succeeded", timeout=60,
                 what="the new worker to run jobs")
    finally:
        t0 = time.monotonic()
        rc = sup.stop()
    assert rc is not None and not sup.alive()
    assert time.monotonic() - t0 < 15
