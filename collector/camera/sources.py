"""Frame sources behind the pyrealsense2-shaped stub (:mod:`collector.camera.rs`).

A source yields :class:`CapturedFrame` objects one after another:

* :class:`SyntheticSource` — frame n renders ``make_scene(objects, seed + n)``;
* :class:`ReplaySource` — frame n is file n of a replay folder (wrapping round when
  ``repeat`` is true, else :class:`CameraError` at the end, like a finished playback).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from collector.camera.frame import CapturedFrame
from collector.camera.intrinsics import D415_DEPTH_SCALE, Intrinsics, d415_intrinsics
from collector.camera.replay import ReplayFolder
from collector.camera.synthetic import make_scene, render_scene

DEFAULT_OBJECT = "005_tomato_soup_can"


class CameraError(RuntimeError):
    """The camera cannot deliver frames (missing package/device, finished playback...)."""


class FrameSource:
    name = "source"
    intrinsics: Intrinsics
    depth_scale: float

    def next_frame(self) -> CapturedFrame:  # pragma: no cover - interface
        raise NotImplementedError


class SyntheticSource(FrameSource):
    name = "synthetic"

    def __init__(self, objects: str | Sequence[str] = DEFAULT_OBJECT, seed: int = 0,
                 noise: bool = True) -> None:
        self.objects = [objects] if isinstance(objects, str) else list(objects)
        self.seed = int(seed)
        self.noise = noise
        self.count = 0
        self.intrinsics = d415_intrinsics()
        self.depth_scale = D415_DEPTH_SCALE
        make_scene(self.objects, self.seed)  # validate names now

    def next_frame(self) -> CapturedFrame:
        spec = make_scene(self.objects, self.seed + self.count, noise=self.noise)
        self.count += 1
        return render_scene(spec, self.intrinsics)


class ReplaySource(FrameSource):
    name = "replay"

    def __init__(self, folder: str | os.PathLike[str], repeat: bool = True) -> None:
        self.replay = ReplayFolder(Path(folder))
        self.repeat = repeat
        self.count = 0
        self.intrinsics = self.replay.intrinsics
        self.depth_scale = self.replay.depth_scale

    def next_frame(self) -> CapturedFrame:
        if not self.repeat and self.count >= len(self.replay):
            raise CameraError(f"{self.replay.folder}: end of replay ({len(self.replay)} frames)")
        f = self.replay.frame(self.count)
        self.count += 1
        return f
