"""Pairs and trials over HTTP, and the full camera → proposals → pair flow."""

from __future__ import annotations

import uuid

import pytest

from tests.integration.db_helpers import (  # noqa: F401
    api_fixture,
    capture_with_proposals,
    storage_counts,
)

V1 = "/api/v1"
IDENT = [1, 0, 0, 0, 0, 0, 0.5]


def test_camera_capture_proposals_and_pair(api):
    """Real synthetic camera + built-in proposer, through the REST API."""
    r = api.post(V1 + "/captures", json={"object": "005_tomato_soup_can", "seed": 7})
    assert r.status_code == 201, r.text
    cap = r.json()
    assert cap["source"] == "synthetic" and cap["seed"] == 7 and cap["object_pose"] is not None
    assert api.get(V1 + f"/captures/{cap['id']}/proposals").json() == []
    props = api.post(V1 + f"/captures/{cap['id']}/proposals", json={"top": 5})
    assert props.status_code == 200, props.text
    props = props.json()
    assert 1 <= len(props) <= 5 and [p["rank"] for p in props] == list(range(len(props)))
    again = api.post(V1 + f"/captures/{cap['id']}/proposals").json()
    assert [p["id"] for p in again] == [p["id"] for p in props]  # proposer ran once
    pair = api.post(V1 + "/pairs", json={"capture_id": cap["id"], "proposal_id": props[0]["id"],
                                         "soft_pose": props[0]["pose"]})
    assert pair.status_code == 201 and pair.json()["rigid_pose"] == pytest.approx(props[0]["pose"])
    bad = api.post(V1 + "/captures", json={"object": "no_such_object"})
    assert bad.status_code == 422 and bad.json()["field"] == "object"


def test_pair_crud_filters_delete_undo(api):
    cap, props = capture_with_proposals(api.ctx, api.operator, n=3)
    ids = []
    for p in props:
        r = api.post(V1 + "/pairs", json={"capture_id": cap.id, "proposal_id": p.id,
                                          "soft_pose": p.pose})
        assert r.status_code == 201
        body = r.json()
        assert body["operator_id"] == api.operator.id and body["created_at"].endswith("Z")
        ids.append(body["id"])
    listed = api.get(V1 + "/pairs").json()
    assert [p["id"] for p in listed] == ids[::-1]
    assert len(api.get(V1 + "/pairs", params={"category": "cylindrical"}).json()) == 3
    assert api.get(V1 + "/pairs", params={"category": "flat"}).json() == []
    assert len(api.get(V1 + "/pairs", params={"object": "005_tomato_soup_can",
                                              "operator_id": api.operator.id}).json()) == 3
    assert api.get(V1 + "/pairs", params={"operator_id": api.admin.id}).json() == []
    since = listed[0]["created_at"]
    assert [p["id"] for p in api.get(V1 + "/pairs", params={"since": since}).json()] == [ids[-1]]
    assert api.get(V1 + "/pairs", params={"until": "2000-01-01T00:00:00Z"}).json() == []
    assert api.get(V1 + "/pairs", params={"limit": 1}).json()[0]["id"] == ids[-1]

    d = api.delete(V1 + f"/pairs/{ids[0]}", admin=True)
    assert d.status_code == 200 and d.json()["deleted_at"] is not None
    assert d.json()["deleted_by_id"] == api.admin.id
    assert len(api.get(V1 + "/pairs").json()) == 2
    assert len(api.get(V1 + "/pairs", params={"include_deleted": True}).json()) == 3
    u = api.post(V1 + f"/pairs/{ids[0]}/undo", admin=True)
    assert u.status_code == 200 and u.json()["deleted_at"] is None
    assert len(api.get(V1 + "/pairs").json()) == 3
    assert api.get(V1 + f"/pairs/{ids[1]}").json()["id"] == ids[1]
    assert api.get(V1 + "/pairs/999").status_code == 404
    assert api.delete(V1 + "/pairs/999", admin=True).json()["field"] == "pair_id"


def test_pair_uid_retry_is_idempotent(api):
    cap, props = capture_with_proposals(api.ctx, api.operator, n=2)
    body = {"capture_id": cap.id, "proposal_id": props[0].id, "soft_pose": props[0].pose,
            "uid": str(uuid.uuid4())}
    a = api.post(V1 + "/pairs", json=body).json()
    b = api.post(V1 + "/pairs", json=body).json()
    assert a["id"] == b["id"]
    c = api.post(V1 + "/pairs", json={**body, "proposal_id": props[1].id})
    assert c.status_code == 409 and c.json()["field"] == "uid"


