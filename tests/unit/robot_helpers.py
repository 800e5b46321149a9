"""Shared helpers for the robot tests: top-down grasps on one object at the origin."""

from __future__ import annotations

import numpy as np

from collector.geometry import Pose, look_at
from collector.objects import get_object, resting_pose
from collector.scenespec import PlacedObject, SceneSpec

CAMERA = look_at([0.0, 0.0, 0.6], [0.0, 0.0, 0.0], up=(1.0, 0.0, 0.0))
# Top-down grasp frame in the base: x (approach) = −z, y (closing) = +y, z = +x.
R_TOP_DOWN = np.stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]], axis=1).astype(float)


def scene(name: str, x: float = 0.0, y: float = 0.0) -> SceneSpec:
    return SceneSpec(objects=(PlacedObject(name, resting_pose(name, x, y)),), T_base_camera=CAMERA)


def top_down(name: str, tip_depth: float, dy: float = 0.0) -> Pose:
    """Top-down grasp (camera frame) whose finger tips end ``tip_depth`` below the object's
    top (the TCP is 2 cm above the tips), shifted ``dy`` along the closing axis."""
    h = float(get_object(name).extents[2])
    return CAMERA.inverse() @ Pose.from_rt(R_TOP_DOWN, [0.0, dy, h - tip_depth + 0.02])
