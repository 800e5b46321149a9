"""The operator station's logic without a browser: real SQLite, synthetic camera, proposer.

capture → select → nudge → save writes the nudged pose; undo soft-deletes; bounds hold;
the login gate holds; bad requests (double save, no selection, expired capture, broken
model) write nothing.
"""

from __future__ import annotations

import math
from datetime import timedelta

import numpy as np
import pytest
from sqlmodel import select

from app.operator.offsets import DEG, Offsets
from app.operator.session import CurrentCaptures, OperatorSession, StationError
from collector.geometry import Pose
from db.models import GraspPair, ModelVersion, Trial, utcnow
from tests.integration.operator_helpers import OBJECT, SEED, make_context


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    st = make_context(tmp_path_factory.mktemp("operator"), robot="record")
    yield st
    st.ctx.close()


@pytest.fixture(scope="module")
def captured(station):
    """One capture shared by the tests of this module (capture + proposer ≈ 1 s)."""
    s = OperatorSession(station.ctx)
    s.login(station.operator_token)
    cap = s.new_capture(OBJECT, SEED)
    assert len(s.proposals) > 1
    return cap


def _pairs(ctx):
    with ctx.session() as s:
        return list(s.exec(select(GraspPair)).all())


def _session(station, captured, token=None, **kw) -> OperatorSession:
    s = OperatorSession(station.ctx, **kw)
    s.login(token or station.operator_token)
    s.current.set(s.operator.id, captured.id)
    assert s.resume() is not None
    return s


def test_login_gate(station):
    s = OperatorSession(station.ctx)
    with pytest.raises(StationError, match="Log in"):
        s.new_capture(OBJECT, SEED)
    with pytest.raises(StationError, match="not valid"):
        s.login("definitely-not-a-token")
    with pytest.raises(StationError, match="Enter"):
        s.login("   ")
    assert s.operator is None
    op = s.login(station.operator_token)
    assert op.name == "olga" and s.stage.value == "idle"


def test_capture_select_nudge_save_writes_the_nudged_pose(station, captured):
    s = _session(station, captured)
    before = len(_pairs(station.ctx))
    s.select(1)
    s.set_field("depth", 0.025)
    s.set_field("tilt_closing", 10 * DEG)
    pair = s.save()
    rows = _pairs(station.ctx)
    assert len(rows) == before + 1
    row = next(r for r in rows if r.id == pair.id)
    rigid = Pose.from_array7(row.rigid_pose)
    soft = Pose.from_array7(row.soft_pose)
    assert row.proposal_id == s.proposals[1].id and row.operator_id == station.operator.id
    assert np.allclose(rigid.to_array7(), Pose.from_array7(s.proposals[1].pose).to_array7())
    # the soft pose is the rigid pose nudged 25 mm along its approach, tilted 10°
    rel = soft.relative_to(rigid)
    assert np.allclose(rel.xyz, [0.025, 0, 0], atol=1e-9)
    assert math.isclose(rigid.angle_to(soft), 10 * DEG, abs_tol=1e-9)
    assert np.allclose(rel.rotation[:, 1], [0, 1, 0], atol=1e-9)  # tilt about closing axis


def test_double_save_is_refused_and_writes_nothing(station, captured):
    s = _session(station, captured)
    s.select(0)
    s.set_field("depth", 0.01)
    s.save()
    n = len(_pairs(station.ctx))
    with pytest.raises(StationError, match="already saved"):
        s.save()
    assert len(_pairs(station.ctx)) == n
    s.set_field("depth", 0.012)  # a changed pose is a new pair
    s.save()
    assert len(_pairs(station.ctx)) == n + 1


def test_undo_soft_deletes_the_operators_last_pair(station, captured):
    s = _session(station, captured)
    s.select(0)
    s.set_field("lateral", 0.004)
    pair = s.save()
    undone = s.undo()
    assert undone.id == pair.id
    row = next(r for r in _pairs(station.ctx) if r.id == pair.id)
    assert row.deleted_at is not None  # still in the table: soft delete
    with pytest.raises(StationError, match="Nothing to undo"):
        s.undo()


def test_bounds_hold_for_sliders_and_gizmo_poses(station, captured):
    s = _session(station, captured)
    s.select(0)
    assert s.set_field("depth", 0.5).depth == pytest.approx(0.08)
    assert s.set_field("depth", -0.5).depth == pytest.approx(-0.02)
    assert s.set_field("tilt_thickness", 3.0).tilt_thickness == pytest.approx(30 * DEG)
    # a gizmo pose 20 cm deep, 80° tilted and rolled: clipped, roll dropped
    far = s.rigid_pose.offset_local([0.2, 0.1, 0.0], [0.3, 80 * DEG, 0.0])
    applied = s.set_from_soft_pose(far)
    assert applied.within_bounds()
    assert applied.depth == pytest.approx(0.08) and applied.lateral == pytest.approx(0.03)
    assert applied.tilt_closing == pytest.approx(30 * DEG)
    pair = s.save()
    rel = Pose.from_array7(pair.soft_pose).relative_to(s.rigid_pose)
    assert rel.xyz[0] <= 0.08 + 1e-9 and abs(rel.xyz[1]) <= 0.03 + 1e-9
    assert s.rigid_pose.angle_to(Pose.from_array7(pair.soft_pose)) <= 30 * DEG * math.sqrt(2)
    assert s.reset() == Offsets() and s.soft_pose.isclose(s.rigid_pose)


