"""``/api/v1/operators``: who may use the system (admin only, except ``GET /operators/me``).

``POST /operators`` returns the new operator's bearer token once (only its sha256 is
stored). ``PATCH /operators/{id}`` changes role / disables; ``POST
/operators/{id}/token`` issues a new token (the old one stops working).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path, status
from sqlmodel import col, select

from app.auth import create_operator, rotate_token
from app.deps import AdminOperator, ContextDep, CurrentOperator, invalidate_auth_cache
from db.models import Operator
from db.schemas import MAX_ID, OperatorCreate, OperatorCreated, OperatorPublic, OperatorUpdate

router = APIRouter(prefix="/operators", tags=["operators"])
OperatorId = Annotated[int, Path(ge=1, le=MAX_ID)]


@router.get("/me", response_model=OperatorPublic)
def me(operator: CurrentOperator) -> Operator:
    return operator


@router.get("", response_model=list[OperatorPublic])
def list_operators(ctx: ContextDep, _admin: AdminOperator) -> list[Operator]:
    with ctx.session() as s:
        return list(s.exec(select(Operator).order_by(col(Operator.id))).all())


@router.post("", response_model=OperatorCreated, status_code=status.HTTP_201_CREATED)
def add_operator(body: OperatorCreate, ctx: ContextDep, _admin: AdminOperator) -> dict:
    with ctx.transaction() as s:
        op, token = create_operator(s, body.name, body.role)
    return {**OperatorPublic.model_validate(op).model_dump(), "token": token}


def _get(s, operator_id: int) -> Operator:
    op = s.get(Operator, operator_id)
    if op is None:
        raise HTTPException(404, detail=f"operator_id: no operator with id {operator_id}")
    return op


@router.patch("/{operator_id}", response_model=OperatorPublic)
def update_operator(operator_id: OperatorId, body: OperatorUpdate, ctx: ContextDep,
                    admin: AdminOperator) -> Operator:
    with ctx.transaction() as s:
        op = _get(s, operator_id)
        if op.id == admin.id and (body.disabled or body.role == "operator"):
            raise HTTPException(409, detail="operator_id: an admin cannot disable or demote "
                                            "themselves")
        if body.role is not None:
            op.role = body.role
        if body.disabled is not None:
            op.disabled = body.disabled
        s.add(op)
        s.flush()
    invalidate_auth_cache(ctx)
    return op


@router.post("/{operator_id}/token", response_model=OperatorCreated)
def new_token(operator_id: OperatorId, ctx: ContextDep, _admin: AdminOperator) -> dict:
    with ctx.transaction() as s:
        op = _get(s, operator_id)
        token = rotate_token(s, op)
    invalidate_auth_cache(ctx)
    return {**OperatorPublic.model_validate(op).model_dump(), "token": token}
