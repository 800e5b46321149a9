"""Statistics for the dashboard, aggregated in SQL (``GROUP BY``), never row by row.

``GET /stats/pairs`` — live (not deleted) pairs per object, per category, per operator;
totals; captures without pairs (count + the most recent); the most recent pairs.

``GET /stats/success`` — labelled trials (outcome success/failure; pending ones are only
counted) grouped by pose source (rigid / cfm / manual) × gripper × category × seen/unseen
× blind, each with ``successes``, ``trials``, ``rate`` and a 95 % Wilson score interval
(:func:`wilson_interval`). Blind and non-blind trials are never pooled. An ``overall``
category row is added per (source, gripper, seen, blind).

*Seen / unseen*: an object is *seen* when it is in the training objects
(``config["train_objects"]``) of the trial's model version; for a trial without a model
version (rigid/manual poses) the active CFM model's training objects are used, else the
newest CFM model's; with no model at all an object is seen when it has live pairs. The
database returns one row per (source, gripper, object, model version, blind); the
seen/unseen fold over those few rows happens here.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query
from sqlalchemy import case, desc, func, select

from app.deps import ContextDep, CurrentOperator
from app.intervals import wilson_interval
from app.worker.claim import as_utc
from db.models import Capture, GraspPair, ModelVersion, ObjectInfo, Operator, Trial

router = APIRouter(tags=["stats"])

GP, CAP, OBJ, OP, TR, MV = (t.__table__ for t in
                            (GraspPair, Capture, ObjectInfo, Operator, Trial, ModelVersion))


@router.get("/stats/pairs")
def pair_stats(ctx: ContextDep, operator: CurrentOperator,
               recent: int = Query(12, ge=0, le=200)) -> dict[str, Any]:
    live = GP.c.deleted_at.is_(None)
    obj_name = func.coalesce(OBJ.c.name, "(unknown)")
    obj_cat = func.coalesce(OBJ.c.category, "other")
    base = GP.join(CAP, GP.c.capture_id == CAP.c.id).outerjoin(OBJ, CAP.c.object_id == OBJ.c.id)
    with ctx.engine.connect() as conn:
        total = conn.execute(select(func.count()).select_from(GP).where(live)).scalar() or 0
        deleted = conn.execute(select(func.count()).select_from(GP).where(~live)).scalar() or 0
        by_object = conn.execute(
            select(obj_name.label("object"), obj_cat.label("category"),
                   func.count(GP.c.id).label("pairs"))
            .select_from(base).where(live).group_by(obj_name, obj_cat)
            .order_by(desc("pairs"), obj_name)
        ).mappings().all()
        by_category = conn.execute(
            select(obj_cat.label("category"), func.count(GP.c.id).label("pairs"))
            .select_from(base).where(live).group_by(obj_cat).order_by(desc("pairs"))
        ).mappings().all()
        op_name = func.coalesce(OP.c.name, "(unknown)")
        by_operator = conn.execute(
            select(op_name.label("operator"), func.count(GP.c.id).label("pairs"))
            .select_from(GP.outerjoin(OP, GP.c.operator_id == OP.c.id)).where(live)
            .group_by(op_name).order_by(desc("pairs"))
        ).mappings().all()
        captures_total = conn.execute(select(func.count()).select_from(CAP)).scalar() or 0
        has_pair = select(GP.c.id).where(GP.c.capture_id == CAP.c.id, live).exists()
        no_pairs = conn.execute(
            select(func.count()).select_from(CAP).where(~has_pair)).scalar() or 0
        recent_empty = conn.execute(
            select(CAP.c.id, obj_name.label("object"), CAP.c.created_at, CAP.c.source)
            .select_from(CAP.outerjoin(OBJ, CAP.c.object_id == OBJ.c.id))
            .where(~has_pair).order_by(CAP.c.id.desc()).limit(recent)
        ).mappings().all()
        recent_pairs = conn.execute(
            select(GP.c.id, GP.c.capture_id, obj_name.label("object"),
                   obj_cat.label("category"), op_name.label("operator"), GP.c.created_at)
            .select_from(base.outerjoin(OP, GP.c.operator_id == OP.c.id)).where(live)
            .order_by(GP.c.id.desc()).limit(recent)
        ).mappings().all()

    def rows(rs) -> list[dict]:
        out = []
        for r in rs:
            d = dict(r)
            if "created_at" in d:
                d["created_at"] = as_utc(d["created_at"]).isoformat() if d["created_at"] else None
            out.append(d)
        return out

    return {
        "total_pairs": int(total),
        "deleted_pairs": int(deleted),
        "by_object": rows(by_object),
        "by_category": rows(by_category),
        "by_operator": rows(by_operator),
        "captures_total": int(captures_total),
        "captures_without_pairs": int(no_pairs),
        "recent_captures_without_pairs": rows(recent_empty),
        "recent_pairs": rows(recent_pairs),
    }


def _train_objects(conn) -> tuple[dict[int, set[str]], set[str] | None]:
    """Training objects per CFM model id, and the default set (active or newest model)."""
    models = conn.execute(
        select(MV.c.id, MV.c.config, MV.c.active).where(MV.c.kind == "cfm")
        .order_by(MV.c.id.desc())
    ).all()
    per: dict[int, set[str]] = {}
    default: set[str] | None = None
    for mid, cfg, active in models:
        objs = set((cfg or {}).get("train_objects") or [])
        per[int(mid)] = objs
        if active:
            default = objs
    if default is None and models:
        default = per[int(models[0][0])]
    return per, default


@router.get("/stats/success")
def success_stats(ctx: ContextDep, operator: CurrentOperator) -> dict[str, Any]:
    labelled = TR.c.outcome.in_(("success", "failure"))
    obj_name = func.coalesce(OBJ.c.name, "(unknown)")
    obj_cat = func.coalesce(OBJ.c.category, "other")
    src = TR.join(CAP, TR.c.capture_id == CAP.c.id).outerjoin(OBJ, CAP.c.object_id == OBJ.c.id)
    with ctx.engine.connect() as conn:
        rows = conn.execute(
            select(TR.c.pose_source, TR.c.gripper, TR.c.blind, TR.c.model_version_id,
                   obj_name.label("object"), obj_cat.label("category"),
                   func.sum(case((TR.c.outcome == "success", 1), else_=0)).label("successes"),
                   func.count(TR.c.id).label("trials"))
            .select_from(src).where(labelled)
            .group_by(TR.c.pose_source, TR.c.gripper, TR.c.blind, TR.c.model_version_id,
                      obj_name, obj_cat)
        ).all()
        pending = conn.execute(
            select(func.count()).select_from(TR).where(TR.c.outcome == "pending")).scalar()
        per_model, default = _train_objects(conn)
        if default is None:
            default = set(conn.execute(
                select(func.distinct(OBJ.c.name)).select_from(
                    GP.join(CAP, GP.c.capture_id == CAP.c.id)
                    .join(OBJ, CAP.c.object_id == OBJ.c.id))
                .where(GP.c.deleted_at.is_(None))).scalars().all())

    groups: dict[tuple, list[int]] = {}
    for source, gripper, blind, mid, obj, cat, succ, n in rows:
        objs = per_model.get(int(mid), default) if mid is not None else default
        seen = obj in objs
        for category in (cat, "overall"):
            key = (source, gripper or "finray", category, seen, bool(blind))
            acc = groups.setdefault(key, [0, 0])
            acc[0] += int(succ or 0)
            acc[1] += int(n or 0)
    out = []
    for (source, gripper, category, seen, blind), (s, n) in sorted(groups.items()):
        lo, hi = wilson_interval(s, n)
        out.append({"pose_source": source, "gripper": gripper, "category": category,
                    "seen": seen, "blind": blind, "successes": s, "trials": n,
                    "rate": s / n if n else None, "ci_low": lo, "ci_high": hi})
    return {"groups": out, "pending_trials": int(pending or 0),
            "labelled_trials": sum(int(r[7] or 0) for r in rows)}