def test_save_without_selection_writes_nothing(station, captured):
    s = _session(station, captured)
    n = len(_pairs(station.ctx))
    with pytest.raises(StationError, match="Select a proposal"):
        s.save()
    fresh = OperatorSession(station.ctx)
    fresh.login(station.operator_token)
    with pytest.raises(StationError, match="capture"):
        fresh.save()
    assert len(_pairs(station.ctx)) == n


def test_expired_capture_refuses_save(station):
    s = OperatorSession(station.ctx)
    s.login(station.operator_token)
    cap = s.new_capture(OBJECT, SEED + 1)
    s.select(0)
    with station.ctx.transaction() as db:
        from db.models import Capture

        row = db.get(Capture, cap.id)
        row.created_at = utcnow() - timedelta(hours=13)
        db.add(row)
    n = len(_pairs(station.ctx))
    with pytest.raises(StationError, match="expired|old"):
        s.save()
    assert len(_pairs(station.ctx)) == n
    # a reload does not resume an expired capture either
    other = OperatorSession(station.ctx, current=s.current)
    other.login(station.operator_token)
    assert other.resume() is None


def test_reload_resumes_the_current_capture(station, captured):
    current = CurrentCaptures()
    a = OperatorSession(station.ctx, current=current)
    a.login(station.operator_token)
    current.set(a.operator.id, captured.id)
    b = OperatorSession(station.ctx, current=current)  # the reloaded tab
    b.login(station.operator_token)
    resumed = b.resume()
    assert resumed.id == captured.id
    a.resume()
    assert [p.id for p in b.proposals] == [p.id for p in a.proposals]
    admin = OperatorSession(station.ctx, current=current)
    admin.login(station.admin_token)
    assert admin.resume() is None  # per operator


def test_execute_then_label_writes_one_trial(station, captured):
    s = _session(station, captured)
    s.select(0)
    s.set_field("depth", 0.015)
    pair = s.save()
    pending = s.execute()
    labels = [w[1] for w in pending.waypoints]
    assert len(labels) >= 3 and any("lift" in lbl for lbl in labels)
    with pytest.raises(StationError, match="Label the last attempt"):
        s.execute()
    trial, source = s.label("success")
    assert source == "manual"
    with station.ctx.session() as db:
        row = db.get(Trial, trial.id)
    assert row.outcome == "success" and row.outcome_source == "operator"
    assert row.pair_id == pair.id and not row.blind
    assert np.allclose(Pose.from_array7(row.pose).to_array7(), s.soft_pose.to_array7())
    with pytest.raises(StationError, match="Nothing to label"):
        s.label("failure")
    with pytest.raises(StationError, match="success or failure"):
        s.label("maybe")


def test_blind_mode_without_a_model_is_refused(station, captured):
    s = _session(station, captured)
    s.select(0)
    with station.ctx.session() as db:
        n = len(db.exec(select(Trial)).all())
    with pytest.raises(StationError, match="Blind A/B needs an active model"):
        s.execute(blind=True)
    with station.ctx.session() as db:
        assert len(db.exec(select(Trial)).all()) == n


def test_broken_model_gives_an_error_preview_and_saving_still_works(station, captured):
    from app.registry import ModelRegistry

    sha = station.ctx.blobs.put(b"this is not a checkpoint")
    with station.ctx.transaction() as db:
        mv = ModelVersion(kind="cfm", artifact_blob=sha, config={}, metrics={}, active=True,
                          activated_at=utcnow())
        db.add(mv)
        db.flush()
        mv_id = mv.id
    try:
        s = _session(station, captured, registry=ModelRegistry(station.ctx))
        s.select(0)
        assert s.preview is not None and s.preview.status == "error"
        assert s.preview.message
        with pytest.raises(StationError, match="No prediction"):
            s.snap_to_prediction()
        s.set_field("height", 0.002)
        assert s.save().id is not None
    finally:
        with station.ctx.transaction() as db:
            row = db.get(ModelVersion, mv_id)
            row.active = False
            db.add(row)


def test_simulated_robot_suggests_the_measured_outcome(station, captured):
    from collector.robot import get_robot

    s = _session(station, captured, robot=get_robot("sim"))
    s.select(0)
    pending = s.execute()
    assert pending.suggested in ("success", "failure")
    assert [w[1] for w in pending.waypoints][:2] == ["pregrasp", "grasp"]
    with station.ctx.session() as db:
        row = db.get(Trial, pending.trial_id)
    assert row.outcome == "pending"  # a suggestion only, until the operator labels
    assert row.suggested_outcome == pending.suggested and row.measurements
    trial, _ = s.label(pending.suggested)
    with station.ctx.session() as db:
        assert db.get(Trial, trial.id).outcome == pending.suggested
