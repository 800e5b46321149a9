"""The Robot interface (DESIGN §6) and its result type."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

from collector.geometry import Pose

Outcome = Literal["success", "failure", "pending"]
OUTCOMES: tuple[str, ...] = ("success", "failure", "pending")


@dataclass
class ExecutionResult:
    """What a backend reports for one attempt.

    ``outcome`` is measured where the backend can measure it (simulation) and
    ``"pending"`` otherwise (until an operator labels it). ``waypoints`` are
    ``(t seconds, label, T_camera_hand as [qw, qx, qy, qz, tx, ty, tz])``.
    """

    outcome: Outcome
    measurements: dict[str, Any] = field(default_factory=dict)
    waypoints: list[tuple[float, str, list[float]]] = field(default_factory=list)
    backend: str = ""

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome: expected one of {OUTCOMES}, got {self.outcome!r}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "outcome": self.outcome,
            "measurements": dict(self.measurements),
            "waypoints": [[t, label, list(p)] for t, label, p in self.waypoints],
            "backend": self.backend,
        }


@runtime_checkable
class Robot(Protocol):
    """``execute(frame_or_spec, pose, gripper)``: pre-grasp 15 cm back along −x, approach,
    close, lift 15 cm, hold 5 s, place back. ``pose`` is the grasp pose in the capture's
    camera frame; ``frame_or_spec`` is a ``CapturedFrame`` (with ``scene_spec`` and
    ``T_base_camera``) or a ``SceneSpec``."""

    name: str

    def execute(self, frame_or_spec: Any, pose: Pose, gripper: str = "finray") -> ExecutionResult:
        ...
