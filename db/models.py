"""SQLModel tables of DESIGN §4 — the single schema every part reads and writes.

Conventions
-----------
* Timestamps are timezone-aware UTC (:func:`utcnow`), stored as ``DateTime(timezone=True)``
  through :class:`db.types.UTCDateTime`, so they also come back aware (SQLite included).
* Poses are JSON lists of 7 floats ``[qw, qx, qy, qz, tx, ty, tz]`` in the capture's
  camera frame (canonical qw ≥ 0), validated with ``collector.geometry.validate_pose7``
  before any write. ``T_base_camera`` and ``object_pose`` use the same 7-number form.
* Blob columns hold the sha256 hex of a file under ``<data>/blobs/<sha[:2]>/<sha>``.
* Enumerations are plain strings; their allowed values are the ``*_VALUES`` tuples.
* Soft delete: ``GraspPair.deleted_at`` set = deleted (undo clears it).

This module must stay free of torch, viser and the web layer.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import JSON, Column, ForeignKey, Index, Integer
from sqlmodel import Field, SQLModel

from db.types import UTCDateTime

ROLE_VALUES = ("operator", "admin")
CATEGORY_VALUES = ("cylindrical", "rectangular", "spherical", "flat", "other")
SOURCE_VALUES = ("synthetic", "replay", "realsense", "upload", "import")
POSE_SOURCE_VALUES = ("rigid", "cfm", "manual")
OUTCOME_VALUES = ("pending", "success", "failure")
OUTCOME_SOURCE_VALUES = ("operator", "sim")
MODEL_KIND_VALUES = ("autoencoder", "cfm")
JOB_KIND_VALUES = ("retrain", "collect")
JOB_STATE_VALUES = ("queued", "running", "succeeded", "failed", "cancelled")


def utcnow() -> datetime:
    return datetime.now(UTC)


def _ts(nullable: bool = False, index: bool = False) -> Any:
    """A UTC timestamp column; non-nullable ones default to :func:`utcnow`."""
    column = Column(UTCDateTime(), nullable=nullable, index=index)
    if nullable:
        return Field(default=None, sa_column=column)
    return Field(default_factory=utcnow, sa_column=column)


def _json(nullable: bool = True) -> Any:
    if nullable:
        return Field(default=None, sa_column=Column(JSON, nullable=True))
    return Field(default_factory=dict, sa_column=Column(JSON, nullable=False))


class Operator(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(index=True, unique=True, max_length=64)
    role: str = Field(default="operator", max_length=16)
    token_hash: str = Field(index=True, unique=True, max_length=64)  # sha256 hex of the token
    created_at: datetime = _ts()
    disabled: bool = False


class ObjectInfo(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(index=True, unique=True, max_length=128)
    category: str = Field(default="other", max_length=16, index=True)
    mesh_ref: str = Field(default="", max_length=256)  # e.g. "ycb:005_tomato_soup_can"
    mass: float | None = None  # kg


class Capture(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    object_id: int | None = Field(default=None, foreign_key="objectinfo.id", index=True)
    operator_id: int | None = Field(default=None, foreign_key="operator.id", index=True)
    created_at: datetime = _ts(index=True)
    source: str = Field(default="synthetic", max_length=16)
    depth_blob: str = Field(max_length=64)
    color_blob: str | None = Field(default=None, max_length=64)
    width: int
    height: int
    intrinsics: dict = _json(nullable=False)  # fx, fy, ppx, ppy, width, height, model, coeffs
    depth_scale: float = 0.001  # metres per depth unit
    T_base_camera: list = _json(nullable=False)  # 7 numbers
    object_pose: list | None = _json()  # 7 numbers, base frame, when known (sim)
    scene_spec: dict | None = _json()  # full synthetic scene spec (re-render / simulate)
    seed: int | None = None


class Proposal(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    capture_id: int = Field(foreign_key="capture.id", index=True)
    rank: int  # 0 = best
    score: float
    width: float
    height: float
    depth: float
    pose: list = _json(nullable=False)  # 7 numbers, camera frame
    proposer: str = Field(default="builtin", max_length=32)


class GraspPair(SQLModel, table=True):
    __table_args__ = (Index("ix_graspppair_created_deleted", "created_at", "deleted_at"),)

    id: int | None = Field(default=None, primary_key=True)
    uid: str = Field(index=True, unique=True, max_length=36)  # uuid4; idempotent import/export
    capture_id: int = Field(foreign_key="capture.id", index=True)
    proposal_id: int = Field(foreign_key="proposal.id", index=True)
    rigid_pose: list = _json(nullable=False)  # copy of the proposal's pose (camera frame)
    soft_pose: list = _json(nullable=False)  # the operator's Fin-ray pose (camera frame)
    operator_id: int | None = Field(default=None, foreign_key="operator.id", index=True)
    created_at: datetime = _ts(index=True)
    deleted_at: datetime | None = _ts(nullable=True)
    deleted_by_id: int | None = Field(default=None, foreign_key="operator.id")  # who deleted


class Trial(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    capture_id: int = Field(foreign_key="capture.id", index=True)
    pair_id: int | None = Field(default=None, foreign_key="grasppair.id", index=True)
    pose_source: str = Field(default="manual", max_length=16)  # rigid / cfm / manual
    gripper: str = Field(default="finray", max_length=16)  # finray / rigid
    pose: list = _json(nullable=False)
    model_version_id: int | None = Field(default=None, foreign_key="modelversion.id")
    outcome: str = Field(default="pending", max_length=16, index=True)
    outcome_source: str | None = Field(default=None, max_length=16)  # operator / sim
    suggested_outcome: str | None = Field(default=None, max_length=16)  # measured (sim)
    measurements: dict | None = _json()
    blind: bool = False
    operator_id: int | None = Field(default=None, foreign_key="operator.id", index=True)
    created_at: datetime = _ts(index=True)
    labelled_at: datetime | None = _ts(nullable=True)
    labelled_by_id: int | None = Field(default=None, foreign_key="operator.id")  # who labelled


class ModelVersion(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    kind: str = Field(default="cfm", max_length=16, index=True)  # autoencoder / cfm
    artifact_blob: str = Field(max_length=64)
    config: dict = _json(nullable=False)
    metrics: dict = _json(nullable=False)
    dataset_fingerprint: str = Field(default="", max_length=64)
    parent_ae_id: int | None = Field(default=None, foreign_key="modelversion.id")
    # ModelVersion ↔ TrainingJob reference each other: this FK is added after both tables
    # exist (use_alter), so create_all and the migration work on PostgreSQL too.
    job_id: int | None = Field(
        default=None,
        sa_column=Column(
            Integer,
            ForeignKey("trainingjob.id", use_alter=True, name="fk_modelversion_job_id"),
            nullable=True,
        ),
    )
    created_at: datetime = _ts()
    active: bool = Field(default=False, index=True)
    activated_at: datetime | None = _ts(nullable=True)


class TrainingJob(SQLModel, table=True):
    id: int | None = Field(default=None, primary_key=True)
    kind: str = Field(default="retrain", max_length=16)
    state: str = Field(default="queued", max_length=16, index=True)
    progress: dict = _json(nullable=False)  # {"stage", "epoch", "epochs", "train_loss", "val_loss", "eta_s"}
    message: str = Field(default="", max_length=2000)
    loss_history: list | None = _json()  # [{"stage", "epoch", "train_loss", "val_loss"}, ...]
    config: dict = _json(nullable=False)
    pid: int | None = None
    worker_id: str | None = Field(default=None, max_length=128)  # "<hostname>:<pid>"
    heartbeat_at: datetime | None = _ts(nullable=True)
    cancel_requested: bool = False
    result_model_id: int | None = Field(default=None, foreign_key="modelversion.id")
    operator_id: int | None = Field(default=None, foreign_key="operator.id")
    created_at: datetime = _ts(index=True)
    started_at: datetime | None = _ts(nullable=True)
    finished_at: datetime | None = _ts(nullable=True)


from db.validation import install as _install_pose_validation  # noqa: E402

_install_pose_validation()
