"""Retrain and dashboard budgets (issue 8).

* **queued → active**: 254 pairs, autoencoder reused; a real ``softgrasp worker``
  subprocess claims the job, snapshots the dataset, trains the CFM (default 2000 epochs)
  with its baselines, evaluates, stores the blob and activates the model. Timed from
  ``enqueue_job`` to the moment the new ModelVersion is active in the database — budget
  ≤ 60 s. Reference: the bare ``model.train_cfm`` call on the same snapshot, in-process.
* **dashboard first load**, 10,000 pairs (and 2,000 labelled trials) in the database: the
  requests the page makes on first load over real HTTP (index.html, CSS, JS modules,
  plotly.min.js, ``/operators/me``, ``/health``, ``/stats/pairs``, 12 thumbnails) —
  budget ≤ 1 s. Also the browser's own time in headless Chromium from navigation to the
  dataset charts drawn (if Chromium is installed). Reference: one ``/health`` round trip.

Usage: ``python benchmarks/retrain.py [--repeats N] [--skip-retrain] [--skip-dashboard]``.
Prints median, p95 and the ratio to the reference for each figure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402


def _report(name: str, values: list[float], ref: list[float], budget: float, unit: str) -> None:
    med = statistics.median(values)
    p95 = float(np.percentile(values, 95))
    rmed = statistics.median(ref) if ref else float("nan")
    verdict = "OK" if p95 <= budget else "OVER"
    print(f"{name:<38} median {med:9.3f} {unit}  p95 {p95:9.3f} {unit}  "
          f"reference {rmed:9.3f} {unit}  ratio {med / rmed:6.2f}  "
          f"budget {budget} {unit} [{verdict}]  (n={len(values)})", flush=True)


def _context(root: Path):
    from tests.integration.worker_helpers import make_context

    return make_context(root)


# --------------------------------------------------------------------------- retrain
def bench_retrain(repeats: int) -> None:
    import torch

    import model
    from app.registry import active_model_id
    from app.worker.enqueue import enqueue_job
    from app.worker.snapshot import snapshot_pairs
    from db.models import ModelVersion, TrainingJob
    from tests.integration.worker_helpers import seed_dataset, worker_cmd, worker_env

    root = Path(tempfile.mkdtemp(prefix="bench-retrain-"))
    ctx = _context(root)
    # 254 pairs: 127 captures × 2 pairs, 480×640 depth like a D415
    seeded = seed_dataset(ctx, n_captures=127, pairs_per_capture=2, shape=(480, 640))
    snap = snapshot_pairs(ctx)
    assert len(snap.dataset) == 254
    torch.set_num_threads(1)
    print("training the autoencoder to reuse (5 epochs)...", flush=True)
    ae_bytes, _ = model.train_autoencoder((snap.dataset.depth, snap.dataset.depth_scale),
                                          {"epochs": 5, "threads": 1})
    with ctx.transaction() as s:
        s.add(ModelVersion(kind="autoencoder", artifact_blob=ctx.blobs.put(ae_bytes),
                           config={"capture_id_max": max(snap.capture_ids)}, metrics={}))
    env = worker_env(root / "data")
    env.pop("SOFTGRASP_WORKER_HANDLERS", None)
    worker = subprocess.Popen(worker_cmd(), env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    totals, refs = [], []
    try:
        time.sleep(3.0)  # let the worker import; its start-up is not part of the job time
        for i in range(repeats):
            t0 = time.perf_counter()
            job = enqueue_job(ctx, "retrain", {"seed": i}, seeded["operators"]["alice"])
            while True:
                with ctx.session() as s:
                    row = s.get(TrainingJob, job.id)
                if row.state in ("failed", "cancelled"):
                    raise SystemExit(f"retrain job {job.id} {row.state}: {row.message}")
                if row.result_model_id and (row.state == "succeeded"):
                    break
                time.sleep(0.05)
            elapsed = time.perf_counter() - t0
            active = active_model_id(ctx.engine)
            print(f"  job {job.id}: {elapsed:.1f} s; {row.message}", flush=True)
            if active != row.result_model_id:
                print("  (not activated: it did not beat the active model; timed to "
                      "registration)", flush=True)
            totals.append(elapsed)
            t1 = time.perf_counter()
            model.train_cfm(snap.dataset, ae_bytes, {"seed": i, "threads": 1})
            refs.append(time.perf_counter() - t1)
    finally:
        worker.terminate()
        worker.wait(timeout=30)
    _report("retrain 254 pairs, queued → active", totals, refs, 60.0, "s")


# --------------------------------------------------------------------------- dashboard
def seed_10k(ctx) -> dict:
    """200 captures (with depth PNGs) × 50 pairs = 10,000 pairs, 2,000 labelled trials,
    inserted in bulk."""
    import uuid

    from db.models import GraspPair, Proposal, Trial, utcnow
    from tests.integration.worker_helpers import seed_dataset

    seeded = seed_dataset(ctx, n_captures=200, pairs_per_capture=1, shape=(480, 640))
    caps = seeded["captures"]
    ops = list(seeded["operators"].values())
    rng = np.random.default_rng(0)
    pose = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.55]
    now = utcnow()
    with ctx.engine.begin() as conn:
        props = conn.execute(Proposal.__table__.select()).all()
        prop_of = {p.capture_id: p.id for p in props}
        rows = []
        for k in range(10_000 - len(caps)):
            c = caps[k % len(caps)]
            rows.append({"uid": str(uuid.uuid4()), "capture_id": c, "proposal_id": prop_of[c],
                         "rigid_pose": pose, "soft_pose": pose, "operator_id": ops[k % 2],
                         "created_at": now})
        conn.execute(GraspPair.__table__.insert(), rows)
        trials = [{"capture_id": caps[k % len(caps)], "pose_source": ("rigid", "cfm")[k % 2],
                   "gripper": "finray", "pose": pose, "blind": bool(k % 3 == 0),
                   "outcome": "success" if rng.random() < 0.4 else "failure",
                   "created_at": now}
                  for k in range(2_000)]
        conn.execute(Trial.__table__.insert(), trials)
    return seeded


def bench_dashboard(repeats: int) -> None:
    import httpx
    import uvicorn

    from app.serve import bind_socket
    from tests.integration.worker_helpers import make_app

    root = Path(tempfile.mkdtemp(prefix="bench-dash-"))
    ctx = _context(root)
    print("seeding 10,000 pairs...", flush=True)
    seeded = seed_10k(ctx)
    token = seeded["tokens"]["alice"]
    sock = bind_socket("127.0.0.1", 0)
    base = f"http://127.0.0.1:{sock.getsockname()[1]}"
    server = uvicorn.Server(uvicorn.Config(make_app(ctx), log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    time.sleep(1.0)
    hdr = {"Authorization": f"Bearer {token}"}
    statics = ["/", "/css/dashboard.css", "/js/app.js", "/js/api.js", "/js/dataset.js",
               "/js/training.js", "/js/models.js", "/js/evaluation.js",
               "/api/v1/assets/plotly.min.js"]
    loads, refs, stats_only = [], [], []
    try:
        with httpx.Client(base_url=base, timeout=30) as client:
            for i in range(repeats + 2):
                t0 = time.perf_counter()
                client.get("/api/v1/health")
                ref = time.perf_counter() - t0
                t0 = time.perf_counter()
                for path in statics:
                    client.get(path).raise_for_status()
                client.get("/api/v1/operators/me", headers=hdr).raise_for_status()
                client.get("/api/v1/health").raise_for_status()
                ts = time.perf_counter()
                st = client.get("/api/v1/stats/pairs?recent=12", headers=hdr)
                st.raise_for_status()
                stats_t = time.perf_counter() - ts
                for p in st.json()["recent_pairs"]:
                    client.get(f"/api/v1/captures/{p['capture_id']}/thumbnail.png?size=128",
                               headers=hdr).raise_for_status()
                total = time.perf_counter() - t0
                if i >= 2:  # two warm-up loads (first thumbnails are rendered then cached)
                    loads.append(total)
                    refs.append(ref)
                    stats_only.append(stats_t)
            assert st.json()["total_pairs"] == 10_000
            t0 = time.perf_counter()
            client.get("/api/v1/stats/success", headers=hdr).raise_for_status()
            print(f"  /stats/success with 2,000 trials: {1000 * (time.perf_counter() - t0):.1f}"
                  " ms", flush=True)
        _report("dashboard first load (HTTP), 10k pairs", [x * 1000 for x in loads],
                [x * 1000 for x in refs], 1000.0, "ms")
        _report("  of which /stats/pairs", [x * 1000 for x in stats_only],
                [x * 1000 for x in refs], 1000.0, "ms")
        if os.path.exists("/usr/bin/chromium"):
            browser_load(base, token, repeats, refs)
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        sock.close()


def browser_load(base: str, token: str, repeats: int, refs: list[float]) -> None:
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="bench-chromium-")
    args = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--headless",
            "--no-sandbox", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--no-first-run"]
    times = []
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(profile, executable_path="/usr/bin/chromium",
                                                   headless=True, args=args)
        page = ctx.pages[0] if ctx.pages else ctx.new_page()
        page.goto(base + "/")
        page.evaluate(f"() => localStorage.setItem('softgrasp.token', {token!r})")
        for i in range(repeats + 1):
            t0 = time.perf_counter()
            page.goto(f"{base}/?load={i}#dataset")
            page.wait_for_selector("body[data-ready=dataset]", timeout=30_000)
            page.wait_for_selector("#chart-by-object .barlayer .point", timeout=30_000)
            if i:
                times.append(time.perf_counter() - t0)
        ctx.close()
    _report("dashboard first load (Chromium), 10k", [x * 1000 for x in times],
            [x * 1000 for x in refs], 1000.0, "ms")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="dashboard loads (retrain: 1)")
    ap.add_argument("--retrain-repeats", type=int, default=1)
    ap.add_argument("--skip-retrain", action="store_true")
    ap.add_argument("--skip-dashboard", action="store_true")
    args = ap.parse_args()
    if not args.skip_dashboard:
        bench_dashboard(args.repeats)
    if not args.skip_retrain:
        bench_retrain(args.retrain_repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
