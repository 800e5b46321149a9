"""``/api/v1/captures``: take or upload depth captures, read them back, run proposals.

* ``POST /captures`` ``{"object": ..., "seed": ...}`` — capture from the configured camera.
* ``POST /captures/upload`` (multipart) — ``depth`` (16-bit PNG, required), ``color``
  (8-bit PNG), ``intrinsics`` (JSON: fx, fy, ppx, ppy, width, height[, model, coeffs]),
  ``depth_scale`` (m/unit, default 0.001), ``T_base_camera`` (JSON 7 numbers, default
  identity), ``object`` and ``category`` (needed for objects outside the library).
* ``GET /captures``, ``GET /captures/{id}`` — metadata.
* ``GET /captures/{id}/depth.png`` (16-bit), ``/color.png`` — the stored images.
* ``GET /captures/{id}/cloud?stride=&max_depth=`` — point cloud binary: packed
  little-endian records ``float32 x, y, z`` (metres, camera frame) + ``uint8 r, g, b``
  (15 bytes/point; header ``X-Point-Count``), see :mod:`app.services.images`.
* ``GET /captures/{id}/proposals`` — stored proposals; ``POST`` runs the proposer once.
"""

from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, File, Form, HTTPException, Path, Query, Response, UploadFile, status
from pydantic import ValidationError
from sqlmodel import col, select

from app import services
from app.deps import ContextDep, CurrentOperator
from app.services.errors import InvalidInput
from app.services.images import CLOUD_FORMAT, cloud_to_bytes
from db.models import Capture, ObjectInfo
from db.schemas import (
    MAX_ID,
    CaptureCreate,
    CapturePublic,
    IntrinsicsIn,
    ProposalPublic,
    ProposalRequest,
)

router = APIRouter(prefix="/captures", tags=["captures"])
CaptureId = Annotated[int, Path(ge=1, le=MAX_ID)]


def capture_public(ctx, cap: Capture) -> dict:
    obj = None
    if cap.object_id is not None:
        with ctx.session() as s:
            obj = s.get(ObjectInfo, cap.object_id)
    data = CapturePublic.model_validate(cap).model_dump()
    data.update(object=obj.name if obj else None, category=obj.category if obj else None,
                has_color=cap.color_blob is not None)
    return data


def _camera_error(exc: Exception) -> HTTPException:
    return HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE,
                         detail=f"camera: capture failed ({type(exc).__name__}: {exc})")


@router.post("", response_model=CapturePublic, status_code=status.HTTP_201_CREATED)
def create_capture(body: CaptureCreate, ctx: ContextDep, operator: CurrentOperator) -> dict:
    try:
        cap = services.create_capture(ctx, operator, object_name=body.object, seed=body.seed)
    except (services.ServiceError, ValueError):
        raise
    except (RuntimeError, ImportError, OSError) as exc:
        raise _camera_error(exc) from exc
    return capture_public(ctx, cap)


def _parse_json_field(text: str | None, field: str):
    if text is None or text == "":
        return None
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise InvalidInput("must be valid JSON", field) from None


@router.post("/upload", response_model=CapturePublic, status_code=status.HTTP_201_CREATED)
def upload_capture(
    ctx: ContextDep,
    operator: CurrentOperator,
    depth: Annotated[UploadFile, File(description="16-bit single-channel PNG, sensor units")],
    intrinsics: Annotated[str, Form(description="JSON: fx, fy, ppx, ppy, width, height")],
    color: Annotated[UploadFile | None, File(description="8-bit RGB PNG")] = None,
    depth_scale: Annotated[float, Form(gt=0, lt=1, allow_inf_nan=False)] = 0.001,
    T_base_camera: Annotated[str | None, Form(description="JSON list of 7 numbers")] = None,
    object: Annotated[str | None, Form(max_length=128, pattern=r"^[^\x00-\x1f\x7f]+$")] = None,
    category: Annotated[str | None, Form(max_length=16)] = None,
) -> dict:
    raw = _parse_json_field(intrinsics, "intrinsics")
    try:
        intr = IntrinsicsIn.model_validate(raw).model_dump()
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ()))
        raise InvalidInput(err.get("msg", "invalid"),
                           f"intrinsics.{loc}" if loc else "intrinsics") from None
    T = _parse_json_field(T_base_camera, "T_base_camera")
    depth_bytes = depth.file.read()
    color_bytes = color.file.read() if color is not None else None
    cap = services.upload_capture(
        ctx, operator, depth_bytes, intr, depth_scale=depth_scale, color_png=color_bytes or None,
        T_base_camera=T, object_name=object or None, category=category or None)
    return capture_public(ctx, cap)


