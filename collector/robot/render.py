"""Look at a trial: a PNG frame strip or an MP4 video, rendered off-screen by MuJoCo.

Rendering needs an OpenGL context: ``MUJOCO_GL=egl`` (set by :mod:`collector.robot`
before MuJoCo is imported; osmesa fails here). The view is a free camera looking at the
grasp point from 0.55 m, azimuth 135°, elevation −25°.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from collector.geometry import Pose
from collector.robot.lift import LiftResult, simulate_lift
from collector.scenespec import SceneSpec

WIDTH, HEIGHT = 320, 240


class _Recorder:
    def __init__(self, lookat: np.ndarray, width: int = WIDTH, height: int = HEIGHT):
        self.lookat = lookat
        self.size = (width, height)
        self.frames: list[tuple[float, str, np.ndarray]] = []
        self.renderer = None

    def __call__(self, m, d, t: float, phase: str) -> None:
        import mujoco

        if self.renderer is None:
            try:
                self.renderer = mujoco.Renderer(m, self.size[1], self.size[0])
            except Exception as exc:  # pragma: no cover - depends on the GL stack
                raise RuntimeError(
                    f"MuJoCo off-screen rendering failed ({exc}); set MUJOCO_GL=egl and make "
                    "sure libEGL is installed"
                ) from exc
            self.cam = mujoco.MjvCamera()
            self.cam.lookat[:] = self.lookat
            self.cam.distance = 0.55
            self.cam.azimuth = 135.0
            self.cam.elevation = -25.0
        self.renderer.update_scene(d, camera=self.cam)
        self.frames.append((t, phase, self.renderer.render().copy()))

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


def record_trial(
    spec: SceneSpec, pose_camera: Pose, gripper: str = "finray", seed: int = 0, fps: float = 20.0
) -> tuple[LiftResult, list[tuple[float, str, np.ndarray]]]:
    """Simulate the full protocol (no early stop) and keep RGB frames at ``fps``."""
    G = spec.T_base_camera @ pose_camera
    rec = _Recorder(np.asarray(G.xyz) + np.array([0, 0, 0.05]))
    try:
        res = simulate_lift(spec, pose_camera, gripper, seed, full=True, observer=rec,
                            observe_every=1.0 / fps)
    finally:
        rec.close()
    return res, rec.frames


def write_strip(frames: list[tuple[float, str, np.ndarray]], out: str | Path, n: int = 8) -> Path:
    """PNG strip of ``n`` frames at the phase boundaries (evenly spread), labelled t/phase."""
    from PIL import Image, ImageDraw

    if not frames:
        raise ValueError("frames: nothing was rendered")
    idx = np.linspace(0, len(frames) - 1, n).round().astype(int)
    h, w = frames[0][2].shape[:2]
    strip = Image.new("RGB", (w * len(idx), h))
    for k, i in enumerate(idx):
        t, phase, img = frames[i]
        tile = Image.fromarray(img)
        ImageDraw.Draw(tile).text((4, 4), f"{t:.2f}s {phase}", fill=(255, 255, 255))
        strip.paste(tile, (k * w, 0))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    strip.save(out)
    return out


def write_video(frames: list[tuple[float, str, np.ndarray]], out: str | Path, fps: float = 20.0) -> Path:
    """MP4 (mp4v) with OpenCV."""
    import cv2

    if not frames:
        raise ValueError("frames: nothing was rendered")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    h, w = frames[0][2].shape[:2]
    vw = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not vw.isOpened():
        raise RuntimeError(f"{out}: OpenCV could not open a video writer")
    for _t, _p, img in frames:
        vw.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    vw.release()
    return out
