"""The model registry of the web process: which CFM model is active, hot reload, previews.

Layout of a trained model in the database
-----------------------------------------
* ``ModelVersion(kind="autoencoder")`` — the depth autoencoder checkpoint blob.
* ``ModelVersion(kind="cfm")`` — the CFM checkpoint blob, ``parent_ae_id`` → its AE.
  At most one CFM version has ``active = True``; that one serves previews.

Hot reload
----------
:meth:`ModelRegistry.active` reads the active id from the database at most every
``check_interval_s`` (default 1 s; one indexed ``SELECT``), so a model activated by the
worker (auto-activation) or by an admin in another process is picked up without a
restart. When the id changes, :meth:`predictor` loads the AE + CFM blobs with
``model.Predictor.from_bytes``; the latent cache is keyed by ``(ae_version_id,
capture_id)`` so a new CFM on the same AE reuses the latents.

Activation
----------
:func:`activate_model` loads the checkpoint first and only then flips ``active`` in one
transaction, so a model that fails to load never becomes active. :func:`rollback_model`
re-activates the version that was active before the current one (latest
``activated_at`` among the others).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from typing import Any

import numpy as np
from sqlalchemy import select, update

from db.models import Capture, ModelVersion, utcnow

log = logging.getLogger("softgrasp.registry")
MV = ModelVersion.__table__
MAX_TRANSLATION_M = 10.0  # a grasp farther than this from the camera is an input error


class NoActiveModel(RuntimeError):
    """No CFM model is active; previews need one (train or activate a version)."""

    def __init__(self, message: str | None = None) -> None:
        super().__init__(
            message
            or "no model is active: run Retrain on the dashboard (or `softgrasp train`) "
            "or activate a model version first"
        )


class ModelLoadError(RuntimeError):
    """A model version's checkpoint is missing or does not load; ``model_id`` names it."""

    def __init__(self, model_id: int, reason: str) -> None:
        super().__init__(f"model {model_id}: cannot be loaded ({reason})")
        self.model_id = model_id


class ActivationError(ValueError):
    """An activation / rollback that is not allowed; ``status`` is the HTTP code."""

    def __init__(self, message: str, field: str = "model_id", status: int = 409) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.status = status


# --------------------------------------------------------------------------- loading
def _model_api():
    try:
        import model
    except ImportError as exc:  # pragma: no cover - model is part of the package
        raise RuntimeError(f"the model package cannot be imported ({exc})") from None
    return model


def load_predictor(ctx: Any, model_id: int) -> tuple[Any, ModelVersion]:
    """Load CFM version ``model_id`` and its autoencoder into a ``model.Predictor``."""
    with ctx.session() as s:
        mv = s.get(ModelVersion, model_id)
        if mv is None:
            raise ActivationError(f"model version {model_id} does not exist", status=404)
        if mv.kind != "cfm":
            raise ActivationError(
                f"model version {model_id} is an {mv.kind}, only a cfm model can be active"
            )
        ae = s.get(ModelVersion, mv.parent_ae_id) if mv.parent_ae_id is not None else None
    if ae is None:
        raise ModelLoadError(model_id, "its autoencoder version is missing")
    try:
        cfm_bytes = ctx.blobs.get(mv.artifact_blob)
        ae_bytes = ctx.blobs.get(ae.artifact_blob)
        predictor = _model_api().Predictor.from_bytes(ae_bytes, cfm_bytes)
    except ModelLoadError:
        raise
    except Exception as exc:  # noqa: BLE001 - any load failure is reported the same way
        raise ModelLoadError(model_id, f"{type(exc).__name__}: {exc}") from None
    return predictor, mv


def activate_model(ctx: Any, model_id: int) -> ModelVersion:
    """Make CFM version ``model_id`` the active one (after checking it loads)."""
    load_predictor(ctx, model_id)  # raises: a model that fails to load never becomes active
    now = utcnow()
    with ctx.transaction() as s:
        s.execute(update(MV).where(MV.c.kind == "cfm", MV.c.active.is_(True),
                                   MV.c.id != model_id).values(active=False))
        s.execute(update(MV).where(MV.c.id == model_id).values(active=True, activated_at=now))
    _invalidate(ctx)
    with ctx.session() as s:
        return s.get(ModelVersion, model_id)


def rollback_model(ctx: Any) -> ModelVersion:
    """Re-activate the CFM version that was active before the current one."""
    with ctx.session() as s:
        current = s.execute(
            select(ModelVersion).where(ModelVersion.kind == "cfm",
                                       ModelVersion.active.is_(True))  # type: ignore[attr-defined]
        ).scalars().first()
        q = select(ModelVersion).where(
            ModelVersion.kind == "cfm",
            ModelVersion.active.is_(False),  # type: ignore[attr-defined]
            ModelVersion.activated_at.is_not(None),  # type: ignore[union-attr]
        ).order_by(ModelVersion.activated_at.desc(), ModelVersion.id.desc())  # type: ignore[union-attr]
        previous = s.execute(q).scalars().first()
    if current is None:
        raise ActivationError("no model is active, there is nothing to roll back", "active")
    if previous is None:
        raise ActivationError(
            f"model {current.id} is the only one ever activated; no earlier model to roll "
            "back to", "active")
    return activate_model(ctx, int(previous.id))


