"""Drawing one client's 3D scene: cloud, proposals, the adjustable Fin-ray gripper, preview.

Scene tree (all client-scoped, so tabs never share a gizmo)::

    /capture                      frame at T_base_camera (the viewer's world is the base
                                  frame, z up); everything below is in the camera frame
    /capture/cloud                coloured point cloud, float32 precision
    /capture/proposals/p<rank>    rigid gripper meshes, magenta (selected bright)
    /capture/rigid                frame at the selected rigid pose G_r
    /capture/rigid/grasp          transform gizmo = the nudge N (local axes = grasp frame)
    /capture/rigid/grasp/finray   Fin-ray gripper mesh, green (moves with the gizmo)
    /capture/preview              CFM prediction, cyan;  /capture/flow: the ODE path
    /capture/anim/finray          execution animation (pre-grasp → grasp → lift → hold)
"""

from __future__ import annotations

import contextlib
import functools
import threading
import time
from typing import Any

import numpy as np

from app.operator.offsets import Offsets, local_wxyz
from collector.geometry import Pose, quat_slerp

MAGENTA = (230, 40, 210)
GREEN = (40, 200, 80)
CYAN = (0, 220, 240)
ORANGE = (255, 150, 40)
FAINT, BRIGHT = 0.18, 0.95
POINT_SIZE = 0.0025


@functools.lru_cache(maxsize=32)
def _rigid_mesh(width_mm: int) -> tuple[np.ndarray, np.ndarray]:
    from collector.grasping.grippers import MAX_WIDTH, rigid_gripper_mesh

    width = min(max(width_mm / 1000.0, 0.0), MAX_WIDTH)
    m = rigid_gripper_mesh(width=width, hand=False)
    return np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32)


@functools.lru_cache(maxsize=1)
def _finray_mesh() -> tuple[np.ndarray, np.ndarray]:
    from collector.grasping.grippers import finray_gripper_mesh

    m = finray_gripper_mesh()
    return np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32)


def _wxyz_xyz(pose: Pose) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return tuple(map(float, pose.wxyz)), tuple(map(float, pose.xyz))


