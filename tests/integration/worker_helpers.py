"""Fixtures for the worker / jobs / stats tests: a real SQLite context, seeded rows, and a
tiny job handler (kind "test-sleep") that sleeps per epoch, reports progress and honours
cancel. Importing this module registers the handler; worker subprocesses load it through
``SOFTGRASP_WORKER_HANDLERS=tests.integration.worker_helpers``.
"""

from __future__ import annotations

import io
import os
import sys
import time
from pathlib import Path

import numpy as np

from app.worker.handlers import JobCancelled, JobRun, register_job_handler

ROOT = Path(__file__).resolve().parents[2]
SLEEPY_KIND = "test-sleep"  # own kind: app.autocollect owns "collect"


def sleepy_handler(run: JobRun) -> dict:
    """``config``: epochs (10), epoch_s (0.1). Writes a marker file per epoch when
    ``marker_dir`` is given so a test can wait until the job is mid-run."""
    epochs = int(run.config.get("epochs", 10))
    epoch_s = float(run.config.get("epoch_s", 0.1))
    marker = run.config.get("marker_dir")
    for epoch in range(1, epochs + 1):
        if run.should_cancel():
            raise JobCancelled("cancelled")
        time.sleep(epoch_s)
        run.progress(stage="sleep", epoch=epoch, epochs=epochs, train_loss=1.0 / epoch)
        if marker:
            Path(marker, f"epoch-{epoch}").write_text(str(os.getpid()))
    if run.config.get("fail"):
        raise RuntimeError("asked to fail")
    return {"message": f"slept {epochs} epochs"}


register_job_handler(SLEEPY_KIND, sleepy_handler)


def make_context(tmp_path: Path, **overrides):
    from app.config import load_settings
    from app.context import build_context

    settings = load_settings(data_dir=tmp_path / "data", **overrides)
    return build_context(settings, migrate=True)


