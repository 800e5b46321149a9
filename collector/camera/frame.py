"""``CapturedFrame``: one depth (+ colour) capture with everything needed to reuse it.

* ``depth``: uint16 (H, W), metres = value × ``depth_scale``; 0 = invalid (DESIGN §3).
* ``color``: uint8 (H, W, 3) **RGB**, registered to the depth image (same intrinsics,
  as after ``rs.align(rs.stream.depth)``), or ``None``.
* ``T_base_camera``: OpenCV camera pose in the base frame (z up, table at z = 0).
* ``scene_spec``: the synthetic scene that produced the frame (re-render/simulate), or None.
* ``labels``: optional uint8 (H, W) instance mask of synthetic renders: 0 = table or
  nothing, k + 1 = ``scene_spec.objects[k]``.
* ``source``: "synthetic" | "replay" | "realsense".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collector.camera.intrinsics import Intrinsics
from collector.geometry import Pose
from collector.scenespec import SceneSpec

SOURCES: tuple[str, ...] = ("synthetic", "replay", "realsense")


class FrameError(ValueError):
    """A frame whose arrays do not match the contract; ``field`` names the bad part."""

    def __init__(self, message: str, field: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True, eq=False)
class CapturedFrame:
    depth: np.ndarray
    color: np.ndarray | None
    intrinsics: Intrinsics
    depth_scale: float
    T_base_camera: Pose
    scene_spec: SceneSpec | None = None
    source: str = "synthetic"
    labels: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        validate_images(self.depth, self.color, self.intrinsics, self.labels)
        if not (isinstance(self.depth_scale, (int, float)) and 0 < float(self.depth_scale) < 1):
            raise FrameError(f"must be in (0, 1) metres per unit, got {self.depth_scale!r}",
                             "depth_scale")
        object.__setattr__(self, "depth_scale", float(self.depth_scale))
        if self.source not in SOURCES:
            raise FrameError(f"must be one of {SOURCES}, got {self.source!r}", "source")

    @property
    def height(self) -> int:
        return int(self.depth.shape[0])

    @property
    def width(self) -> int:
        return int(self.depth.shape[1])

    def depth_m(self) -> np.ndarray:
        """Depth in metres as float32, NaN where invalid."""
        z = self.depth.astype(np.float32) * np.float32(self.depth_scale)
        z[self.depth == 0] = np.nan
        return z

    def valid_fraction(self) -> float:
        return float(np.count_nonzero(self.depth)) / self.depth.size

    def object_pixel_count(self) -> int | None:
        """Pixels showing an object (from ``labels``), or None when there are no labels."""
        if self.labels is None:
            return None
        return int(np.count_nonzero((self.labels > 0) & (self.depth > 0)))


def validate_images(
    depth: Any, color: Any, intrinsics: Intrinsics, labels: Any = None, where: str = ""
) -> None:
    """Raise :class:`FrameError` unless depth is uint16 (H, W) matching ``intrinsics``, not
    all zero, colour uint8 (H, W, 3) of the same size, labels uint8 (H, W). ``where``
    prefixes field names (e.g. a file name)."""
    p = f"{where}: " if where else ""
    if not isinstance(depth, np.ndarray) or depth.dtype != np.uint16 or depth.ndim != 2:
        desc = (f"{depth.dtype} {depth.shape}" if isinstance(depth, np.ndarray)
                else type(depth).__name__)
        raise FrameError(f"{p}must be a uint16 (H, W) image, got {desc}", "depth")
    if depth.shape != intrinsics.shape:
        raise FrameError(
            f"{p}size {depth.shape[1]}×{depth.shape[0]} does not match intrinsics "
            f"{intrinsics.width}×{intrinsics.height}", "depth")
    if not np.any(depth):
        raise FrameError(f"{p}all pixels are 0 (no valid depth)", "depth")
    if color is not None:
        if not isinstance(color, np.ndarray) or color.dtype != np.uint8 or color.ndim != 3 \
                or color.shape[2] != 3:
            desc = (f"{color.dtype} {color.shape}" if isinstance(color, np.ndarray)
                    else type(color).__name__)
            raise FrameError(f"{p}must be a uint8 (H, W, 3) RGB image, got {desc}", "color")
        if color.shape[:2] != depth.shape:
            raise FrameError(
                f"{p}size {color.shape[1]}×{color.shape[0]} does not match depth "
                f"{depth.shape[1]}×{depth.shape[0]}", "color")
    if labels is not None and (not isinstance(labels, np.ndarray) or labels.dtype != np.uint8
                               or labels.shape != depth.shape):
        raise FrameError(f"{p}must be uint8 with the depth image's shape", "labels")
