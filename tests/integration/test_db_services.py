"""app.services on real SQLite and a real PostgreSQL server (same tests, both backends)."""

from __future__ import annotations

import threading
import uuid
from datetime import UTC, timedelta

import numpy as np
import pytest

from app import services
from app.services.errors import Conflict, Forbidden, InvalidInput, NotFound
from collector.geometry import PoseError
from db.engine import current_revision, head_revision, schema_diff
from db.models import Capture, GraspPair, ObjectInfo, Operator
from tests.integration.db_helpers import (  # noqa: F401 (fixtures)
    add_operator,
    capture_with_proposals,
    ctx_fixture,
    grasp_rows,
    small_frame,
    storage_counts,
)
from tests.integration.pg_helpers import pg_server_fixture, pg_url_fixture  # noqa: F401


def test_schema_is_migrated_to_head_and_matches_models(ctx):
    assert current_revision(ctx.engine) == head_revision()
    assert schema_diff(ctx.engine) == []


def test_capture_roundtrip_blobs_and_aware_timestamps(ctx):
    op, _ = add_operator(ctx, "alice")
    frame = small_frame(seed=3)
    cap = services.create_capture(ctx, op, object_name="005_tomato_soup_can", frame=frame)
    assert ctx.blobs.exists(cap.depth_blob) and ctx.blobs.exists(cap.color_blob)
    with ctx.session() as s:
        row = s.get(Capture, cap.id)
        obj = s.get(ObjectInfo, row.object_id)
    assert row.operator_id == op.id
    assert row.created_at.tzinfo is not None and row.created_at.utcoffset() == timedelta(0)
    assert obj.name == "005_tomato_soup_can" and obj.category == "cylindrical"
    assert row.intrinsics["fx"] == 60.0 and row.width == 64 and row.height == 48
    assert row.T_base_camera == pytest.approx(frame.T_base_camera.to_list())
    back = services.load_frame(ctx, row)
    np.testing.assert_array_equal(back.depth, frame.depth)
    np.testing.assert_array_equal(back.color, frame.color)
    assert back.depth_scale == frame.depth_scale
    assert back.intrinsics.to_dict()["ppx"] == frame.intrinsics.ppx


def test_proposals_stored_once_ranked(ctx):
    op, _ = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op, n=4)
    assert [p.rank for p in props] == [0, 1, 2, 3]
    assert props[0].score > props[3].score
    again = services.store_proposals(ctx, cap.id, grasp_rows(7, seed=9), proposer="other")
    assert [p.id for p in again] == [p.id for p in props]  # idempotent: first set kept
    assert services.run_proposals(ctx, cap)[0].id == props[0].id  # no proposer call needed


def test_concurrent_first_proposals_store_one_set(ctx):
    op, _ = add_operator(ctx, "alice")
    cap = services.create_capture(ctx, op, object_name="005_tomato_soup_can",
                                  frame=small_frame())
    errors = []

    def worker(seed):
        try:
            services.store_proposals(ctx, cap.id, grasp_rows(5, seed), proposer="t")
        except Exception as exc:  # noqa: BLE001 - collected for the assertion
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(services.list_proposals(ctx, cap.id)) == 5


def test_save_pair_aligns_sign_and_records_operator(ctx):
    op, _ = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op)
    rigid = np.asarray(props[1].pose)
    soft = rigid.copy()
    soft[:4] *= -1  # same rotation, opposite sign
    soft[4] += 0.01
    pair = services.save_pair(ctx, cap.id, props[1].id, soft, op)
    assert pair.operator_id == op.id and pair.deleted_at is None
    assert pair.rigid_pose == pytest.approx(props[1].pose)
    assert np.dot(pair.soft_pose[:4], pair.rigid_pose[:4]) > 0
    assert pair.soft_pose[4] == pytest.approx(rigid[4] + 0.01)
    assert pair.created_at.tzinfo == UTC


def test_save_pair_uid_is_idempotent_and_conflicts(ctx):
    op, _ = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op)
    uid = str(uuid.uuid4())
    a = services.save_pair(ctx, cap.id, props[0].id, props[0].pose, op, uid=uid)
    b = services.save_pair(ctx, cap.id, props[0].id, props[0].pose, op, uid=uid)
    assert a.id == b.id
    with pytest.raises(Conflict) as exc:
        services.save_pair(ctx, cap.id, props[1].id, props[1].pose, op, uid=uid)
    assert exc.value.field == "uid"
    assert storage_counts(ctx)["grasppair"] == 1


BAD_PAIRS = [
    ("nan", lambda c, p: (c.id, p[0].id, [np.nan, 0, 0, 0, 0, 0, 0]), PoseError, "soft_pose"),
    ("non-unit", lambda c, p: (c.id, p[0].id, [1, 0, 0, 0.2, 0, 0, 0]), PoseError, "soft_pose"),
    ("short", lambda c, p: (c.id, p[0].id, [1, 0, 0, 0, 0, 0]), PoseError, "soft_pose"),
    ("inf", lambda c, p: (c.id, p[0].id, [1, 0, 0, 0, np.inf, 0, 0]), PoseError, "soft_pose"),
    ("capture", lambda c, p: (c.id + 99, p[0].id + 99, p[0].pose), NotFound, "capture_id"),
    ("proposal", lambda c, p: (c.id, p[-1].id + 99, p[0].pose), NotFound, "proposal_id"),
    ("zero-id", lambda c, p: (0, p[0].id, p[0].pose), InvalidInput, "capture_id"),
]