def active_model_id(engine) -> int | None:
    with engine.connect() as conn:
        row = conn.execute(
            select(MV.c.id).where(MV.c.kind == "cfm", MV.c.active.is_(True))
            .order_by(MV.c.activated_at.desc(), MV.c.id.desc()).limit(1)
        ).first()
    return int(row[0]) if row else None


# --------------------------------------------------------------------------- registry
class ModelRegistry:
    """Per-process cache of the active predictor and of capture latents (thread-safe)."""

    def __init__(self, ctx: Any, *, check_interval_s: float = 1.0,
                 latent_cache_size: int = 512) -> None:
        self.ctx = ctx
        self.check_interval_s = check_interval_s
        self.latent_cache_size = latent_cache_size
        self._lock = threading.RLock()
        self._active_id: int | None = None
        self._checked_at = -1e9
        self._loaded_id: int | None = None
        self._predictor: Any = None
        self._ae_id: int | None = None
        self._failed: dict[int, str] = {}
        self._latents: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        self.loads = 0  # how many times a predictor was loaded (tests, health)

    def invalidate(self) -> None:
        """Re-read the active id on the next call (after an activation in this process)."""
        with self._lock:
            self._checked_at = -1e9

    def active(self) -> int | None:
        """The active CFM ModelVersion id (re-read at most every ``check_interval_s``).

        "No model" is not cached: until one is active every call asks the database (one
        indexed query), so the first activation — by any process — shows at once.
        """
        now = time.monotonic()
        with self._lock:
            if self._active_id is None or now - self._checked_at >= self.check_interval_s:
                self._active_id = active_model_id(self.ctx.engine)
                self._checked_at = now
            return self._active_id

    def predictor(self) -> tuple[int, Any]:
        """``(model_version_id, Predictor)`` of the active model, loading it when it changed."""
        model_id = self.active()
        if model_id is None:
            raise NoActiveModel()
        with self._lock:
            if self._loaded_id == model_id and self._predictor is not None:
                return model_id, self._predictor
            if model_id in self._failed:
                raise ModelLoadError(model_id, self._failed[model_id])
            if self.loads == 0:
                _set_preview_threads(self.ctx)
            try:
                predictor, mv = load_predictor(self.ctx, model_id)
            except ModelLoadError as exc:
                self._failed[model_id] = str(exc)
                log.error("%s", exc)
                raise
            self._predictor, self._loaded_id, self._ae_id = predictor, model_id, mv.parent_ae_id
            self.loads += 1
            log.info("loaded model %d for previews", model_id)
            return model_id, predictor

    def latent(self, capture: Capture, predictor: Any = None) -> np.ndarray:
        """The AE latent of ``capture`` under the active model's AE (cached per capture)."""
        if predictor is None:
            _, predictor = self.predictor()
        key = (int(self._ae_id or 0), int(capture.id))
        with self._lock:
            z = self._latents.get(key)
            if z is not None:
                self._latents.move_to_end(key)
                return z
        from app.services.images import decode_depth_png

        depth = decode_depth_png(self.ctx.blobs.get(capture.depth_blob), "depth")
        z = np.asarray(predictor.encode(depth, capture.depth_scale, capture.intrinsics))
        with self._lock:
            self._latents[key] = z
            while len(self._latents) > self.latent_cache_size:
                self._latents.popitem(last=False)
        return z

    def preview(self, capture: Capture, rigid_pose7: Any, method: str = "dopri5") -> dict:
        """Active model's soft pose for ``rigid_pose7`` on ``capture`` + the flow trajectory.

        Returns ``{"pose": [7], "trajectory": [[7], ...], "model_version_id": int}``.
        """
        from collector.geometry import PoseError, validate_pose7

        rigid = validate_pose7(rigid_pose7, field="pose")
        if float(np.linalg.norm(rigid[4:])) > MAX_TRANSLATION_M:
            raise PoseError(f"translation is {np.linalg.norm(rigid[4:]):.3g} m from the camera, "
                            f"more than {MAX_TRANSLATION_M} m", "pose")
        model_id, predictor = self.predictor()
        z = self.latent(capture, predictor)
        pose, traj = predictor.predict(rigid, z, method=method)
        if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(traj))):
            raise PoseError("the model's prediction is not finite for this pose", "pose")
        return {
            "pose": [float(x) for x in np.asarray(pose).reshape(7)],
            "trajectory": np.asarray(traj, dtype=float).reshape(-1, 7).tolist(),
            "model_version_id": model_id,
        }


def _set_preview_threads(ctx: Any) -> None:
    """Previews use ``settings.torch_threads`` (default 1: fastest for one small ODE solve)."""
    n = getattr(getattr(ctx, "settings", None), "torch_threads", None)
    if n:
        import torch

        torch.set_num_threads(int(n))


_REGISTRY_KEY = "model_registry"
_REGISTRY_LOCK = threading.Lock()


def get_registry(ctx: Any) -> ModelRegistry:
    """The process's :class:`ModelRegistry` for ``ctx`` (created on first use)."""
    with _REGISTRY_LOCK:
        reg = ctx.cache.get(_REGISTRY_KEY)
        if reg is None:
            reg = ModelRegistry(ctx)
            ctx.cache[_REGISTRY_KEY] = reg
        return reg


def _invalidate(ctx: Any) -> None:
    reg = getattr(ctx, "cache", {}).get(_REGISTRY_KEY)
    if reg is not None:
        reg.invalidate()
