"""Crash safety: SIGKILL a real uvicorn server during a burst of pair writes and uploads.

After restart every write that got its 201 is present, ``PRAGMA integrity_check`` is
``ok`` and no row points at a missing blob.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import httpx
import numpy as np

from db.queries import check_storage
from tests.integration.db_helpers import (
    INTR,
    add_operator,
    capture_with_proposals,
    depth_image,
    make_ctx,
    png16,
)
from tests.integration.pg_helpers import free_port

ROOT = Path(__file__).resolve().parents[2]


def _start_server(data_dir: Path, port: int) -> subprocess.Popen:
    env = {**os.environ, "SOFTGRASP_DATA_DIR": str(data_dir), "SOFTGRASP_WORKER": "false"}
    env.pop("DATABASE_URL", None)
    env.pop("SOFTGRASP_DATABASE_URL", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "app.web:app_from_env", "--host",
         "127.0.0.1", "--port", str(port), "--log-level", "warning", "--no-access-log"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        start_new_session=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited: {proc.stdout.read().decode()[-2000:]}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("server did not start in 90 s")


def _stop(proc: subprocess.Popen, sig=signal.SIGTERM) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


def test_sigkill_during_write_burst_loses_nothing(tmp_path):
    data = tmp_path / "data"
    ctx = make_ctx(data)
    op, token = add_operator(ctx, "alice")
    cap, props = capture_with_proposals(ctx, op, n=4)
    ctx.close()
    headers = {"Authorization": f"Bearer {token}"}
    port = free_port()
    proc = _start_server(data, port)
    base = f"http://127.0.0.1:{port}/api/v1"
    acked_pairs: list[str] = []
    acked_caps: list[int] = []
    lock = threading.Lock()
    stop = threading.Event()

    def pair_writer(k: int) -> None:
        with httpx.Client(base_url=base, headers=headers, timeout=10) as c:
            i = 0
            while not stop.is_set():
                uid = str(uuid.uuid4())
                p = props[(k + i) % len(props)]
                i += 1
                try:
                    r = c.post("/pairs", json={"capture_id": cap.id, "proposal_id": p.id,
                                               "soft_pose": p.pose, "uid": uid})
                except httpx.HTTPError:
                    return  # server gone
                if r.status_code == 201:
                    with lock:
                        acked_pairs.append(uid)

    def uploader() -> None:
        rng = np.random.default_rng(1)
        with httpx.Client(base_url=base, headers=headers, timeout=10) as c:
            while not stop.is_set():
                depth = depth_image(int(rng.integers(1 << 30)))
                try:
                    r = c.post("/captures/upload", data={"intrinsics": json.dumps(INTR)},
                               files={"depth": ("d.png", png16(depth), "image/png")})
                except httpx.HTTPError:
                    return
                if r.status_code == 201:
                    with lock:
                        acked_caps.append(r.json()["id"])

    threads = [threading.Thread(target=pair_writer, args=(k,)) for k in range(4)]
    threads.append(threading.Thread(target=uploader))
    try:
        for t in threads:
            t.start()
        deadline = time.monotonic() + 60
        while len(acked_pairs) < 60 and time.monotonic() < deadline:
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # mid-burst: writers are still sending
        proc.wait(timeout=10)
        assert proc.returncode == -signal.SIGKILL
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=20)
        _stop(proc, signal.SIGKILL)
    assert len(acked_pairs) >= 60, "burst too small to be meaningful"

    # restart: the server migrates and serves everything that was acknowledged
    proc = _start_server(data, port)
    try:
        with httpx.Client(base_url=base, headers=headers, timeout=10) as c:
            listed = c.get("/pairs", params={"limit": 1000}).json()
            while len(listed) % 1000 == 0 and listed:
                more = c.get("/pairs", params={"limit": 1000, "offset": len(listed)}).json()
                if not more:
                    break
                listed += more
            for cid in acked_caps:
                assert c.get(f"/captures/{cid}/depth.png").status_code == 200
    finally:
        _stop(proc)
    present = {p["uid"] for p in listed}
    missing = set(acked_pairs) - present
    assert not missing, f"{len(missing)} acknowledged pairs lost"

    ctx = make_ctx(data)
    report = check_storage(ctx.engine, ctx.blobs)
    ctx.close()
    assert report.integrity == "ok"
    assert report.dangling == {}
