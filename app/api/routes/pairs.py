"""``/api/v1/pairs``: save rigid→soft pairs, list with filters, soft delete and undo (admin).

List filters: ``object``, ``category``, ``operator_id``, ``capture_id``, ``since`` /
``until`` (ISO-8601; naive = UTC), ``include_deleted``; newest first, ``limit``/``offset``.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Path, Query, status

from app import services
from app.deps import AdminOperator, ContextDep, CurrentOperator
from db.models import GraspPair
from db.schemas import MAX_ID, Category, PairCreate, PairPublic
from db.types import as_utc

router = APIRouter(prefix="/pairs", tags=["pairs"])
PairId = Annotated[int, Path(ge=1, le=MAX_ID)]


@router.post("", response_model=PairPublic, status_code=status.HTTP_201_CREATED)
def save_pair(body: PairCreate, ctx: ContextDep, operator: CurrentOperator) -> GraspPair:
    return services.save_pair(ctx, body.capture_id, body.proposal_id, body.soft_pose, operator,
                              uid=body.uid)


@router.get("", response_model=list[PairPublic])
def list_pairs(
    ctx: ContextDep,
    _op: CurrentOperator,
    object: Annotated[str | None, Query(max_length=128)] = None,
    category: Category | None = None,
    operator_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
    capture_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
    since: datetime | None = None,
    until: datetime | None = None,
    include_deleted: bool = False,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[GraspPair]:
    return services.list_pairs(
        ctx, object_name=object, category=category, operator_id=operator_id,
        capture_id=capture_id, since=as_utc(since) if since else None,
        until=as_utc(until) if until else None, include_deleted=include_deleted,
        limit=limit, offset=offset)


@router.get("/{pair_id}", response_model=PairPublic)
def get_pair(pair_id: PairId, ctx: ContextDep, _op: CurrentOperator) -> GraspPair:
    return services.get_pair(ctx, pair_id)


@router.delete("/{pair_id}", response_model=PairPublic)
def delete_pair(pair_id: PairId, ctx: ContextDep, admin: AdminOperator) -> GraspPair:
    return services.delete_pair(ctx, pair_id, admin)


@router.post("/{pair_id}/undo", response_model=PairPublic)
def undo_delete(pair_id: PairId, ctx: ContextDep, admin: AdminOperator) -> GraspPair:
    return services.undo_delete(ctx, pair_id, admin)