@router.get("", response_model=list[CapturePublic])
def list_captures(
    ctx: ContextDep,
    _op: CurrentOperator,
    object: Annotated[str | None, Query(max_length=128)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[dict]:
    q = select(Capture)
    if object is not None:
        q = q.join(ObjectInfo, col(ObjectInfo.id) == col(Capture.object_id)).where(
            col(ObjectInfo.name) == object)
    q = q.order_by(col(Capture.created_at).desc(), col(Capture.id).desc()).offset(offset).limit(
        limit)
    with ctx.session() as s:
        caps = list(s.exec(q).all())
    return [capture_public(ctx, c) for c in caps]


@router.get("/{capture_id}", response_model=CapturePublic)
def get_capture(capture_id: CaptureId, ctx: ContextDep, _op: CurrentOperator) -> dict:
    return capture_public(ctx, services.get_capture(ctx, capture_id))


_PNG = {200: {"content": {"image/png": {}}, "description": "PNG image"}}


@router.get("/{capture_id}/depth.png", response_class=Response, responses=_PNG)
def depth_png(capture_id: CaptureId, ctx: ContextDep, _op: CurrentOperator) -> Response:
    cap = services.get_capture(ctx, capture_id)
    return Response(ctx.blobs.get(cap.depth_blob), media_type="image/png",
                    headers={"X-Depth-Scale": repr(float(cap.depth_scale)),
                             "Cache-Control": "private, max-age=31536000, immutable"})


@router.get("/{capture_id}/color.png", response_class=Response, responses=_PNG)
def color_png(capture_id: CaptureId, ctx: ContextDep, _op: CurrentOperator) -> Response:
    cap = services.get_capture(ctx, capture_id)
    if cap.color_blob is None:
        raise HTTPException(404, detail=f"capture_id: capture {capture_id} has no colour image")
    return Response(ctx.blobs.get(cap.color_blob), media_type="image/png",
                    headers={"Cache-Control": "private, max-age=31536000, immutable"})


@router.get("/{capture_id}/cloud", response_class=Response,
            responses={200: {"content": {"application/octet-stream": {}},
                             "description": CLOUD_FORMAT}})
def cloud(
    capture_id: CaptureId,
    ctx: ContextDep,
    _op: CurrentOperator,
    stride: Annotated[int, Query(ge=1, le=16)] = 1,
    max_depth: Annotated[float | None, Query(gt=0, le=100, allow_inf_nan=False)] = None,
) -> Response:
    cap = services.get_capture(ctx, capture_id)
    pts = services.capture_cloud(ctx, cap, stride=stride, max_depth=max_depth)
    return Response(cloud_to_bytes(pts), media_type="application/octet-stream",
                    headers={"X-Point-Count": str(len(pts)), "X-Point-Format": CLOUD_FORMAT})


@router.get("/{capture_id}/proposals", response_model=list[ProposalPublic])
def get_proposals(capture_id: CaptureId, ctx: ContextDep, _op: CurrentOperator) -> list:
    services.get_capture(ctx, capture_id)
    return services.list_proposals(ctx, capture_id)


@router.post("/{capture_id}/proposals", response_model=list[ProposalPublic])
def run_proposals(capture_id: CaptureId, ctx: ContextDep, _op: CurrentOperator,
                  body: ProposalRequest | None = None) -> list:
    body = body or ProposalRequest()
    cap = services.get_capture(ctx, capture_id)
    try:
        return services.run_proposals(ctx, cap, top=body.top, rerun=body.rerun)
    except (services.ServiceError, ValueError):
        raise
    except (RuntimeError, ImportError, OSError) as exc:
        raise HTTPException(status.HTTP_503_SERVICE_UNAVAILABLE,
                            detail=f"proposer: failed ({type(exc).__name__}: {exc})") from exc
