"""``WorkerSupervisor(settings)``: ``serve`` starts a child ``softgrasp worker`` and restarts it.

The child is ``softgrasp worker`` (run as ``python -c "...app.cli.main()" worker``) with the parent's environment plus the
settings that locate the data (``SOFTGRASP_DATA_DIR``, ``SOFTGRASP_DATABASE_URL``), so it
talks to the same database and blob store. It receives SIGTERM if the parent dies
(Linux ``PR_SET_PDEATHSIG``). When the child exits unexpectedly it is restarted after a
back-off of 1 s, doubling to at most 30 s (reset after 60 s of healthy running); on
restart the new worker marks the job the dead one held as failed. ``stop()`` sends
SIGTERM, waits ``grace_s``, then SIGKILLs.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time

from app.config import Settings

log = logging.getLogger("softgrasp.worker")
CHILD_CODE = "import sys; from app.cli import main; sys.exit(main())"


class WorkerSupervisor:
    def __init__(self, settings: Settings, *, grace_s: float = 10.0,
                 extra_args: list[str] | None = None, env: dict[str, str] | None = None) -> None:
        self.settings = settings
        self.grace_s = grace_s
        self.extra_args = list(extra_args or [])
        self.extra_env = dict(env or {})
        self.proc: subprocess.Popen | None = None
        self.restarts = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def command(self) -> list[str]:
        # not ``-m app.cli``: then app.cli runs as __main__ and its CLIError class differs
        # from the one the commands raise, so user errors would print a traceback
        return [sys.executable, "-c", CHILD_CODE, "worker", *self.extra_args]

    def child_env(self) -> dict[str, str]:
        env = dict(os.environ)
        env["SOFTGRASP_DATA_DIR"] = str(self.settings.data_dir.resolve())
        env["SOFTGRASP_DATABASE_URL"] = self.settings.db_url
        env["SOFTGRASP_LOG_LEVEL"] = self.settings.log_level
        env["SOFTGRASP_WORKER_PDEATHSIG"] = "1"
        env.update(self.extra_env)
        return env

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def _spawn(self) -> None:
        with self._lock:
            self.proc = subprocess.Popen(self.command(), env=self.child_env(),
                                         cwd=os.getcwd(), stdin=subprocess.DEVNULL)
        log.info("worker started (pid %d)", self.proc.pid)

    def start(self) -> WorkerSupervisor:
        """Start the child and the thread that restarts it; returns self."""
        if self._thread is not None:
            return self
        self._stop.clear()
        self._spawn()
        self._thread = threading.Thread(target=self._watch, name="worker-supervisor",
                                        daemon=True)
        self._thread.start()
        return self

    def _watch(self) -> None:
        backoff = 1.0
        started = time.monotonic()
        while not self._stop.is_set():
            proc = self.proc
            if proc is None:
                break
            try:
                rc = proc.wait(timeout=0.5)
            except subprocess.TimeoutExpired:
                if time.monotonic() - started > 60:
                    backoff = 1.0
                continue
            if self._stop.is_set():
                break
            print(f"softgrasp: worker exited (code {rc}); restarting in {backoff:.0f} s",
                  file=sys.stderr, flush=True)
            if self._stop.wait(backoff):
                break
            backoff = min(30.0, backoff * 2)
            self.restarts += 1
            self._spawn()
            started = time.monotonic()

    def stop(self) -> int | None:
        """Stop supervising and terminate the child; returns its exit code."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        proc = self.proc
        if proc is None:
            return None
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=self.grace_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        return proc.returncode
