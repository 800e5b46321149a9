"""``POST /captures/{id}/preview``: the active CFM model's soft pose for a rigid pose.

Body ``{"pose": [qw, qx, qy, qz, tx, ty, tz], "method": "dopri5" | "euler"}`` (camera
frame of the capture). Response ``{"pose": [7], "trajectory": [[7], ...],
"model_version_id", "capture_id", "method", "time_ms"}``. 409 with a clear message when
no model is active (or the active one cannot be loaded); 422 naming ``pose`` for a bad
pose; 404 for an unknown capture. The AE latent is cached per capture
(:class:`app.registry.ModelRegistry`).
"""

from __future__ import annotations

import time
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Path
from pydantic import BaseModel, Field

from app.deps import ContextDep, CurrentOperator
from app.registry import ModelLoadError, NoActiveModel, get_registry
from collector.geometry import PoseError
from db.models import Capture
from db.schemas import MAX_ID

IdPath = Annotated[int, Path(ge=1, le=MAX_ID)]
router = APIRouter(tags=["preview"])


class PreviewRequest(BaseModel):
    pose: list[float] = Field(..., min_length=7, max_length=7,
                              description="rigid grasp [qw,qx,qy,qz,tx,ty,tz], camera frame")
    method: Literal["dopri5", "euler"] = "dopri5"


class PreviewResponse(BaseModel):
    pose: list[float]
    trajectory: list[list[float]]
    model_version_id: int
    capture_id: int
    method: str
    time_ms: float


@router.post("/captures/{capture_id}/preview", response_model=PreviewResponse)
def preview(capture_id: IdPath, body: PreviewRequest, ctx: ContextDep,
            operator: CurrentOperator) -> PreviewResponse:
    with ctx.session() as s:
        capture = s.get(Capture, capture_id)
    if capture is None:
        raise HTTPException(404, detail=f"capture_id: no capture with id {capture_id}")
    t0 = time.perf_counter()
    try:
        out = get_registry(ctx).preview(capture, body.pose, method=body.method)
    except PoseError as exc:
        raise HTTPException(422, detail=str(exc)) from None
    except NoActiveModel as exc:
        raise HTTPException(409, detail=str(exc)) from None
    except ModelLoadError as exc:
        raise HTTPException(409, detail=f"{exc}; activate another model version") from None
    return PreviewResponse(**out, capture_id=capture_id, method=body.method,
                           time_ms=round((time.perf_counter() - t0) * 1000, 3))
