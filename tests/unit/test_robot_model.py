"""The MJCF builder, convex pieces and the robot backends."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from collector.geometry import Pose
from collector.robot import get_robot
from collector.robot import params as P
from collector.robot.backends import RobotUnavailable, protocol_waypoints
from collector.robot.base import ExecutionResult, Robot
from collector.robot.mjcf import build_mjcf, convex_pieces, needs_decomposition, sim_object
from tests.unit.robot_helpers import CAMERA, scene, top_down


def _model(gripper: str) -> mujoco.MjModel:
    box = trimesh.creation.box((0.05, 0.05, 0.1))
    ob = sim_object("b", box, 0.2, Pose.identity(), category="rectangular")
    return mujoco.MjModel.from_xml_string(build_mjcf([ob], gripper, Pose.identity()))


def test_finray_fingers_are_hinge_chains_with_graded_springs():
    m = _model("finray")
    for side in ("l", "r"):
        hinges = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"bend_{side}{i}")
                  for i in range(P.FINRAY_LINKS)]
        assert all(h >= 0 for h in hinges) and P.FINRAY_LINKS >= 5
        k = m.jnt_stiffness[hinges]
        assert np.all(k > 0) and np.all(np.diff(k) < 0)  # stiff root, soft tip
        assert np.all(m.dof_damping[m.jnt_dofadr[hinges]] > 0)
    seg = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"seg_l{i}") for i in range(5)]
    total_len = sum(2 * m.geom_size[g][0] + 0.001 for g in seg)
    assert total_len == pytest.approx(P.FINRAY_LENGTH, abs=1e-6)


def test_rigid_jaw_has_proposer_geometry():
    m = _model("rigid")
    pad = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "pad_l")
    assert 2 * m.geom_size[pad][0] == pytest.approx(0.06)  # 60 mm long
    assert 2 * m.geom_size[pad][1] == pytest.approx(0.01)  # 10 mm thick
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "slide_l")
    assert m.jnt_range[j][1] == pytest.approx(P.MAX_APERTURE / 2)  # aperture ≤ 100 mm
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "finger_l")
    tip_x = d.xpos[b][0] + 0.06
    assert tip_x == pytest.approx(P.TIP_DEPTH)  # tips 2 cm past the TCP


def test_hand_is_a_gravity_compensated_free_body_welded_to_mocap():
    m = _model("finray")
    hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand")
    assert m.body_gravcomp[hand] == 1.0
    assert m.jnt_type[m.body_jntadr[hand]] == mujoco.mjtJoint.mjJNT_FREE
    assert m.neq == 1 and m.eq_type[0] == mujoco.mjtEq.mjEQ_WELD


def test_concave_mesh_is_decomposed_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("SOFTGRASP_CACHE", str(tmp_path))
    parts = [trimesh.creation.box((0.1, 0.02, 0.02), trimesh.transformations.translation_matrix(t))
             for t in ((0, 0, 0), (-0.04, 0.04, 0), (0.04, 0.04, 0))]
    u = trimesh.util.concatenate(parts)  # a U shape
    assert needs_decomposition(u, "other")
    pieces = convex_pieces(u, "other")
    assert len(pieces) >= 2
    assert list(tmp_path.rglob("*.npz"))  # cached on disk
    # a convex category keeps one hull
    assert len(convex_pieces(u, "cylindrical")) == 1


def test_bad_mass_is_rejected():
    with pytest.raises(ValueError, match="mass"):
        sim_object("x", trimesh.creation.box((0.05, 0.05, 0.05)), 0.0, Pose.identity())


def test_sim_backend_measures_an_outcome():
    robot = get_robot("sim")
    assert isinstance(robot, Robot)
    res = robot.execute(scene("cylinder_r30_h100"), top_down("cylinder_r30_h100", 0.07))
    assert isinstance(res, ExecutionResult)
    assert res.outcome == "success" and res.backend == "sim"
    assert res.measurements["lift_height"] > 0.1


def test_sim_backend_rejects_a_frame_without_scene():
    class Frame:
        scene_spec = None
        T_base_camera = CAMERA

    with pytest.raises(ValueError, match="synthetic"):
        get_robot("sim").execute(Frame(), Pose.identity())


def test_record_backend_is_pending_with_protocol_waypoints():
    pose = top_down("cylinder_r30_h100", 0.05)
    res = get_robot("record").execute(scene("cylinder_r30_h100"), pose)
    assert res.outcome == "pending"
    labels = [w[1] for w in res.waypoints]
    assert labels == ["pregrasp", "grasp", "closed", "lifted", "hold_end", "released"]
    assert res.waypoints == protocol_waypoints(pose, CAMERA)
    lifted = CAMERA @ Pose.from_array7(res.waypoints[3][2])
    assert lifted.xyz[2] - (CAMERA @ pose).xyz[2] == pytest.approx(P.LIFT_HEIGHT)


def test_franka_backend_fails_clearly_without_sdk():
    with pytest.raises(RobotUnavailable, match="robot_ip"):
        get_robot("franka")
    try:
        import franky  # noqa: F401
    except ImportError:
        with pytest.raises(RobotUnavailable, match="franky"):
            get_robot("franka", ip="172.16.0.2")


def test_unknown_backend_and_outcome_are_rejected():
    with pytest.raises(ValueError, match="robot"):
        get_robot("ur5")
    with pytest.raises(ValueError, match="outcome"):
        ExecutionResult("maybe")
