"""Operator tokens and roles.

A token is 32 random bytes, URL-safe base64 (``secrets.token_urlsafe(32)``), shown once
at creation; the database keeps only ``sha256(token)`` as hex (:func:`hash_token`).
Requests carry it as ``Authorization: Bearer <token>``. Roles: ``operator`` (capture,
propose, save pairs, trials) and ``admin`` (also operator management, delete/undo,
retraining and model activation). A disabled operator cannot authenticate.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import re
import secrets

from sqlmodel import Session, col, select

from db.models import ROLE_VALUES, Operator

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.@-]{0,63}$")


class AuthError(ValueError):
    """Bad operator input; ``field`` names it (HTTP 422)."""

    status_code = 422

    def __init__(self, message: str, field: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


class NameTaken(AuthError):
    """The operator name is already used (HTTP 409)."""

    status_code = 409


def hash_token(token: str) -> str:
    """``sha256(token)`` as 64 hex characters."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def new_token() -> str:
    return secrets.token_urlsafe(32)


def validate_name(name: str) -> str:
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise AuthError("1–64 characters: letters, digits, '_', '.', '@', '-' (no spaces)", "name")
    return name


def validate_role(role: str) -> str:
    if role not in ROLE_VALUES:
        raise AuthError(f"must be one of {', '.join(ROLE_VALUES)}", "role")
    return role


def create_operator(session: Session, name: str, role: str = "operator") -> tuple[Operator, str]:
    """Add an operator (flushed, not committed); return it and its plain token (shown once).

    Raises :class:`AuthError` (field ``name``) when the name is invalid or taken.
    """
    validate_name(name)
    validate_role(role)
    if session.exec(select(Operator).where(col(Operator.name) == name)).first() is not None:
        raise NameTaken(f"an operator named {name!r} already exists", "name")
    token = new_token()
    op = Operator(name=name, role=role, token_hash=hash_token(token))
    session.add(op)
    session.flush()
    return op, token


def authenticate(session: Session, token: str | None) -> Operator | None:
    """The enabled operator holding ``token``, or None."""
    if not token or len(token) > 256:
        return None
    digest = hash_token(token)
    op = session.exec(select(Operator).where(col(Operator.token_hash) == digest)).first()
    if op is None or op.disabled or not hmac.compare_digest(op.token_hash, digest):
        return None
    return op


def is_admin(operator: Operator | None) -> bool:
    return operator is not None and operator.role == "admin" and not operator.disabled


def has_admin(session: Session) -> bool:
    """True when at least one enabled admin exists (``serve`` on a non-loopback host needs one)."""
    q = select(Operator).where(col(Operator.role) == "admin", col(Operator.disabled).is_(False))
    return session.exec(q).first() is not None


def rotate_token(session: Session, operator: Operator) -> str:
    """Give ``operator`` a new token (the old one stops working); return it."""
    token = new_token()
    operator.token_hash = hash_token(token)
    session.add(operator)
    session.flush()
    return token


class BindRefused(RuntimeError):
    """``serve`` asked to listen beyond loopback while no admin exists."""


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host in ("localhost", "localhost.localdomain"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def ensure_bind_allowed(session: Session, host: str) -> None:
    """Raise :class:`BindRefused` when ``host`` is not loopback and no enabled admin exists
    (DESIGN §8: binding elsewhere requires tokens, so someone must be able to issue them)."""
    if is_loopback(host) or has_admin(session):
        return
    raise BindRefused(
        f"host: refusing to listen on {host!r} (not loopback) before an admin exists; create "
        "one with `softgrasp db create-operator NAME --role admin` (its token is printed "
        "once), or bind 127.0.0.1")
