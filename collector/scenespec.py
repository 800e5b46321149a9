"""Scene specification: what a synthetic capture shows, enough to re-render and simulate it.

Convention: base frame z up, table surface at z = 0. ``PlacedObject.pose`` is
``T_base_object`` — it maps the object's mesh frame (as the object library ships it,
metres) into the base frame. ``T_base_camera`` is the OpenCV camera pose in the base
frame (z forward out of the lens, y down in the image). A spec round-trips through JSON
(:meth:`SceneSpec.to_dict` / :meth:`SceneSpec.from_dict`) and is stored with each capture.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from collector.geometry import Pose


@dataclass(frozen=True)
class PlacedObject:
    name: str  # stable object-library name, e.g. "005_tomato_soup_can" or "cylinder_r30_h100"
    pose: Pose  # T_base_object

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "pose": self.pose.to_list()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PlacedObject:
        return cls(name=str(d["name"]), pose=Pose.from_array7(d["pose"], "objects[].pose"))


@dataclass(frozen=True)
class SceneSpec:
    objects: tuple[PlacedObject, ...]
    T_base_camera: Pose
    seed: int = 0
    noise: bool = True  # apply the D415-like noise model when rendering
    table_size: tuple[float, float] = (1.0, 1.0)  # metres, centred on the base origin
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "objects": [o.to_dict() for o in self.objects],
            "T_base_camera": self.T_base_camera.to_list(),
            "seed": int(self.seed),
            "noise": bool(self.noise),
            "table_size": list(self.table_size),
            "extra": dict(self.extra),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SceneSpec:
        return cls(
            objects=tuple(PlacedObject.from_dict(o) for o in d.get("objects", [])),
            T_base_camera=Pose.from_array7(d["T_base_camera"], "T_base_camera"),
            seed=int(d.get("seed", 0)),
            noise=bool(d.get("noise", True)),
            table_size=tuple(d.get("table_size", (1.0, 1.0))),  # type: ignore[arg-type]
            extra=dict(d.get("extra", {})),
        )
