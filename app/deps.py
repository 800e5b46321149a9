"""FastAPI dependencies: the context, a database session, the authenticated operator.

* ``ContextDep`` — the :class:`app.context.AppContext` stored on ``app.state.context``.
* ``SessionDep`` — a read session, closed after the request.
* ``CurrentOperator`` — the operator of ``Authorization: Bearer <token>``; 401 when the
  header is missing or the token unknown/disabled.
* ``AdminOperator`` — the same, 403 unless the role is ``admin``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlmodel import Session
from starlette.concurrency import run_in_threadpool

from app.auth import authenticate, hash_token
from app.context import AppContext
from db.models import Operator

bearer_scheme = HTTPBearer(auto_error=False, description="Operator token (shown once at creation)")


async def get_context(request: Request) -> AppContext:
    """(async: no I/O, so no thread-pool hop per request)"""
    ctx = getattr(request.app.state, "context", None)
    if ctx is None:  # pragma: no cover - create_app always sets it
        raise RuntimeError("app.state.context is not set; build the app with app.web.create_app")
    return ctx


ContextDep = Annotated[AppContext, Depends(get_context)]


def get_session(ctx: ContextDep) -> Iterator[Session]:
    with ctx.session() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]


AUTH_CACHE_TTL_S = 2.0


def invalidate_auth_cache(ctx: AppContext) -> None:
    """Forget cached token lookups (call after changing an operator's role/token/disabled)."""
    ctx.cache.pop("auth", None)


def _lookup(ctx: AppContext, token: str) -> Operator | None:
    with ctx.session() as session:
        return authenticate(session, token)


async def get_current_operator(
    ctx: ContextDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer_scheme)],
) -> Operator:
    """The token's operator. Lookups are cached for :data:`AUTH_CACHE_TTL_S` seconds per
    process (saves a database read and a thread hop per request); the operator routes
    invalidate the cache, so a change made through the API applies at once and one made
    by another process (CLI) within 2 s."""
    if credentials is None or not credentials.credentials:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="Authorization: a bearer token is required (Authorization: Bearer <token>)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    token = credentials.credentials
    cache: dict = ctx.cache.setdefault("auth", {})
    key = hash_token(token)
    hit = cache.get(key)
    now = time.monotonic()
    if hit is not None and hit[1] > now:
        return hit[0]
    op = await run_in_threadpool(_lookup, ctx, token)
    if op is None:
        cache.pop(key, None)
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="Authorization: unknown or disabled token",
            headers={"WWW-Authenticate": "Bearer"},
        )
    if len(cache) > 1000:
        cache.clear()
    cache[key] = (op, now + AUTH_CACHE_TTL_S)
    return op


CurrentOperator = Annotated[Operator, Depends(get_current_operator)]


async def get_admin_operator(operator: CurrentOperator) -> Operator:
    if operator.role != "admin":
        raise HTTPException(
            status.HTTP_403_FORBIDDEN,
            detail=f"role: this action needs the admin role (operator {operator.name!r} "
            f"has role {operator.role!r})",
        )
    return operator


AdminOperator = Annotated[Operator, Depends(get_admin_operator)]
