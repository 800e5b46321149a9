"""Dashboard statistics: pair counts per object/category/operator and success rates with
Wilson intervals, blind and non-blind apart (real SQLite, real app)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.api.routes.stats import wilson_interval
from db.models import Capture, ModelVersion, Trial, utcnow
from tests.integration.worker_helpers import auth, make_app, make_context, seed_dataset


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(3, 10)
    assert lo == pytest.approx(0.1078, abs=1e-4) and hi == pytest.approx(0.6032, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(0.7225, abs=1e-4)


def test_pair_stats(tmp_path):
    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=8, pairs_per_capture=3)
    with ctx.transaction() as s:  # soft-delete one pair of capture 0 ("can")
        from db.models import GraspPair

        s.get(GraspPair, seeded["pairs"][0]).deleted_at = utcnow()
        cap = s.get(Capture, seeded["captures"][0])
        empty = Capture(object_id=cap.object_id, operator_id=cap.operator_id,
                        depth_blob=cap.depth_blob, width=cap.width, height=cap.height,
                        intrinsics=cap.intrinsics, T_base_camera=cap.T_base_camera)
        s.add(empty)
        s.flush()
        empty_id = empty.id
    with TestClient(make_app(ctx)) as client:
        assert client.get("/api/v1/stats/pairs").status_code == 401
        st = client.get("/api/v1/stats/pairs", headers=auth(seeded["tokens"]["bob"])).json()
    assert st["total_pairs"] == 23 and st["deleted_pairs"] == 1
    by_obj = {r["object"]: r["pairs"] for r in st["by_object"]}
    assert by_obj == {"can": 5, "box": 6, "ball": 6, "plate": 6}
    assert {r["category"]: r["pairs"] for r in st["by_category"]} == {
        "cylindrical": 5, "rectangular": 6, "spherical": 6, "flat": 6}
    by_op = {r["operator"]: r["pairs"] for r in st["by_operator"]}
    assert sum(by_op.values()) == 23 and set(by_op) == {"alice", "bob"}
    assert st["captures_total"] == 9 and st["captures_without_pairs"] == 1
    assert [c["id"] for c in st["recent_captures_without_pairs"]] == [empty_id]
    assert st["recent_pairs"][0]["id"] == seeded["pairs"][-1]
    assert seeded["pairs"][0] not in [p["id"] for p in st["recent_pairs"]]


def test_success_rates_by_source_category_seen_blind(tmp_path):
    ctx = make_context(tmp_path)
    seeded = seed_dataset(ctx, n_captures=4, pairs_per_capture=1)
    caps = seeded["captures"]  # can, box, ball, plate
    with ctx.transaction() as s:
        mv = ModelVersion(kind="cfm", artifact_blob="0" * 64, config={
            "train_objects": ["can", "box"]}, metrics={}, active=True)
        s.add(mv)
        s.flush()
        pose = [1, 0, 0, 0, 0, 0, 0.5]

        def add(cap, source, outcome, n, blind=False, model=None):
            for _ in range(n):
                s.add(Trial(capture_id=cap, pose_source=source, pose=pose, outcome=outcome,
                            blind=blind, model_version_id=model))

        add(caps[0], "cfm", "success", 3, model=mv.id)     # can: seen
        add(caps[0], "cfm", "failure", 7, model=mv.id)
        add(caps[2], "cfm", "success", 2, model=mv.id)     # ball: unseen
        add(caps[0], "rigid", "failure", 4)                # rigid on seen can
        add(caps[0], "rigid", "success", 1, blind=True)    # blind kept apart
        add(caps[1], "rigid", "pending", 5)                # pending: counted only
    with TestClient(make_app(ctx)) as client:
        st = client.get("/api/v1/stats/success", headers=auth(seeded["tokens"]["bob"])).json()
    assert st["pending_trials"] == 5 and st["labelled_trials"] == 17
    g = {(r["pose_source"], r["category"], r["seen"], r["blind"]): r for r in st["groups"]}
    can = g[("cfm", "cylindrical", True, False)]
    assert (can["successes"], can["trials"]) == (3, 10) and can["rate"] == 0.3
    assert can["ci_low"] == pytest.approx(0.1078, abs=1e-4)
    assert (g[("cfm", "spherical", False, False)]["trials"]) == 2
    assert g[("cfm", "overall", True, False)]["trials"] == 10
    assert g[("cfm", "overall", False, False)]["trials"] == 2
    assert (g[("rigid", "cylindrical", True, False)]["successes"],
            g[("rigid", "cylindrical", True, False)]["trials"]) == (0, 4)
    blind = g[("rigid", "cylindrical", True, True)]
    assert (blind["successes"], blind["trials"]) == (1, 1)
    assert not any(k[0] == "rigid" and k[1] == "rectangular" for k in g)  # pending only
