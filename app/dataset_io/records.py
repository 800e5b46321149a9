"""Reading pairs out of the database as plain records — the one row shape every export uses.

A *record* is a ``dict`` with the keys of :data:`RECORD_FIELDS` (one per exported pair),
plus ``_pair_id`` / ``_capture_id`` (this database's ids, used only by the npz export).
Integer ids are station-local and are **not** exported: a pair is identified by its
``pair_uid`` (uuid4, unique across stations), a capture by ``capture_sha`` (sha256 of its
depth blob), operators and objects by name. Poses are 7 floats ``[qw, qx, qy, qz, tx, ty,
tz]`` in the capture's camera frame (``T_base_camera`` and ``object_pose``: base frame).
Records are sorted by ``(pair_created_at, pair_uid)``, so an export is deterministic.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from typing import Any

from sqlalchemy.engine import Engine
from sqlmodel import select

from app.dataset_io.filters import ExportFilters

INTRINSICS_KEYS = ("fx", "fy", "ppx", "ppy", "width", "height", "model", "coeffs")

RECORD_FIELDS = (
    "pair_uid", "pair_created_at", "pair_operator",
    "object", "category", "object_mesh_ref", "object_mass",
    "rigid_pose", "soft_pose",
    "proposal_rank", "proposal_score", "proposal_width", "proposal_height", "proposal_depth",
    "proposal_pose", "proposer",
    "outcome", "n_trials", "trials",
    "capture_sha", "capture_created_at", "capture_operator", "capture_source", "capture_seed",
    "width", "height", "depth_scale", "intrinsics", "T_base_camera", "object_pose",
    "scene_spec", "depth_png", "color_png",
)
TRIAL_FIELDS = (
    "pose_source", "gripper", "pose", "outcome", "outcome_source", "suggested_outcome",
    "measurements", "blind", "operator", "created_at", "labelled_at",
)


def _utc(dt: datetime | None) -> datetime | None:
    if dt is None:
        return None
    return dt.replace(tzinfo=UTC) if dt.tzinfo is None else dt.astimezone(UTC)


def _floats(v: Any) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def canonical_json(v: Any) -> str | None:
    """``json.dumps`` with sorted keys and no spaces (stable bytes), None stays None."""
    if v is None:
        return None
    return json.dumps(v, sort_keys=True, separators=(",", ":"))


def intrinsics_struct(d: dict) -> dict:
    """The intrinsics dict reduced to :data:`INTRINSICS_KEYS` with fixed types."""
    coeffs = d.get("coeffs")
    return {
        "fx": float(d["fx"]), "fy": float(d["fy"]),
        "ppx": float(d["ppx"]), "ppy": float(d["ppy"]),
        "width": int(d.get("width", 0)), "height": int(d.get("height", 0)),
        "model": None if d.get("model") is None else str(d["model"]),
        "coeffs": None if coeffs is None else [float(c) for c in coeffs],
    }


def query_pairs(session, filters: ExportFilters) -> list:
    """``(GraspPair, Capture, Proposal, ObjectInfo|None)`` rows passing the SQL filters."""
    from db.models import Capture, GraspPair, ObjectInfo, Operator, Proposal

    stmt = (
        select(GraspPair, Capture, Proposal, ObjectInfo)
        .join(Capture, GraspPair.capture_id == Capture.id)
        .join(Proposal, GraspPair.proposal_id == Proposal.id)
        .join(ObjectInfo, Capture.object_id == ObjectInfo.id, isouter=True)
        .where(GraspPair.deleted_at.is_(None))  # type: ignore[union-attr]
    )
    if filters.objects:
        stmt = stmt.where(ObjectInfo.name.in_(filters.objects))  # type: ignore[attr-defined]
    if filters.categories:
        stmt = stmt.where(ObjectInfo.category.in_(filters.categories))  # type: ignore[attr-defined]
    if filters.operators:
        stmt = stmt.join(Operator, GraspPair.operator_id == Operator.id).where(
            Operator.name.in_(filters.operators)  # type: ignore[attr-defined]
        )
    if filters.since is not None:
        stmt = stmt.where(GraspPair.created_at >= filters.since)
    if filters.until is not None:
        stmt = stmt.where(GraspPair.created_at < filters.until)
    stmt = stmt.order_by(GraspPair.created_at, GraspPair.uid)
    return list(session.exec(stmt).all())


def iter_records(
    engine: Engine,
    blobs,
    filters: ExportFilters | None = None,
    with_images: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Iterator[dict]:
    """Yield one record per exported pair (see module docstring), in export order.

    ``blobs`` is a :class:`db.blobs.BlobStore`; ``with_images=False`` skips reading the
    depth/colour blobs (``depth_png``/``color_png`` are then None). ``progress(done, total)``
    is called after each record.
    """
    from app.dataset_io.images import blob_to_png, depth_blob_to_png
    from db.models import Operator, Trial

    filters = filters or ExportFilters()
    from db.engine import read_session

    with read_session(engine) as session:
        rows = query_pairs(session, filters)
        op_names = {o.id: o.name for o in session.exec(select(Operator)).all()}
        pair_ids = [p.id for p, *_ in rows]
        trials_by_pair: dict[int, list] = {}
        if pair_ids:
            for chunk_start in range(0, len(pair_ids), 500):
                chunk = pair_ids[chunk_start:chunk_start + 500]
                stmt = (select(Trial).where(Trial.pair_id.in_(chunk))  # type: ignore[union-attr]
                        .order_by(Trial.created_at, Trial.id))
                for t in session.exec(stmt).all():
                    trials_by_pair.setdefault(t.pair_id, []).append(t)
        total = len(rows)
        done = 0
        images: dict[str, tuple[bytes, bytes | None]] = {}  # per capture: read blobs once
        for pair, cap, prop, obj in rows:
            trials = trials_by_pair.get(pair.id, [])
            latest = trials[-1] if trials else None
            if filters.success_only and (latest is None or latest.outcome != "success"):
                done += 1
                if progress:
                    progress(done, total)
                continue
            rec = {
                "_pair_id": pair.id,
                "_capture_id": cap.id,
                "pair_uid": pair.uid,
                "pair_created_at": _utc(pair.created_at),
                "pair_operator": op_names.get(pair.operator_id),
                "object": obj.name if obj else None,
                "category": obj.category if obj else None,
                "object_mesh_ref": obj.mesh_ref if obj else None,
                "object_mass": obj.mass if obj else None,
                "rigid_pose": _floats(pair.rigid_pose),
                "soft_pose": _floats(pair.soft_pose),
                "proposal_rank": int(prop.rank),
                "proposal_score": float(prop.score),
                "proposal_width": float(prop.width),
                "proposal_height": float(prop.height),
                "proposal_depth": float(prop.depth),
                "proposal_pose": _floats(prop.pose),
                "proposer": prop.proposer,
                "outcome": latest.outcome if latest else None,
                "n_trials": len(trials),
                "trials": [
                    {
                        "pose_source": t.pose_source,
                        "gripper": t.gripper,
                        "pose": _floats(t.pose),
                        "outcome": t.outcome,
                        "outcome_source": t.outcome_source,
                        "suggested_outcome": t.suggested_outcome,
                        "measurements": canonical_json(t.measurements),
                        "blind": bool(t.blind),
                        "operator": op_names.get(t.operator_id),
                        "created_at": _utc(t.created_at),
                        "labelled_at": _utc(t.labelled_at),
                    }
                    for t in trials
                ],
                "capture_sha": cap.depth_blob,
                "capture_created_at": _utc(cap.created_at),
                "capture_operator": op_names.get(cap.operator_id),
                "capture_source": cap.source,
                "capture_seed": cap.seed,
                "width": int(cap.width),
                "height": int(cap.height),
                "depth_scale": float(cap.depth_scale),
                "intrinsics": intrinsics_struct(cap.intrinsics),
                "T_base_camera": _floats(cap.T_base_camera),
                "object_pose": _floats(cap.object_pose),
                "scene_spec": canonical_json(cap.scene_spec),
                "depth_png": None,
                "color_png": None,
            }
            if with_images:
                if cap.depth_blob not in images:
                    depth = depth_blob_to_png(blobs.get(cap.depth_blob), cap.depth_blob)
                    color = (blob_to_png(blobs.get(cap.color_blob), f"colour blob {cap.color_blob}")
                             if cap.color_blob else None)
                    images[cap.depth_blob] = (depth, color)
                rec["depth_png"], rec["color_png"] = images[cap.depth_blob]
            done += 1
            if progress:
                progress(done, total)
            yield rec
