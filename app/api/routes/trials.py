"""``/api/v1/trials``: record a trial (a pose executed on a capture) and label its outcome."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, status

from app import services
from app.deps import ContextDep, CurrentOperator
from db.models import Trial
from db.schemas import MAX_ID, Outcome, TrialCreate, TrialLabel, TrialPublic

router = APIRouter(prefix="/trials", tags=["trials"])
TrialId = Annotated[int, Path(ge=1, le=MAX_ID)]


@router.post("", response_model=TrialPublic, status_code=status.HTTP_201_CREATED)
def create_trial(body: TrialCreate, ctx: ContextDep, operator: CurrentOperator) -> Trial:
    return services.create_trial(
        ctx, body.capture_id, body.pose, operator, pose_source=body.pose_source,
        gripper=body.gripper, pair_id=body.pair_id, model_version_id=body.model_version_id,
        blind=body.blind, outcome=body.outcome, outcome_source=body.outcome_source,
        suggested_outcome=body.suggested_outcome, measurements=body.measurements)


@router.get("", response_model=list[TrialPublic])
def list_trials(
    ctx: ContextDep,
    _op: CurrentOperator,
    capture_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
    outcome: Outcome | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[Trial]:
    return services.list_trials(ctx, capture_id=capture_id, outcome=outcome, limit=limit,
                                offset=offset)


@router.get("/{trial_id}", response_model=TrialPublic)
def get_trial(trial_id: TrialId, ctx: ContextDep, _op: CurrentOperator) -> Trial:
    return services.get_trial(ctx, trial_id)


@router.post("/{trial_id}/label", response_model=TrialPublic)
def label_trial(trial_id: TrialId, body: TrialLabel, ctx: ContextDep,
                operator: CurrentOperator) -> Trial:
    return services.label_trial(ctx, trial_id, body.outcome, operator,
                                outcome_source=body.outcome_source)
