"""Robot backends behind :class:`~collector.robot.base.Robot`: ``sim``, ``record``, ``franka``.

* ``sim``    — :func:`collector.robot.lift.simulate_lift` on the capture's scene spec; the
               measured outcome is a *suggestion* (the operator's label is the truth).
* ``record`` — records the attempt only: waypoints of the protocol, outcome ``pending``.
* ``franka`` — a real Franka Panda through ``franky`` (preferred) or ``panda_py``, imported
               lazily; without either, a clear :class:`RobotUnavailable` error. The grasp
               pose is mapped to the base frame with the capture's ``T_base_camera`` (a
               hand-eye calibration) and the protocol is executed with Cartesian motions;
               the outcome stays ``pending`` until the operator labels it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from collector.geometry import Pose
from collector.robot import params as P
from collector.robot.base import ExecutionResult
from collector.scenespec import SceneSpec

BACKENDS = ("sim", "record", "franka")
# Franka's end-effector frame has z = approach, y = closing; the grasp frame has x = approach,
# y = closing. Columns: EE x = −grasp z, EE y = grasp y, EE z = grasp x. The arm's EE
# (``franky`` end-effector transform) must be set to the gripper's TCP (Fin-ray: between the
# finger tips minus 2 cm, as in collector.robot.params.TIP_DEPTH).
GRASP_TO_FRANKA_EE = Pose.from_rt(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]), np.zeros(3))


class RobotUnavailable(RuntimeError):
    """The requested backend cannot run here (SDK missing, no arm reachable)."""


def _spec_and_T(frame_or_spec: Any) -> tuple[SceneSpec | None, Pose]:
    if isinstance(frame_or_spec, SceneSpec):
        return frame_or_spec, frame_or_spec.T_base_camera
    spec = getattr(frame_or_spec, "scene_spec", None)
    T = getattr(frame_or_spec, "T_base_camera", None)
    if T is None and spec is not None:
        T = spec.T_base_camera
    if T is None:
        raise ValueError("frame: needs a SceneSpec or a CapturedFrame with T_base_camera")
    return spec, T


def _as_pose(pose: Any) -> Pose:
    return pose if isinstance(pose, Pose) else Pose.from_array7(pose, "pose")


def protocol_waypoints(pose_camera: Pose, T_base_camera: Pose) -> list[tuple[float, str, list[float]]]:
    """Planned hand poses (camera frame) of the protocol, at their nominal times."""
    G = T_base_camera @ pose_camera
    up = Pose(np.array([1.0, 0, 0, 0]), np.array([0, 0, P.LIFT_HEIGHT]))
    lifted = up @ G
    Tc = T_base_camera.inverse()
    t1 = P.T_SETTLE
    t2 = t1 + P.T_APPROACH
    t3 = t2 + P.T_CLOSE
    t4 = t3 + P.T_LIFT
    t5 = t4 + P.T_HOLD
    t6 = t5 + P.T_PLACE
    return [
        (t1, "pregrasp", (Tc @ G.pregrasp(P.PREGRASP_DISTANCE)).to_list()),
        (t2, "grasp", pose_camera.to_list()),
        (t3, "closed", pose_camera.to_list()),
        (t4, "lifted", (Tc @ lifted).to_list()),
        (t5, "hold_end", (Tc @ lifted).to_list()),
        (t6 + P.T_RELEASE, "released", pose_camera.to_list()),
    ]


class SimRobot:
    """Simulated lift; needs a synthetic capture (one with a scene spec)."""

    name = "sim"

    def __init__(self, seed: int = 0) -> None:
        self.seed = int(seed)

    def execute(self, frame_or_spec: Any, pose: Any, gripper: str = "finray") -> ExecutionResult:
        from collector.robot.lift import simulate_lift

        spec, _T = _spec_and_T(frame_or_spec)
        if spec is None:
            raise ValueError(
                "frame: the sim backend needs a synthetic capture (no scene_spec on this frame)"
            )
        r = simulate_lift(spec, _as_pose(pose), gripper, self.seed)
        m = dict(r.measurements, gripper=gripper, seed=self.seed)
        return ExecutionResult(r.outcome, m, r.waypoints, backend=self.name)  # type: ignore[arg-type]


class RecordRobot:
    """Records the attempt only: planned waypoints, outcome pending."""

    name = "record"

    def execute(self, frame_or_spec: Any, pose: Any, gripper: str = "finray") -> ExecutionResult:
        _spec, T = _spec_and_T(frame_or_spec)
        p = _as_pose(pose)
        return ExecutionResult(
            "pending", {"gripper": gripper}, protocol_waypoints(p, T), backend=self.name
        )


class FrankaRobot:
    """Real Franka Panda via ``franky`` (or ``panda_py``). Not testable here (no arm)."""

    name = "franka"

    def __init__(self, ip: str | None = None) -> None:
        if not ip:
            raise RobotUnavailable("robot_ip: the franka backend needs the arm's IP address")
        self.ip = ip
        self._lib = None
        for mod in ("franky", "panda_py"):
            try:
                self._lib = __import__(mod)
                self._libname = mod
                break
            except ImportError:
                continue
        if self._lib is None:
            raise RobotUnavailable(
                "franka backend needs `franky` (pip install franky-panda) or `panda_py` "
                "(pip install panda-python) and a reachable arm"
            )

    def execute(self, frame_or_spec: Any, pose: Any, gripper: str = "finray") -> ExecutionResult:
        _spec, T = _spec_and_T(frame_or_spec)
        p = _as_pose(pose)
        wps = protocol_waypoints(p, T)
        if self._libname != "franky":
            raise RobotUnavailable("panda_py motion is not wired yet; install franky")
        franky = self._lib
        robot = franky.Robot(self.ip)
        robot.relative_dynamics_factor = 0.1
        hand = franky.Gripper(self.ip)
        hand.open(0.05)
        for _t, label, p7 in wps:
            base = T @ Pose.from_array7(p7) @ GRASP_TO_FRANKA_EE
            q = base.wxyz
            affine = franky.Affine(list(base.xyz), [q[1], q[2], q[3], q[0]])  # xyzw
            robot.move(franky.CartesianMotion(affine, franky.ReferenceType.Absolute))
            if label == "grasp":
                hand.grasp(0.0, 0.05, 20.0, epsilon_outer=0.1)
            if label == "released":
                hand.open(0.05)
        return ExecutionResult("pending", {"gripper": gripper}, wps, backend=self.name)


def get_robot(name: str, **kwargs: Any):
    """``sim`` (kwargs: seed), ``record``, ``franka`` (kwargs: ip)."""
    if name == "sim":
        return SimRobot(**kwargs)
    if name == "record":
        return RecordRobot()
    if name == "franka":
        return FrankaRobot(**kwargs)
    raise ValueError(f"robot: unknown backend {name!r}; expected one of {BACKENDS}")


def robot_from_settings(settings: Any):
    """The backend named by ``settings.robot``, with ``settings.robot_ip`` for ``franka``."""
    name = settings.robot
    if name == "franka":
        return get_robot(name, ip=getattr(settings, "robot_ip", None))
    return get_robot(name)
