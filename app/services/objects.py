"""Object rows (:class:`db.models.ObjectInfo`) mirrored from the object library.

An object used by a capture gets its row on first use (:func:`ensure_object`) with the
library's category, mesh reference (``"ycb:<name>"`` or ``"primitive:<name>"``) and mass.
Objects outside the library (uploads from a real camera) need an explicit category.
"""

from __future__ import annotations

from sqlmodel import Session, col, select

from app.services.errors import InvalidInput
from db.models import CATEGORY_VALUES, ObjectInfo


def library_info(name: str) -> dict | None:
    """``{"category", "mesh_ref", "mass"}`` of a library object, or None when unknown."""
    from collector.objects import UnknownObjectError, get_object

    try:
        spec = get_object(name)
    except UnknownObjectError:
        return None
    mesh_ref = getattr(spec, "mesh_ref", "") or f"{spec.source}:{spec.name}"
    return {"category": spec.category, "mesh_ref": str(mesh_ref), "mass": spec.mass}


def ensure_object(
    session: Session,
    name: str,
    category: str | None = None,
    field: str = "object",
    create: bool = True,
) -> ObjectInfo | None:
    """The row for ``name``, created (flushed) when missing.

    Library objects take the library's category; others need ``category`` from
    :data:`db.models.CATEGORY_VALUES`, else :class:`InvalidInput` naming ``field``.
    With ``create=False`` only validates (returns None where a row would be created).
    """
    if not isinstance(name, str) or not name.strip() or len(name) > 128:
        raise InvalidInput("object name must be 1–128 characters", field)
    if category is not None and category not in CATEGORY_VALUES:
        raise InvalidInput(f"category must be one of {', '.join(CATEGORY_VALUES)}", "category")
    row = session.exec(select(ObjectInfo).where(col(ObjectInfo.name) == name)).first()
    if row is not None:
        return row
    info = library_info(name)
    if info is None:
        if category is None:
            raise InvalidInput(
                f"unknown object {name!r}: not in the object library (`softgrasp objects`); "
                "give a category to register an object of your own", field)
        info = {"category": category, "mesh_ref": "", "mass": None}
    if not create:
        return None
    row = ObjectInfo(name=name, **info)
    session.add(row)
    session.flush()
    return row


def sync_objects(ctx) -> int:
    """Create rows for every library object; returns how many were added."""
    from collector.objects import list_objects

    added = 0
    with ctx.transaction() as session:
        have = set(session.exec(select(ObjectInfo.name)).all())
        for spec in list_objects():
            if spec.name in have:
                continue
            mesh_ref = getattr(spec, "mesh_ref", "") or f"{spec.source}:{spec.name}"
            session.add(ObjectInfo(name=spec.name, category=spec.category,
                                   mesh_ref=str(mesh_ref), mass=spec.mass))
            added += 1
    return added
