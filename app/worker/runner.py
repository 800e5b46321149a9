"""``run_worker(settings)``: the training worker loop (``softgrasp worker``).

Loop: on start reap jobs whose worker is gone (marked ``failed``, never re-queued), then
repeatedly claim the oldest queued job whose kind has a handler
(:func:`app.worker.claim.claim_next_job`), run its handler in this thread while a
heartbeat thread refreshes ``heartbeat_at`` every ``heartbeat_s`` and watches the cancel
flag, and move the job to ``succeeded`` / ``cancelled`` / ``failed``. Stale jobs are reaped
again every ``reap_every_s``. SIGTERM / SIGINT stop the loop: a running job sees
``should_cancel()`` at its next epoch and is marked ``failed`` ("worker shut down").
Training never runs in the web process; ``serve`` starts this loop as a child process
(:class:`app.worker.supervisor.WorkerSupervisor`).
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
import traceback
from typing import Any

from app.config import Settings
from app.worker import claim
from app.worker.handlers import JobCancelled, JobRun, job_handlers, load_handler_modules

log = logging.getLogger("softgrasp.worker")

HEARTBEAT_S = 2.0
STALE_AFTER_S = 30.0
REAP_EVERY_S = 10.0


class Worker:
    """One worker process's loop; :func:`run_worker` is the entry point."""

    def __init__(
        self,
        ctx: Any,
        *,
        poll_s: float = 1.0,
        heartbeat_s: float = HEARTBEAT_S,
        stale_after_s: float = STALE_AFTER_S,
        kinds: list[str] | None = None,
        parallel: bool = False,
    ) -> None:
        self.ctx = ctx
        self.poll_s = poll_s
        self.heartbeat_s = heartbeat_s
        self.stale_after_s = stale_after_s
        self.kinds = kinds
        self.parallel = parallel
        self.worker_id = claim.make_worker_id()
        self.stop_event = threading.Event()
        self.current: JobRun | None = None

    # ------------------------------------------------------------------ loop
    def reap(self) -> list[int]:
        ids = claim.reap_stale_jobs(self.ctx.engine, stale_after_s=self.stale_after_s,
                                    own_worker_id=self.worker_id)
        for job_id in ids:
            log.warning("job %d: its worker is gone; marked failed", job_id)
        return ids

    def handled_kinds(self) -> list[str]:
        kinds = sorted(job_handlers())
        if self.kinds is not None:
            kinds = [k for k in kinds if k in self.kinds]
        return kinds

    def run(self, *, once: bool = False, max_jobs: int | None = None) -> int:
        """Process jobs until stopped (``once``: until the queue is empty). Returns jobs run."""
        self.reap()
        done = 0
        last_reap = time.monotonic()
        while not self.stop_event.is_set():
            if time.monotonic() - last_reap >= REAP_EVERY_S:
                self.reap()
                last_reap = time.monotonic()
            job_id = claim.claim_next_job(self.ctx.engine, self.worker_id, self.handled_kinds(),
                                          parallel=self.parallel)
            if job_id is None:
                if once:
                    break
                self.stop_event.wait(self.poll_s)
                continue
            self.run_job(job_id)
            done += 1
            if max_jobs is not None and done >= max_jobs:
                break
        return done

    def run_job(self, job_id: int) -> str:
        """Run one claimed job to a terminal state; returns that state."""
        from sqlalchemy import select

        engine = self.ctx.engine
        with engine.connect() as conn:
            row = conn.execute(
                select(claim.JOBS.c.kind, claim.JOBS.c.config, claim.JOBS.c.operator_id)
                .where(claim.JOBS.c.id == job_id)
            ).one()
        kind, config, operator_id = row
        run = JobRun(job_id=job_id, kind=kind, config=dict(config or {}),
                     operator_id=operator_id, ctx=self.ctx, worker_id=self.worker_id,
                     stop_event=self.stop_event)
        self.current = run
        handler = job_handlers().get(kind)
        hb_stop = threading.Event()
        hb = threading.Thread(target=self._heartbeat_loop, args=(run, hb_stop),
                              name=f"heartbeat-{job_id}", daemon=True)
        hb.start()
        state, message, result_id = "failed", "", None
        try:
            if handler is None:
                raise RuntimeError(f"no handler for job kind {kind!r}")
            log.info("job %d (%s): started", job_id, kind)
            result = handler(run) or {}
            result_id = result.get("result_model_id")
            state, message = "succeeded", str(result.get("message") or "done")
        except JobCancelled as exc:
            if self.stop_event.is_set():
                state, message = "failed", "failed: the worker shut down during the job"
            else:
                detail = "" if str(exc) in ("", "cancelled") else f" ({exc})"
                state, message = "cancelled", f"cancelled by request{detail}"
        except Exception as exc:  # noqa: BLE001 - any handler error fails the job
            log.error("job %d failed:\n%s", job_id, traceback.format_exc())
            state, message = "failed", f"failed: {type(exc).__name__}: {exc}"
        finally:
            hb_stop.set()
            hb.join(timeout=5)
            self.current = None
        progress = run.last_progress
        if state == "succeeded":
            progress["stage"] = "done"
            progress["eta_s"] = 0.0
        claim.finish_job(engine, job_id, self.worker_id, state, message,
                         result_model_id=result_id, progress=progress,
                         loss_history=run.loss_history)
        log.info("job %d: %s — %s", job_id, state, message)
        return state

    def _heartbeat_loop(self, run: JobRun, stop: threading.Event) -> None:
        while not stop.wait(self.heartbeat_s):
            try:
                if claim.heartbeat(self.ctx.engine, run.job_id, self.worker_id):
                    run.mark_cancel_seen()
            except Exception:  # noqa: BLE001 - a transient DB error must not kill the job
                log.warning("heartbeat failed for job %d", run.job_id, exc_info=True)

    def stop(self) -> None:
        self.stop_event.set()


def _die_with_parent() -> None:
    """Linux: get SIGTERM when the parent (``serve``) dies, even by SIGKILL."""
    if os.environ.get("SOFTGRASP_WORKER_PDEATHSIG") != "1":
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:  # pragma: no cover - non-Linux
        pass


def run_worker(
    settings: Settings,
    *,
    once: bool = False,
    max_jobs: int | None = None,
    poll_s: float | None = None,
    kinds: list[str] | None = None,
    context: Any = None,
    install_signals: bool = True,
) -> int:
    """Run the worker loop against ``settings``' database; returns the number of jobs run."""
    from app.context import build_context

    _die_with_parent()
    load_handler_modules()
    ctx = context if context is not None else build_context(settings, migrate=True)
    worker = Worker(
        ctx,
        poll_s=poll_s if poll_s is not None else float(getattr(settings, "worker_poll_s", 1.0)),
        kinds=kinds,
        parallel=bool(getattr(settings, "worker_parallel_jobs", False)),
    )
    if install_signals and threading.current_thread() is threading.main_thread():
        def _stop(signum, _frame):
            log.info("worker: signal %d, stopping", signum)
            worker.stop()

        signal.signal(signal.SIGTERM, _stop)
        signal.signal(signal.SIGINT, _stop)
    print(f"softgrasp worker {worker.worker_id}: handling {', '.join(worker.handled_kinds())}"
          f" on {ctx.engine.url.render_as_string(hide_password=True)}", flush=True)
    return worker.run(once=once, max_jobs=max_jobs)
