"""The simulated lift trial: the paper's protocol in MuJoCo.

Protocol (durations in :mod:`collector.robot.params`), hand targets in the base frame,
G = T_base_camera @ pose_camera (the grasp pose, grasp frame = hand frame):

1. settle   — hand waits at the pre-grasp G·(−0.15 m along x), fingers open;
2. approach — straight line to G (smoothstep profile);
3. close    — finger sliders driven fully closed (force-limited: the squeeze is set by the
              actuator force limit and, on the Fin-ray, by the finger's compliance);
4. lift     — straight up 15 cm in the base frame;
5. hold     — 5 s;
6. place    — back down to G, then open.

Measured on the *target* object — the scene object whose centre is nearest to the TCP
at G. Success (thresholds in params): at the end of the hold the object's centre has
risen ≥ ``SUCCESS_MIN_LIFT`` above its settled height, it moved ≤ ``SUCCESS_MAX_SLIP``
and rotated ≤ ``SUCCESS_MAX_ROT_SLIP`` in the hand frame during the hold.

Deterministic: the seed only jitters the objects' initial x/y/yaw
(``NOISE_POS``/``NOISE_YAW``); MuJoCo itself is deterministic. With ``full=False``
(default) a trial that has already failed stops early (object not lifted at the end of the
lift, or slip already past threshold during the hold); place-back is simulated only for
successes or with ``full=True``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from collector.geometry import Pose, geodesic_angle, matrix_to_quat, quat_from_axis_angle, quat_mul
from collector.robot import params as P
from collector.robot.mjcf import GRIPPERS, SimObject, build_mjcf, sim_object
from collector.scenespec import SceneSpec

Observer = Callable[[mujoco.MjModel, mujoco.MjData, float, str], None]


@dataclass
class LiftResult:
    """Outcome of one simulated lift. ``waypoints``: (t, label, T_camera_hand 7)."""

    success: bool
    gripper: str
    seed: int
    measurements: dict[str, Any]
    waypoints: list[tuple[float, str, list[float]]] = field(default_factory=list)

    @property
    def outcome(self) -> str:
        return "success" if self.success else "failure"

    def to_dict(self) -> dict[str, Any]:
        return {
            "outcome": self.outcome,
            "success": self.success,
            "gripper": self.gripper,
            "seed": self.seed,
            "measurements": dict(self.measurements),
            "waypoints": [[t, label, list(p)] for t, label, p in self.waypoints],
        }


def _smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3 - 2 * s)


def scene_objects(spec: SceneSpec, seed: int) -> list[SimObject]:
    """SimObjects of a scene from the object library, poses jittered by ``seed``."""
    from collector.objects import get_object

    rng = np.random.default_rng(seed)
    out = []
    for po in spec.objects:
        ob = get_object(po.name)
        dx, dy = rng.normal(0.0, P.NOISE_POS, 2)
        dyaw = rng.normal(0.0, P.NOISE_YAW)
        q = quat_mul(quat_from_axis_angle([0, 0, 1], dyaw), po.pose.wxyz)
        pose = Pose(q, po.pose.xyz + np.array([dx, dy, 0.0]))
        out.append(
            sim_object(
                po.name,
                ob.mesh(),
                float(ob.mass),
                pose,
                category=getattr(ob, "category", None),
                friction=getattr(ob, "friction", None),
            )
        )
    return out


class _Trial:
    def __init__(self, objects: list[SimObject], gripper: str, grasp_base: Pose, table_size,
                 tip_depth: float):
        self.G = grasp_base
        self.pre = grasp_base.pregrasp(P.PREGRASP_DISTANCE)
        xml = build_mjcf(objects, gripper, self.pre, table_size, tip_depth)
        self.m = mujoco.MjModel.from_xml_string(xml)
        self.d = mujoco.MjData(self.m)
        m = self.m
        self.hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hand")
        self.mocap = m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "target")]
        self.grip_geoms = {g for g in range(m.ngeom) if m.geom_contype[g] == 2}
        self.obj_bodies = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"obj{k}") for k in range(len(objects))
        ]
        self.hinges = [
            m.jnt_qposadr[j] for j in range(m.njnt)
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        ]
        mujoco.mj_forward(m, self.d)
        # target = object whose (COM) centre is nearest to the TCP at G
        dists = [np.linalg.norm(self.d.xipos[b] - grasp_base.xyz) for b in self.obj_bodies]
        self.target = self.obj_bodies[int(np.argmin(dists))] if dists else -1
        self.t = 0.0

    def set_target(self, pos: np.ndarray, quat: np.ndarray, close: float) -> None:
        self.d.mocap_pos[self.mocap] = pos
        self.d.mocap_quat[self.mocap] = quat
        self.d.ctrl[:] = close

    def obj_in_hand(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.target
        Rh = self.d.xmat[self.hand].reshape(3, 3)
        p = Rh.T @ (self.d.xipos[b] - self.d.xpos[self.hand])
        Ro = self.d.xmat[b].reshape(3, 3)
        return p, matrix_to_quat(Rh.T @ Ro)

    def contacts(self) -> int:
        n = 0
        for i in range(self.d.ncon):
            c = self.d.contact[i]
            g1, g2 = c.geom1, c.geom2
            b1, b2 = self.m.geom_bodyid[g1], self.m.geom_bodyid[g2]
            if (g1 in self.grip_geoms and b2 == self.target) or (
                g2 in self.grip_geoms and b1 == self.target
            ):
                n += 1
        return n

    def max_bend(self) -> float:
        if not self.hinges:
            return 0.0
        return float(np.max(np.abs(self.d.qpos[self.hinges])))


def simulate_lift(
    spec: SceneSpec,
    pose_camera: Pose,
    gripper: str = "finray",
    seed: int = 0,
    *,
    full: bool = False,
    objects: list[SimObject] | None = None,
    observer: Observer | None = None,
    observe_every: float = 0.05,
    tip_depth: float = P.TIP_DEPTH,
) -> LiftResult:
    """Run the lift protocol for ``pose_camera`` (grasp frame, camera frame of ``spec``).

    ``objects`` overrides the library lookup (tests with hand-made meshes); ``observer``
    is called every ``observe_every`` simulated seconds with (model, data, t, phase) —
    :mod:`collector.robot.render` uses it for frame strips and videos. ``tip_depth``: the
    finger tips reach this far past the TCP (pass a proposal's ``depth`` to execute it as
    the proposer planned it; 7-D poses use :data:`params.TIP_DEPTH` = 2 cm).
    """
    if gripper not in GRIPPERS:
        raise ValueError(f"gripper: expected one of {GRIPPERS}, got {gripper!r}")
    if not isinstance(pose_camera, Pose):
        pose_camera = Pose.from_array7(pose_camera, "pose")
    wall0 = time.perf_counter()
    if objects is None:
        objects = scene_objects(spec, seed)
    G = spec.T_base_camera @ pose_camera
    tr = _Trial(objects, gripper, G, spec.table_size, float(tip_depth))
    m, d = tr.m, tr.d
    dt = m.opt.timestep
    close_full = P.MAX_APERTURE / 2
    T_cam_base = spec.T_base_camera.inverse()
    waypoints: list[tuple[float, str, list[float]]] = []
    meas: dict[str, Any] = {"params_version": P.PARAMS_VERSION, "early_stop": None,
                            "tip_depth": float(tip_depth)}
    next_obs = [0.0]

    def wp(label: str) -> None:
        hp = Pose(d.xquat[tr.hand] / np.linalg.norm(d.xquat[tr.hand]), d.xpos[tr.hand])
        waypoints.append((round(tr.t, 4), label, (T_cam_base @ hp).to_list()))

    def run(duration: float, phase: str, target: Callable[[float], tuple], stop=None) -> bool:
        n = max(1, int(round(duration / dt)))
        for i in range(n):
            pos, quat, close = target((i + 1) / n)
            tr.set_target(pos, quat, close)
            mujoco.mj_step(m, d)
            tr.t += dt
            if observer is not None and tr.t >= next_obs[0] - 1e-9:
                observer(m, d, tr.t, phase)
                next_obs[0] += observe_every
            if stop is not None and i % 25 == 0 and stop():
                return False
        return True

    Gq, Gp, pre_p = G.wxyz, G.xyz, tr.pre.xyz
    up = np.array([0.0, 0.0, P.LIFT_HEIGHT])
    if observer is not None:
        observer(m, d, 0.0, "start")
        next_obs[0] = observe_every
    run(P.T_SETTLE, "settle", lambda s: (pre_p, Gq, 0.0))
    z0 = float(d.xipos[tr.target][2]) if tr.target >= 0 else 0.0
    wp("pregrasp")
    run(P.T_APPROACH, "approach", lambda s: (pre_p + _smooth(s) * (Gp - pre_p), Gq, 0.0))
    wp("grasp")
    run(P.T_CLOSE, "close", lambda s: (Gp, Gq, close_full * min(1.0, 2 * s)))
    wp("closed")
    meas["contacts_closed"] = tr.contacts()
    meas["finger_bend_closed"] = round(tr.max_bend(), 4)
    p_closed, _ = tr.obj_in_hand()
    run(P.T_LIFT, "lift", lambda s: (Gp + _smooth(s) * up, Gq, close_full))
    wp("lifted")
    lift_end = float(d.xipos[tr.target][2]) - z0
    meas["lift_height_after_lift"] = round(lift_end, 4)
    meas["contacts_lifted"] = tr.contacts()
    meas["finger_bend_lifted"] = round(tr.max_bend(), 4)
    p0, q0 = tr.obj_in_hand()
    meas["slip_during_lift"] = round(float(np.linalg.norm(p0 - p_closed)), 4)

    def failed_hold() -> bool:
        p, q = tr.obj_in_hand()
        return (
            float(d.xipos[tr.target][2]) - z0 < P.SUCCESS_MIN_LIFT
            or float(np.linalg.norm(p - p0)) > P.SUCCESS_MAX_SLIP
            or float(geodesic_angle(q, q0)) > P.SUCCESS_MAX_ROT_SLIP
        )

    if not full and lift_end < P.SUCCESS_MIN_LIFT:
        meas["early_stop"] = "not lifted"
    else:
        completed = run(P.T_HOLD, "hold", lambda s: (Gp + up, Gq, close_full),
                        stop=None if full else failed_hold)
        if not completed:
            meas["early_stop"] = "slipped during hold"
        wp("hold_end")
    p1, q1 = tr.obj_in_hand()
    lift_h = float(d.xipos[tr.target][2]) - z0
    slip = float(np.linalg.norm(p1 - p0))
    rot = float(geodesic_angle(q1, q0))
    success = (
        meas["early_stop"] is None
        and lift_h >= P.SUCCESS_MIN_LIFT
        and slip <= P.SUCCESS_MAX_SLIP
        and rot <= P.SUCCESS_MAX_ROT_SLIP
    )
    meas.update(
        lift_height=round(lift_h, 4),
        slip=round(slip, 4),
        rot_slip=round(rot, 4),
        contact_count=tr.contacts(),
        finger_bend=round(tr.max_bend(), 4),
    )
    if success or full:
        run(P.T_PLACE, "place", lambda s: (Gp + (1 - _smooth(s)) * up, Gq, close_full))
        run(P.T_RELEASE, "release", lambda s: (Gp, Gq, close_full * (1 - min(1.0, 2 * s))))
        wp("released")
        meas["placed_height"] = round(float(d.xipos[tr.target][2]) - z0, 4)
    meas["sim_time"] = round(tr.t, 3)
    meas["wall_time"] = round(time.perf_counter() - wall0, 4)
    return LiftResult(bool(success), gripper, int(seed), meas, waypoints)
