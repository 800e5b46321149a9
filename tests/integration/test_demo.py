"""``softgrasp demo``: admin + login links, collect → retrain chain to an active model with
previews, a second run that reuses the data, and ``--fresh`` safety."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx

OBJECTS = "cylinder_r30_h120,box_60x40x120,sphere_r35"


def _start_demo(workdir: Path, *extra: str) -> tuple[subprocess.Popen, list[str]]:
    env = dict(os.environ, SOFTGRASP_DATA_DIR=str(workdir / "data"), SOFTGRASP_WEB_PORT="0",
               SOFTGRASP_OPERATOR_PORT="0", PYTHONUNBUFFERED="1")
    env.pop("DATABASE_URL", None)
    env.pop("SOFTGRASP_DATABASE_URL", None)
    proc = subprocess.Popen(
        [sys.executable, "-c", "import sys; from app.cli import main; sys.exit(main())", "demo",
         "--objects", OBJECTS, "--pairs-per-object", "3", "--epochs", "200", *extra],
        cwd=workdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    lines: list[str] = []
    assert proc.stdout is not None
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            break
        lines.append(line)
        if line.startswith("Press Ctrl+C"):
            web = int(re.search(r"dashboard:\s+http://localhost:(\d+)/\n", "".join(lines))[1])
            while time.monotonic() < deadline:  # uvicorn owns SIGINT once it answers
                try:
                    httpx.get(f"http://127.0.0.1:{web}/api/v1/health", timeout=2)
                    return proc, lines
                except httpx.HTTPError:
                    time.sleep(0.2)
    proc.kill()
    raise AssertionError("demo did not start:\n" + "".join(lines))


def _stop(proc: subprocess.Popen) -> int:
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_demo_reaches_an_active_model_with_previews_then_reuses_data(tmp_path):
    proc, lines = _start_demo(tmp_path)
    text = "".join(lines)
    try:
        web = int(re.search(r"dashboard:\s+http://localhost:(\d+)/\n", text).group(1))
        token = re.search(r"token shown once\): (\S+)", text).group(1)
        assert f"?token={token}" in text and "login%2F" + token in text
        assert "queued job" in text and "automatic operator" in text
        base, hdr = f"http://127.0.0.1:{web}/api/v1", {"Authorization": f"Bearer {token}"}
        me = httpx.get(base + "/operators/me", headers=hdr, timeout=10).json()
        assert me["name"] == "admin" and me["role"] == "admin"
        active = None
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and active is None:
            models = httpx.get(base + "/models", headers=hdr, timeout=10).json()
            active = next((m for m in models if m["active"] and m["kind"] == "cfm"), None)
            time.sleep(2)
        jobs = httpx.get(base + "/jobs", headers=hdr, timeout=10).json()
        assert active is not None, jobs
        assert {j["kind"]: j["state"] for j in jobs} == {"collect": "succeeded",
                                                         "retrain": "succeeded"}
        pairs = httpx.get(base + "/pairs", headers=hdr, params={"limit": 100}, timeout=10).json()
        assert len(pairs) == 9
        cap, prop = pairs[0]["capture_id"], pairs[0]["rigid_pose"]
        r = httpx.post(f"{base}/captures/{cap}/preview", json={"pose": prop}, headers=hdr,
                       timeout=30)
        assert r.status_code == 200, r.text
        assert r.json()["model_version_id"] == active["id"] and len(r.json()["trajectory"]) > 2
    finally:
        assert _stop(proc) == 0
    # second run: same data, a new token, nothing queued
    proc, lines = _start_demo(tmp_path)
    try:
        text2 = "".join(lines)
        assert "nothing to queue" in text2
        assert re.search(r"token shown once\): (\S+)", text2).group(1) != token
    finally:
        assert _stop(proc) == 0


def test_fresh_refuses_a_folder_that_is_not_a_softgrasp_data_dir(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "thesis.tex").write_text("precious")
    env = dict(os.environ, SOFTGRASP_DATA_DIR=str(tmp_path / "data"))
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from app.cli import main; sys.exit(main())", "demo",
         "--fresh"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--fresh" in proc.stderr and "refusing" in proc.stderr
    assert (tmp_path / "data" / "thesis.tex").read_text() == "precious"
