"""Point clouds: deprojection, crop, voxels, normals, table removal, clustering."""

from __future__ import annotations

import numpy as np
import pytest

from collector.camera import Intrinsics, make_scene, render_scene, top_down_scene
from collector.geometry import look_at
from collector.objects import resting_pose
from collector.scene import (
    DEFAULT_LIMS,
    CloudError,
    PointCloud,
    cluster_labels,
    depth_to_points,
    fit_table_plane,
    frame_to_cloud,
    remove_table,
    segment_objects,
    table_plane_from_pose,
    voxel_downsample,
)

BOX = "box_60x40x120"


@pytest.fixture(scope="module")
def two_objects():
    return render_scene(make_scene(["005_tomato_soup_can", BOX], 3, noise=True))


def test_depth_to_points_matches_the_pinhole_formula():
    intr = Intrinsics(500.0, 400.0, 3.5, 2.0, 8, 6)
    depth = np.full((6, 8), 1000, dtype=np.uint16)
    depth[0, 0] = 0
    depth[5, 7] = 2000
    pts = depth_to_points(depth, intr, 0.001)
    assert pts.shape == (47, 3) and pts.dtype == np.float32
    org = depth_to_points(depth, intr, 0.001, organized=True)
    assert np.isnan(org[0, 0]).all()
    np.testing.assert_allclose(org[5, 7], [2 * (7 - 3.5) / 500, 2 * (5 - 2.0) / 400, 2.0], rtol=1e-6)
    np.testing.assert_allclose(org[2, 3], [(3 - 3.5) / 500, 0.0, 1.0], atol=1e-7)
    with pytest.raises(CloudError, match="depth"):
        depth_to_points(depth[:-1], intr, 0.001)


def test_distorted_rays_undo_librealsense_inverse_brown_conrady():
    intr = Intrinsics(600.0, 600.0, 320.0, 240.0, 640, 480, "inverse_brown_conrady",
                      (0.1, -0.05, 0.001, 0.0, 0.0))
    X, Y = intr.pixel_rays()
    x, y = (600 - 320.0) / 600, (400 - 240.0) / 600
    r2 = x * x + y * y
    f = 1 + 0.1 * r2 - 0.05 * r2 * r2
    assert X[400, 600] == pytest.approx(x * f + 2 * 0.001 * x * y, rel=1e-5)
    assert Y[400, 600] == pytest.approx(y * f + 0.001 * (r2 + 2 * y * y), rel=1e-5)


def test_crop_uses_anygrasp_lims_order_in_the_camera_frame(two_objects):
    full = frame_to_cloud(two_objects, lims=None, voxel=None, normals=False)
    assert len(full) == np.count_nonzero(two_objects.depth)
    wide = [-10.0, 10.0, -10.0, 10.0, 0.0, 10.0]
    for k in range(3):  # xmin/xmax, ymin/ymax, zmin/zmax restrict axis k only
        lo, hi = np.percentile(full.points[:, k], [20, 70])
        lims = list(wide)
        lims[2 * k], lims[2 * k + 1] = lo, hi
        c = frame_to_cloud(two_objects, lims=lims, voxel=None, normals=False)
        expected = (full.points[:, k] >= lo - 1e-6) & (full.points[:, k] <= hi + 1e-6)
        assert abs(len(c) - expected.sum()) <= 0.002 * len(full)
        assert c.points[:, k].min() >= lo - 1e-3 and c.points[:, k].max() <= hi + 1e-3
    with pytest.raises(CloudError, match="lims"):
        frame_to_cloud(two_objects, lims=(0.1, -0.1, 0, 1, 0, 1))


def test_voxel_downsample_one_point_per_cube_with_means():
    pts = np.array([[0.0001, 0.0001, 0.0001], [0.0009, 0.0009, 0.0009], [0.0031, 0, 0]],
                   dtype=np.float32)
    cols = np.array([[0, 0, 0], [1, 1, 1], [0.5, 0.5, 0.5]], dtype=np.float32)
    out, oc = voxel_downsample(pts, 0.001, cols, origin=(0, 0, 0))
    assert len(out) == 2
    np.testing.assert_allclose(out[0], [0.0005] * 3, atol=1e-7)
    np.testing.assert_allclose(oc[0], [0.5] * 3)


def test_frame_to_cloud_voxels_colours_normals(two_objects):
    c = frame_to_cloud(two_objects)
    assert c.points.dtype == np.float32 and c.points.shape[1] == 3
    assert c.colors.min() >= 0 and c.colors.max() <= 1
    assert 5_000 < len(c) < 60_000
    # at most one point per 3 mm cube
    keys = np.floor((c.points - np.array(DEFAULT_LIMS[::2])) / 0.003).astype(int)
    assert len(np.unique(keys, axis=0)) >= 0.97 * len(c)
    # normals: unit, facing the camera, table normals close to the true table normal
    np.testing.assert_allclose(np.linalg.norm(c.normals, axis=1), 1, atol=1e-4)
    assert (np.einsum("ij,ij->i", c.normals, -c.points) >= 0).all()
    plane = table_plane_from_pose(two_objects.T_base_camera)
    tab = c.labels == 0
    ang = np.degrees(np.arccos(np.clip(c.normals[tab] @ plane[:3], -1, 1)))
    assert np.median(ang) < 6 and np.percentile(ang, 90) < 15
    pca = frame_to_cloud(two_objects, normals="pca")
    ang_pca = np.degrees(np.arccos(np.clip(pca.normals[pca.labels == 0] @ plane[:3], -1, 1)))
    assert np.median(ang_pca) < 6


