"""The automatic operator through app/services, on a real SQLite database."""

from __future__ import annotations

import numpy as np
import pytest
from sqlmodel import select

from app.autocollect import auto_collect, candidate_poses, normalise_depth
from app.config import load_settings
from app.context import build_context
from collector.geometry import Pose
from collector.robot import simulate_lift
from collector.scenespec import SceneSpec
from db.models import Capture, GraspPair, Operator, Trial


@pytest.fixture()
def ctx(tmp_path):
    return build_context(load_settings(data_dir=str(tmp_path / "data")))


def test_auto_collect_saves_pairs_that_succeed_in_simulation(ctx):
    events = []
    rep = auto_collect(ctx, ["cylinder_r30_h100"], pairs_per_object=2, seed=0,
                       progress=events.append)
    assert rep.pairs == {"cylinder_r30_h100": 2}
    assert events and events[-1]["done"] == 2 and events[-1]["total"] == 2
    with ctx.session() as s:
        pairs = list(s.exec(select(GraspPair)))
        auto = s.exec(select(Operator).where(Operator.name == "auto")).one()
        trials = list(s.exec(select(Trial)))
        caps = {c.id: c for c in s.exec(select(Capture))}
    assert len(pairs) == 2 and all(p.operator_id == auto.id for p in pairs)
    assert len(trials) == 2 and all(t.outcome == "success" and t.outcome_source == "sim"
                                    for t in trials)
    for p in pairs:
        cap = caps[p.capture_id]
        spec = SceneSpec.from_dict(cap.scene_spec)
        # the saved soft pose really succeeds on the Fin-ray gripper (same seed)
        assert simulate_lift(spec, Pose.from_array7(p.soft_pose), "finray", cap.seed).success
        assert not np.allclose(p.rigid_pose, p.soft_pose)


def test_auto_collect_cancel_and_bad_object(ctx):
    rep = auto_collect(ctx, ["cylinder_r30_h100"], 2, should_cancel=lambda: True)
    assert rep.cancelled and sum(rep.pairs.values()) == 0
    from collector.objects import UnknownObjectError

    with pytest.raises(UnknownObjectError):
        auto_collect(ctx, ["not_an_object"], 1)
    with ctx.session() as s:
        assert s.exec(select(GraspPair)).first() is None


def test_candidates_follow_the_papers_adjustments():
    from tests.unit.robot_helpers import CAMERA, top_down

    rigid = top_down("cylinder_r30_h100", 0.01)
    cands = list(candidate_poses(rigid, CAMERA, np.zeros(2), 0.1))
    kinds = [k for k, _ in cands]
    assert kinds[0] == "as_is"
    assert kinds[1:8] == [f"deeper_{d}cm" for d in range(1, 8)]
    for k, p in cands:
        if k.startswith("top_down"):
            assert np.allclose((CAMERA @ p).approach, [0, 0, -1], atol=1e-9)
    deeper3 = dict(cands)["deeper_3cm"]
    assert np.linalg.norm(deeper3.xyz - rigid.xyz) == pytest.approx(0.03)
    moved = normalise_depth(rigid, 0.04)
    assert np.linalg.norm(moved.xyz - rigid.xyz) == pytest.approx(0.02)


def test_collect_cli_rejects_unknown_objects(tmp_path, capsys):
    from app.cli import main

    rc = main(["collect", "--auto", "--objects", "cylinder_r30_h100,nope",
               "--data-dir", str(tmp_path / "d")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--objects" in err and "nope" in err
    assert not (tmp_path / "d").exists()  # nothing written
