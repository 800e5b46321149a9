"""``enqueue_job(ctx, kind, config, operator) -> TrainingJob`` and the retrain options.

Retrain options (:class:`RetrainConfig`, all optional):

============  =========  ======================================================
epochs        2000       CFM epochs (1–100000)
ae_epochs     30         autoencoder epochs when the AE is (re)trained (1–1000)
rot_mode      quat_lerp  ``quat_lerp`` (the paper) or ``so3_geodesic``
retrain_ae    false      force a new autoencoder even if the captures barely changed
seed          0          split and initialisation seed
batch_size    64         CFM batch size (2–4096)
patience      400        CFM early-stopping patience in epochs on the validation loss;
                         0 = off (run all ``epochs``)
============  =========  ======================================================

A retrain needs at least :data:`MIN_RETRAIN_PAIRS` live pairs on at least
:data:`MIN_RETRAIN_CAPTURES` captures (enough for train / validation / held-out test
splits); otherwise :class:`EnqueueError` and nothing is written. A second retrain while
one is queued or running is *queued* behind it (the worker never runs two at once).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError
from sqlalchemy import func, select

from db.models import JOB_KIND_VALUES, Capture, GraspPair, Operator, TrainingJob

MIN_RETRAIN_PAIRS = 8
MIN_RETRAIN_CAPTURES = 3


class EnqueueError(ValueError):
    """A job that cannot be queued; ``field`` names the input, ``status`` the HTTP code."""

    def __init__(self, message: str, field: str, status: int = 422) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.status = status


class RetrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    epochs: int = Field(2000, ge=1, le=100_000)
    ae_epochs: int = Field(30, ge=1, le=1000)
    rot_mode: Literal["quat_lerp", "so3_geodesic"] = "quat_lerp"
    retrain_ae: bool = False
    seed: int = Field(0, ge=0, le=2**31 - 1)
    batch_size: int = Field(64, ge=2, le=4096)
    patience: int = Field(400, ge=0, le=100_000)


def validate_config(kind: str, config: dict[str, Any] | None) -> dict[str, Any]:
    """Checked, defaults-filled config for ``kind`` (``EnqueueError`` naming the field)."""
    if kind not in JOB_KIND_VALUES:
        raise EnqueueError(f"must be one of {', '.join(JOB_KIND_VALUES)} (got {kind!r})", "kind")
    config = dict(config or {})
    if kind != "retrain":
        return config
    try:
        return RetrainConfig(**config).model_dump()
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "config"
        raise EnqueueError(f"{err['msg']} (got {err.get('input')!r})", f"config.{loc}") from None


def dataset_counts(session) -> tuple[int, int]:
    """(live pairs, captures with live pairs)."""
    live = GraspPair.deleted_at.is_(None)  # type: ignore[union-attr]
    pairs = session.execute(select(func.count()).select_from(GraspPair).where(live)).scalar()
    caps = session.execute(
        select(func.count(func.distinct(GraspPair.capture_id))).where(live)
    ).scalar()
    return int(pairs or 0), int(caps or 0)


def enqueue_job(ctx: Any, kind: str, config: dict[str, Any] | None,
                operator: Operator | int | None) -> TrainingJob:
    """Validate and queue a job (state ``queued``); the worker picks it up."""
    cfg = validate_config(kind, config)
    op_id = operator.id if isinstance(operator, Operator) else operator
    with ctx.transaction() as session:
        if kind == "retrain":
            pairs, caps = dataset_counts(session)
            if pairs < MIN_RETRAIN_PAIRS or caps < MIN_RETRAIN_CAPTURES:
                raise EnqueueError(
                    f"too few pairs to retrain: {pairs} pairs on {caps} captures, need at "
                    f"least {MIN_RETRAIN_PAIRS} pairs on {MIN_RETRAIN_CAPTURES} captures "
                    "(train / validation / held-out splits)",
                    "dataset",
                    status=409,
                )
        job = TrainingJob(kind=kind, state="queued", config=cfg, operator_id=op_id,
                          progress={"stage": "queued"}, message="queued", loss_history=[])
        session.add(job)
        session.flush()
        session.refresh(job)
    return job


def capture_count(session) -> int:
    return int(session.execute(select(func.count()).select_from(Capture)).scalar() or 0)
