"""``GET /api/v1/objects``: the object library plus objects registered by uploads."""

from __future__ import annotations

from fastapi import APIRouter
from sqlmodel import select

from app.deps import ContextDep, CurrentOperator
from db.models import ObjectInfo
from db.schemas import ObjectPublic

router = APIRouter(prefix="/objects", tags=["objects"])


@router.get("", response_model=list[ObjectPublic])
def list_objects(ctx: ContextDep, _op: CurrentOperator) -> list[dict]:
    from collector.objects import list_objects as library

    with ctx.session() as s:
        rows = {o.name: o for o in s.exec(select(ObjectInfo)).all()}
    out = []
    for spec in library():
        row = rows.pop(spec.name, None)
        out.append({"name": spec.name, "category": spec.category, "mesh_ref": spec.mesh_ref,
                    "mass": spec.mass, "id": row.id if row else None, "in_library": True})
    for row in sorted(rows.values(), key=lambda r: r.name):
        out.append({"name": row.name, "category": row.category, "mesh_ref": row.mesh_ref,
                    "mass": row.mass, "id": row.id, "in_library": False})
    return out
