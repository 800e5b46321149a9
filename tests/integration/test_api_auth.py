"""Bearer tokens, roles, operator management over the real app (SQLite)."""

from __future__ import annotations

from db.models import Operator
from tests.integration.db_helpers import api_fixture, storage_counts  # noqa: F401

V1 = "/api/v1"


def test_missing_and_bad_tokens_are_401(api):
    for path in ("/operators/me", "/pairs", "/captures", "/objects", "/trials"):
        r = api.client.get(V1 + path)
        assert r.status_code == 401, path
        assert r.json()["field"] == "Authorization"
        assert r.headers["www-authenticate"] == "Bearer"
    r = api.client.get(V1 + "/operators/me", headers={"Authorization": "Bearer nope"})
    assert r.status_code == 401 and "unknown" in r.json()["detail"]
    before = storage_counts(api.ctx)
    r = api.client.post(V1 + "/pairs", json={"capture_id": 1, "proposal_id": 1,
                                             "soft_pose": [1, 0, 0, 0, 0, 0, 0]})
    assert r.status_code == 401
    assert storage_counts(api.ctx) == before


def test_operator_cannot_call_admin_routes(api):
    before = storage_counts(api.ctx)
    r = api.post(V1 + "/operators", json={"name": "mallory", "role": "admin"})
    assert r.status_code == 403 and r.json()["field"] == "role"
    assert "admin" in r.json()["detail"]
    assert api.get(V1 + "/operators").status_code == 403
    assert api.delete(V1 + "/pairs/1").status_code == 403
    assert api.post(V1 + "/pairs/1/undo").status_code == 403
    assert storage_counts(api.ctx) == before


def test_admin_creates_operator_token_shown_once(api):
    r = api.post(V1 + "/operators", admin=True, json={"name": "bob"})
    assert r.status_code == 201
    body = r.json()
    token = body["token"]
    assert body["role"] == "operator" and body["created_at"].endswith("Z")
    me = api.client.get(V1 + "/operators/me", headers={"Authorization": f"Bearer {token}"})
    assert me.status_code == 200 and me.json()["name"] == "bob"
    listing = api.get(V1 + "/operators", admin=True).json()
    assert {o["name"] for o in listing} == {"admin", "alice", "bob"}
    assert all("token" not in o and "token_hash" not in o for o in listing)
    with api.ctx.session() as s:
        assert s.get(Operator, body["id"]).token_hash != token
    # duplicate name: 409 naming the field, nothing written
    before = storage_counts(api.ctx)
    dup = api.post(V1 + "/operators", admin=True, json={"name": "bob"})
    assert dup.status_code == 409 and dup.json()["field"] == "name"
    bad = api.post(V1 + "/operators", admin=True, json={"name": "bad name", "role": "x"})
    assert bad.status_code == 422 and {e["field"] for e in bad.json()["errors"]} == {"name",
                                                                                       "role"}
    assert storage_counts(api.ctx) == before


def test_disable_and_rotate(api):
    bob = api.post(V1 + "/operators", admin=True, json={"name": "bob"}).json()
    h = {"Authorization": f"Bearer {bob['token']}"}
    r = api.patch(V1 + f"/operators/{bob['id']}", admin=True, json={"disabled": True})
    assert r.status_code == 200 and r.json()["disabled"] is True
    assert api.client.get(V1 + "/operators/me", headers=h).status_code == 401
    api.patch(V1 + f"/operators/{bob['id']}", admin=True, json={"disabled": False})
    new = api.post(V1 + f"/operators/{bob['id']}/token", admin=True).json()["token"]
    assert api.client.get(V1 + "/operators/me", headers=h).status_code == 401
    assert api.client.get(V1 + "/operators/me",
                          headers={"Authorization": f"Bearer {new}"}).status_code == 200
    selfdemote = api.patch(V1 + f"/operators/{api.admin.id}", admin=True, json={"role": "operator"})
    assert selfdemote.status_code == 409
    assert api.patch(V1 + "/operators/999", admin=True, json={}).status_code == 404


def test_cors_closed_by_default_and_open_when_configured(api, tmp_path):
    r = api.client.options(V1 + "/pairs", headers={"Origin": "http://evil.example",
                                                   "Access-Control-Request-Method": "POST"})
    assert "access-control-allow-origin" not in r.headers
    from fastapi.testclient import TestClient

    from app.web import create_app

    settings = api.ctx.settings.model_copy(update={"cors_origins": ["http://lab.example"]})
    with TestClient(create_app(settings, context=api.ctx)) as c:
        r = c.options(V1 + "/pairs", headers={"Origin": "http://lab.example",
                                              "Access-Control-Request-Method": "POST"})
        assert r.headers["access-control-allow-origin"] == "http://lab.example"
        r = c.options(V1 + "/pairs", headers={"Origin": "http://evil.example",
                                              "Access-Control-Request-Method": "POST"})
        assert "access-control-allow-origin" not in r.headers
