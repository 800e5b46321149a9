"""The pyrealsense2-shaped stub, used the way RealSense sample code uses the real one."""

from __future__ import annotations

import numpy as np
import pytest

from collector.camera import (
    CameraError,
    SyntheticSource,
    capture_frame,
    make_context,
    make_scene,
    render_scene,
    rs,
    write_replay,
)
from collector.camera.backends import open_context, rs_module


def _stream(pipe, cfg=None):
    cfg = cfg or rs.config()
    cfg.enable_stream(rs.stream.depth, 640, 480, rs.format.z16, 30)
    cfg.enable_stream(rs.stream.color, 640, 480, rs.format.rgb8, 30)
    return pipe.start(cfg)


def test_realsense_sample_code_runs_against_the_synthetic_backend():
    pipe = rs.pipeline(make_context(SyntheticSource("box_60x40x120", seed=7)))
    profile = _stream(pipe)
    scale = profile.get_device().first_depth_sensor().get_depth_scale()
    intr = profile.get_stream(rs.stream.depth).as_video_stream_profile().get_intrinsics()
    assert scale == pytest.approx(0.001)
    assert (intr.width, intr.height) == (640, 480) and intr.fx == pytest.approx(615)
    assert intr.model == rs.distortion.brown_conrady and len(intr.coeffs) == 5
    frames = rs.align(rs.stream.color).process(pipe.wait_for_frames())
    depth_frame = frames.get_depth_frame()
    color_frame = frames.get_color_frame()
    depth = np.asanyarray(depth_frame.get_data())
    color = np.asanyarray(color_frame.get_data())
    assert depth.dtype == np.uint16 and depth.shape == (480, 640)
    assert color.dtype == np.uint8 and color.shape == (480, 640, 3)
    assert depth_frame.get_width() == 640 and depth_frame.get_height() == 480
    v, u = np.argwhere(depth > 0)[100]
    assert depth_frame.get_distance(int(u), int(v)) == pytest.approx(depth[v, u] * scale)
    # the frames are the render of the seeded scene
    expected = render_scene(make_scene("box_60x40x120", 7))
    assert np.array_equal(depth, expected.depth) and np.array_equal(color, expected.color)
    # next frame: next seed
    d2 = np.asanyarray(pipe.wait_for_frames().get_depth_frame().get_data())
    assert np.array_equal(d2, render_scene(make_scene("box_60x40x120", 8)).depth)
    assert not depth.flags.writeable  # a view of the frame, not to be written through
    pipe.stop()


def test_pipeline_state_errors_and_formats():
    pipe = rs.pipeline(make_context(SyntheticSource("sphere_r35", seed=1)))
    with pytest.raises(RuntimeError):
        pipe.wait_for_frames()
    cfg = rs.config()
    cfg.enable_stream(rs.stream.depth, rs.format.z16, 30)
    cfg.enable_stream(rs.stream.color, 640, 480, rs.format.bgr8, 30)
    pipe.start(cfg)
    with pytest.raises(RuntimeError, match="already started"):
        pipe.start(cfg)
    fs = pipe.wait_for_frames()
    assert fs.size() == 2 and len(fs) == 2
    bgr = np.asanyarray(fs.get_color_frame().get_data())
    rgb = render_scene(make_scene("sphere_r35", 1)).color
    assert np.array_equal(bgr, rgb[..., ::-1])
    ok, fs2 = pipe.try_wait_for_frames()
    assert ok and fs2.get_frame_number() == fs.get_frame_number() + 1
    pipe.stop()
    with pytest.raises(RuntimeError):
        rs.config().enable_stream(rs.stream.depth, rs.format.rgb8, 30)
    bad = rs.config()
    bad.enable_stream(rs.stream.depth, 1280, 720, rs.format.z16, 30)
    with pytest.raises(RuntimeError, match="1280x720"):
        rs.pipeline(make_context(SyntheticSource("sphere_r35"))).start(bad)


def test_enable_device_from_file_replays_a_folder(tmp_path):
    frames = [capture_frame(None, "cylinder_r30_h120", s) for s in (1, 2)]
    write_replay(tmp_path / "rec", frames)
    cfg = rs.config()
    cfg.enable_device_from_file(str(tmp_path / "rec"), repeat_playback=False)
    pipe = rs.pipeline()
    profile = pipe.start(cfg)
    assert profile.get_device().first_depth_sensor().get_depth_scale() == pytest.approx(0.001)
    got = [np.asanyarray(pipe.wait_for_frames().get_depth_frame().get_data()) for _ in range(2)]
    assert all(np.array_equal(g, f.depth) for g, f in zip(got, frames, strict=True))
    with pytest.raises(RuntimeError, match="end of replay"):
        pipe.wait_for_frames()
    pipe.stop()


def test_backend_selection_from_settings(tmp_path):
    from app.config import load_settings

    assert rs_module(load_settings(camera="synthetic")) is rs
    s = load_settings(camera="replay", replay_dir=None)
    with pytest.raises(CameraError, match="SOFTGRASP_REPLAY_DIR"):
        capture_frame(s)
    with pytest.raises(CameraError, match="SOFTGRASP_REPLAY_DIR"):
        open_context(s)
    f = capture_frame(load_settings(camera="synthetic"), "sphere_r25", 3)
    assert f.scene_spec.seed == 3 and f.scene_spec.objects[0].name == "sphere_r25"
    assert capture_frame(None, "sphere_r25", None).scene_spec.seed >= 0


def test_the_realsense_capture_code_runs_unchanged_on_the_stub():
    from collector.camera.realsense import grab_frame

    f = grab_frame(rs, make_context(SyntheticSource("box_60x40x120", seed=20)), warmup=2,
                   source="synthetic")
    expected = render_scene(make_scene("box_60x40x120", 21))  # the second (warm-up) frame
    assert np.array_equal(f.depth, expected.depth) and np.array_equal(f.color, expected.color)
    assert f.intrinsics == expected.intrinsics and f.depth_scale == expected.depth_scale
