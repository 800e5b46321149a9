"""Jobs: ``POST /jobs`` (admin) · ``GET /jobs`` · ``GET /jobs/{id}`` · ``POST /jobs/{id}/cancel``
(admin) · ``GET /jobs/{id}/events`` (Server-Sent Events of progress).

The SSE stream polls the job row every 0.5 s and sends ``event: progress`` with
``{"job": <JobPublic without loss_history>, "history": [...], "history_reset": bool}``:
the first event carries the whole loss history (``history_reset: true``), later ones only
the points added since. It ends with ``event: end`` once the job is in a terminal state.
A ``: keep-alive`` comment goes out every 15 s. Authorization as every route (bearer).
"""

from __future__ import annotations

import asyncio
import json
import time
from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, Field
from sqlalchemy import select
from starlette.concurrency import run_in_threadpool

from app.deps import AdminOperator, ContextDep, CurrentOperator
from app.worker.claim import TERMINAL_STATES, as_utc, queue_position, request_cancel
from app.worker.enqueue import EnqueueError, enqueue_job
from db.models import JOB_STATE_VALUES, TrainingJob
from db.schemas import MAX_ID

IdPath = Annotated[int, Path(ge=1, le=MAX_ID)]
router = APIRouter(tags=["jobs"])


class JobCreate(BaseModel):
    kind: Literal["retrain", "collect"] = "retrain"
    config: dict[str, Any] = Field(default_factory=dict,
                                   description="retrain: epochs, ae_epochs, rot_mode, "
                                   "retrain_ae, seed, batch_size, patience")


class JobPublic(BaseModel):
    id: int
    kind: str
    state: str
    progress: dict[str, Any]
    message: str
    config: dict[str, Any]
    loss_history: list[dict[str, Any]] | None = None
    worker_id: str | None
    heartbeat_at: datetime | None
    cancel_requested: bool
    result_model_id: int | None
    operator_id: int | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    queue_position: int | None = None


def to_public(job: TrainingJob, *, history: bool = True, position: int | None = None) -> JobPublic:
    return JobPublic(
        id=job.id, kind=job.kind, state=job.state, progress=job.progress or {},
        message=job.message or "", config=job.config or {},
        loss_history=(job.loss_history or []) if history else None,
        worker_id=job.worker_id, heartbeat_at=as_utc(job.heartbeat_at),
        cancel_requested=bool(job.cancel_requested), result_model_id=job.result_model_id,
        operator_id=job.operator_id, created_at=as_utc(job.created_at),
        started_at=as_utc(job.started_at), finished_at=as_utc(job.finished_at),
        queue_position=position,
    )


def _get(ctx, job_id: int) -> TrainingJob:
    with ctx.session() as s:
        job = s.get(TrainingJob, job_id)
    if job is None:
        raise HTTPException(404, detail=f"job_id: no job with id {job_id}")
    return job


@router.post("/jobs", status_code=201, response_model=JobPublic)
def create_job(body: JobCreate, ctx: ContextDep, operator: AdminOperator) -> JobPublic:
    """Queue a job (admin). A retrain needs enough pairs; a second one waits in the queue."""
    try:
        job = enqueue_job(ctx, body.kind, body.config, operator)
    except EnqueueError as exc:
        raise HTTPException(exc.status, detail=str(exc)) from None
    return to_public(job, position=queue_position(ctx.engine, job.id))


@router.get("/jobs", response_model=list[JobPublic])
def list_jobs(
    ctx: ContextDep,
    operator: CurrentOperator,
    state: str | None = Query(None, description="filter: " + ", ".join(JOB_STATE_VALUES)),
    limit: int = Query(50, ge=1, le=500),
) -> list[JobPublic]:
    """Newest first, without loss histories."""
    if state is not None and state not in JOB_STATE_VALUES:
        raise HTTPException(422, detail=f"state: must be one of {', '.join(JOB_STATE_VALUES)}")
    q = select(TrainingJob).order_by(TrainingJob.id.desc()).limit(limit)  # type: ignore[union-attr]
    if state is not None:
        q = q.where(TrainingJob.state == state)
    with ctx.session() as s:
        jobs = s.execute(q).scalars().all()
    queued = sorted(j.id for j in jobs if j.state == "queued")
    return [to_public(j, history=False,
                      position=queued.index(j.id) if j.id in queued else None) for j in jobs]


@router.get("/jobs/{job_id}", response_model=JobPublic)
def get_job(job_id: IdPath, ctx: ContextDep, operator: CurrentOperator) -> JobPublic:
    job = _get(ctx, job_id)
    pos = queue_position(ctx.engine, job_id) if job.state == "queued" else None
    return to_public(job, position=pos)


@router.post("/jobs/{job_id}/cancel", response_model=JobPublic)
def cancel_job(job_id: IdPath, ctx: ContextDep, operator: AdminOperator) -> JobPublic:
    """Queued → cancelled at once; running → the worker stops within one epoch."""
    job = _get(ctx, job_id)
    if job.state in TERMINAL_STATES:
        raise HTTPException(409, detail=f"job_id: job {job_id} is already {job.state}")
    request_cancel(ctx.engine, job_id)
    return to_public(_get(ctx, job_id))


def _sse(event: str, data: Any) -> bytes:
    return f"event: {event}\ndata: {json.dumps(data, default=str)}\n\n".encode()


@router.get("/jobs/{job_id}/events", response_class=StreamingResponse,
            responses={200: {"content": {"text/event-stream": {}}}})
async def job_events(job_id: IdPath, request: Request, ctx: ContextDep,
                     operator: CurrentOperator,
                     poll_s: float = Query(0.5, ge=0.1, le=10)) -> StreamingResponse:
    """Server-Sent Events: progress of one job until it finishes."""
    await run_in_threadpool(_get, ctx, job_id)  # 404 before the stream starts

    async def stream():
        sent: list[dict] | None = None
        last_payload = None
        last_beat = time.monotonic()
        yield b"retry: 2000\n\n"
        while True:
            job = await run_in_threadpool(_get, ctx, job_id)
            history = list(job.loss_history or [])
            public = to_public(job, history=False).model_dump(mode="json")
            if sent is None or len(history) < len(sent) or history[: len(sent)] != sent:
                delta, reset = history, True
            else:
                delta, reset = history[len(sent):], False
            payload = {"job": public, "history": delta, "history_reset": reset}
            key = json.dumps([public["state"], public["progress"], public["message"],
                              len(history), reset])
            if key != last_payload:
                yield _sse("progress", payload)
                last_payload, sent = key, history
                last_beat = time.monotonic()
            if job.state in TERMINAL_STATES:
                yield _sse("end", {"state": job.state, "message": job.message})
                return
            if time.monotonic() - last_beat > 15:
                yield b": keep-alive\n\n"
                last_beat = time.monotonic()
            if await request.is_disconnected():
                return
            await asyncio.sleep(poll_s)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
