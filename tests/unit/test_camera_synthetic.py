"""Synthetic camera: scene sampling, noise-free geometry, the D415-like noise model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from collector.camera import (
    CapturedFrame,
    FrameError,
    Intrinsics,
    IntrinsicsError,
    d415_intrinsics,
    make_scene,
    render_scene,
    top_down_scene,
)
from collector.camera.synthetic import NOISE_K, NOISE_SIGMA0
from collector.objects import UnknownObjectError, footprint_radius, resting_pose
from collector.scene import depth_to_points
from collector.scenespec import SceneSpec

BOX = "box_60x40x120"


def test_intrinsics_round_trip_and_validation():
    i = d415_intrinsics()
    assert (i.width, i.height) == (640, 480)
    assert i.fx == pytest.approx(615) and abs(i.ppx - 320) < 5 and abs(i.ppy - 240) < 5
    assert Intrinsics.from_dict(i.to_dict()) == i
    d = i.to_dict()
    del d["fy"]
    with pytest.raises(IntrinsicsError, match="fy") as ei:
        Intrinsics.from_dict(d)
    assert ei.value.field == "fy"
    with pytest.raises(IntrinsicsError, match="width"):
        Intrinsics.from_dict(i.to_dict() | {"width": -3})
    with pytest.raises(IntrinsicsError, match="model"):
        Intrinsics.from_dict(i.to_dict() | {"model": "fisheye"})


def test_make_scene_is_reproducible_and_within_the_brief():
    names = ["005_tomato_soup_can", BOX, "sphere_r35"]
    a, b = make_scene(names, 11), make_scene(names, 11)
    assert a.to_dict() == b.to_dict()
    assert make_scene(names, 12).to_dict() != a.to_dict()
    assert SceneSpec.from_dict(a.to_dict()).to_dict() == a.to_dict()
    for seed in range(8):
        s = make_scene(names, seed)
        cam = s.T_base_camera
        assert 0.35 - 1e-9 <= cam.xyz[2] <= 0.60 + 1e-9
        # optical axis (camera z) points down, tilt at most 8°
        assert math.degrees(math.acos(-cam.rotation[2, 2])) <= 8.0 + 1e-6
        centres = [o.pose.transform_points([[0, 0, 0]])[0] for o in s.objects]
        xy = []
        for o in s.objects:
            assert abs(o.pose.xyz[2]) < 0.05  # on the table
        # non-overlapping footprints: distance between bbox centres ≥ r1 + r2
        for o, name in zip(s.objects, names, strict=True):
            lo = np.asarray(o.pose.transform_points(_mesh_vertices(name)).min(axis=0))
            hi = np.asarray(o.pose.transform_points(_mesh_vertices(name)).max(axis=0))
            xy.append(((lo[:2] + hi[:2]) / 2, footprint_radius(name)))
            assert lo[2] == pytest.approx(0.0, abs=1e-9)
        for i in range(len(xy)):
            for j in range(i + 1, len(xy)):
                assert np.linalg.norm(xy[i][0] - xy[j][0]) >= xy[i][1] + xy[j][1]
        assert len(centres) == 3


def _mesh_vertices(name):
    from collector.objects import get_object

    return get_object(name).mesh().vertices


def test_unknown_object_in_scene_is_rejected():
    with pytest.raises(UnknownObjectError, match="no_such_thing"):
        make_scene(["no_such_thing"], 0)


def _box_distance(p_obj: np.ndarray, ext) -> np.ndarray:
    """Unsigned distance of points (object frame, origin at the bottom centre) to the box
    surface [−ex/2, ex/2] × [−ey/2, ey/2] × [0, ez]."""
    c = np.array([0.0, 0.0, ext[2] / 2])
    h = np.array(ext) / 2
    q = np.abs(p_obj - c) - h
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(q.max(axis=1), 0)
    return np.abs(outside + inside)


def test_noise_free_render_of_a_known_box_deprojects_onto_its_surface():
    pose = resting_pose(BOX, 0.02, -0.01, 0.4)
    spec = top_down_scene([(BOX, pose)], height=0.45)
    f = render_scene(spec)
    assert isinstance(f, CapturedFrame) and f.depth.dtype == np.uint16
    assert f.scene_spec is spec and f.source == "synthetic"
    box_px = (f.labels == 1) & (f.depth > 0)
    assert box_px.sum() > 5000
    pts = depth_to_points(f.depth, f.intrinsics, f.depth_scale, organized=True)[box_px]
    p_base = f.T_base_camera.transform_points(pts)
    p_obj = pose.inverse().transform_points(p_base)
    d = _box_distance(p_obj, (0.06, 0.04, 0.12))
    assert d.max() < 0.002, d.max()
    # the top face is at 12 cm, the table at 0
    table_px = (f.labels == 0) & (f.depth > 0)
    tb = f.T_base_camera.transform_points(
        depth_to_points(f.depth, f.intrinsics, f.depth_scale, organized=True)[table_px])
    assert np.abs(tb[:, 2]).max() < 0.002
    assert np.isclose(np.percentile(p_base[:, 2], 90), 0.12, atol=0.002)


def test_noise_model_depends_on_distance_and_is_seeded():
    clean = render_scene(make_scene(BOX, 5, noise=False))
    noisy = render_scene(make_scene(BOX, 5, noise=True))
    again = render_scene(make_scene(BOX, 5, noise=True))
    other = render_scene(SceneSpec.from_dict(make_scene(BOX, 5).to_dict() | {"seed": 6}))
    assert np.array_equal(noisy.depth, again.depth) and np.array_equal(noisy.color, again.color)
    assert not np.array_equal(noisy.depth, other.depth)
    assert clean.valid_fraction() > noisy.valid_fraction()  # edges + dropouts
    both = (clean.depth > 0) & (noisy.depth > 0) & (clean.labels == 0)
    diff = (noisy.depth[both].astype(float) - clean.depth[both]) * 1e-3
    z = clean.depth[both] * 1e-3
    expected = NOISE_SIGMA0 + NOISE_K * np.mean(z) ** 2
    # std of noise + two 1 mm quantisations (variance 2/12 mm²)
    measured = math.sqrt(max(np.var(diff) - 2 * (1e-3) ** 2 / 12, 0))
    assert 0.6 * expected < measured < 1.6 * expected
    # invalid pixels at the box outline (depth discontinuity) but not on flat table
    lab = clean.labels
    edge = np.zeros_like(lab, dtype=bool)
    edge[:, 1:] |= lab[:, 1:] != lab[:, :-1]
    edge[1:] |= lab[1:] != lab[:-1]
    assert (noisy.depth[edge] == 0).mean() > 0.5
    flat = ~edge & (clean.depth > 0)
    assert 0.0005 < (noisy.depth[flat] == 0).mean() < 0.01  # random dropouts ≈ 0.2 %


def test_colour_is_rgb_registered_and_per_object():
    f = render_scene(make_scene([BOX, "sphere_r35"], 2, noise=False))
    assert f.color.shape == (480, 640, 3) and f.color.dtype == np.uint8
    m1 = f.color[f.labels == 1].mean(axis=0)
    m2 = f.color[f.labels == 2].mean(axis=0)
    mt = f.color[f.labels == 0].mean(axis=0)
    assert np.linalg.norm(m1 - m2) > 30 and np.linalg.norm(m1 - mt) > 30


def test_captured_frame_rejects_bad_arrays():
    f = render_scene(make_scene(BOX, 1, noise=False))
    with pytest.raises(FrameError, match="uint16"):
        CapturedFrame(f.depth.astype(np.float32), None, f.intrinsics, 0.001, f.T_base_camera)
    with pytest.raises(FrameError, match="all pixels are 0"):
        CapturedFrame(np.zeros_like(f.depth), None, f.intrinsics, 0.001, f.T_base_camera)
    with pytest.raises(FrameError, match="does not match depth"):
        CapturedFrame(f.depth, f.color[:-1], f.intrinsics, 0.001, f.T_base_camera)
    with pytest.raises(FrameError, match="depth_scale"):
        CapturedFrame(f.depth, None, f.intrinsics, 0.0, f.T_base_camera)


def test_every_object_of_a_scene_is_seen_whole_inside_the_default_workspace():
    from collector.scene import frame_to_cloud

    names = ["005_tomato_soup_can", BOX, "013_apple"]
    for seed in (0, 2):
        f = render_scene(make_scene(names, seed))
        seen = np.bincount(f.labels[f.depth > 0], minlength=4)[1:]
        assert (seen > 2000).all(), seen
        cropped = np.bincount(frame_to_cloud(f, voxel=None, normals=False).labels,
                              minlength=4)[1:]
        assert (cropped >= 0.99 * seen).all()


def test_intrinsics_scale_with_resolution():
    i = d415_intrinsics().scaled(1280, 960)
    assert i.fx == pytest.approx(1230) and i.width == 1280
    assert i.ppx == pytest.approx((320.3 + 0.5) * 2 - 0.5)
