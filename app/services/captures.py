"""Captures: store a camera frame (or an upload) as PNG blobs + a :class:`Capture` row.

Order of a write (crash safe): validate everything → write the blobs (fsynced files) →
insert the row in one transaction. A crash between the last two leaves at most an orphan
blob (``softgrasp db check --sweep``), never a row without its files.

Stored per capture: depth PNG16 and optional colour PNG blobs; ``intrinsics`` JSON
(fx, fy, ppx, ppy, width, height, model, coeffs); ``depth_scale`` (m/unit);
``T_base_camera`` (7 numbers); the synthetic ``scene_spec`` JSON, the object's
``object_pose`` (T_base_object, 7 numbers) and ``seed`` when known.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from app.services.errors import InvalidInput, NotFound, retry_on_integrity
from app.services.images import (
    decode_color_png,
    decode_depth_png,
    depth_to_cloud,
    encode_color_png,
    encode_depth_png,
)
from app.services.objects import ensure_object
from collector.geometry import validate_pose7
from db.models import SOURCE_VALUES, Capture, Operator

INTRINSIC_KEYS = ("fx", "fy", "ppx", "ppy", "width", "height")
FRAME_CACHE_SIZE = 8
FRAME_SOURCES = ("synthetic", "replay", "realsense")


def _require_operator(operator: Operator | None) -> Operator:
    if not isinstance(operator, Operator) or operator.id is None:
        raise InvalidInput("every write must be attributed to a saved operator", "operator")
    return operator


def validate_intrinsics(intr: Any, field: str = "intrinsics") -> dict:
    """Normalised intrinsics dict, or :class:`InvalidInput` naming ``intrinsics.<key>``."""
    if hasattr(intr, "to_dict"):
        intr = intr.to_dict()
    if not isinstance(intr, dict):
        raise InvalidInput("expected an object with fx, fy, ppx, ppy, width, height", field)
    out: dict[str, Any] = {}
    for key in INTRINSIC_KEYS:
        if key not in intr:
            raise InvalidInput("missing", f"{field}.{key}")
        val = intr[key]
        if isinstance(val, bool) or not isinstance(val, int | float | np.integer | np.floating):
            raise InvalidInput("must be a number", f"{field}.{key}")
        val = float(val)
        if not math.isfinite(val):
            raise InvalidInput("must be finite", f"{field}.{key}")
        out[key] = val
    for key in ("fx", "fy"):
        if out[key] <= 0:
            raise InvalidInput("must be > 0", f"{field}.{key}")
    for key in ("width", "height"):
        if out[key] != int(out[key]) or not 1 <= out[key] <= 4096:
            raise InvalidInput("must be an integer 1–4096", f"{field}.{key}")
        out[key] = int(out[key])
    model = intr.get("model", "brown_conrady")
    out["model"] = str(getattr(model, "name", model))[:64]
    coeffs = intr.get("coeffs", [0.0] * 5)
    try:
        coeffs = [float(c) for c in coeffs]
    except (TypeError, ValueError):
        raise InvalidInput("must be a list of numbers", f"{field}.coeffs") from None
    if len(coeffs) > 14 or not all(math.isfinite(c) for c in coeffs):
        raise InvalidInput("must be at most 14 finite numbers", f"{field}.coeffs")
    out["coeffs"] = coeffs
    return out


def _check_images(depth: Any, color: Any, intr: dict) -> tuple[np.ndarray, np.ndarray | None]:
    depth = np.asarray(depth)
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise InvalidInput(f"must be uint16 H×W, got {depth.dtype} with shape {depth.shape}",
                           "depth")
    if depth.shape != (intr["height"], intr["width"]):
        raise InvalidInput(
            f"depth is {depth.shape[1]}×{depth.shape[0]} px but intrinsics say "
            f"{intr['width']}×{intr['height']}", "depth")
    if color is not None:
        color = np.asarray(color)
        if color.dtype != np.uint8 or color.shape != depth.shape + (3,):
            raise InvalidInput(
                f"must be uint8 {depth.shape[0]}×{depth.shape[1]}×3 RGB matching the depth, "
                f"got {color.dtype} {color.shape}", "color")
    return depth, color


def _check_depth_scale(depth_scale: Any) -> float:
    try:
        s = float(depth_scale)
    except (TypeError, ValueError):
        raise InvalidInput("must be a number (metres per depth unit)", "depth_scale") from None
    if not math.isfinite(s) or not 1e-6 <= s < 1.0:
        raise InvalidInput("must be in [1e-6, 1) metres per depth unit", "depth_scale")
    return s


def _store(
    ctx,
    operator: Operator,
    *,
    depth: np.ndarray,
    color: np.ndarray | None,
    intrinsics: dict,
    depth_scale: float,
    T_base_camera: list[float],
    source: str,
    object_name: str | None,
    category: str | None = None,
    scene_spec: dict | None = None,
    object_pose: list[float] | None = None,
    seed: int | None = None,
) -> Capture:
    if source not in SOURCE_VALUES:
        raise InvalidInput(f"must be one of {', '.join(SOURCE_VALUES)}", "source")
    if object_name is not None:  # validate the object before writing any blob
        with ctx.session() as s:
            ensure_object(s, object_name, category, create=False)
    depth_png = encode_depth_png(depth)
    color_png = encode_color_png(color) if color is not None else None
    depth_sha = ctx.blobs.put(depth_png)
    color_sha = ctx.blobs.put(color_png) if color_png is not None else None
    def insert() -> Capture:
        with ctx.transaction() as session:
            obj = ensure_object(session, object_name, category) if object_name else None
            cap = Capture(
                object_id=obj.id if obj else None,
                operator_id=operator.id,
                source=source,
                depth_blob=depth_sha,
                color_blob=color_sha,
                width=int(depth.shape[1]),
                height=int(depth.shape[0]),
                intrinsics=intrinsics,
                depth_scale=depth_scale,
                T_base_camera=T_base_camera,
                object_pose=object_pose,
                scene_spec=scene_spec,
                seed=seed,
            )
            session.add(cap)
            session.flush()
        return cap

    return retry_on_integrity(insert)


def create_capture(
    ctx,
    operator: Operator,
    object_name: str | None = None,
    seed: int | None = None,
    frame: Any = None,
) -> Capture:
    """Capture a frame from the configured camera (or store ``frame``) and save it.

    With ``frame=None`` calls ``collector.camera.capture_frame(ctx.settings, object_name,
    seed)``. The object defaults to the first object of the frame's scene spec. The
    returned :class:`Capture` is committed and detached (attributes loaded).
    """
    operator = _require_operator(operator)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                             or not 0 <= seed < 2**31):
        raise InvalidInput("must be an integer in [0, 2^31)", "seed")
    if object_name is not None:
        with ctx.session() as s:  # unknown object → clear error before rendering anything
            ensure_object(s, object_name, create=False)
    if frame is None:
        from collector.camera import capture_frame

        frame = capture_frame(ctx.settings, object_name=object_name, seed=seed)
    intr = validate_intrinsics(frame.intrinsics)
    depth, color = _check_images(frame.depth, getattr(frame, "color", None), intr)
    T = validate_pose7(frame.T_base_camera.to_list() if hasattr(frame.T_base_camera, "to_list")
                       else frame.T_base_camera, "T_base_camera").tolist()
    spec = getattr(frame, "scene_spec", None)
    spec_dict = spec.to_dict() if spec is not None and hasattr(spec, "to_dict") else spec
    object_pose = None
    if spec_dict:
        objs = spec_dict.get("objects") or []
        if object_name is None and objs:
            object_name = objs[0]["name"]
        for o in objs:
            if o["name"] == object_name:
                object_pose = validate_pose7(o["pose"], "scene_spec.objects.pose").tolist()
                break
        if seed is None and spec_dict.get("seed") is not None:
            seed = int(spec_dict["seed"])
    meta = getattr(frame, "meta", None) or {}
    if object_name is None and meta.get("object"):
        object_name = str(meta["object"])
    source = str(getattr(frame, "source", "synthetic") or "synthetic")
    return _store(
        ctx, operator, depth=depth, color=color, intrinsics=intr,
        depth_scale=_check_depth_scale(frame.depth_scale), T_base_camera=T, source=source,
        object_name=object_name, scene_spec=spec_dict, object_pose=object_pose, seed=seed,
    )


def upload_capture(
    ctx,
    operator: Operator,
    depth_png: bytes,
    intrinsics: dict,
    depth_scale: float = 0.001,
    color_png: bytes | None = None,
    T_base_camera: list[float] | None = None,
    object_name: str | None = None,
    category: str | None = None,
) -> Capture:
    """Store an uploaded capture: 16-bit depth PNG (+ optional 8-bit colour PNG) + intrinsics.

    ``T_base_camera`` defaults to identity (camera frame = base frame) when unknown.
    Every check runs before anything is written; errors name the field.
    """
    operator = _require_operator(operator)
    intr = validate_intrinsics(intrinsics)
    scale = _check_depth_scale(depth_scale)
    depth = decode_depth_png(depth_png, "depth")
    color = decode_color_png(color_png, "color") if color_png else None
    depth, color = _check_images(depth, color, intr)
    T = validate_pose7(T_base_camera if T_base_camera is not None else [1, 0, 0, 0, 0, 0, 0],
                       "T_base_camera").tolist()
    return _store(ctx, operator, depth=depth, color=color, intrinsics=intr, depth_scale=scale,
                  T_base_camera=T, source="upload", object_name=object_name, category=category)


def get_capture(ctx, capture_id: int, field: str = "capture_id") -> Capture:
    with ctx.session() as s:
        cap = s.get(Capture, capture_id)
    if cap is None:
        raise NotFound(f"no capture with id {capture_id}", field)
    return cap


def load_images(ctx, capture: Capture) -> tuple[np.ndarray, np.ndarray | None]:
    """(depth uint16 H×W, colour uint8 H×W×3 RGB or None) of a stored capture (LRU cached)."""
    cache: OrderedDict = ctx.cache.setdefault("frames", OrderedDict())
    lock: threading.Lock = ctx.cache.setdefault("frames_lock", threading.Lock())
    key = (capture.depth_blob, capture.color_blob)
    with lock:
        if key in cache:
            cache.move_to_end(key)
            return cache[key]
    depth = decode_depth_png(ctx.blobs.get(capture.depth_blob), "depth")
    color = decode_color_png(ctx.blobs.get(capture.color_blob), "color") \
        if capture.color_blob else None
    depth.setflags(write=False)
    if color is not None:
        color.setflags(write=False)
    with lock:
        cache[key] = (depth, color)
        while len(cache) > FRAME_CACHE_SIZE:
            cache.popitem(last=False)
    return depth, color


def load_frame(ctx, capture: Capture | int):
    """The stored capture as a ``collector.camera.CapturedFrame``."""
    from collector.camera import CapturedFrame, Intrinsics
    from collector.geometry import Pose
    from collector.scenespec import SceneSpec

    if isinstance(capture, int):
        capture = get_capture(ctx, capture)
    depth, color = load_images(ctx, capture)
    return CapturedFrame(
        depth=depth.copy(),
        color=None if color is None else color.copy(),
        intrinsics=Intrinsics.from_dict(dict(capture.intrinsics)),
        depth_scale=float(capture.depth_scale),
        T_base_camera=Pose.from_array7(capture.T_base_camera, "T_base_camera"),
        scene_spec=SceneSpec.from_dict(capture.scene_spec) if capture.scene_spec else None,
        # CapturedFrame knows camera sources only: a stored upload/import is replayed.
        source=capture.source if capture.source in FRAME_SOURCES else "replay",
        meta={"capture_id": capture.id, "capture_source": capture.source},
    )


def capture_cloud(ctx, capture: Capture, stride: int = 1, max_depth: float | None = None):
    """Structured point array (see :mod:`app.services.images`) of a stored capture."""
    if not 1 <= int(stride) <= 16:
        raise InvalidInput("must be 1–16", "stride")
    depth, color = load_images(ctx, capture)
    return depth_to_cloud(depth, capture.intrinsics, capture.depth_scale, color,
                          stride=int(stride), max_depth=max_depth)
