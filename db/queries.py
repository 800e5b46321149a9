"""Reusable queries: row counts, blob references, integrity report, pair listing.

Blob references (the columns holding a sha256 of a file in the blob store) are listed
in :data:`BLOB_COLUMNS`; :func:`check_storage` reports rows pointing at missing blobs
("dangling") and blobs no row references ("orphans", older than a grace period so a blob
written just before its row commits is never swept).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

from sqlalchemy import func
from sqlalchemy.engine import Engine
from sqlmodel import Session, SQLModel, col, select

from db.blobs import BlobStore
from db.engine import sqlite_integrity_check
from db.models import (
    Capture,
    GraspPair,
    ModelVersion,
    ObjectInfo,
    Operator,
    Proposal,
    TrainingJob,
    Trial,
)

TABLES: tuple[type[SQLModel], ...] = (
    Operator, ObjectInfo, Capture, Proposal, GraspPair, Trial, ModelVersion, TrainingJob,
)
BLOB_COLUMNS: tuple[tuple[type[SQLModel], str], ...] = (
    (Capture, "depth_blob"),
    (Capture, "color_blob"),
    (ModelVersion, "artifact_blob"),
)
SWEEP_GRACE_S = 3600.0


def row_counts(session: Session) -> dict[str, int]:
    """``{table name: rows}`` for every table (tests compare before/after bad input)."""
    return {
        t.__tablename__: int(session.exec(select(func.count()).select_from(t)).one())  # type: ignore[attr-defined]
        for t in TABLES
    }


def referenced_blobs(session: Session) -> dict[str, list[str]]:
    """``{sha: ["capture.depth_blob:12", ...]}`` for every blob a row points at."""
    refs: dict[str, list[str]] = {}
    for model, column in BLOB_COLUMNS:
        attr = getattr(model, column)
        rows = session.exec(select(model.id, attr).where(attr.is_not(None))).all()  # type: ignore[attr-defined]
        for row_id, sha in rows:
            refs.setdefault(sha, []).append(f"{model.__tablename__}.{column}:{row_id}")
    return refs


@dataclass
class StorageReport:
    integrity: str
    rows: dict[str, int]
    blobs: int
    dangling: dict[str, list[str]] = field(default_factory=dict)  # sha → referencing rows
    orphans: list[str] = field(default_factory=list)  # unreferenced, older than the grace
    young_unreferenced: list[str] = field(default_factory=list)  # may be mid-write
    temp_files: list[str] = field(default_factory=list)
    swept: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.integrity in ("ok", "n/a") and not self.dangling


def check_storage(
    engine: Engine, blobs: BlobStore, sweep: bool = False, grace_s: float = SWEEP_GRACE_S
) -> StorageReport:
    """Integrity check, dangling references, orphan blobs; ``sweep`` deletes the orphans
    (and interrupted temp files) older than ``grace_s`` seconds."""
    with Session(engine) as session:
        refs = referenced_blobs(session)
        rows = row_counts(session)
    stored = set(blobs.iter_shas())
    report = StorageReport(integrity=sqlite_integrity_check(engine), rows=rows, blobs=len(stored))
    report.dangling = {sha: where for sha, where in sorted(refs.items()) if sha not in stored}
    for sha in sorted(stored - set(refs)):
        if blobs.age_s(sha) >= grace_s:
            report.orphans.append(sha)
        else:
            report.young_unreferenced.append(sha)
    report.temp_files = [str(p) for p in blobs.iter_temp_files(min_age_s=grace_s)]
    if sweep:
        # Re-read references right before deleting: a row committed meanwhile keeps its blob.
        with Session(engine) as session:
            live = set(referenced_blobs(session))
        for sha in report.orphans:
            if sha not in live and blobs.delete(sha):
                report.swept.append(sha)
        for p in blobs.iter_temp_files(min_age_s=grace_s):
            p.unlink(missing_ok=True)
    return report


def pair_query(
    *,
    object_name: str | None = None,
    category: str | None = None,
    operator_id: int | None = None,
    capture_id: int | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
    include_deleted: bool = False,
):
    """A ``select(GraspPair)`` with the dashboard's filters, newest first."""
    q = select(GraspPair)
    if object_name is not None or category is not None:
        q = q.join(Capture, col(Capture.id) == col(GraspPair.capture_id)).join(
            ObjectInfo, col(ObjectInfo.id) == col(Capture.object_id)
        )
        if object_name is not None:
            q = q.where(col(ObjectInfo.name) == object_name)
        if category is not None:
            q = q.where(col(ObjectInfo.category) == category)
    if operator_id is not None:
        q = q.where(col(GraspPair.operator_id) == operator_id)
    if capture_id is not None:
        q = q.where(col(GraspPair.capture_id) == capture_id)
    if since is not None:
        q = q.where(col(GraspPair.created_at) >= since)
    if until is not None:
        q = q.where(col(GraspPair.created_at) < until)
    if not include_deleted:
        q = q.where(col(GraspPair.deleted_at).is_(None))
    return q.order_by(col(GraspPair.created_at).desc(), col(GraspPair.id).desc())


def live_pairs(session: Session) -> list[GraspPair]:
    """Every pair not soft-deleted, oldest first (training data)."""
    return list(
        session.exec(
            select(GraspPair).where(col(GraspPair.deleted_at).is_(None)).order_by(col(GraspPair.id))
        ).all()
    )
