"""Built-in detector: AnyGrasp-shaped call, determinism, reference loop, bad input."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.spatial import cKDTree

from collector.camera import make_scene, render_scene
from collector.grasping import AntipodalDetector, GraspGroup, get_proposer, propose_for_frame
from collector.grasping.antipodal import ProcessedCloud, boxes_collide
from collector.scene import DEFAULT_LIMS, frame_to_cloud


@pytest.fixture(scope="module")
def scene_cloud():
    frame = render_scene(make_scene(["cylinder_r30_h100"], seed=3))
    cloud = frame_to_cloud(frame, lims=DEFAULT_LIMS)
    return frame, cloud


def test_anygrasp_shaped_call_returns_group_and_cloud(scene_cloud):
    _, cloud = scene_cloud
    det = get_proposer("builtin")
    gg, pc = det.get_grasp(cloud.points, cloud.colors, lims=list(DEFAULT_LIMS),
                           apply_object_mask=True, dense_grasp=False, collision_detection=True)
    assert isinstance(gg, GraspGroup) and len(gg) >= 20
    assert isinstance(pc, ProcessedCloud) and len(pc) > 1000
    assert 0 < pc.object_mask.sum() < len(pc)  # the table was removed
    assert pc.table_plane is not None
    # AnyGrasp's demo post-processing works on the result
    top = gg.nms().sort_by_score()[0:20]
    assert len(top) == 20 and np.all(np.diff(top.scores) <= 0)
    # lims filter the grasp centres
    t = gg.translations
    lo, hi = np.asarray(DEFAULT_LIMS)[0::2], np.asarray(DEFAULT_LIMS)[1::2]
    assert np.all((t >= lo) & (t <= hi))
    # scores are GraspNet-style 1.1 − μ with μ ≤ mu_max
    np.testing.assert_allclose(gg.scores, 1.1 - gg.extras["mu"])
    assert np.all(gg.extras["mu"] <= det.config.mu_max + 1e-9)


def test_deterministic_and_dense_gives_more(scene_cloud):
    _, cloud = scene_cloud
    a, _ = AntipodalDetector().get_grasp(cloud.points, cloud.colors)
    b, _ = AntipodalDetector().get_grasp(cloud.points, cloud.colors)
    np.testing.assert_array_equal(a.grasp_group_array, b.grasp_group_array)
    dense, _ = AntipodalDetector(num_seeds=60).get_grasp(cloud.points, cloud.colors,
                                                         dense_grasp=True)
    sparse, _ = AntipodalDetector(num_seeds=60).get_grasp(cloud.points, cloud.colors)
    assert len(dense) > len(sparse)


def test_vectorised_search_equals_reference_loop(scene_cloud):
    _, cloud = scene_cloud
    det = AntipodalDetector(num_seeds=6, num_spins=2)
    fast, _ = det.get_grasp(cloud.points, cloud.colors)
    slow, _ = det.get_grasp(cloud.points, cloud.colors, vectorized=False)
    assert len(fast) > 0
    np.testing.assert_allclose(fast.grasp_group_array, slow.grasp_group_array, atol=1e-5)


def test_options_and_propose_for_frame(scene_cloud):
    frame, cloud = scene_cloud
    det = AntipodalDetector()
    with_cd, _ = det.get_grasp(cloud.points, cloud.colors)
    without_cd, pc = det.get_grasp(cloud.points, cloud.colors, collision_detection=False)
    assert len(with_cd) > 0 and len(without_cd) > 0
    scene = pc.points[pc.object_mask].astype(float)
    tree = cKDTree(scene)
    hit = boxes_collide(tree, scene, with_cd.rotation_matrices, with_cd.translations,
                        with_cd.widths, with_cd.depths, det.config)
    assert not hit.any()  # every kept grasp passed the box-vs-cloud check
    # seeds anywhere (no object mask): seeds on the bare table enclose nothing, the
    # grasps still sit on the object (above the table plane)
    unmasked, pc = det.get_grasp(cloud.points, cloud.colors, apply_object_mask=False)
    n, d = pc.table_plane
    assert len(unmasked) > 0 and np.all(unmasked.translations @ n + d > 0.005)
    top = propose_for_frame(frame, det, top=5)
    assert len(top) == 5 and np.all(np.diff(top.scores) <= 0)
    with pytest.raises(ValueError, match="top"):
        propose_for_frame(frame, det, top=-1)


def test_bad_input_gives_empty_group_with_reason(caplog, scene_cloud):
    _, cloud = scene_cloud
    det = AntipodalDetector()
    caplog.set_level(logging.INFO, logger="collector.grasping")
    cases = {
        "empty": (np.zeros((0, 3)), "empty point cloud"),
        "nan": (np.full((500, 3), np.nan), "NaN"),
        "outside": (cloud.points + np.float32(5.0), "outside lims"),
        "table only": (cloud.points[cloud.points[:, 2] > np.percentile(cloud.points[:, 2], 60)],
                       None),
    }
    for label, (pts, reason) in cases.items():
        caplog.clear()
        gg, pc = det.get_grasp(pts, None, lims=list(DEFAULT_LIMS))
        assert isinstance(gg, GraspGroup) and len(gg) == 0, label
        assert det.last_reason, label
        if reason:
            assert reason in det.last_reason, (label, det.last_reason)
        assert any(det.last_reason in r.getMessage() for r in caplog.records), label
    # a table with no object: nothing left after table removal
    flat = np.stack(np.meshgrid(np.linspace(-0.1, 0.1, 60), np.linspace(-0.1, 0.1, 60)), -1)
    table = np.column_stack([flat.reshape(-1, 2), np.full(3600, 0.5)])
    gg, _ = det.get_grasp(table, None)
    assert len(gg) == 0 and "table removal" in det.last_reason
    # NaN rows mixed into a good cloud are dropped, not fatal
    mixed = np.vstack([cloud.points, np.full((50, 3), np.nan, np.float32)])
    gg, _ = det.get_grasp(mixed, None)
    assert len(gg) > 0 and det.last_reason is None


def test_malformed_arguments_raise_clear_errors(scene_cloud):
    _, cloud = scene_cloud
    det = AntipodalDetector()
    with pytest.raises(ValueError, match="points"):
        det.get_grasp(np.zeros((10, 2)), None)
    with pytest.raises(ValueError, match="colors"):
        det.get_grasp(cloud.points, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="lims"):
        det.get_grasp(cloud.points, None, lims=[0, 1, 2])
    with pytest.raises(ValueError, match="lims"):
        det.get_grasp(cloud.points, None, lims=[1, 0, 0, 1, 0, 1])
    with pytest.raises(ValueError, match="proposer"):
        get_proposer("nope")


def test_table_hint_is_refined_and_a_wrong_hint_ignored(scene_cloud):
    from collector.scene import table_plane_from_pose

    frame, cloud = scene_cloud
    true = table_plane_from_pose(frame.T_base_camera)
    det = AntipodalDetector()
    _, pc_fit = det.get_grasp(cloud.points, cloud.colors)  # RANSAC
    _, pc_hint = det.get_grasp(cloud.points, cloud.colors, table_plane=true)
    gg_bad, pc_bad = det.get_grasp(cloud.points, cloud.colors,
                                   table_plane=(np.array([1.0, 0.0, 0.0]), 5.0))
    for pc in (pc_fit, pc_hint, pc_bad):
        n, d = pc.table_plane
        assert n @ true[:3] > 0.999 and abs(d - true[3]) < 0.003
    assert len(gg_bad) >= 20
