"""`softgrasp sim lift`, rendering (MUJOCO_GL=egl) and the process pool."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from app.cli import main
from collector.camera import make_scene
from collector.geometry import Pose
from collector.objects import get_object
from collector.robot import simulate_lift
from collector.robot.parallel import TrialJob, run_trials
from tests.unit.robot_helpers import R_TOP_DOWN, scene, top_down

CAN = "005_tomato_soup_can"


def _deep_pose_in_make_scene(name: str, seed: int, tip_depth: float) -> Pose:
    """A centred top-down pose in the camera frame of make_scene([name], seed)."""
    spec = make_scene([name], seed)
    po = spec.objects[0]
    v = po.pose.transform_points(get_object(name).mesh().vertices)
    c = (v.min(0) + v.max(0)) / 2
    G = Pose.from_rt(R_TOP_DOWN, [c[0], c[1], v[:, 2].max() - tip_depth + 0.02])
    return spec.T_base_camera.inverse() @ G


def test_cli_lift_json_reports_outcome_and_measurements(capsys):
    pose = _deep_pose_in_make_scene(CAN, 4, 0.09)
    arg = ",".join(f"{v:.6f}" for v in pose.to_list())
    rc = main(["sim", "lift", "--object", CAN, "--pose", arg, "--gripper", "finray",
               "--seed", "4", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["outcome"] == "success"
    for key in ("lift_height", "slip", "contact_count"):
        assert key in out["measurements"]
    assert out["measurements"]["lift_height"] > 0.1
    rc = main(["sim", "lift", "--object", CAN, "--pose", arg, "--gripper", "finray",
               "--seed", "4"])
    assert rc == 0 and "SUCCESS" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, field",
    [
        (["--object", CAN, "--pose", "1,0,0"], "--pose"),
        (["--object", CAN, "--pose", "2,0,0,0,0,0,0.3"], "--pose"),
        (["--object", CAN, "--pose", "1,0,0,0,0,0,nan"], "--pose"),
        (["--object", "no_such_thing", "--pose", "1,0,0,0,0,0,0.3"], "--object"),
    ],
)
def test_cli_bad_input_is_a_clean_error(args, field, capsys):
    rc = main(["sim", "lift", *args])
    assert rc == 2
    assert field in capsys.readouterr().err


def test_cli_strip_png(tmp_path, capsys):
    pose = _deep_pose_in_make_scene("cylinder_r30_h100", 1, 0.07)
    out = tmp_path / "strip.png"
    rc = main(["sim", "lift", "--object", "cylinder_r30_h100", "--pose",
               ",".join(map(str, pose.to_list())), "--gripper", "rigid", "--seed", "1",
               "--strip", str(out)])
    assert rc == 0
    img = np.asarray(Image.open(out))
    assert img.shape[0] == 240 and img.shape[1] == 8 * 320
    assert img.std() > 10  # a rendered scene, not a blank image
    first, last = img[:, :320].astype(float), img[:, -320:].astype(float)
    assert np.abs(first - last).mean() > 1  # the hand moved between the first and last frame


def test_pool_matches_single_process():
    jobs = [TrialJob.make(scene("cylinder_r30_h100"), top_down("cylinder_r30_h100", d), g, s)
            for d, g, s in ((0.01, "finray", 0), (0.08, "finray", 1), (0.02, "rigid", 2),
                            (0.03, "finray", 3))]
    pooled = run_trials(jobs, workers=2)
    single = [simulate_lift(scene("cylinder_r30_h100"), Pose.from_array7(j.pose7), j.gripper,
                            j.seed) for j in jobs]
    assert [r.success for r in pooled] == [r.success for r in single] == [False, True, True, False]
    assert [r.measurements["lift_height"] for r in pooled] == \
        [r.measurements["lift_height"] for r in single]