def worker_env(data_dir: Path, database_url: str | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env["SOFTGRASP_DATA_DIR"] = str(data_dir)
    env.pop("DATABASE_URL", None)
    env.pop("SOFTGRASP_DATABASE_URL", None)
    if database_url:
        env["SOFTGRASP_DATABASE_URL"] = database_url
    env["SOFTGRASP_WORKER_HANDLERS"] = "tests.integration.worker_helpers"
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    env["OMP_NUM_THREADS"] = "1"
    return env


def worker_cmd(*args: str) -> list[str]:
    from app.worker.supervisor import CHILD_CODE

    return [sys.executable, "-c", CHILD_CODE, "worker", "--poll", "0.2", *args]


def insert_job(ctx, kind: str = SLEEPY_KIND, config: dict | None = None, **fields) -> int:
    from db.models import TrainingJob

    with ctx.transaction() as s:
        job = TrainingJob(kind=kind, config=config or {}, progress={}, **fields)
        s.add(job)
        s.flush()
        return int(job.id)


def get_job(ctx, job_id: int):
    from db.models import TrainingJob

    with ctx.session() as s:
        return s.get(TrainingJob, job_id)


def wait_for(pred, timeout: float = 30.0, interval: float = 0.05, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


# --------------------------------------------------------------------------- seeding
def depth_png(depth: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", depth.astype(np.uint16))
    assert ok
    return buf.tobytes()


def synthetic_depth(seed: int, shape=(96, 128), kind: int = 0) -> np.ndarray:
    """A table plane at ~0.6 m with one blob-shaped object whose size/place depend on seed."""
    rng = np.random.default_rng(seed)
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    depth = np.full(shape, 600.0) + rng.normal(0, 1.0, shape)
    cy, cx = rng.uniform(0.35, 0.65) * h, rng.uniform(0.35, 0.65) * w
    r = rng.uniform(0.12, 0.22) * min(h, w) * (1 + 0.3 * kind)
    mask = (yy - cy) ** 2 + (xx - cx) ** 2 < r**2
    depth[mask] = 600 - 60 * (1 + kind) + rng.normal(0, 1.0, int(mask.sum()))
    return np.clip(depth, 0, 65535).astype(np.uint16)


OBJECTS = (
    ("can", "cylindrical"),
    ("box", "rectangular"),
    ("ball", "spherical"),
    ("plate", "flat"),
)


def seed_dataset(ctx, *, n_captures: int = 8, pairs_per_capture: int = 4, seed: int = 0,
                 objects=OBJECTS, operator_names=("alice", "bob"), shape=(96, 128)) -> dict:
    """Operators (first is admin), objects, captures with depth PNG blobs, proposals and
    pairs with a learnable rigid→soft offset (soft = rigid moved 2 cm along approach +
    a capture-dependent lateral shift). Returns ids and tokens."""
    from app.auth import create_operator
    from collector.geometry import Pose
    from db.models import Capture, GraspPair, ObjectInfo, Operator, Proposal

    rng = np.random.default_rng(seed)
    out: dict = {"tokens": {}, "operators": {}, "objects": {}, "captures": [], "pairs": []}
    with ctx.transaction() as s:
        for i, name in enumerate(operator_names):
            existing = s.query(Operator).filter(Operator.name == name).first()
            if existing is None:
                op, token = create_operator(s, name, "admin" if i == 0 else "operator")
                out["tokens"][name] = token
            else:
                op = existing
            out["operators"][name] = op.id
        for name, cat in objects:
            obj = s.query(ObjectInfo).filter(ObjectInfo.name == name).first()
            if obj is None:
                obj = ObjectInfo(name=name, category=cat, mesh_ref=f"primitive:{name}")
                s.add(obj)
                s.flush()
            out["objects"][name] = obj.id
    op_ids = list(out["operators"].values())
    obj_names = [o[0] for o in objects]
    for c in range(n_captures):
        kind = c % len(obj_names)
        depth = synthetic_depth(seed * 1000 + c, shape, kind)
        sha = ctx.blobs.put(depth_png(depth))
        h, w = shape
        intr = {"fx": 0.9 * w, "fy": 0.9 * w, "ppx": w / 2, "ppy": h / 2, "width": w,
                "height": h, "model": "none", "coeffs": [0, 0, 0, 0, 0]}
        with ctx.transaction() as s:
            cap = Capture(object_id=out["objects"][obj_names[kind]], operator_id=op_ids[0],
                          source="synthetic", depth_blob=sha, width=w, height=h,
                          intrinsics=intr, depth_scale=0.001,
                          T_base_camera=[1, 0, 0, 0, 0, 0, 0.6], seed=c)
            s.add(cap)
            s.flush()
            out["captures"].append(cap.id)
            for r in range(pairs_per_capture):
                q = rng.normal(size=4)
                q /= np.linalg.norm(q)
                if q[0] < 0:
                    q = -q
                t = rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.55]
                rigid7 = [float(x) for x in (*q, *t)]
                approach = Pose.from_array7(rigid7).approach
                soft_t = np.asarray(t) + 0.02 * approach + [0.01 * (kind - 1.5), 0, 0]
                soft7 = [float(x) for x in (*q, *soft_t)]
                prop = Proposal(capture_id=cap.id, rank=r, score=1.0 - 0.1 * r, width=0.06,
                                height=0.02, depth=0.02, pose=rigid7)
                s.add(prop)
                s.flush()
                pair = GraspPair(uid=f"{seed}-{c}-{r}-{rng.integers(1 << 30)}",
                                 capture_id=cap.id, proposal_id=prop.id, rigid_pose=rigid7,
                                 soft_pose=soft7, operator_id=op_ids[(c + r) % len(op_ids)])
                s.add(pair)
                s.flush()
                out["pairs"].append(pair.id)
    return out


def png_size(data: bytes) -> tuple[int, int]:
    from PIL import Image

    img = Image.open(io.BytesIO(data))
    return img.size


def make_app(ctx):
    """The real FastAPI app bound to ``ctx`` (works before and after ``context=`` exists)."""
    from app.web import create_app

    try:
        app = create_app(ctx.settings, context=ctx)
    except TypeError:
        app = create_app(ctx.settings)
    app.state.context = ctx
    return app


def auth(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def count_rows(ctx, table) -> int:
    from sqlalchemy import func, select

    with ctx.engine.connect() as conn:
        return int(conn.execute(select(func.count()).select_from(table.__table__)).scalar())


def register_tiny_models(ctx, n: int = 2, *, cfm_epochs: int = 15, ae_epochs: int = 2,
                         activate_first: bool = True) -> list[int]:
    """Train one tiny AE and ``n`` tiny CFMs (different seeds) on the DB's pairs with the
    real model API and register them as ModelVersions (first one active). Returns CFM ids."""
    import model
    from app.worker.snapshot import snapshot_pairs
    from db.models import ModelVersion

    snap = snapshot_pairs(ctx)
    ds = snap.dataset
    ae_bytes, _ = model.train_autoencoder((ds.depth, ds.depth_scale),
                                          {"epochs": ae_epochs, "seed": 0, "threads": 1})
    ae_sha = ctx.blobs.put(ae_bytes)
    with ctx.transaction() as s:
        ae = ModelVersion(kind="autoencoder", artifact_blob=ae_sha, metrics={},
                          config={"capture_id_max": int(max(snap.capture_ids))})
        s.add(ae)
        s.flush()
        ae_id = ae.id
    ids = []
    for i in range(n):
        cfm_bytes, metrics = model.train_cfm(ds, ae_bytes, {"epochs": cfm_epochs, "seed": i,
                                                            "train_delta": False})
        sha = ctx.blobs.put(cfm_bytes)
        with ctx.transaction() as s:
            mv = ModelVersion(kind="cfm", artifact_blob=sha, parent_ae_id=ae_id,
                              config={"train_objects": sorted(set(ds.objects()))},
                              metrics={"n_pairs": len(ds)},
                              active=bool(activate_first and i == 0),
                              activated_at=utcnow() if activate_first and i == 0 else None)
            s.add(mv)
            s.flush()
            ids.append(int(mv.id))
    return ids


def utcnow():
    from db.models import utcnow as _now

    return _now()
