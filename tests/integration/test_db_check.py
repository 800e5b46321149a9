"""``softgrasp db check [--sweep]``: dangling references, orphans, integrity, exit codes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from db.queries import check_storage
from tests.integration.db_helpers import add_operator, capture_with_proposals, make_ctx

CLI = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"
ROOT = Path(__file__).resolve().parents[2]


def _cli(data: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "SOFTGRASP_DATA_DIR": str(data)}
    env.pop("DATABASE_URL", None)
    env.pop("SOFTGRASP_DATABASE_URL", None)
    return subprocess.run([sys.executable, "-c", CLI, "db", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


def test_check_reports_and_sweeps(tmp_path):
    data = tmp_path / "data"
    ctx = make_ctx(data)
    op, _ = add_operator(ctx, "alice")
    cap, _ = capture_with_proposals(ctx, op)
    orphan = ctx.blobs.put(b"nobody references me")
    old = time.time() - 7200
    os.utime(ctx.blobs.path(orphan), (old, old))
    young = ctx.blobs.put(b"just written, row not committed yet")

    ok = _cli(data, "check")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "integrity_check: ok" in ok.stdout
    assert "0 missing, 1 orphan (+1 unreferenced" in ok.stdout and orphan in ok.stdout

    swept = _cli(data, "check", "--sweep")
    assert swept.returncode == 0 and "swept 1 orphan" in swept.stdout
    assert not ctx.blobs.exists(orphan)
    assert ctx.blobs.exists(young)  # inside the grace period: kept
    assert ctx.blobs.exists(cap.depth_blob) and ctx.blobs.exists(cap.color_blob)

    ctx.blobs.path(cap.color_blob).unlink()  # simulate a lost file
    report = check_storage(ctx.engine, ctx.blobs)
    assert not report.ok
    assert report.dangling == {cap.color_blob: [f"capture.color_blob:{cap.id}"]}
    ctx.close()


def test_check_on_empty_database_says_upgrade(tmp_path):
    r = _cli(tmp_path / "empty", "check")
    assert r.returncode == 2 and "db upgrade" in r.stderr
    up = _cli(tmp_path / "empty", "upgrade")
    assert up.returncode == 0 and "(empty) → 0001" in up.stdout
