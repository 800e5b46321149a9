"""Operator tokens: only a hash stored, roles, disabled operators, bad names."""

from __future__ import annotations

import pytest
from sqlmodel import Session

from app.auth import (
    AuthError,
    NameTaken,
    authenticate,
    create_operator,
    has_admin,
    hash_token,
    rotate_token,
)
from db.engine import make_engine, migrate


@pytest.fixture
def session(tmp_path):
    engine = make_engine(f"sqlite:///{tmp_path}/auth.db")
    migrate(engine)
    with Session(engine) as s:
        yield s
    engine.dispose()


def test_token_roundtrip_stores_only_hash(session):
    op, token = create_operator(session, "alice", "admin")
    session.commit()
    assert op.token_hash == hash_token(token) and token not in op.token_hash
    assert len(token) >= 40
    assert authenticate(session, token).id == op.id
    assert authenticate(session, token + "x") is None
    assert authenticate(session, "") is None and authenticate(session, None) is None
    assert has_admin(session)


def test_disabled_and_rotated_tokens_stop_working(session):
    op, token = create_operator(session, "bob")
    assert not has_admin(session)
    new = rotate_token(session, op)
    assert authenticate(session, token) is None and authenticate(session, new).id == op.id
    op.disabled = True
    session.add(op)
    session.flush()
    assert authenticate(session, new) is None


@pytest.mark.parametrize("name,role,field", [
    ("", "operator", "name"), ("has space", "operator", "name"), ("x" * 65, "operator", "name"),
    ("ok", "root", "role"),
])
def test_bad_operator_input(session, name, role, field):
    with pytest.raises(AuthError) as exc:
        create_operator(session, name, role)
    assert exc.value.field == field


def test_duplicate_name(session):
    create_operator(session, "carol")
    with pytest.raises(NameTaken) as exc:
        create_operator(session, "carol")
    assert exc.value.field == "name" and exc.value.status_code == 409


def test_bind_beyond_loopback_needs_an_admin(session):
    from app.auth import BindRefused, ensure_bind_allowed, is_loopback

    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    ensure_bind_allowed(session, "127.0.0.1")
    with pytest.raises(BindRefused, match="admin"):
        ensure_bind_allowed(session, "0.0.0.0")
    create_operator(session, "op")  # an operator is not enough
    with pytest.raises(BindRefused):
        ensure_bind_allowed(session, "0.0.0.0")
    create_operator(session, "boss", "admin")
    ensure_bind_allowed(session, "0.0.0.0")