BAD = [
    ("non-unit", lambda c, p: {"soft_pose": [1, 0, 0, 0.3, 0, 0, 0]}, 422, "soft_pose", "norm"),
    ("zero quat", lambda c, p: {"soft_pose": [0, 0, 0, 0, 0, 0, 0]}, 422, "soft_pose", "norm"),
    ("6 numbers", lambda c, p: {"soft_pose": [1, 0, 0, 0, 0, 0]}, 422, "soft_pose", "7"),
    ("8 numbers", lambda c, p: {"soft_pose": [1, 0, 0, 0, 0, 0, 0, 0]}, 422, "soft_pose", "7"),
    ("string", lambda c, p: {"soft_pose": ["a", 0, 0, 0, 0, 0, 0]}, 422, "soft_pose.0",
     "number"),
    ("unknown capture", lambda c, p: {"capture_id": 9999, "proposal_id": 9999}, 404,
     "capture_id", "no capture"),
    ("unknown proposal", lambda c, p: {"proposal_id": 9999}, 404, "proposal_id", "no proposal"),
    ("zero id", lambda c, p: {"capture_id": 0}, 422, "capture_id", "greater"),
    ("huge id", lambda c, p: {"proposal_id": 2**70}, 422, "proposal_id", "less"),
    ("missing", lambda c, p: {"soft_pose": None}, 422, "soft_pose", "list"),
    ("extra field", lambda c, p: {"colour": "red"}, 422, "colour", "extra"),
    ("bad uid", lambda c, p: {"uid": "x" * 36}, 422, "uid", "pattern"),
]


@pytest.mark.parametrize("case", BAD, ids=[b[0] for b in BAD])
def test_bad_pair_requests(api, case):
    _n, patch, status, field, msg = case
    cap, props = capture_with_proposals(api.ctx, api.operator, n=2)
    body = {"capture_id": cap.id, "proposal_id": props[0].id, "soft_pose": props[0].pose,
            **patch(cap, props)}
    before = storage_counts(api.ctx)
    r = api.post(V1 + "/pairs", json=body)
    assert r.status_code == status, r.text
    assert r.json()["field"] == field and msg.lower() in r.json()["detail"].lower(), r.json()
    assert storage_counts(api.ctx) == before


def test_nan_and_infinity_json_literals_are_rejected(api):
    cap, props = capture_with_proposals(api.ctx, api.operator, n=1)
    before = storage_counts(api.ctx)
    for literal in ("NaN", "Infinity", "-Infinity"):
        raw = (f'{{"capture_id": {cap.id}, "proposal_id": {props[0].id}, '
               f'"soft_pose": [{literal}, 0, 0, 0, 0, 0, 0]}}')
        r = api.post(V1 + "/pairs", content=raw, headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and r.json()["field"].startswith("soft_pose"), r.text
    assert storage_counts(api.ctx) == before


def test_trials_create_label_and_bad_input(api):
    cap, props = capture_with_proposals(api.ctx, api.operator, n=1)
    r = api.post(V1 + "/trials", json={"capture_id": cap.id, "pose": props[0].pose,
                                       "pose_source": "rigid", "blind": True})
    assert r.status_code == 201, r.text
    t = r.json()
    assert t["outcome"] == "pending" and t["blind"] is True and t["operator_id"] == api.operator.id
    lab = api.post(V1 + f"/trials/{t['id']}/label", json={"outcome": "success"}, admin=True)
    assert lab.status_code == 200
    assert lab.json()["outcome"] == "success" and lab.json()["labelled_by_id"] == api.admin.id
    assert api.get(V1 + "/trials", params={"outcome": "success"}).json()[0]["id"] == t["id"]
    assert api.get(V1 + f"/trials/{t['id']}").json()["outcome_source"] == "operator"
    before = storage_counts(api.ctx)
    cases = [
        ({"capture_id": cap.id, "pose": IDENT, "pose_source": "x"}, 422, "pose_source"),
        ({"capture_id": cap.id, "pose": [1, 1, 0, 0, 0, 0, 0]}, 422, "pose"),
        ({"capture_id": 12345, "pose": IDENT}, 404, "capture_id"),
        ({"capture_id": cap.id, "pose": IDENT, "outcome": "success"}, 422, "outcome_source"),
        ({"capture_id": cap.id, "pose": IDENT, "model_version_id": 5}, 404, "model_version_id"),
    ]
    for body, status, field in cases:
        r = api.post(V1 + "/trials", json=body)
        assert (r.status_code, r.json()["field"]) == (status, field), r.text
    assert api.post(V1 + "/trials/999/label", json={"outcome": "failure"}).status_code == 404
    r = api.post(V1 + f"/trials/{t['id']}/label", json={"outcome": "maybe"})
    assert r.status_code == 422 and r.json()["field"] == "outcome"
    assert storage_counts(api.ctx) == before
