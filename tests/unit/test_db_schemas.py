"""API request models: field constraints name the field."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from db.schemas import IntrinsicsIn, OperatorCreate, PairCreate, TrialCreate


def _field(exc: ValidationError) -> str:
    return ".".join(str(p) for p in exc.errors()[0]["loc"])


@pytest.mark.parametrize("pose,msg", [
    ([1, 0, 0, 0.5, 0, 0, 0], "norm"),
    ([float("nan"), 0, 0, 0, 0, 0, 0], "NaN"),
    ([1, 0, 0, 0, 0, 0], "at least 7"),
    ([1, 0, 0, 0, 0, 0, 0, 0], "at most 7"),
])
def test_pose7_rejections_name_soft_pose(pose, msg):
    with pytest.raises(ValidationError, match=msg) as exc:
        PairCreate(capture_id=1, proposal_id=1, soft_pose=pose)
    assert _field(exc.value).startswith("soft_pose")


def test_pose7_renormalises_within_tolerance():
    p = PairCreate(capture_id=1, proposal_id=2, soft_pose=[1.0005, 0, 0, 0, 0.1, 0, 0.5])
    assert p.soft_pose[0] == 1.0 and p.soft_pose[4] == 0.1


@pytest.mark.parametrize("data,field", [
    ({"capture_id": 0, "proposal_id": 1}, "capture_id"),
    ({"capture_id": 2**64, "proposal_id": 1}, "capture_id"),
    ({"capture_id": 1, "proposal_id": 1, "extra": 1}, "extra"),
])
def test_pair_ids(data, field):
    with pytest.raises(ValidationError) as exc:
        PairCreate(soft_pose=[1, 0, 0, 0, 0, 0, 0], **data)
    assert _field(exc.value) == field


def test_trial_enums_and_operator_names():
    with pytest.raises(ValidationError) as exc:
        TrialCreate(capture_id=1, pose=[1, 0, 0, 0, 0, 0, 0], pose_source="magic")
    assert _field(exc.value) == "pose_source"
    with pytest.raises(ValidationError) as exc:
        OperatorCreate(name="a b")
    assert _field(exc.value) == "name"
    with pytest.raises(ValidationError) as exc:
        IntrinsicsIn(fx=-1, fy=1, ppx=0, ppy=0, width=4, height=4)
    assert _field(exc.value) == "fx"
