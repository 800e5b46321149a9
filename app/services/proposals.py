"""Rigid-gripper grasp proposals of a capture, computed once and stored ranked.

:func:`run_proposals` loads the capture's frame, calls
``collector.grasping.propose_for_frame(frame, proposer, top)`` (cloud → get_grasp → nms →
sort → top, camera frame) and stores each grasp as a :class:`Proposal` (rank 0 = best).
A second call returns the stored rows (the proposer runs once per capture) unless
``rerun=True``, which is refused once a pair references a proposal.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sqlmodel import col, select

from app.services.captures import get_capture, load_frame
from app.services.errors import Conflict, InvalidInput, NotFound
from collector.geometry import GRASP_ROW_LEN, Pose, PoseError
from db.models import Capture, GraspPair, Proposal

MAX_TOP = 200


def list_proposals(ctx, capture_id: int) -> list[Proposal]:
    with ctx.session() as s:
        return list(s.exec(select(Proposal).where(col(Proposal.capture_id) == capture_id)
                           .order_by(col(Proposal.rank))).all())


def grasp_rows(grasps: Any) -> np.ndarray:
    """(N, 17) float array from a ``GraspGroup`` or an array of graspnetAPI rows."""
    arr = getattr(grasps, "grasp_group_array", grasps)
    arr = np.asarray(arr, dtype=float)
    if arr.size == 0:
        return np.zeros((0, GRASP_ROW_LEN))
    if arr.ndim != 2 or arr.shape[1] != GRASP_ROW_LEN:
        raise InvalidInput(f"expected (N, {GRASP_ROW_LEN}) grasp rows, got {arr.shape}", "grasps")
    return arr


def store_proposals(ctx, capture_id: int, grasps: Any, proposer: str = "builtin",
                    replace: bool = False) -> list[Proposal]:
    """Store ranked grasps (GraspGroup or (N,17) rows, already sorted best first).

    Idempotent: when the capture already has proposals they are returned unchanged, unless
    ``replace`` (refused with :class:`Conflict` when a pair uses one of them).
    """
    rows = grasp_rows(grasps)
    built = []
    for i, r in enumerate(rows):
        if not np.all(np.isfinite(r)):
            raise PoseError("contains NaN or inf", f"grasps[{i}]")
        pose = Pose.from_grasp_row(r).to_list()
        built.append(dict(rank=i, score=float(r[0]), width=float(r[1]), height=float(r[2]),
                          depth=float(r[3]), pose=pose, proposer=proposer[:32]))
    with ctx.transaction() as s:
        # Lock the capture row (PostgreSQL; SQLite's BEGIN IMMEDIATE already serialises) so
        # two concurrent first calls store one set of proposals.
        if s.exec(select(Capture).where(col(Capture.id) == capture_id).with_for_update()
                  ).first() is None:
            raise NotFound(f"no capture with id {capture_id}", "capture_id")
        existing = list(s.exec(select(Proposal).where(col(Proposal.capture_id) == capture_id)
                               .order_by(col(Proposal.rank))).all())
        if existing and not replace:
            return existing
        if existing:
            used = s.exec(select(GraspPair.id).where(col(GraspPair.capture_id) == capture_id)
                          ).first()
            if used is not None:
                raise Conflict("proposals of this capture are used by saved pairs; "
                               "take a new capture instead", "capture_id")
            for p in existing:
                s.delete(p)
            s.flush()
        out = [Proposal(capture_id=capture_id, **b) for b in built]
        s.add_all(out)
        s.flush()
    return out


def run_proposals(ctx, capture: Capture | int, proposer: Any = None, top: int = 20,
                  rerun: bool = False) -> list[Proposal]:
    """The capture's ranked proposals, running the grasp proposer the first time."""
    if isinstance(top, bool) or not isinstance(top, int) or not 1 <= top <= MAX_TOP:
        raise InvalidInput(f"must be an integer 1–{MAX_TOP}", "top")
    if isinstance(capture, int):
        capture = get_capture(ctx, capture)
    if not rerun:
        existing = list_proposals(ctx, capture.id)
        if existing:
            return existing
    from collector.grasping import propose_for_frame, proposer_from_settings

    name = str(getattr(ctx.settings, "proposer", "builtin"))
    if proposer is None:
        proposer = ctx.cache.get("proposer")
        if proposer is None:  # built once per process (AnyGrasp loads a checkpoint)
            proposer = ctx.cache["proposer"] = proposer_from_settings(ctx.settings)
    else:
        name = str(getattr(proposer, "name", None) or type(proposer).__name__)
    frame = load_frame(ctx, capture)
    gg = propose_for_frame(frame, proposer=proposer, top=top)
    return store_proposals(ctx, capture.id, gg, proposer=str(name), replace=rerun)
