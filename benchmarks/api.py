"""API benchmark: save-pair latency and concurrent writers over HTTP on loopback.

Starts a real ``uvicorn`` server (``app.web:app_from_env``, SQLite in a temp data dir,
WAL + synchronous=FULL), then

1. **sequential**: one keep-alive client saves ``--seq`` pairs; prints median / p95 of
   ``POST /api/v1/pairs``; the reference, measured in the same run on the same server,
   is ``GET /api/v1/health`` (HTTP + framework overhead, no database), and the ratio
   save-pair p95 / reference p95.
2. **concurrent**: ``--clients`` threads each save ``--pairs`` pairs; counts HTTP errors
   and "database is locked" responses, checks every 201 is a row afterwards, prints
   throughput (pairs/s) and the latency percentiles under load.

Budget (DESIGN §7): save a pair ≤ 20 ms p95; 16 × 200 → 3,200 rows, zero locked errors.
Run: ``.venv/bin/python benchmarks/api.py`` (``--quick`` for a short run).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _setup(data_dir: Path):
    from app import services
    from app.auth import create_operator
    from app.config import load_settings
    from app.context import build_context
    from collector.camera import CapturedFrame, Intrinsics
    from collector.geometry import Pose

    ctx = build_context(load_settings(data_dir=data_dir))
    with ctx.transaction() as s:
        op, token = create_operator(s, "bench", "operator")
    w, h = 640, 480
    intr = Intrinsics(615.0, 615.0, 319.5, 239.5, w, h)
    depth = np.full((h, w), 700, np.uint16)
    frame = CapturedFrame(depth=depth, color=None, intrinsics=intr, depth_scale=0.001,
                          T_base_camera=Pose.identity(), source="replay")
    cap = services.create_capture(ctx, op, object_name="005_tomato_soup_can", frame=frame)
    rng = np.random.default_rng(0)
    rows = []
    for i in range(20):
        q = rng.normal(size=4)
        pose = Pose(q / np.linalg.norm(q), rng.uniform(-0.1, 0.1, 3) + [0, 0, 0.6])
        rows.append(pose.to_grasp_row(score=1 - 0.01 * i))
    props = services.store_proposals(ctx, cap.id, np.asarray(rows), proposer="bench")
    ctx.close()
    return token, cap.id, [(p.id, p.pose) for p in props]


def _start(data_dir: Path, port: int) -> subprocess.Popen:
    import httpx

    env = {**os.environ, "SOFTGRASP_DATA_DIR": str(data_dir), "SOFTGRASP_WORKER": "false"}
    env.pop("DATABASE_URL", None)
    env.pop("SOFTGRASP_DATABASE_URL", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "app.web:app_from_env", "--host",
         "127.0.0.1", "--port", str(port), "--log-level", "warning", "--no-access-log"],
        cwd=ROOT, env=env, start_new_session=True)
    for _ in range(900):
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("server did not start")


def _pct(ms: list[float]) -> tuple[float, float]:
    a = np.asarray(ms)
    return float(np.median(a)), float(np.percentile(a, 95))


def main(argv=None) -> int:
    import httpx

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seq", type=int, default=300, help="sequential saves")
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--pairs", type=int, default=200, help="pairs per concurrent client")
    ap.add_argument("--quick", action="store_true", help="--seq 100 --pairs 50")
    args = ap.parse_args(argv)
    if args.quick:
        args.seq, args.pairs = 100, 50

    tmp = Path(tempfile.mkdtemp(prefix="softgrasp-bench-"))
    data = tmp / "data"
    token, cap_id, props = _setup(data)
    port = _free_port()
    proc = _start(data, port)
    base = f"http://127.0.0.1:{port}/api/v1"
    headers = {"Authorization": f"Bearer {token}"}
    try:
        with httpx.Client(base_url=base, headers=headers, timeout=30) as c:
            for i in range(20):  # warm-up
                c.get("/health")
                pid, pose = props[i % len(props)]
                c.post("/pairs", json={"capture_id": cap_id, "proposal_id": pid,
                                       "soft_pose": pose})
            ref, save = [], []
            for i in range(args.seq):  # interleaved, so load drifts hit both equally
                t0 = time.perf_counter()
                r = c.get("/health")
                ref.append((time.perf_counter() - t0) * 1e3)
                assert r.status_code == 200
                pid, pose = props[i % len(props)]
                t0 = time.perf_counter()
                r = c.post("/pairs", json={"capture_id": cap_id, "proposal_id": pid,
                                           "soft_pose": pose})
                save.append((time.perf_counter() - t0) * 1e3)
                assert r.status_code == 201, r.text
        rmed, rp95 = _pct(ref)
        smed, sp95 = _pct(save)
        print(f"sequential save pair ({args.seq}): median {smed:.2f} ms, p95 {sp95:.2f} ms "
              f"(budget 20 ms p95)")
        print(f"reference GET /health ({args.seq}): median {rmed:.2f} ms, p95 {rp95:.2f} ms; "
              f"ratio save/reference p95 = {sp95 / rp95:.2f}x")

        lat: list[float] = []
        acked: list[int] = []
        errors: list[str] = []
        lock = threading.Lock()

        def client(k: int) -> None:
            mine, my_lat = [], []
            with httpx.Client(base_url=base, headers=headers, timeout=60) as c:
                for i in range(args.pairs):
                    pid, pose = props[(k + i) % len(props)]
                    t0 = time.perf_counter()
                    try:
                        r = c.post("/pairs", json={"capture_id": cap_id, "proposal_id": pid,
                                                   "soft_pose": pose})
                    except httpx.HTTPError as exc:
                        with lock:
                            errors.append(repr(exc))
                        continue
                    my_lat.append((time.perf_counter() - t0) * 1e3)
                    if r.status_code == 201:
                        mine.append(r.json()["id"])
                    else:
                        with lock:
                            errors.append(f"{r.status_code} {r.text[:200]}")
            with lock:
                acked.extend(mine)
                lat.extend(my_lat)

        threads = [threading.Thread(target=client, args=(k,)) for k in range(args.clients)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.perf_counter() - t0
        total = args.clients * args.pairs
        locked = sum("locked" in e or e.startswith("503") for e in errors)
        with httpx.Client(base_url=base, headers=headers, timeout=60) as c:
            rows, offset = set(), 0
            while True:
                page = c.get("/pairs", params={"limit": 1000, "offset": offset}).json()
                rows |= {p["id"] for p in page}
                offset += len(page)
                if len(page) < 1000:
                    break
        missing = set(acked) - rows
        cmed, cp95 = _pct(lat) if lat else (float("nan"), float("nan"))
        print(f"concurrent: {args.clients} clients x {args.pairs} pairs = {total}: "
              f"{len(acked)} acknowledged, {len(missing)} missing after, {len(errors)} errors "
              f"({locked} 'database is locked' / busy)")
        print(f"concurrent: {wall:.2f} s wall, throughput {len(acked) / wall:.0f} pairs/s, "
              f"latency median {cmed:.1f} ms, p95 {cp95:.1f} ms")
        ok = len(acked) == total and not missing and not errors
        print("RESULT:", "ok" if ok else "FAILED")
        return 0 if ok else 1
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