def test_box_top_normals_point_up_in_base_frame():
    pose = resting_pose(BOX, 0.0, 0.0, 0.3)
    f = render_scene(top_down_scene([(BOX, pose)], height=0.45, noise=True))
    c = frame_to_cloud(f).transformed(f.T_base_camera)
    top = (c.labels == 1) & (c.points[:, 2] > 0.118)
    assert top.sum() > 100
    assert np.median(c.normals[top, 2]) > 0.99


def test_remove_table_keeps_objects_and_drops_table(two_objects):
    c = frame_to_cloud(two_objects)
    r = remove_table(c)
    obj = c.labels > 0
    kept = ~r.table_mask
    assert kept[obj].mean() >= 0.95
    assert kept[~obj].mean() <= 0.02
    true = table_plane_from_pose(two_objects.T_base_camera)
    assert np.degrees(np.arccos(abs(r.plane[:3] @ true[:3]))) < 1.0
    assert abs(r.plane[3] - true[3]) < 0.003
    assert len(r.objects) + len(r.table) == len(c)
    # deterministic for a seed
    assert np.array_equal(remove_table(c, seed=0).table_mask, r.table_mask)


def test_segment_objects_separates_the_two_objects(two_objects):
    c = frame_to_cloud(two_objects)
    segs = segment_objects(c)
    assert len(segs) == 2
    assert len(segs[0]) >= len(segs[1])
    for s in segs:
        labs = np.bincount(s.labels, minlength=3)
        assert labs.max() / labs.sum() > 0.97  # each cluster is (almost) one object
    assert {int(np.argmax(np.bincount(s.labels))) for s in segs} == {1, 2}


def test_table_fit_needs_a_table():
    with pytest.raises(CloudError, match="at least 3"):
        fit_table_plane(np.zeros((2, 3), np.float32))
    wall = np.random.default_rng(0).uniform(-1, 1, (500, 3)).astype(np.float32)
    wall[:, 0] = 0.5  # a plane parallel to the optical axis is not a table
    with pytest.raises(CloudError, match="table"):
        fit_table_plane(wall)
    assert len(cluster_labels(PointCloud(np.zeros((0, 3), np.float32),
                                         np.zeros((0, 3), np.float32)))) == 0


def test_table_plane_from_pose_is_the_base_table():
    T = look_at((0.1, 0.0, 0.5), (0.0, 0.0, 0.0))
    plane = table_plane_from_pose(T)
    base_pts = np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.0]])
    cam_pts = T.inverse().transform_points(base_pts)
    np.testing.assert_allclose(cam_pts @ plane[:3] + plane[3], 0, atol=1e-9)
    assert plane[3] > 0


def test_cloud_options_without_voxels_or_normals(two_objects):
    f = two_objects
    raw = frame_to_cloud(f, lims=None, voxel=None, normals=False)
    assert raw.normals is None
    assert len(raw) > 5 * len(frame_to_cloud(f, normals=False))
    # uncropped, un-voxelised: the valid pixels in row-major order, colour = pixel / 255
    np.testing.assert_array_equal(raw.points, depth_to_points(f.depth, f.intrinsics,
                                                              f.depth_scale))
    idx = np.flatnonzero(f.depth.reshape(-1))
    np.testing.assert_allclose(raw.colors, f.color.reshape(-1, 3)[idx] / 255, atol=1e-6)
    with pytest.raises(CloudError, match="normals"):
        frame_to_cloud(f, normals="magic")


def test_normals_on_a_box_match_its_faces_including_the_sides():
    pose = resting_pose(BOX, 0.11, 0.05, 0.5)  # off-centre: two sides face the camera
    f = render_scene(top_down_scene([(BOX, pose)], height=0.45, noise=True))
    c = frame_to_cloud(f)
    sel = c.labels == 1
    T = f.T_base_camera
    p_obj = pose.inverse().transform_points(T.transform_points(c.points[sel]))
    n_obj = (c.normals[sel] @ T.rotation.T) @ pose.rotation
    half = np.array([0.03, 0.02, 0.06])
    q = (p_obj - [0, 0, 0.06]) / half
    face = np.argmax(np.abs(q), axis=1)
    true_n = np.zeros_like(p_obj)
    true_n[np.arange(len(face)), face] = np.sign(q[np.arange(len(face)), face])
    ang = np.degrees(np.arccos(np.clip(np.sum(n_obj * true_n, axis=1), -1, 1)))
    assert np.median(ang) < 5 and np.percentile(ang, 90) < 15
    edge = (np.abs(np.abs(q) - 1) * half < 0.004).sum(axis=1) >= 2  # ambiguous at edges
    assert (ang[~edge] > 30).mean() < 0.01
    side = face != 2
    assert side.sum() > 20 and np.median(ang[side]) < 10  # steep sides get PCA normals
