"""ModelRegistry: active lookup with a cheap periodic check, hot reload, latent cache,
NoActiveModel, a model that fails to load never becomes active, rollback.
Real SQLite, real blobs and a real (tiny) AE + CFM."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from app.registry import (
    ActivationError,
    ModelLoadError,
    ModelRegistry,
    NoActiveModel,
    activate_model,
    active_model_id,
    rollback_model,
)
from db.models import Capture, ModelVersion
from tests.integration.worker_helpers import make_context, register_tiny_models, seed_dataset

RIGID = [0.9238795, 0.0, 0.3826834, 0.0, 0.01, -0.02, 0.55]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    torch.set_num_threads(1)
    ctx = make_context(tmp_path_factory.mktemp("registry"))
    seeded = seed_dataset(ctx, n_captures=6, pairs_per_capture=3)
    ids = register_tiny_models(ctx, n=2)
    return ctx, seeded, ids


def _capture(ctx, cid):
    with ctx.session() as s:
        return s.get(Capture, cid)


def test_no_active_model_raises(tmp_path):
    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=1, pairs_per_capture=1)
    reg = ModelRegistry(ctx)
    assert reg.active() is None
    with pytest.raises(NoActiveModel, match="no model is active"):
        reg.preview(_capture(ctx, seeded["captures"][0]), RIGID)


def test_hot_reload_and_latent_cache(world):
    ctx, seeded, (a, b) = world
    activate_model(ctx, a)
    reg = ModelRegistry(ctx, check_interval_s=0.3)
    cap = _capture(ctx, seeded["captures"][0])
    first = reg.preview(cap, RIGID)
    assert first["model_version_id"] == a
    assert len(first["pose"]) == 7 and abs(np.linalg.norm(first["pose"][:4]) - 1) < 1e-6
    traj = np.array(first["trajectory"])
    assert traj.shape[1] == 7 and np.allclose(traj[0], RIGID, atol=1e-5)
    assert np.allclose(traj[-1], first["pose"], atol=1e-5)
    assert reg.preview(cap, RIGID)["pose"] == first["pose"]  # deterministic, cached latent
    assert len(reg._latents) == 1 and reg.loads == 1
    # another process activates b directly in the database (no invalidate() here)
    from sqlalchemy import update

    mv = ModelVersion.__table__
    with ctx.engine.begin() as conn:
        conn.execute(update(mv).values(active=False))
        conn.execute(update(mv).where(mv.c.id == b).values(active=True))
    assert reg.preview(cap, RIGID)["model_version_id"] == a  # within the check interval
    time.sleep(0.35)
    second = reg.preview(cap, RIGID)
    assert second["model_version_id"] == b and reg.loads == 2
    assert not np.allclose(second["pose"], first["pose"], atol=1e-7)
    assert len(reg._latents) == 1  # same AE: the latent is reused
    reg.preview(_capture(ctx, seeded["captures"][1]), RIGID)
    assert len(reg._latents) == 2


def test_bad_pose_is_rejected_by_field(world):
    ctx, seeded, (a, _b) = world
    activate_model(ctx, a)
    reg = ModelRegistry(ctx)
    from collector.geometry import PoseError

    with pytest.raises(PoseError, match="pose"):
        reg.preview(_capture(ctx, seeded["captures"][0]), [2, 0, 0, 0, 0, 0, 0.5])


def test_a_model_that_fails_to_load_never_becomes_active(world):
    ctx, _seeded, (a, _b) = world
    activate_model(ctx, a)
    broken = ctx.blobs.put(b"not a checkpoint")
    with ctx.transaction() as s:
        ae_id = s.get(ModelVersion, a).parent_ae_id
        mv = ModelVersion(kind="cfm", artifact_blob=broken, parent_ae_id=ae_id, config={},
                          metrics={})
        s.add(mv)
        s.flush()
        bad = mv.id
    with pytest.raises(ModelLoadError, match=f"model {bad}: cannot be loaded"):
        activate_model(ctx, bad)
    assert active_model_id(ctx.engine) == a
    with pytest.raises(ActivationError, match="only a cfm"):
        activate_model(ctx, ae_id)
    with pytest.raises(ActivationError, match="does not exist"):
        activate_model(ctx, 10_000)
    assert active_model_id(ctx.engine) == a


def test_rollback_returns_to_the_previous_model(world):
    ctx, _seeded, (a, b) = world
    activate_model(ctx, a)
    time.sleep(0.01)
    activate_model(ctx, b)
    assert active_model_id(ctx.engine) == b
    assert rollback_model(ctx).id == a
    assert active_model_id(ctx.engine) == a
