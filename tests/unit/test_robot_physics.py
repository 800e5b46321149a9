"""Physics sanity of the simulated lift (issue 9): the paper's story for honest reasons."""

from __future__ import annotations

import numpy as np
import pytest

from collector.geometry import Pose
from collector.robot import params as P
from collector.robot import simulate_lift
from tests.unit.robot_helpers import CAMERA, R_TOP_DOWN, scene, top_down

CYL = "cylinder_r30_h100"
HEAVY_CAN = "005_tomato_soup_can"  # 0.35 kg


def test_centred_deep_finray_grasp_on_cylinder_succeeds():
    r = simulate_lift(scene(CYL), top_down(CYL, 0.07), "finray", seed=0)
    assert r.success, r.measurements
    assert r.measurements["lift_height"] >= P.SUCCESS_MIN_LIFT
    assert r.measurements["contact_count"] >= 2
    assert r.measurements["finger_bend"] > 0.02  # the compliant fingers did deform


def test_fingertip_pinch_on_rim_of_heavy_can_fails():
    r = simulate_lift(scene(HEAVY_CAN), top_down(HEAVY_CAN, 0.015), "finray", seed=0)
    assert not r.success
    assert r.measurements["contacts_closed"] > 0  # it touched the can, then slipped
    assert r.measurements["lift_height"] < P.SUCCESS_MIN_LIFT


def test_rigid_holds_the_same_fingertip_pinch():
    """The representation gap: what fails on the Fin-ray holds with the rigid jaw."""
    r = simulate_lift(scene(HEAVY_CAN), top_down(HEAVY_CAN, 0.015), "rigid", seed=0)
    assert r.success, r.measurements


def test_grasp_in_free_air_fails():
    far = CAMERA.inverse() @ Pose.from_rt(R_TOP_DOWN, [0.3, 0.3, 0.1])
    for gripper in ("finray", "rigid"):
        r = simulate_lift(scene(CYL), far, gripper, seed=0)
        assert not r.success
        assert r.measurements["contacts_closed"] == 0
        assert abs(r.measurements["lift_height"]) < 0.005


def test_same_seed_same_outcome_and_measurements():
    pose = top_down(CYL, 0.05)
    a = simulate_lift(scene(CYL), pose, "finray", seed=3)
    b = simulate_lift(scene(CYL), pose, "finray", seed=3)
    assert a.success == b.success
    ka = {k: v for k, v in a.measurements.items() if k != "wall_time"}
    kb = {k: v for k, v in b.measurements.items() if k != "wall_time"}
    assert ka == kb
    assert a.waypoints == b.waypoints


def test_rigid_holds_a_box_it_is_centred_on():
    box = "box_50x50x100"
    r = simulate_lift(scene(box), top_down(box, 0.03), "rigid", seed=0)
    assert r.success, r.measurements
    assert r.measurements["slip"] < 0.005


def test_finray_depth_has_a_success_edge():
    """Going deeper (the paper's 1–7 cm adjustment) turns a slip into a hold."""
    outcomes = [simulate_lift(scene(CYL), top_down(CYL, d), "finray", seed=0).success
                for d in (0.01, 0.08)]
    assert outcomes == [False, True]


def test_off_centre_finray_grasp_is_worse_than_centred():
    centred = simulate_lift(scene(CYL), top_down(CYL, 0.06), "finray", seed=0)
    off = simulate_lift(scene(CYL), top_down(CYL, 0.06, dy=0.045), "finray", seed=0)
    assert centred.success
    assert not off.success


def test_waypoints_follow_the_protocol():
    pose = top_down(CYL, 0.07)
    r = simulate_lift(scene(CYL), pose, "finray", seed=0)
    labels = [w[1] for w in r.waypoints]
    assert labels[:4] == ["pregrasp", "grasp", "closed", "lifted"]
    pre = Pose.from_array7(r.waypoints[0][2])
    assert np.linalg.norm(pre.xyz - pose.pregrasp().xyz) < 0.01
    lifted = CAMERA @ Pose.from_array7(r.waypoints[3][2])
    grasp = CAMERA @ pose
    assert lifted.xyz[2] - grasp.xyz[2] == pytest.approx(P.LIFT_HEIGHT, abs=0.01)


def test_bad_gripper_name_is_rejected():
    with pytest.raises(ValueError, match="gripper"):
        simulate_lift(scene(CYL), top_down(CYL, 0.05), "suction")
