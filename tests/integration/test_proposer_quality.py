"""Built-in proposer against ground truth on synthetic scenes (true meshes and poses known).

Seven objects over the four categories, YCB and primitives, one seeded scene each (the
synthetic camera's top-down D415-like view with noise). Metrics in proposer_helpers.
"""

from __future__ import annotations

import numpy as np
import pytest

from collector.camera import make_scene, render_scene
from collector.grasping import AntipodalDetector, propose_for_frame
from collector.grasping.grippers import MAX_WIDTH
from tests.integration.proposer_helpers import contact_metrics, ground_truth, penetrations

OBJECTS = {
    "005_tomato_soup_can": "cylindrical",
    "cylinder_r30_h100": "cylindrical",
    "003_cracker_box": "rectangular",
    "box_80x50x60": "rectangular",
    "056_tennis_ball": "spherical",
    "017_orange": "spherical",
    "026_sponge": "flat",
}
# Distinct grasps (after 3 cm / 30° NMS) an object allows with a ≤ 10 cm aperture: the thin
# 8 × 11 cm sponge and the 16 × 21 × 6 cm cracker box (only its 6 cm side fits) have few.
MIN_GRASPS = {"026_sponge": 3, "003_cracker_box": 15}
FEW_GRASPS = {"026_sponge"}  # too few grasps for a top-5 / bottom-5 comparison


@pytest.fixture(scope="module")
def results():
    det = AntipodalDetector()
    out = {}
    for name in OBJECTS:
        frame = render_scene(make_scene([name], seed=1))
        gg = propose_for_frame(frame, det, top=20)
        gt = ground_truth(frame)
        out[name] = (frame, gg, gt)
    return out


def test_covers_four_categories_with_ycb_and_primitives():
    assert set(OBJECTS.values()) == {"cylindrical", "rectangular", "spherical", "flat"}
    assert any(n[:3].isdigit() for n in OBJECTS) and any(not n[:3].isdigit() for n in OBJECTS)


@pytest.mark.parametrize("name", list(OBJECTS))
def test_enough_ranked_grasps_in_the_grasp_frame(results, name):
    frame, gg, gt = results[name]
    assert len(gg) >= MIN_GRASPS.get(name, 20)
    assert len(gg) <= 20
    assert np.all(np.diff(gg.scores) <= 1e-12)  # sorted by score
    R = gg.rotation_matrices
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-6)
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-6)
    assert np.all((gg.widths > 0) & (gg.widths <= MAX_WIDTH + 1e-9))
    # camera frame: grasp centres lie near the object (within its bounding sphere + 5 cm)
    c = gt.mesh_cam.bounds.mean(axis=0)
    r = np.linalg.norm(gt.mesh_cam.extents) / 2
    assert np.all(np.linalg.norm(gg.translations - c, axis=1) < r + 0.05)
    # approach points away from the camera (into the scene)
    view = gg.translations / np.linalg.norm(gg.translations, axis=1, keepdims=True)
    assert np.all(np.sum(R[:, :, 0] * view, axis=1) > 0.2)


@pytest.mark.parametrize("name", list(OBJECTS))
def test_top10_contacts_on_true_surface_within_friction_cone(results, name):
    _, gg, gt = results[name]
    top = gg[0:10]
    ok, _, dist, ang = contact_metrics(top, gt, mu=0.5, tol=0.005)
    assert ok.mean() >= 0.9, (
        f"{name}: {ok.sum()}/{len(top)} ok; dist mm {np.round(dist * 1000, 1).tolist()}, "
        f"angles deg {np.round(np.degrees(ang)).tolist()}"
    )


@pytest.mark.parametrize("name", list(OBJECTS))
def test_top20_gripper_penetrates_neither_table_nor_object(results, name):
    _, gg, gt = results[name]
    hit, below = penetrations(gg[0:20], gt)
    assert not hit.any(), f"{name}: grasps {np.flatnonzero(hit).tolist()} penetrate the object"
    assert not below.any(), f"{name}: grasps {np.flatnonzero(below).tolist()} reach under the table"


@pytest.mark.parametrize("name", [n for n in OBJECTS if n not in FEW_GRASPS])
def test_rank_correlates_with_true_quality(results, name):
    _, gg, gt = results[name]
    _, quality, _, _ = contact_metrics(gg, gt)
    assert quality[:5].mean() >= quality[-5:].mean()


def test_ground_truth_check_catches_a_bad_grasp(results):
    """The metric is not vacuous: shifting grasps 3 cm sideways fails contacts or collides."""
    _, gg, gt = results["003_cracker_box"]
    moved = gg[0:10]
    y = moved.rotation_matrices[:, :, 1]
    moved.grasp_group_array[:, 13:16] += 0.03 * y
    moved.extras["contacts"] = moved.extras["contacts"] + 0.03 * y[:, None, :]
    ok, _, _, _ = contact_metrics(moved, gt)
    hit, _ = penetrations(moved, gt)
    assert (ok.mean() < 0.9) or hit.any()
    assert (~ok).sum() + hit.sum() >= 5
