"""Job handlers: ``register_job_handler(kind, fn)`` and the :class:`JobRun` a handler gets.

A handler is ``fn(run: JobRun) -> dict | None``. It reports with ``run.progress(...)``,
checks ``run.should_cancel()`` once per epoch (raise :class:`JobCancelled`, or call
``run.check_cancel()``) and returns ``{"result_model_id": int | None, "message": str}``.
An exception marks the job ``failed`` with the exception's text.

The worker imports :data:`HANDLER_MODULES` (and the comma-separated module names in the
``SOFTGRASP_WORKER_HANDLERS`` environment variable) at start; a module registers its
handlers at import time, e.g. ``register_job_handler("collect", run_collect)`` in
``app/autocollect.py``. A missing optional module is skipped.
"""

from __future__ import annotations

import importlib
import logging
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.worker import claim

log = logging.getLogger("softgrasp.worker")

HANDLER_MODULES: tuple[str, ...] = ("app.worker.retrain", "app.autocollect")
HANDLER_ENV = "SOFTGRASP_WORKER_HANDLERS"

JobHandler = Callable[["JobRun"], "dict[str, Any] | None"]
_HANDLERS: dict[str, JobHandler] = {}
_LOCK = threading.Lock()


class JobCancelled(Exception):
    """Raised inside a handler when the job's cancel flag (or a worker shutdown) is seen."""


def register_job_handler(kind: str, fn: JobHandler) -> None:
    """Make ``fn`` run jobs of ``kind`` (replaces an earlier handler of that kind)."""
    if not kind or not isinstance(kind, str):
        raise ValueError("kind: must be a non-empty string")
    with _LOCK:
        _HANDLERS[kind] = fn


def unregister_job_handler(kind: str) -> None:
    with _LOCK:
        _HANDLERS.pop(kind, None)


def job_handlers() -> dict[str, JobHandler]:
    with _LOCK:
        return dict(_HANDLERS)


def load_handler_modules(extra: list[str] | None = None) -> list[str]:
    """Import the modules that register handlers; returns the names imported."""
    names = list(HANDLER_MODULES)
    names += [m.strip() for m in os.environ.get(HANDLER_ENV, "").split(",") if m.strip()]
    names += list(extra or [])
    loaded = []
    for name in names:
        try:
            importlib.import_module(name)
            loaded.append(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):
                log.debug("handler module %s not present", name)
                continue
            raise
    return loaded


@dataclass
class JobRun:
    """What a handler sees of its job: config, context, progress and cancel callbacks.

    ``progress(stage=..., epoch=..., epochs=..., train_loss=..., val_loss=...)`` stores
    the latest progress (written at most every ``min_write_s`` unless ``force``) and, when
    the dict carries an ``epoch`` and a loss, appends a point to the loss history: every
    k-th epoch with ``k = ceil(epochs / max_history)`` (plus the first and last), so a stage
    keeps at most ``max_history`` evenly spaced points. ``eta_s`` is
    estimated per stage from the mean epoch time: ``eta = (epochs − epoch) · elapsed / epoch``
    unless the caller passes one.
    """

    job_id: int
    kind: str
    config: dict[str, Any]
    operator_id: int | None
    ctx: Any  # app.context.AppContext
    worker_id: str
    stop_event: threading.Event = field(default_factory=threading.Event)
    min_write_s: float = 0.5
    max_history: int = 400
    cancel_poll_s: float = 0.25
    _progress: dict[str, Any] = field(default_factory=dict)
    _history: list[dict[str, Any]] = field(default_factory=list)
    _stage_start: dict[str, float] = field(default_factory=dict)
    _stride: dict[str, int] = field(default_factory=dict)
    _count: dict[str, int] = field(default_factory=dict)
    _last_write: float = 0.0
    _last_cancel_check: float = 0.0
    _cancel_seen: bool = False
    _dirty: bool = False

    # ---------------------------------------------------------------- progress
    def progress(self, info: dict[str, Any] | None = None, *, force: bool = False,
                 **fields: Any) -> None:
        data = dict(info or {})
        data.update(fields)
        for k, v in list(data.items()):  # NaN/inf are not JSON: store them as null
            if isinstance(v, float) and not math.isfinite(v):
                data[k] = None
        stage = str(data.get("stage", self._progress.get("stage", "")))
        now = time.monotonic()
        if stage and stage not in self._stage_start:
            self._stage_start[stage] = now
        epoch, epochs = data.get("epoch"), data.get("epochs")
        if "eta_s" not in data and epoch and epochs and stage in self._stage_start:
            elapsed = now - self._stage_start[stage]
            data["eta_s"] = round(max(0.0, (epochs - epoch) * elapsed / max(epoch, 1)), 2)
        merged = {**self._progress, **data, "stage": stage}
        merged["updated"] = claim.utcnow().isoformat()
        self._progress = merged
        if epoch is not None and ("train_loss" in data or "val_loss" in data):
            self._append_history(stage, data)
        self._dirty = True
        if force or now - self._last_write >= self.min_write_s:
            self.flush()

    def _append_history(self, stage: str, data: dict[str, Any]) -> None:
        epoch, epochs = int(data["epoch"]), data.get("epochs")
        stride = self._stride.get(stage)
        if stride is None:
            stride = max(1, math.ceil(int(epochs) / self.max_history)) if epochs else 1
            self._stride[stage] = stride
        if epoch % stride and epoch != 1 and epoch != epochs:
            return
        point = {"stage": stage, "epoch": epoch}
        for key in ("train_loss", "val_loss"):
            if data.get(key) is not None:
                point[key] = float(data[key])
        if len(point) == 2:  # no finite loss: nothing to plot
            return
        self._history.append(point)
        count = self._count[stage] = self._count.get(stage, 0) + 1
        if count > self.max_history + 2:  # (+ first and last) unknown epochs: double stride
            stride *= 2
            self._stride[stage] = stride
            self._history = [p for p in self._history
                             if p["stage"] != stage or p["epoch"] % stride == 0
                             or p["epoch"] == 1]
            self._count[stage] = sum(1 for p in self._history if p["stage"] == stage)

    def flush(self) -> None:
        if not self._dirty:
            return
        claim.write_progress(self.ctx.engine, self.job_id, self.worker_id, self._progress,
                             list(self._history))
        self._last_write = time.monotonic()
        self._dirty = False

    @property
    def last_progress(self) -> dict[str, Any]:
        return dict(self._progress)

    @property
    def loss_history(self) -> list[dict[str, Any]]:
        return list(self._history)

    # ---------------------------------------------------------------- cancel
    def should_cancel(self) -> bool:
        """True once the job's cancel flag is set or the worker is shutting down.

        The database is read at most every ``cancel_poll_s`` (cheap for 2000 tiny CFM
        epochs); the heartbeat thread also refreshes the flag.
        """
        if self._cancel_seen or self.stop_event.is_set():
            return True
        now = time.monotonic()
        if now - self._last_cancel_check >= self.cancel_poll_s:
            self._last_cancel_check = now
            self._cancel_seen = claim.cancel_requested(self.ctx.engine, self.job_id)
        return self._cancel_seen

    def mark_cancel_seen(self) -> None:
        self._cancel_seen = True

    def check_cancel(self) -> None:
        if self.should_cancel():
            raise JobCancelled("cancelled")

    @property
    def shutting_down(self) -> bool:
        return self.stop_event.is_set()
