"""The database-write boundary of DESIGN §3: no pose column is flushed unless valid.

A ``before_flush`` hook on every SQLAlchemy session checks the 7-number pose columns of
new and changed rows with :func:`collector.geometry.validate_pose7` (7 finite numbers,
unit quaternion within 1e-3) and raises ``PoseError`` naming ``<table>.<column>`` —
so an importer, the worker or a script cannot store what the API would refuse.
Installed when :mod:`db.models` is imported.
"""

from __future__ import annotations

from sqlalchemy import event
from sqlalchemy.orm import Session

from collector.geometry import validate_pose7

# table name → (pose columns, nullable pose columns)
POSE_COLUMNS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "proposal": (("pose",), ()),
    "grasppair": (("rigid_pose", "soft_pose"), ()),
    "trial": (("pose",), ()),
    "capture": (("T_base_camera",), ("object_pose",)),
}
_installed = False


def check_row(obj) -> None:
    table = getattr(obj, "__tablename__", None)
    spec = POSE_COLUMNS.get(table) if table else None
    if spec is None:
        return
    required, optional = spec
    for column in required + optional:
        value = getattr(obj, column, None)
        if value is None and column in optional:
            continue
        validate_pose7(value if value is not None else [], f"{table}.{column}")


def _before_flush(session: Session, _ctx, _instances) -> None:
    for obj in list(session.new) + list(session.dirty):
        check_row(obj)


def install() -> None:
    global _installed
    if not _installed:
        event.listen(Session, "before_flush", _before_flush)
        _installed = True
