"""Request (Create) and response (Public) models of the REST API, with field constraints.

Tables live in :mod:`db.models` (the ``*Base`` columns); here are the API shapes:
``<Thing>Create`` validates a request body (a bad field → 422 naming it), ``<Thing>Public``
is what the API returns (``from_attributes``, so a table row converts directly).

* ``Pose7``: exactly 7 finite numbers ``[qw, qx, qy, qz, tx, ty, tz]`` whose quaternion is
  unit within 1e-3 (renormalised), via :func:`collector.geometry.validate_pose7`.
* Ids are positive 63-bit integers (``Id``); timestamps are UTC ISO-8601 with offset.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from collector.geometry import PoseError, validate_pose7

MAX_ID = 2**63 - 1
Id = Annotated[int, Field(ge=1, le=MAX_ID)]
Name = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[^\x00-\x1f\x7f]+$")]


def _pose7(v: list[float]) -> list[float]:
    try:
        return [float(x) for x in validate_pose7(v, "pose")]
    except PoseError as exc:
        raise ValueError(exc.reason) from None


Pose7 = Annotated[list[float], Field(min_length=7, max_length=7,
                                     description="[qw, qx, qy, qz, tx, ty, tz], camera frame"),
                  AfterValidator(_pose7)]

Role = Literal["operator", "admin"]
Category = Literal["cylindrical", "rectangular", "spherical", "flat", "other"]
PoseSource = Literal["rigid", "cfm", "manual"]
Outcome = Literal["pending", "success", "failure"]
OutcomeSource = Literal["operator", "sim"]
Gripper = Literal["finray", "rigid"]


class _Public(BaseModel):
    model_config = ConfigDict(from_attributes=True)


class _Create(BaseModel):
    model_config = ConfigDict(extra="forbid")


# --------------------------------------------------------------------------- operators


class OperatorBase(BaseModel):
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.@-]{0,63}$")
    role: Role = "operator"


class OperatorCreate(OperatorBase, _Create):
    pass


class OperatorUpdate(_Create):
    role: Role | None = None
    disabled: bool | None = None


class OperatorPublic(OperatorBase, _Public):
    id: int
    created_at: datetime
    disabled: bool


class OperatorCreated(OperatorPublic):
    token: str = Field(description="Bearer token; shown only in this response")


# --------------------------------------------------------------------------- objects


class ObjectPublic(_Public):
    name: str
    category: str
    mesh_ref: str = ""
    mass: float | None = None
    id: int | None = None  # row id once a capture used the object
    in_library: bool = True


# --------------------------------------------------------------------------- captures


class CaptureCreate(_Create):
    object: Name | None = Field(None, description="library object; default: camera's choice")
    seed: int | None = Field(None, ge=0, lt=2**31, description="synthetic scene seed")


class IntrinsicsIn(_Create):
    fx: float = Field(gt=0, le=1e5, allow_inf_nan=False)
    fy: float = Field(gt=0, le=1e5, allow_inf_nan=False)
    ppx: float = Field(ge=-1e5, le=1e5, allow_inf_nan=False)
    ppy: float = Field(ge=-1e5, le=1e5, allow_inf_nan=False)
    width: int = Field(ge=1, le=4096)
    height: int = Field(ge=1, le=4096)
    model: str = Field("brown_conrady", max_length=64)
    coeffs: list[Annotated[float, Field(allow_inf_nan=False)]] = Field(
        default_factory=lambda: [0.0] * 5, max_length=14)


class CapturePublic(_Public):
    id: int
    object: str | None = None
    category: str | None = None
    object_id: int | None
    operator_id: int | None
    created_at: datetime
    source: str
    width: int
    height: int
    intrinsics: dict
    depth_scale: float
    T_base_camera: list[float]
    object_pose: list[float] | None = None
    seed: int | None = None
    has_color: bool = False
    depth_blob: str
    color_blob: str | None = None


class ProposalRequest(_Create):
    top: int = Field(20, ge=1, le=200)
    rerun: bool = False


class ProposalPublic(_Public):
    id: int
    capture_id: int
    rank: int
    score: float
    width: float
    height: float
    depth: float
    pose: list[float]
    proposer: str


# --------------------------------------------------------------------------- pairs


class PairCreate(_Create):
    capture_id: Id
    proposal_id: Id
    soft_pose: Pose7
    uid: str | None = Field(None, min_length=32, max_length=36,
                            pattern=r"^[0-9a-fA-F-]{32,36}$",
                            description="client uuid4 for idempotent retries")


class PairPublic(_Public):
    id: int
    uid: str
    capture_id: int
    proposal_id: int
    rigid_pose: list[float]
    soft_pose: list[float]
    operator_id: int | None
    created_at: datetime
    deleted_at: datetime | None = None
    deleted_by_id: int | None = None


# --------------------------------------------------------------------------- trials


class TrialCreate(_Create):
    capture_id: Id
    pose: Pose7
    pose_source: PoseSource = "manual"
    gripper: Gripper = "finray"
    pair_id: Id | None = None
    model_version_id: Id | None = None
    blind: bool = False
    outcome: Outcome = "pending"
    outcome_source: OutcomeSource | None = None
    suggested_outcome: Outcome | None = None
    measurements: dict | None = None


class TrialLabel(_Create):
    outcome: Outcome
    outcome_source: OutcomeSource = "operator"


class TrialPublic(_Public):
    id: int
    capture_id: int
    pair_id: int | None
    pose_source: str
    gripper: str
    pose: list[float]
    model_version_id: int | None
    outcome: str
    outcome_source: str | None
    suggested_outcome: str | None
    measurements: dict | None
    blind: bool
    operator_id: int | None
    created_at: datetime
    labelled_at: datetime | None
    labelled_by_id: int | None = None
