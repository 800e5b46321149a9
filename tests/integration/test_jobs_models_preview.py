"""Models + preview REST API: list, activate (admin), roll back, refuse a model that does
not load, 409 when no model is active, and hot reload — activating a model changes the
preview the API returns, with no restart."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from fastapi.testclient import TestClient

from app.registry import active_model_id
from db.models import ModelVersion
from tests.integration.worker_helpers import (
    auth,
    make_app,
    make_context,
    register_tiny_models,
    seed_dataset,
)

RIGID = [0.9238795, 0.0, 0.3826834, 0.0, 0.01, -0.02, 0.55]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    torch.set_num_threads(1)
    ctx = make_context(tmp_path_factory.mktemp("models"))
    seeded = seed_dataset(ctx, n_captures=6, pairs_per_capture=3)
    return ctx, seeded


def test_preview_409_without_a_model_then_hot_reload(world):
    ctx, seeded = world
    admin, op = auth(seeded["tokens"]["alice"]), auth(seeded["tokens"]["bob"])
    cap = seeded["captures"][0]
    with TestClient(make_app(ctx)) as client:
        r = client.post(f"/api/v1/captures/{cap}/preview", json={"pose": RIGID}, headers=op)
        assert r.status_code == 409 and "no model is active" in r.json()["detail"]
        a, b = register_tiny_models(ctx, n=2)
        r = client.post(f"/api/v1/captures/{cap}/preview", json={"pose": RIGID}, headers=op)
        assert r.status_code == 200, r.text
        first = r.json()
        assert first["model_version_id"] == a and first["capture_id"] == cap
        assert len(first["trajectory"]) > 2 and np.allclose(first["trajectory"][0], RIGID,
                                                            atol=1e-5)
        # an operator may not activate
        r = client.post(f"/api/v1/models/{b}/activate", headers=op)
        assert r.status_code == 403 and active_model_id(ctx.engine) == a
        r = client.post(f"/api/v1/models/{b}/activate", headers=admin)
        assert r.status_code == 200 and r.json()["active"] is True
        second = client.post(f"/api/v1/captures/{cap}/preview", json={"pose": RIGID},
                             headers=op).json()
        assert second["model_version_id"] == b
        assert not np.allclose(second["pose"], first["pose"], atol=1e-7)
        euler = client.post(f"/api/v1/captures/{cap}/preview",
                            json={"pose": RIGID, "method": "euler"}, headers=op).json()
        assert len(euler["trajectory"]) == 11
        listed = client.get("/api/v1/models", headers=op).json()
        assert [m["id"] for m in listed if m["active"]] == [b]
        assert {m["kind"] for m in listed} == {"cfm", "autoencoder"}
        r = client.post("/api/v1/models/rollback", headers=admin)
        assert r.status_code == 200 and r.json()["id"] == a
        assert client.post(f"/api/v1/captures/{cap}/preview", json={"pose": RIGID},
                           headers=op).json()["model_version_id"] == a


def test_preview_and_activation_bad_input(world):
    ctx, seeded = world
    admin, op = auth(seeded["tokens"]["alice"]), auth(seeded["tokens"]["bob"])
    if active_model_id(ctx.engine) is None:
        register_tiny_models(ctx, n=1)
    active = active_model_id(ctx.engine)
    cap = seeded["captures"][0]
    broken = ctx.blobs.put(b"garbage checkpoint")
    with ctx.transaction() as s:
        ae_id = s.get(ModelVersion, active).parent_ae_id
        mv = ModelVersion(kind="cfm", artifact_blob=broken, parent_ae_id=ae_id, config={},
                          metrics={})
        s.add(mv)
        s.flush()
        bad = mv.id
    with TestClient(make_app(ctx)) as client:
        url = f"/api/v1/captures/{cap}/preview"
        r = client.post(url, json={"pose": [2, 0, 0, 0, 0, 0, 0.5]}, headers=op)
        assert r.status_code == 422 and "pose" in r.json()["detail"]
        r = client.post(url, json={"pose": [1, 0, 0, 0, 1e300, 0, 0.5]}, headers=op)
        assert r.status_code == 422 and "more than 10" in r.json()["detail"]
        r = client.post(url, json={"pose": [1, 0, 0]}, headers=op)
        assert r.status_code == 422
        body = '{"pose": [NaN, 0, 0.38, 0, 0.01, -0.02, 0.55]}'
        r = client.post(url, content=body, headers={**op, "Content-Type": "application/json"})
        assert r.status_code == 422 and "pose" in r.json()["detail"]
        assert client.post("/api/v1/captures/99999/preview", json={"pose": RIGID},
                           headers=op).status_code == 404
        assert client.post(url, json={"pose": RIGID}).status_code == 401
        r = client.post(f"/api/v1/models/{bad}/activate", headers=admin)
        assert r.status_code == 409 and "cannot be loaded" in r.json()["detail"]
        r = client.post(f"/api/v1/models/{ae_id}/activate", headers=admin)
        assert r.status_code == 409 and "only a cfm" in r.json()["detail"]
        r = client.post("/api/v1/models/424242/activate", headers=admin)
        assert r.status_code == 404
        assert client.get("/api/v1/models/424242", headers=op).status_code == 404
        assert active_model_id(ctx.engine) == active  # nothing changed
        js = client.get("/api/v1/assets/plotly.min.js")
        assert js.status_code == 200 and js.headers["content-type"].startswith(
            "application/javascript") and len(js.content) > 1_000_000
        th = client.get(f"/api/v1/captures/{cap}/thumbnail.png?size=64", headers=op)
        assert th.status_code == 200 and th.content[:8] == b"\x89PNG\r\n\x1a\n"
        from tests.integration.worker_helpers import png_size

        assert max(png_size(th.content)) == 64
