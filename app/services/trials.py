"""Trials: one execution of a grasp pose on a capture, and its labelled outcome.

``pose_source`` says where the pose came from (``rigid`` proposal, ``cfm`` prediction,
``manual`` operator pose); ``gripper`` is ``finray`` or ``rigid``. A trial starts
``pending`` unless the executor measured an outcome (simulation: ``outcome_source="sim"``);
the operator's label (:func:`label_trial`) is final and records who gave it. A ``blind``
trial hides its pose source from the operator until labelled (the UI's job).
``measurements`` is a JSON object of finite numbers/strings (e.g. lift height, slip).
"""

from __future__ import annotations

import json
import math

from sqlmodel import col, select

from app.services.captures import _require_operator
from app.services.errors import InvalidInput, NotFound
from app.services.pairs import _check_id
from collector.geometry import validate_pose7
from db.models import (
    OUTCOME_SOURCE_VALUES,
    OUTCOME_VALUES,
    POSE_SOURCE_VALUES,
    Capture,
    GraspPair,
    ModelVersion,
    Operator,
    Trial,
    utcnow,
)

GRIPPER_VALUES = ("finray", "rigid")
MAX_MEASUREMENTS_BYTES = 64 * 1024


def _one_of(value, allowed: tuple[str, ...], field: str) -> str:
    if value not in allowed:
        raise InvalidInput(f"must be one of {', '.join(allowed)} (got {value!r})", field)
    return value


def _check_measurements(m) -> dict | None:
    if m is None:
        return None
    if not isinstance(m, dict):
        raise InvalidInput("must be a JSON object", "measurements")
    try:
        text = json.dumps(m, allow_nan=False, default=_np_default)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"must hold only finite numbers, strings, lists, objects ({exc})",
                           "measurements") from None
    if len(text) > MAX_MEASUREMENTS_BYTES:
        raise InvalidInput(f"larger than {MAX_MEASUREMENTS_BYTES} bytes", "measurements")
    return json.loads(text)


def _np_default(o):
    if hasattr(o, "tolist"):
        v = o.tolist()
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError("NaN or inf")
        return v
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def create_trial(
    ctx,
    capture_id: int,
    pose7,
    operator: Operator,
    pose_source: str = "manual",
    gripper: str = "finray",
    pair_id: int | None = None,
    model_version_id: int | None = None,
    blind: bool = False,
    outcome: str = "pending",
    outcome_source: str | None = None,
    suggested_outcome: str | None = None,
    measurements: dict | None = None,
) -> Trial:
    """Record a trial (committed). A non-pending ``outcome`` needs ``outcome_source``.

    Errors (nothing written): PoseError ``pose``; InvalidInput ``pose_source`` /
    ``gripper`` / ``outcome`` / ``outcome_source`` / ``measurements`` / ``pair_id`` (pair of
    another capture); NotFound ``capture_id`` / ``pair_id`` / ``model_version_id``.
    """
    operator = _require_operator(operator)
    capture_id = _check_id(capture_id, "capture_id")
    pose = [float(v) for v in validate_pose7(pose7, "pose")]
    _one_of(pose_source, POSE_SOURCE_VALUES, "pose_source")
    _one_of(gripper, GRIPPER_VALUES, "gripper")
    _one_of(outcome, OUTCOME_VALUES, "outcome")
    if outcome_source is not None:
        _one_of(outcome_source, OUTCOME_SOURCE_VALUES, "outcome_source")
    if outcome != "pending" and outcome_source is None:
        raise InvalidInput("needed when the outcome is not pending (operator or sim)",
                           "outcome_source")
    if suggested_outcome is not None:
        _one_of(suggested_outcome, OUTCOME_VALUES, "suggested_outcome")
    meas = _check_measurements(measurements)
    if pair_id is not None:
        pair_id = _check_id(pair_id, "pair_id")
    if model_version_id is not None:
        model_version_id = _check_id(model_version_id, "model_version_id")
    with ctx.transaction() as s:
        if s.get(Capture, capture_id) is None:
            raise NotFound(f"no capture with id {capture_id}", "capture_id")
        if pair_id is not None:
            pair = s.get(GraspPair, pair_id)
            if pair is None:
                raise NotFound(f"no pair with id {pair_id}", "pair_id")
            if pair.capture_id != capture_id:
                raise InvalidInput(f"pair {pair_id} belongs to capture {pair.capture_id}",
                                   "pair_id")
        if model_version_id is not None and s.get(ModelVersion, model_version_id) is None:
            raise NotFound(f"no model version with id {model_version_id}", "model_version_id")
        trial = Trial(
            capture_id=capture_id, pair_id=pair_id, pose_source=pose_source, gripper=gripper,
            pose=pose, model_version_id=model_version_id, outcome=outcome,
            outcome_source=outcome_source if outcome != "pending" else None,
            suggested_outcome=suggested_outcome, measurements=meas, blind=bool(blind),
            operator_id=operator.id,
        )
        if outcome != "pending":
            trial.labelled_at = utcnow()
            trial.labelled_by_id = operator.id
        s.add(trial)
        s.flush()
    return trial


def label_trial(ctx, trial_id: int, outcome: str, operator: Operator,
                outcome_source: str = "operator") -> Trial:
    """Set a trial's outcome (success / failure, or back to pending); records who and when."""
    operator = _require_operator(operator)
    trial_id = _check_id(trial_id, "trial_id")
    _one_of(outcome, OUTCOME_VALUES, "outcome")
    _one_of(outcome_source, OUTCOME_SOURCE_VALUES, "outcome_source")
    with ctx.transaction() as s:
        trial = s.exec(select(Trial).where(col(Trial.id) == trial_id).with_for_update()).first()
        if trial is None:
            raise NotFound(f"no trial with id {trial_id}", "trial_id")
        trial.outcome = outcome
        if outcome == "pending":
            trial.outcome_source = None
            trial.labelled_at = None
            trial.labelled_by_id = None
        else:
            trial.outcome_source = outcome_source
            trial.labelled_at = utcnow()
            trial.labelled_by_id = operator.id
        s.add(trial)
        s.flush()
    return trial


def get_trial(ctx, trial_id: int) -> Trial:
    with ctx.session() as s:
        trial = s.get(Trial, trial_id)
    if trial is None:
        raise NotFound(f"no trial with id {trial_id}", "trial_id")
    return trial


def list_trials(ctx, capture_id: int | None = None, outcome: str | None = None,
                limit: int = 100, offset: int = 0) -> list[Trial]:
    if not 1 <= limit <= 1000:
        raise InvalidInput("must be 1–1000", "limit")
    q = select(Trial)
    if capture_id is not None:
        q = q.where(col(Trial.capture_id) == capture_id)
    if outcome is not None:
        q = q.where(col(Trial.outcome) == _one_of(outcome, OUTCOME_VALUES, "outcome"))
    q = q.order_by(col(Trial.created_at).desc(), col(Trial.id).desc()).offset(offset).limit(limit)
    with ctx.session() as s:
        return list(s.exec(q).all())