@pytest.mark.parametrize("case", BAD_PAIRS, ids=[b[0] for b in BAD_PAIRS])
def test_bad_pair_writes_nothing(ctx, case):
    _name, args, exc_type, field = case
    op, _ = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op)
    before = storage_counts(ctx)
    with pytest.raises(exc_type) as exc:
        services.save_pair(ctx, *args(cap, props), op)
    assert exc.value.field == field
    assert storage_counts(ctx) == before


def test_pair_of_other_capture_is_rejected(ctx):
    op, _ = add_operator(ctx, "alice")
    cap1, props1 = capture_with_proposals(ctx, op, seed=1)
    cap2, _ = capture_with_proposals(ctx, op, seed=2)
    before = storage_counts(ctx)
    with pytest.raises(InvalidInput) as exc:
        services.save_pair(ctx, cap2.id, props1[0].id, props1[0].pose, op)
    assert exc.value.field == "proposal_id"
    assert storage_counts(ctx) == before


def test_unknown_object_capture_writes_nothing(ctx):
    op, _ = add_operator(ctx, "alice")
    before = storage_counts(ctx)
    with pytest.raises(InvalidInput) as exc:
        services.create_capture(ctx, op, object_name="no_such_thing", frame=small_frame())
    assert exc.value.field == "object"
    assert storage_counts(ctx) == before


def test_delete_and_undo_need_admin_and_filter_lists(ctx):
    op, _ = add_operator(ctx, "alice")
    admin, _ = add_operator(ctx, "root", "admin")
    cap, props = capture_with_proposals(ctx, op)
    pairs = [services.save_pair(ctx, cap.id, p.id, p.pose, op) for p in props[:3]]
    with pytest.raises(Forbidden):
        services.delete_pair(ctx, pairs[0].id, op)
    deleted = services.delete_pair(ctx, pairs[0].id, admin)
    assert deleted.deleted_at is not None and deleted.deleted_by_id == admin.id
    live = services.list_pairs(ctx)
    assert {p.id for p in live} == {pairs[1].id, pairs[2].id}
    assert len(services.list_pairs(ctx, include_deleted=True)) == 3
    assert services.list_pairs(ctx, category="cylindrical", operator_id=op.id)[0].id == \
        pairs[2].id  # newest first
    assert services.list_pairs(ctx, category="flat") == []
    assert services.list_pairs(ctx, object_name="005_tomato_soup_can", capture_id=cap.id)
    since = pairs[2].created_at
    assert [p.id for p in services.list_pairs(ctx, since=since)] == [pairs[2].id]
    restored = services.undo_delete(ctx, pairs[0].id, admin)
    assert restored.deleted_at is None
    assert len(services.list_pairs(ctx)) == 3
    # the operator station's own-undo path
    own = services.delete_pair(ctx, pairs[1].id, op, allow_own=True)
    assert own.deleted_by_id == op.id
    bob, _ = add_operator(ctx, "bob")
    with pytest.raises(Forbidden):
        services.delete_pair(ctx, pairs[2].id, bob, allow_own=True)


def test_trials_create_and_label(ctx):
    op, _ = add_operator(ctx, "alice")
    labeller, _ = add_operator(ctx, "bob")
    cap, props = capture_with_proposals(ctx, op)
    pair = services.save_pair(ctx, cap.id, props[0].id, props[0].pose, op)
    t = services.create_trial(ctx, cap.id, props[0].pose, op, pose_source="rigid",
                              gripper="finray", pair_id=pair.id,
                              suggested_outcome="success", measurements={"lift_m": 0.1})
    assert t.outcome == "pending" and t.labelled_at is None and t.operator_id == op.id
    labelled = services.label_trial(ctx, t.id, "failure", labeller)
    assert labelled.outcome == "failure" and labelled.outcome_source == "operator"
    assert labelled.labelled_by_id == labeller.id and labelled.labelled_at.tzinfo == UTC
    sim = services.create_trial(ctx, cap.id, props[1].pose, op, outcome="success",
                                outcome_source="sim")
    assert sim.labelled_at is not None
    assert [x.id for x in services.list_trials(ctx, outcome="failure")] == [t.id]


@pytest.mark.parametrize("kwargs,field", [
    ({"pose_source": "guess"}, "pose_source"),
    ({"gripper": "hand"}, "gripper"),
    ({"outcome": "success"}, "outcome_source"),
    ({"measurements": {"x": float("nan")}}, "measurements"),
    ({"pair_id": 10**6}, "pair_id"),
    ({"model_version_id": 10**6}, "model_version_id"),
])
def test_bad_trial_writes_nothing(ctx, kwargs, field):
    op, _ = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op)
    before = storage_counts(ctx)
    with pytest.raises((InvalidInput, NotFound)) as exc:
        services.create_trial(ctx, cap.id, props[0].pose, op, **kwargs)
    assert exc.value.field == field
    assert storage_counts(ctx) == before


def test_concurrent_pair_writes_all_land(ctx):
    op, _ = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op, n=3)
    errors, ids = [], []
    lock = threading.Lock()

    def worker(k):
        for i in range(15):
            try:
                p = services.save_pair(ctx, cap.id, props[(k + i) % 3].id, props[0].pose, op)
                with lock:
                    ids.append(p.id)
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(set(ids)) == 90
    assert storage_counts(ctx)["grasppair"] == 90


def test_operators_and_rows_keep_their_relations(ctx):
    op, _ = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op)
    services.save_pair(ctx, cap.id, props[0].id, props[0].pose, op)
    with ctx.session() as s:
        pair = s.query(GraspPair).one()
        assert s.get(Operator, pair.operator_id).name == "alice"
