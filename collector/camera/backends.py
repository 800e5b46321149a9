"""Choosing a camera backend from :class:`app.config.Settings`-like objects.

``settings.camera``:

* ``"synthetic"`` (default) — :func:`~collector.camera.synthetic.make_scene` +
  :func:`~collector.camera.synthetic.render_scene`;
* ``"replay"`` — the folder ``settings.replay_dir``
  (see :mod:`collector.camera.replay`);
* ``"realsense"`` — the real camera (:mod:`collector.camera.realsense`).

Only the attributes ``camera`` and ``replay_dir`` are read (plus an optional
``camera_pose`` 7-vector, the hand–eye calibrated ``T_base_camera`` of a real camera), so
any object with them works; ``None`` means the defaults.
"""

from __future__ import annotations

import os
import random
import threading
from pathlib import Path
from typing import Any

from collector.camera import rs
from collector.camera.frame import CapturedFrame
from collector.camera.replay import ReplayFolder
from collector.camera.sources import (
    DEFAULT_OBJECT,
    CameraError,
    FrameSource,
    ReplaySource,
    SyntheticSource,
)
from collector.camera.synthetic import make_scene, render_scene
from collector.geometry import Pose

_replay_cursor: dict[str, int] = {}
_replay_lock = threading.Lock()


def _backend(settings: Any) -> str:
    name = getattr(settings, "camera", "synthetic") if settings is not None else "synthetic"
    if name not in ("synthetic", "replay", "realsense"):
        raise CameraError(f"camera: unknown backend {name!r} (synthetic, replay, realsense)")
    return name


def _replay_dir(settings: Any) -> Path:
    d = getattr(settings, "replay_dir", None)
    if not d:
        raise CameraError("camera=replay needs a folder: set SOFTGRASP_REPLAY_DIR")
    return Path(d)


def make_context(source: FrameSource) -> rs.context:
    """An ``rs.context`` whose pipelines stream from ``source``."""
    ctx = rs.context()
    ctx._source = source
    return ctx


def open_context(settings: Any = None, object_names: str | list[str] | None = None,
                 seed: int = 0) -> Any:
    """A context for the configured backend: the stub's for synthetic/replay, the real
    ``pyrealsense2.context()`` for realsense. Use it as ``rs.pipeline(ctx)`` of the same
    module (:func:`rs_module`)."""
    backend = _backend(settings)
    if backend == "synthetic":
        return make_context(SyntheticSource(object_names or DEFAULT_OBJECT, seed))
    if backend == "replay":
        return make_context(ReplaySource(_replay_dir(settings)))
    from collector.camera.realsense import import_pyrealsense2

    return import_pyrealsense2().context()


def rs_module(settings: Any = None):
    """The pyrealsense2-shaped module for the backend: the stub, or the real package."""
    if _backend(settings) == "realsense":
        from collector.camera.realsense import import_pyrealsense2

        return import_pyrealsense2()
    return rs


def capture_frame(settings: Any = None, object_name: str | None = None,
                  seed: int | None = None) -> CapturedFrame:
    """One frame from the configured camera.

    * synthetic: renders ``make_scene(object_name or "005_tomato_soup_can", seed)``;
      ``seed=None`` draws a fresh seed (recorded in ``frame.scene_spec.seed``).
    * replay: frame ``seed % count`` of the folder, or, with ``seed=None``, the next one
      (a per-folder cursor, wrapping round); ``object_name`` is recorded in ``frame.meta``.
    * realsense: one aligned depth + colour frame from the first device.
    """
    backend = _backend(settings)
    if backend == "synthetic":
        if seed is None:
            seed = random.SystemRandom().randrange(2**31)
        return render_scene(make_scene(object_name or DEFAULT_OBJECT, int(seed)))
    if backend == "replay":
        folder = ReplayFolder(_replay_dir(settings))
        key = str(folder.folder.resolve())
        with _replay_lock:
            if seed is None:
                index = _replay_cursor.get(key, 0)
                _replay_cursor[key] = index + 1
            else:
                index = int(seed)
        f = folder.frame(index % len(folder))
        if object_name:
            f.meta["object"] = object_name
        return f
    from collector.camera.realsense import capture_realsense

    pose = getattr(settings, "camera_pose", None)
    T = Pose.from_array7(pose, "camera_pose") if pose is not None else None
    return capture_realsense(T)


def reset_replay_cursor(folder: str | os.PathLike[str] | None = None) -> None:
    """Restart replay at frame 0 (one folder, or all)."""
    with _replay_lock:
        if folder is None:
            _replay_cursor.clear()
        else:
            _replay_cursor.pop(str(Path(folder).resolve()), None)
