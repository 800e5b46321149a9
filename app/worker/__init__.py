"""The background job worker (``softgrasp worker``) and its supervisor.

* :func:`run_worker` — the worker loop (:mod:`app.worker.runner`).
* :class:`WorkerSupervisor` — ``serve`` starts/restarts a child worker (:mod:`.supervisor`).
* :func:`enqueue_job` — queue a job (:mod:`.enqueue`).
* :func:`register_job_handler` — plug a job kind in (:mod:`.handlers`).
* claim / heartbeat / reap primitives in :mod:`.claim`; the retrain job in :mod:`.retrain`.
"""

from __future__ import annotations

from app.worker.enqueue import EnqueueError, RetrainConfig, enqueue_job
from app.worker.handlers import JobCancelled, JobRun, register_job_handler
from app.worker.runner import Worker, run_worker
from app.worker.supervisor import WorkerSupervisor

__all__ = [
    "EnqueueError",
    "JobCancelled",
    "JobRun",
    "RetrainConfig",
    "Worker",
    "WorkerSupervisor",
    "enqueue_job",
    "register_job_handler",
    "run_worker",
]
