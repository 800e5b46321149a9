"""GraspGroup: graspnetAPI's 17-float rows, accessors, slicing, sorting, NMS, poses, .npy."""

from __future__ import annotations

import numpy as np
import pytest

from collector.geometry import Pose, quat_from_axis_angle
from collector.grasping import Grasp, GraspGroup, GraspGroupError


def _rot_z(angle: float) -> np.ndarray:
    return Pose(quat_from_axis_angle((0, 0, 1), angle), np.zeros(3)).rotation


def _group(scores, translations, angles=None) -> GraspGroup:
    n = len(scores)
    angles = np.zeros(n) if angles is None else angles
    rots = np.stack([_rot_z(a) for a in angles])
    return GraspGroup.from_components(
        scores=scores, widths=np.linspace(0.02, 0.08, n), heights=0.02,
        depths=np.full(n, 0.03), rotations=rots, translations=np.asarray(translations, float),
        object_ids=np.arange(n),
    )


def test_row_layout_matches_graspnetapi():
    R = _rot_z(0.3)
    gg = GraspGroup.from_components([0.7], [0.05], [0.02], [0.03], R[None], [[0.1, -0.2, 0.5]], [4])
    row = gg.grasp_group_array[0]
    assert row.shape == (17,)
    assert row[0] == pytest.approx(0.7) and row[1] == pytest.approx(0.05)
    assert row[2] == pytest.approx(0.02) and row[3] == pytest.approx(0.03)
    np.testing.assert_allclose(row[4:13].reshape(3, 3), R)  # row-major R
    np.testing.assert_allclose(row[13:16], [0.1, -0.2, 0.5])
    assert row[16] == 4
    g = gg[0]
    assert isinstance(g, Grasp)
    assert (g.score, g.width, g.height, g.depth, g.object_id) == pytest.approx(
        (0.7, 0.05, 0.02, 0.03, 4)
    )
    np.testing.assert_allclose(g.rotation_matrix, R)
    np.testing.assert_allclose(g.translation, [0.1, -0.2, 0.5])


def test_accessors_slicing_len():
    gg = _group([0.1, 0.9, 0.5, 0.3], np.arange(12).reshape(4, 3) * 0.1)
    assert len(gg) == 4
    np.testing.assert_allclose(gg.scores, [0.1, 0.9, 0.5, 0.3])
    assert gg.rotation_matrices.shape == (4, 3, 3)
    assert gg.translations.shape == (4, 3)
    np.testing.assert_array_equal(gg.object_ids, [0, 1, 2, 3])
    sub = gg[1:3]
    assert isinstance(sub, GraspGroup) and len(sub) == 2
    np.testing.assert_allclose(sub.scores, [0.9, 0.5])
    assert len(gg[0:20]) == 4  # slicing past the end, as AnyGrasp's demo does
    assert len(gg[np.array([3, 0])]) == 2
    sub.grasp_group_array[0, 0] = -1  # a slice is a copy
    assert gg.scores[1] == pytest.approx(0.9)


def test_sort_by_score_descending_and_ascending():
    gg = _group([0.1, 0.9, 0.5, 0.3], np.zeros((4, 3)))
    gg.extras["tag"] = np.array([10, 11, 12, 13])
    out = gg.sort_by_score()
    assert out is gg
    np.testing.assert_allclose(gg.scores, [0.9, 0.5, 0.3, 0.1])
    np.testing.assert_array_equal(gg.extras["tag"], [11, 12, 13, 10])  # extras follow rows
    gg.sort_by_score(reverse=True)
    np.testing.assert_allclose(gg.scores, [0.1, 0.3, 0.5, 0.9])


def test_nms_drops_only_when_both_close_in_translation_and_rotation():
    t = [[0, 0, 0.5], [0.01, 0, 0.5], [0.01, 0, 0.5], [0.2, 0, 0.5], [0.0, 0.029, 0.5]]
    angles = np.deg2rad([0, 10, 45, 0, 29])
    gg = _group([0.9, 0.8, 0.7, 0.6, 0.95], t, angles)
    gg.nms()  # defaults 0.03 m, 30°
    # kept: 0.95 (best); 0.9 at 2.9 cm but 29° → suppressed by 0.95? distance 0.029 < 0.03
    # and angle 29° < 30° → yes, suppressed. 0.8: 1.0 cm from 0.9 (gone) but from 0.95
    # 3.07 cm → kept. 0.7: 45° from everything → kept. 0.6: 20 cm away → kept.
    np.testing.assert_allclose(gg.scores, [0.95, 0.8, 0.7, 0.6])
    strict = _group([0.9, 0.8], [[0, 0, 0.5], [0.01, 0, 0.5]], np.deg2rad([0, 10]))
    assert len(strict.nms(translation_thresh=0.005)) == 2
    assert len(strict.nms(rotation_thresh=np.deg2rad(5))) == 2
    assert len(strict.nms()) == 1
    assert len(GraspGroup().nms()) == 0


def test_to_poses_and_transform():
    R = _rot_z(np.pi / 2)
    gg = GraspGroup.from_components([0.5], [0.04], [0.02], [0.02], R[None], [[0.1, 0.2, 0.3]])
    (pose,) = gg.to_poses()
    assert isinstance(pose, Pose)
    np.testing.assert_allclose(pose.rotation, R, atol=1e-12)
    np.testing.assert_allclose(pose.xyz, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(pose.approach, R[:, 0], atol=1e-12)
    T = Pose(quat_from_axis_angle((1, 0, 0), 0.7), np.array([1.0, 2.0, 3.0]))
    moved = gg.copy().transform(T)
    np.testing.assert_allclose(moved.to_poses()[0].as_matrix(), (T @ pose).as_matrix(), atol=1e-12)
    d = gg.to_dicts()[0]
    assert d["rank"] == 1 and len(d["pose"]) == 7 and d["pose"][0] >= 0


def test_save_load_npy_roundtrip(tmp_path):
    gg = _group([0.3, 0.2], [[0, 0, 0.4], [0.1, 0, 0.4]], [0.0, 1.0])
    path = tmp_path / "gg.npy"
    gg.save_npy(path)
    back = GraspGroup.from_npy(path)
    np.testing.assert_array_equal(back.grasp_group_array, gg.grasp_group_array)
    assert len(GraspGroup().load_npy(path)) == 2


def test_bad_arrays_are_rejected_naming_the_input(tmp_path):
    with pytest.raises(GraspGroupError, match=r"\(N, 17\)"):
        GraspGroup(np.zeros((3, 16)))
    bad = np.zeros((1, 17))
    bad[0, 5] = np.nan
    with pytest.raises(GraspGroupError, match="NaN"):
        GraspGroup(bad)
    p = tmp_path / "bad.npy"
    np.save(p, np.zeros((2, 5)))
    with pytest.raises(GraspGroupError, match="bad.npy"):
        GraspGroup.from_npy(p)
    with pytest.raises(GraspGroupError, match="missing.npy"):
        GraspGroup.from_npy(tmp_path / "missing.npy")
    with pytest.raises(GraspGroupError, match="extras"):
        GraspGroup(np.zeros((2, 17)), {"x": np.zeros(3)})
    assert len(GraspGroup(np.zeros((0, 17)))) == 0
