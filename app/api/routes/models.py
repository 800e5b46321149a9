"""Model versions: ``GET /models`` · ``GET /models/{id}`` · ``POST /models/{id}/activate``
(admin) · ``POST /models/rollback`` (admin).

Activation loads the checkpoint first (a model that fails to load is refused with 409 and
nothing changes); the web process's previews switch to it at once, other processes
within ~1 s (:mod:`app.registry`). Rollback re-activates the previously active version.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query
from pydantic import BaseModel
from sqlalchemy import select

from app.deps import AdminOperator, ContextDep, CurrentOperator
from app.registry import ActivationError, ModelLoadError, activate_model, rollback_model
from app.worker.claim import as_utc
from db.models import MODEL_KIND_VALUES, ModelVersion
from db.schemas import MAX_ID

IdPath = Annotated[int, Path(ge=1, le=MAX_ID)]
router = APIRouter(tags=["models"])


class ModelPublic(BaseModel):
    id: int
    kind: str
    active: bool
    created_at: datetime
    activated_at: datetime | None
    dataset_fingerprint: str
    parent_ae_id: int | None
    job_id: int | None
    config: dict[str, Any]
    metrics: dict[str, Any]


def to_public(mv: ModelVersion) -> ModelPublic:
    return ModelPublic(
        id=mv.id, kind=mv.kind, active=bool(mv.active), created_at=as_utc(mv.created_at),
        activated_at=as_utc(mv.activated_at), dataset_fingerprint=mv.dataset_fingerprint,
        parent_ae_id=mv.parent_ae_id, job_id=mv.job_id, config=mv.config or {},
        metrics=mv.metrics or {},
    )


@router.get("/models", response_model=list[ModelPublic])
def list_models(ctx: ContextDep, operator: CurrentOperator,
                kind: str | None = Query(None, description="autoencoder or cfm"),
                limit: int = Query(100, ge=1, le=1000)) -> list[ModelPublic]:
    """Newest first."""
    if kind is not None and kind not in MODEL_KIND_VALUES:
        raise HTTPException(422, detail=f"kind: must be one of {', '.join(MODEL_KIND_VALUES)}")
    q = select(ModelVersion).order_by(ModelVersion.id.desc()).limit(limit)  # type: ignore[union-attr]
    if kind is not None:
        q = q.where(ModelVersion.kind == kind)
    with ctx.session() as s:
        return [to_public(m) for m in s.execute(q).scalars().all()]


@router.get("/models/{model_id}", response_model=ModelPublic)
def get_model(model_id: IdPath, ctx: ContextDep, operator: CurrentOperator) -> ModelPublic:
    with ctx.session() as s:
        mv = s.get(ModelVersion, model_id)
    if mv is None:
        raise HTTPException(404, detail=f"model_id: no model version with id {model_id}")
    return to_public(mv)


def _activation(fn, *args) -> ModelPublic:
    try:
        return to_public(fn(*args))
    except ActivationError as exc:
        raise HTTPException(exc.status, detail=str(exc)) from None
    except ModelLoadError as exc:
        raise HTTPException(409, detail=f"{exc}; the active model is unchanged") from None


@router.post("/models/rollback", response_model=ModelPublic)
def rollback(ctx: ContextDep, operator: AdminOperator) -> ModelPublic:
    """Re-activate the version that was active before the current one (admin)."""
    return _activation(rollback_model, ctx)


@router.post("/models/{model_id}/activate", response_model=ModelPublic)
def activate(model_id: IdPath, ctx: ContextDep, operator: AdminOperator) -> ModelPublic:
    """Make a CFM version the active one (admin); it must load."""
    return _activation(activate_model, ctx, model_id)
