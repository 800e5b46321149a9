"""Seeded databases for the export/import tests (real SQLite, real blob store).

Captures go through ``app.services.captures`` (create_capture with an in-memory frame,
upload_capture for an object outside the library); proposals, pairs and trials are
inserted as rows, the way the services store them. Synthetic depth arrays, fixed seeds.
"""

from __future__ import annotations

import os
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
from sqlmodel import select

os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

T0 = datetime(2026, 11, 2, 9, 0, 0, tzinfo=UTC)
LIBRARY_OBJECTS = ("005_tomato_soup_can", "003_cracker_box", "013_apple")


@dataclass
class Frame:
    """Duck-typed ``CapturedFrame`` (what ``create_capture(frame=...)`` reads)."""

    depth: np.ndarray
    color: np.ndarray | None
    intrinsics: dict
    depth_scale: float
    T_base_camera: list
    scene_spec: dict | None
    source: str = "synthetic"


def make_ctx(root: Path, database_url: str | None = None):
    """A migrated context on ``root`` (SQLite there unless ``database_url`` is given)."""
    from app.config import load_settings
    from app.context import build_context

    return build_context(load_settings(data_dir=root, database_url=database_url))


def rand_pose(rng: np.random.Generator, centre=(0.0, 0.0, 0.5)) -> list[float]:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    t = np.asarray(centre) + rng.normal(scale=0.03, size=3)
    return [float(x) for x in (*q, *t)]


def intrinsics(w: int, h: int) -> dict:
    return {"fx": 60.0, "fy": 61.5, "ppx": w / 2 - 0.5, "ppy": h / 2 + 0.25, "width": w,
            "height": h, "model": "brown_conrady", "coeffs": [0.0, 0.01, 0.0, 0.0, 0.0]}


def seed_station(ctx, seed: int = 0, prefix: str = "", n_pairs_per_capture: int = 2) -> dict:
    """Operators, 4 captures (3 library objects + one upload), proposals, pairs, trials.

    Returns ``{"operators": {name: Operator}, "tokens": {name: token}, "deleted_uid": str}``. Pair times are
    ``T0 + k hours``; one pair is soft-deleted; trial outcomes vary (one pair has a
    success followed by a failure: its latest outcome is failure).
    """
    from app.auth import create_operator
    from app.services.captures import create_capture, upload_capture
    from app.services.images import encode_color_png, encode_depth_png
    from db.models import GraspPair, Proposal, Trial

    rng = np.random.default_rng(seed)
    with ctx.transaction() as s:
        alice, alice_token = create_operator(s, f"{prefix}alice", "admin")
        bob, bob_token = create_operator(s, f"{prefix}bob", "operator")
    w, h = 64, 48
    caps = []
    for i, name in enumerate(LIBRARY_OBJECTS):
        depth = rng.integers(300, 900, size=(h, w), dtype=np.uint16)
        depth[rng.random((h, w)) < 0.05] = 0
        color = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
        T = rand_pose(rng, (0.0, 0.0, 0.6))
        spec = {"objects": [{"name": name, "pose": rand_pose(rng, (0.0, 0.0, 0.03))}],
                "T_base_camera": T, "seed": seed * 100 + i, "noise": True,
                "table_size": [1.0, 1.0], "extra": {}}
        frame = Frame(depth, color if i != 1 else None, intrinsics(w, h), 0.001, T, spec)
        caps.append(create_capture(ctx, alice if i % 2 == 0 else bob, frame=frame))
    depth = rng.integers(200, 700, size=(h, w), dtype=np.uint16)
    caps.append(upload_capture(ctx, bob, encode_depth_png(depth), intrinsics(w, h), 0.00025,
                               color_png=encode_color_png(
                                   rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)),
                               object_name=f"{prefix}lab_mug", category="cylindrical"))
    k = 0
    deleted_uid = None
    with ctx.transaction() as s:
        for ci, cap in enumerate(caps):
            props = []
            for rank in range(4):
                p = Proposal(capture_id=cap.id, rank=rank, score=float(0.9 - 0.1 * rank),
                             width=0.08, height=0.02, depth=0.02 + 0.005 * rank,
                             pose=rand_pose(rng), proposer="builtin")
                s.add(p)
                props.append(p)
            s.flush()
            for j in range(n_pairs_per_capture):
                prop = props[(j * 2 + ci) % 4]
                op = alice if (ci + j) % 2 == 0 else bob
                uid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"softgrasp-test/{prefix}{seed}/{k}"))
                pair = GraspPair(uid=uid, capture_id=cap.id, proposal_id=prop.id,
                                 rigid_pose=list(prop.pose), soft_pose=rand_pose(rng),
                                 operator_id=op.id, created_at=T0 + timedelta(hours=k))
                s.add(pair)
                s.flush()
                outcomes = [["success"], ["failure"], ["success", "failure"], [], ["pending"]][
                    k % 5]
                for n, outcome in enumerate(outcomes):
                    s.add(Trial(capture_id=cap.id, pair_id=pair.id, pose_source="manual",
                                gripper="finray", pose=list(pair.soft_pose), outcome=outcome,
                                outcome_source="sim" if outcome != "pending" else None,
                                suggested_outcome=outcome if outcome != "pending" else None,
                                measurements={"lift_mm": 50.0 + n, "slip": n * 0.5},
                                operator_id=op.id,
                                created_at=T0 + timedelta(hours=k, minutes=5 + n),
                                labelled_at=(T0 + timedelta(hours=k, minutes=6 + n))
                                if outcome != "pending" else None))
                if k == 3:
                    pair.deleted_at = T0 + timedelta(days=1)
                    deleted_uid = uid
                    s.add(pair)
                k += 1
    return {"operators": {"alice": alice, "bob": bob}, "deleted_uid": deleted_uid,
            "tokens": {"alice": alice_token, "bob": bob_token}}


def table_counts(ctx) -> dict[str, int]:
    """Row count of every table plus the number of blob files."""
    from sqlalchemy import func
    from sqlmodel import SQLModel

    import db.models  # noqa: F401

    out = {}
    with ctx.engine.connect() as conn:
        for name, table in SQLModel.metadata.tables.items():
            out[name] = conn.execute(select(func.count()).select_from(table)).scalar_one()
    out["blobs"] = ctx.blobs.count()
    return out


def db_truth(ctx) -> dict[str, dict]:
    """Every non-deleted pair from the database, computed here independently of the exporter."""
    from app.services.images import decode_depth_png
    from db.models import Capture, GraspPair, ObjectInfo, Operator, Proposal, Trial

    truth = {}
    with ctx.session() as s:
        names = {o.id: o.name for o in s.exec(select(Operator)).all()}
        for pair in s.exec(select(GraspPair)).all():
            if pair.deleted_at is not None:
                continue
            cap = s.get(Capture, pair.capture_id)
            prop = s.get(Proposal, pair.proposal_id)
            obj = s.get(ObjectInfo, cap.object_id) if cap.object_id else None
            trials = sorted(s.exec(select(Trial).where(Trial.pair_id == pair.id)).all(),
                            key=lambda t: (t.created_at, t.id))
            truth[pair.uid] = {
                "pair": pair, "capture": cap, "proposal": prop, "object": obj,
                "operator": names.get(pair.operator_id),
                "capture_operator": names.get(cap.operator_id),
                "trials": trials,
                "outcome": trials[-1].outcome if trials else None,
                "depth": decode_depth_png(ctx.blobs.get(cap.depth_blob)),
                "color_blob": ctx.blobs.get(cap.color_blob) if cap.color_blob else None,
            }
    return truth
