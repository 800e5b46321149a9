"""``GET /captures/{id}/thumbnail.png?size=160``: an 8-bit preview of a capture's depth.

Valid depth (≠ 0) is mapped linearly from its 2nd–98th percentile to 255..40 (near is
bright), invalid pixels are black; the image is resized (area) so its longer side is
``size`` px. Results are cached per (capture, size) in the process (LRU, 2048 entries).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Annotated

import numpy as np
from fastapi import APIRouter, HTTPException, Path, Query
from fastapi.responses import Response

from app.deps import ContextDep, CurrentOperator
from db.models import Capture
from db.schemas import MAX_ID

IdPath = Annotated[int, Path(ge=1, le=MAX_ID)]
router = APIRouter(tags=["captures"])
_CACHE: OrderedDict[tuple[str, int], bytes] = OrderedDict()
_LOCK = threading.Lock()
_MAX = 2048


def depth_thumbnail(depth: np.ndarray, size: int) -> bytes:
    import cv2

    d = depth.astype(np.float32)
    valid = d > 0
    img = np.zeros(d.shape, np.uint8)
    if valid.any():
        lo, hi = np.percentile(d[valid], [2, 98])
        span = max(float(hi - lo), 1.0)
        v = np.clip((d - lo) / span, 0, 1)
        img = np.where(valid, (255 - 215 * v), 0).astype(np.uint8)
    h, w = img.shape
    scale = size / max(h, w)
    if scale < 1:
        img = cv2.resize(img, (max(1, round(w * scale)), max(1, round(h * scale))),
                         interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


@router.get("/captures/{capture_id}/thumbnail.png", response_class=Response,
            responses={200: {"content": {"image/png": {}}}})
def thumbnail(capture_id: IdPath, ctx: ContextDep, operator: CurrentOperator,
              size: int = Query(160, ge=16, le=640)) -> Response:
    with ctx.session() as s:
        cap = s.get(Capture, capture_id)
    if cap is None:
        raise HTTPException(404, detail=f"capture_id: no capture with id {capture_id}")
    key = (cap.depth_blob, size)
    with _LOCK:
        data = _CACHE.get(key)
    if data is None:
        from app.services.images import decode_depth_png

        data = depth_thumbnail(decode_depth_png(ctx.blobs.get(cap.depth_blob), "depth"), size)
        with _LOCK:
            _CACHE[key] = data
            while len(_CACHE) > _MAX:
                _CACHE.popitem(last=False)
    return Response(data, media_type="image/png",
                    headers={"Cache-Control": "private, max-age=3600"})
