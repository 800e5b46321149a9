"""Start a real ``softgrasp serve`` process on free loopback ports, and stop it."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

URL_RE = re.compile(r"softgrasp (dashboard|operator station):\s+http://[^:]+:(\d+)/")


@dataclass
class Served:
    proc: subprocess.Popen
    web_port: int
    viser_port: int
    output: list[str]

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.web_port}"


@contextmanager
def serve_process(data_dir: Path, extra_env: dict[str, str] | None = None,
                  timeout: float = 90.0) -> Iterator[Served]:
    env = dict(os.environ)
    env.update({
        "SOFTGRASP_DATA_DIR": str(data_dir),
        "SOFTGRASP_WEB_PORT": "0",
        "SOFTGRASP_OPERATOR_PORT": "0",
        "SOFTGRASP_HOST": "127.0.0.1",
        "PYTHONUNBUFFERED": "1",
    })
    env.pop("DATABASE_URL", None)
    env.pop("SOFTGRASP_DATABASE_URL", None)
    env.update(extra_env or {})
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve"], env=env, cwd=data_dir,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    ports: dict[str, int] = {}
    output: list[str] = []
    deadline = time.monotonic() + timeout
    try:
        assert proc.stdout is not None
        while len(ports) < 2:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError("serve did not start:\n" + "".join(output))
            line = proc.stdout.readline()
            output.append(line)
            m = URL_RE.search(line)
            if m:
                ports[m.group(1)] = int(m.group(2))
        served = Served(proc, ports["dashboard"], ports["operator station"], output)
        while True:
            try:
                if httpx.get(served.base_url + "/api/v1/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError("serve never became healthy:\n" + "".join(output))
            time.sleep(0.2)
        yield served
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
