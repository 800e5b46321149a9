"""Rigid → soft grasp pairs: save, list, soft delete, undo.

A pair stores a copy of its proposal's rigid pose and the operator's Fin-ray pose, both
7 numbers ``[qw, qx, qy, qz, tx, ty, tz]`` in the capture's camera frame. The soft
quaternion is sign-aligned to the rigid one (dot ≥ 0, DESIGN §3) so the pair interpolates
the short way. Each pair has a ``uid`` (uuid4): saving again with the same uid and the
same content returns the stored pair (a client retry after a lost response), a different
content with a used uid is a :class:`Conflict`.

Deleting sets ``deleted_at`` (and ``deleted_by_id``); :func:`undo_delete` clears them.
Both need the admin role (DESIGN §8).
"""

from __future__ import annotations

import uuid as uuid_mod
from datetime import datetime

import numpy as np
from sqlmodel import col, select

from app.services.captures import _require_operator
from app.services.errors import Conflict, Forbidden, InvalidInput, NotFound, retry_on_integrity
from collector.geometry import quat_align, validate_pose7
from db.models import Capture, GraspPair, Operator, Proposal, utcnow
from db.queries import pair_query

MAX_PAGE = 1000


def _check_id(value, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InvalidInput("must be a positive integer id", field)
    return int(value)


def _check_uid(uid: str | None) -> str:
    if uid is None:
        return str(uuid_mod.uuid4())
    try:
        return str(uuid_mod.UUID(str(uid)))
    except ValueError:
        raise InvalidInput("must be a UUID", "uid") from None


def save_pair(ctx, capture_id: int, proposal_id: int, soft_pose7, operator: Operator,
              uid: str | None = None) -> GraspPair:
    """Save the operator's soft pose for a proposal; returns the committed pair.

    Raises PoseError (field ``soft_pose``), :class:`NotFound` (``capture_id`` /
    ``proposal_id``), :class:`InvalidInput` (proposal of another capture), Conflict (uid).
    Nothing is written on error.
    """
    operator = _require_operator(operator)
    capture_id = _check_id(capture_id, "capture_id")
    proposal_id = _check_id(proposal_id, "proposal_id")
    soft = validate_pose7(soft_pose7, "soft_pose")
    uid = _check_uid(uid)
    return retry_on_integrity(
        lambda: _insert_pair(ctx, capture_id, proposal_id, soft, operator, uid))


def _insert_pair(ctx, capture_id: int, proposal_id: int, soft: np.ndarray, operator: Operator,
                 uid: str) -> GraspPair:
    with ctx.transaction() as s:
        prop = s.get(Proposal, proposal_id)
        if prop is None:
            if s.get(Capture, capture_id) is None:
                raise NotFound(f"no capture with id {capture_id}", "capture_id")
            raise NotFound(f"no proposal with id {proposal_id}", "proposal_id")
        if prop.capture_id != capture_id:
            if s.get(Capture, capture_id) is None:
                raise NotFound(f"no capture with id {capture_id}", "capture_id")
            raise InvalidInput(
                f"proposal {proposal_id} belongs to capture {prop.capture_id}, not {capture_id}",
                "proposal_id")
        rigid = np.asarray(prop.pose, dtype=float)
        soft[:4] = quat_align(soft[:4], rigid[:4])
        soft_list = [float(v) for v in soft]
        existing = s.exec(select(GraspPair).where(col(GraspPair.uid) == uid)).first()
        if existing is not None:
            same = (existing.capture_id == capture_id and existing.proposal_id == proposal_id
                    and np.allclose(existing.soft_pose, soft_list, atol=1e-12))
            if not same:
                raise Conflict(f"uid {uid} is already used by pair {existing.id}", "uid")
            return existing
        pair = GraspPair(uid=uid, capture_id=capture_id, proposal_id=proposal_id,
                         rigid_pose=[float(v) for v in rigid], soft_pose=soft_list,
                         operator_id=operator.id)
        s.add(pair)
        s.flush()
    return pair


def get_pair(ctx, pair_id: int) -> GraspPair:
    with ctx.session() as s:
        pair = s.get(GraspPair, pair_id)
    if pair is None:
        raise NotFound(f"no pair with id {pair_id}", "pair_id")
    return pair


def _require_admin(operator: Operator, action: str) -> None:
    if operator.role != "admin":
        raise Forbidden(f"{action} needs the admin role (operator {operator.name!r} has role "
                        f"{operator.role!r})", "role")


def delete_pair(ctx, pair_id: int, operator: Operator, allow_own: bool = False) -> GraspPair:
    """Soft-delete a pair (admin); deleting a deleted pair is a no-op.

    ``allow_own=True`` (the operator station's "undo my last save") also lets the operator
    who saved the pair delete it; the REST route never sets it.
    """
    operator = _require_operator(operator)
    if not allow_own:
        _require_admin(operator, "deleting a pair")
    pair_id = _check_id(pair_id, "pair_id")
    with ctx.transaction() as s:
        pair = s.exec(select(GraspPair).where(col(GraspPair.id) == pair_id).with_for_update()
                      ).first()
        if pair is None:
            raise NotFound(f"no pair with id {pair_id}", "pair_id")
        if allow_own and operator.role != "admin" and pair.operator_id != operator.id:
            raise Forbidden("only an admin or the operator who saved the pair can delete it",
                            "pair_id")
        if pair.deleted_at is None:
            pair.deleted_at = utcnow()
            pair.deleted_by_id = operator.id
            s.add(pair)
            s.flush()
    return pair


def undo_delete(ctx, pair_id: int, operator: Operator) -> GraspPair:
    """Restore a soft-deleted pair (admin); restoring a live pair is a no-op."""
    operator = _require_operator(operator)
    _require_admin(operator, "restoring a pair")
    pair_id = _check_id(pair_id, "pair_id")
    with ctx.transaction() as s:
        pair = s.exec(select(GraspPair).where(col(GraspPair.id) == pair_id).with_for_update()
                      ).first()
        if pair is None:
            raise NotFound(f"no pair with id {pair_id}", "pair_id")
        if pair.deleted_at is not None:
            pair.deleted_at = None
            pair.deleted_by_id = None
            s.add(pair)
            s.flush()
    return pair


def list_pairs(
    ctx,
    *,
    object_name: str | None = None,
    category: str | None = None,
    operator_id: int | None = None,
    capture_id: int | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
    include_deleted: bool = False,
    limit: int = 100,
    offset: int = 0,
) -> list[GraspPair]:
    """Pairs newest first with the dashboard filters (see :func:`db.queries.pair_query`)."""
    if not 1 <= limit <= MAX_PAGE:
        raise InvalidInput(f"must be 1–{MAX_PAGE}", "limit")
    if offset < 0:
        raise InvalidInput("must be ≥ 0", "offset")
    q = pair_query(object_name=object_name, category=category, operator_id=operator_id,
                   capture_id=capture_id, since=since, until=until,
                   include_deleted=include_deleted).offset(offset).limit(limit)
    with ctx.session() as s:
        return list(s.exec(q).all())
