"""Gripper meshes live in the grasp frame: x approach, y closing, z thickness, TCP at origin."""

from __future__ import annotations

import numpy as np
import pytest

from collector.grasping.grippers import (
    FINGER_LENGTH,
    FINGER_WIDTH,
    FINRAY_LENGTH,
    HEIGHT,
    finray_gripper_mesh,
    rigid_collision_boxes,
    rigid_gripper_mesh,
)


def _inside(mesh, pts: np.ndarray) -> np.ndarray:
    """Point-in-mesh by open3d ray-parity occupancy (trimesh's needs rtree)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
    )
    return scene.compute_occupancy(o3d.core.Tensor(pts.astype(np.float32))).numpy() > 0.5


@pytest.mark.parametrize("width,depth", [(0.08, 0.02), (0.03, 0.035)])
def test_rigid_fingers_bracket_the_tcp(width, depth):
    mesh = rigid_gripper_mesh(width=width, depth=depth, hand=False)
    lo, hi = mesh.bounds
    assert hi[0] == pytest.approx(depth)  # finger tips reach `depth` past the TCP along +x
    assert lo[0] == pytest.approx(depth - FINGER_LENGTH - 0.01)  # palm 10 mm behind
    assert hi[1] == pytest.approx(width / 2 + FINGER_WIDTH)
    assert lo[2] == pytest.approx(-HEIGHT / 2) and hi[2] == pytest.approx(HEIGHT / 2)
    # the space between the fingers in front of the palm is empty (the TCP is free)
    inner = np.array([[depth - 0.001, 0.0, 0.0], [depth - FINGER_LENGTH + 0.002, 0.0, 0.0],
                      [0.0, width / 2 - 0.001, 0.0]])
    assert not _inside(mesh, inner).any()
    # a point inside each finger is inside the mesh
    fingers = np.array([[depth - 0.01, s * (width / 2 + FINGER_WIDTH / 2), 0.0] for s in (-1, 1)])
    assert _inside(mesh, fingers).all()


def test_rigid_collision_boxes_match_graspnet_model():
    (left, right, palm) = rigid_collision_boxes(0.06, 0.02)
    np.testing.assert_allclose(left[0], [0.02 - 0.06, -0.03 - 0.01, -0.01])
    np.testing.assert_allclose(left[1], [0.02, -0.03, 0.01])
    np.testing.assert_allclose(right[0], [0.02 - 0.06, 0.03, -0.01])
    np.testing.assert_allclose(palm[1], [0.02 - 0.06, 0.04, 0.01])


def test_rigid_hand_housing_behind_palm_and_width_validated():
    with_hand = rigid_gripper_mesh(0.08, 0.02, hand=True)
    assert with_hand.bounds[0][0] < 0.02 - 0.07 - 0.06  # housing + flange behind the palm
    assert with_hand.bounds[1][1] == pytest.approx(0.10)  # Franka-hand-like 200 mm wide
    with pytest.raises(ValueError, match="width"):
        rigid_gripper_mesh(width=0.2)


def test_finray_fingers_taper_and_are_100mm_long():
    mesh = finray_gripper_mesh(width=0.1, depth=0.04)
    v = mesh.vertices
    assert v[:, 0].max() == pytest.approx(0.04)  # tips at x = depth
    fingers = v[v[:, 0] >= 0.04 - FINRAY_LENGTH - 1e-9]
    assert fingers[:, 0].min() == pytest.approx(0.04 - FINRAY_LENGTH, abs=1e-6)
    # inner contact faces at |y| = width/2; outer face tapers: thick at the base, thin at the tip
    assert np.abs(fingers[:, 1]).min() == pytest.approx(0.05, abs=1e-6)
    near_base = fingers[fingers[:, 0] < 0.04 - FINRAY_LENGTH + 0.01]
    near_tip = fingers[fingers[:, 0] > 0.04 - 0.005]
    assert np.abs(near_base[:, 1]).max() - 0.05 > 0.02
    assert np.abs(near_tip[:, 1]).max() - 0.05 < 0.008
    assert v[:, 0].min() < 0.04 - FINRAY_LENGTH  # palm behind the finger bases
