"""The real RealSense camera through ``pyrealsense2`` (imported lazily).

:func:`capture_realsense` opens the first device, streams depth (z16) and colour (rgb8)
at 640×480 / 30 fps, lets auto-exposure settle for ``warmup`` frames, aligns colour to
depth with ``rs.align(rs.stream.depth)``, and returns one :class:`CapturedFrame` in the
depth stream's intrinsics. ``T_base_camera`` is not measured by the camera: pass the
hand–eye calibrated pose (default: :data:`~collector.camera.replay.DEFAULT_T_BASE_CAMERA`).
"""

from __future__ import annotations

import numpy as np

from collector.camera.frame import CapturedFrame
from collector.camera.intrinsics import Intrinsics
from collector.camera.replay import DEFAULT_T_BASE_CAMERA
from collector.camera.sources import CameraError
from collector.geometry import Pose

INSTALL_HINT = "pip install pyrealsense2 (or the softgrasp[test] extra)"


def import_pyrealsense2():
    """The real ``pyrealsense2`` module, or :class:`CameraError` saying how to install it."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise CameraError(f"camera=realsense needs the pyrealsense2 package ({INSTALL_HINT}): "
                          f"{exc}") from None
    return rs


def realsense_device_count() -> int:
    rs = import_pyrealsense2()
    return len(rs.context().query_devices())


def capture_realsense(
    T_base_camera: Pose | None = None, width: int = 640, height: int = 480, fps: int = 30,
    warmup: int = 5, timeout_ms: int = 5000,
) -> CapturedFrame:
    """One aligned depth + colour frame from the first connected RealSense."""
    rs = import_pyrealsense2()
    if len(rs.context().query_devices()) == 0:
        raise CameraError("camera=realsense: no RealSense device connected (check the USB 3 "
                          "cable and `rs-enumerate-devices`), or set SOFTGRASP_CAMERA=synthetic")
    return grab_frame(rs, None, T_base_camera, width, height, fps, warmup, timeout_ms,
                      source="realsense")


def grab_frame(
    rs, ctx=None, T_base_camera: Pose | None = None, width: int = 640, height: int = 480,
    fps: int = 30, warmup: int = 5, timeout_ms: int = 5000, source: str = "realsense",
) -> CapturedFrame:
    """The capture sequence, written once against the pyrealsense2 API: ``rs`` is the real
    module or :mod:`collector.camera.rs` (with ``ctx`` from
    :func:`collector.camera.make_context`) — the same code runs on both."""
    pipe = rs.pipeline(ctx) if ctx is not None else rs.pipeline()
    cfg = rs.config()
    cfg.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
    cfg.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
    try:
        profile = pipe.start(cfg)
    except RuntimeError as exc:
        raise CameraError(f"camera={source}: could not start streaming: {exc}") from None
    try:
        scale = profile.get_device().first_depth_sensor().get_depth_scale()
        intr = Intrinsics.from_rs(
            profile.get_stream(rs.stream.depth).as_video_stream_profile().get_intrinsics())
        align = rs.align(rs.stream.depth)
        frames = None
        for _ in range(max(1, warmup)):
            frames = pipe.wait_for_frames(timeout_ms)
        frames = align.process(frames)
        depth = np.array(np.asanyarray(frames.get_depth_frame().get_data()), dtype=np.uint16)
        cf = frames.get_color_frame()
        color = np.array(np.asanyarray(cf.get_data()), dtype=np.uint8) if cf else None
    except RuntimeError as exc:
        raise CameraError(f"camera={source}: no frames: {exc}") from None
    finally:
        pipe.stop()
    return CapturedFrame(depth=depth, color=color, intrinsics=intr, depth_scale=float(scale),
                         T_base_camera=T_base_camera or DEFAULT_T_BASE_CAMERA, scene_spec=None,
                         source=source)
