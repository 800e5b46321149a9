"""Cameras: a pyrealsense2-shaped API (:mod:`collector.camera.rs`) over three backends —
synthetic (open3d ray casting, D415-like noise), replay (PNG folders) and the real RealSense.

Most callers need only :func:`capture_frame` and :class:`CapturedFrame`; code written for
``pyrealsense2`` uses :mod:`collector.camera.rs` unchanged.
"""

from collector.camera import rs
from collector.camera.backends import (
    capture_frame,
    make_context,
    open_context,
    reset_replay_cursor,
    rs_module,
)
from collector.camera.frame import CapturedFrame, FrameError, validate_images
from collector.camera.intrinsics import (
    D415_DEPTH_SCALE,
    Intrinsics,
    IntrinsicsError,
    d415_intrinsics,
)
from collector.camera.replay import (
    DEFAULT_T_BASE_CAMERA,
    ReplayError,
    ReplayFolder,
    read_intrinsics,
    read_replay,
    write_replay,
)
from collector.camera.sources import CameraError, ReplaySource, SyntheticSource
from collector.camera.synthetic import SceneError, make_scene, render_scene, top_down_scene

__all__ = [
    "CameraError",
    "CapturedFrame",
    "D415_DEPTH_SCALE",
    "DEFAULT_T_BASE_CAMERA",
    "FrameError",
    "Intrinsics",
    "IntrinsicsError",
    "ReplayError",
    "ReplayFolder",
    "ReplaySource",
    "SceneError",
    "SyntheticSource",
    "capture_frame",
    "d415_intrinsics",
    "make_context",
    "make_scene",
    "open_context",
    "read_intrinsics",
    "read_replay",
    "render_scene",
    "reset_replay_cursor",
    "rs",
    "rs_module",
    "top_down_scene",
    "validate_images",
    "write_replay",
]