class SceneView:
    """The 3D part of one client's page; every method is cheap and idempotent."""

    def __init__(self, client: Any) -> None:
        self.client = client
        self.scene = client.scene
        self.proposal_handles: list[Any] = []
        self.gizmo: Any = None
        self.rigid_frame: Any = None
        self.finray: Any = None
        self.preview_mesh: Any = None
        self.flow: Any = None
        self._highlight: int | None = None
        self._anim_stop = threading.Event()

    # ---------------------------------------------------------------- capture
    def show_capture(self, T_base_camera: Pose, points: np.ndarray, colors: np.ndarray,
                     proposals: list[Any], on_click=None, on_gizmo=None) -> None:
        """Cloud + all proposals (faint) + the (hidden) gizmo, Fin-ray and preview meshes.

        Everything that a selection changes is created here once per capture, so that a
        selection only sends poses and opacities (no mesh buffers).
        """
        self.clear()
        q, t = _wxyz_xyz(T_base_camera)
        self.scene.add_frame("/capture", show_axes=False, wxyz=q, position=t)
        self.scene.add_point_cloud(
            "/capture/cloud", np.asarray(points, np.float32), np.asarray(colors),
            point_size=POINT_SIZE, precision="float32", point_shape="circle")
        self.proposal_handles = []
        for p in proposals:
            verts, faces = _rigid_mesh(int(round(p.width * 1000)))
            q, t = _wxyz_xyz(Pose.from_array7(p.pose))
            h = self.scene.add_mesh_simple(
                f"/capture/proposals/p{p.rank}", verts, faces, color=MAGENTA,
                opacity=FAINT, wxyz=q, position=t, cast_shadow=False, receive_shadow=False)
            if on_click is not None:
                h.on_click(functools.partial(on_click, p.rank))
            self.proposal_handles.append(h)
        self.rigid_frame = self.scene.add_frame("/capture/rigid", show_axes=False, visible=False)
        self.gizmo = self.scene.add_transform_controls(
            "/capture/rigid/grasp", scale=0.09, line_width=2.0, depth_test=False)
        if on_gizmo is not None:
            self.gizmo.on_update(on_gizmo)
        verts, faces = _finray_mesh()
        self.finray = self.scene.add_mesh_simple(
            "/capture/rigid/grasp/finray", verts, faces, color=GREEN, opacity=0.6,
            cast_shadow=False, receive_shadow=False)
        self.preview_mesh = self.scene.add_mesh_simple(
            "/capture/preview", verts, faces, color=CYAN, opacity=0.5, visible=False,
            cast_shadow=False, receive_shadow=False)

    def look_at_capture(self, T_base_camera: Pose, points: np.ndarray,
                        distance: float = 0.45) -> None:
        """Look at the cloud's centre from 45° above, on the real camera's side."""
        if len(points) == 0:
            return
        target = T_base_camera.transform_points(np.asarray(points, float)).mean(axis=0)
        v = T_base_camera.xyz - target
        h = np.array([v[0], v[1], 0.0])
        h = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-6 else np.array([1.0, 0.0, 0.0])
        eye = target + distance * (0.7071 * h + np.array([0.0, 0.0, 0.7071]))
        cam = self.client.camera
        with self.client.atomic():
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position = tuple(map(float, eye))
            cam.look_at = tuple(map(float, target))

    def clear(self) -> None:
        self.stop_animation()
        self.gizmo = self.rigid_frame = self.finray = self.preview_mesh = self.flow = None
        self.proposal_handles = []
        self._highlight = None
        with contextlib.suppress(Exception):  # a disconnected client
            self.scene.reset()

    # ---------------------------------------------------------------- selection
    def show_selection(self, index: int, rigid: Pose, offsets: Offsets) -> None:
        """Highlight proposal ``index``; move the rigid frame to G_r and the gizmo to N."""
        if self.rigid_frame is None:
            return
        with self.client.atomic():
            if self._highlight is not None and self._highlight < len(self.proposal_handles):
                self.proposal_handles[self._highlight].opacity = FAINT
            if index < len(self.proposal_handles):
                self.proposal_handles[index].opacity = BRIGHT
            self._highlight = index
            q, t = _wxyz_xyz(rigid)
            self.rigid_frame.wxyz = q
            self.rigid_frame.position = t
            self.set_gizmo(offsets)
            self.rigid_frame.visible = True

    def set_gizmo(self, offsets: Offsets) -> None:
        """Move the gizmo to the nudge (does not fire the gizmo's on_update)."""
        if self.gizmo is None:
            return
        self.gizmo.wxyz = tuple(map(float, local_wxyz(offsets)))
        self.gizmo.position = (offsets.depth, offsets.lateral, offsets.height)

    def set_adjustable(self, on: bool) -> None:
        """Show or hide the gizmo and the green gripper (hidden in blind A/B mode)."""
        if self.gizmo is not None:
            self.gizmo.visible = on
            self.finray.visible = on

    # ---------------------------------------------------------------- preview
    def show_preview(self, pose: Pose | None, trajectory: np.ndarray | None) -> None:
        """Cyan gripper at the CFM pose and its flow path (ODE positions); None hides."""
        if self.preview_mesh is None:
            return
        if self.flow is not None:
            self.flow.remove()
            self.flow = None
        if pose is None:
            self.preview_mesh.visible = False
            return
        q, t = _wxyz_xyz(pose)
        with self.client.atomic():
            self.preview_mesh.wxyz = q
            self.preview_mesh.position = t
            self.preview_mesh.visible = True
        if trajectory is not None and len(trajectory) >= 2:
            pts = np.asarray(trajectory, np.float32)[:, 4:7]
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            self.flow = self.scene.add_line_segments("/capture/flow", segs, CYAN,
                                                     thickness=0.002)

    # ---------------------------------------------------------------- execution
    def animate(self, waypoints: list[tuple[float, str, list[float]]], fps: float = 30.0,
                speed: float = 2.0) -> None:
        """Move an orange Fin-ray through the waypoints (camera frame) in a thread."""
        self.stop_animation()
        if not waypoints:
            return
        verts, faces = _finray_mesh()
        q, t = _wxyz_xyz(Pose.from_array7(waypoints[0][2]))
        mesh = self.scene.add_mesh_simple("/capture/anim/finray", verts, faces, color=ORANGE,
                                          opacity=0.9, wxyz=q, position=t, cast_shadow=False,
                                          receive_shadow=False)
        stop = self._anim_stop = threading.Event()

        def run() -> None:
            poses = [np.asarray(p, float) for _, _, p in waypoints]
            times = [float(tt) for tt, _, _ in waypoints]
            for k in range(len(poses) - 1):
                steps = max(2, int((times[k + 1] - times[k]) / speed * fps))
                for s in range(1, steps + 1):
                    if stop.is_set():
                        return
                    a = s / steps
                    wq = quat_slerp(poses[k][:4], poses[k + 1][:4], a)
                    xyz = (1 - a) * poses[k][4:] + a * poses[k + 1][4:]
                    try:
                        with self.client.atomic():
                            mesh.wxyz = tuple(map(float, wq))
                            mesh.position = tuple(map(float, xyz))
                    except Exception:  # client went away
                        return
                    time.sleep(1.0 / fps)

        threading.Thread(target=run, name="operator-anim", daemon=True).start()

    def stop_animation(self) -> None:
        self._anim_stop.set()
