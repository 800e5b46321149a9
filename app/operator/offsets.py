"""The operator's nudge of a rigid grasp, as five bounded numbers in the grasp frame.

Convention
----------
A nudge is a local transform ``N = (R_N, t_N)`` right-multiplied onto the rigid grasp
pose ``G_r`` (camera frame, DESIGN §3), so the soft pose is ``G_s = G_r @ N``:

* ``t_N = (depth, lateral, height)`` in the *rigid* grasp frame: ``depth`` along the
  approach axis x (positive = deeper into the object), ``lateral`` along the closing
  axis y, ``height`` along the finger-thickness axis z. Metres.
* ``R_N = R_y(tilt_closing) · R_z(tilt_thickness)``: a tilt about the closing axis y,
  then about the thickness axis z. Radians. No roll about the approach axis: a roll
  would only swap which finger touches first, and the Fin-ray fingers are symmetric.

The approach direction of the nudged gripper in the rigid frame is
``R_N e_x = (cos a cos b, sin b, −sin a cos b)`` with ``a = tilt_closing``,
``b = tilt_thickness``, which is how :func:`offsets_from_local` inverts an arbitrary
rotation (e.g. from the gizmo): ``b = asin(R[1,0])``, ``a = atan2(−R[2,0], R[0,0])``;
any roll in the input is dropped.

Bounds (:data:`BOUNDS`) are enforced here, on the server: viser's gizmo limits count the
accumulated drag offset since mount, not absolute positions (NOTES, viser 1.1.1).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from collector.geometry import Pose, matrix_to_quat, quat_to_matrix

DEG = math.pi / 180.0

#: (low, high) for each field, SI units.
BOUNDS: dict[str, tuple[float, float]] = {
    "depth": (-0.02, 0.08),
    "lateral": (-0.03, 0.03),
    "height": (-0.03, 0.03),
    "tilt_closing": (-30 * DEG, 30 * DEG),
    "tilt_thickness": (-30 * DEG, 30 * DEG),
}
LINEAR_FIELDS = ("depth", "lateral", "height")
ANGULAR_FIELDS = ("tilt_closing", "tilt_thickness")
FIELDS = LINEAR_FIELDS + ANGULAR_FIELDS


@dataclass(frozen=True)
class Offsets:
    """A nudge from the rigid pose (metres, radians); see the module docstring."""

    depth: float = 0.0
    lateral: float = 0.0
    height: float = 0.0
    tilt_closing: float = 0.0
    tilt_thickness: float = 0.0

    def __post_init__(self) -> None:
        for name in FIELDS:
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"{name}: must be a finite number, got {value!r}")
            object.__setattr__(self, name, value)

    # ---- bounds
    def clamped(self) -> Offsets:
        """Each field clipped into :data:`BOUNDS`."""
        return Offsets(**{k: min(max(v, BOUNDS[k][0]), BOUNDS[k][1]) for k, v in asdict(self).items()})

    def within_bounds(self, tol: float = 1e-9) -> bool:
        return all(BOUNDS[k][0] - tol <= v <= BOUNDS[k][1] + tol for k, v in asdict(self).items())

    def with_field(self, name: str, value: float) -> Offsets:
        if name not in FIELDS:
            raise ValueError(f"unknown offset field {name!r}; expected one of {FIELDS}")
        return replace(self, **{name: float(value)})

    def is_zero(self, tol: float = 1e-12) -> bool:
        return all(abs(v) <= tol for v in asdict(self).values())

    # ---- transforms
    def rotation(self) -> np.ndarray:
        """R_N = R_y(tilt_closing) · R_z(tilt_thickness)."""
        a, b = self.tilt_closing, self.tilt_thickness
        ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
        rz = np.array([[math.cos(b), -math.sin(b), 0], [math.sin(b), math.cos(b), 0], [0, 0, 1]])
        return ry @ rz

    def local_pose(self) -> Pose:
        """N = (R_N, t_N) in the rigid grasp frame."""
        return Pose.from_rt(self.rotation(), [self.depth, self.lateral, self.height])

    def apply(self, rigid: Pose) -> Pose:
        """Soft pose G_s = G_r @ N (camera frame when G_r is)."""
        return rigid @ self.local_pose()

    # ---- display
    def display(self) -> dict[str, float]:
        """Offsets in the UI's units: millimetres and degrees."""
        out = {k: getattr(self, k) * 1000.0 for k in LINEAR_FIELDS}
        out.update({k: math.degrees(getattr(self, k)) for k in ANGULAR_FIELDS})
        return out

    def describe(self) -> str:
        d = self.display()
        return (
            f"depth {d['depth']:+.1f} mm · lateral {d['lateral']:+.1f} mm · "
            f"height {d['height']:+.1f} mm · tilt(closing) {d['tilt_closing']:+.1f}° · "
            f"tilt(thickness) {d['tilt_thickness']:+.1f}°"
        )


def offsets_from_local(wxyz: np.ndarray | tuple, xyz: np.ndarray | tuple) -> Offsets:
    """Invert :meth:`Offsets.local_pose` for any local transform (roll dropped, unclamped)."""
    r = quat_to_matrix(np.asarray(wxyz, dtype=float))
    b = math.asin(float(np.clip(r[1, 0], -1.0, 1.0)))
    a = math.atan2(-float(r[2, 0]), float(r[0, 0]))
    t = np.asarray(xyz, dtype=float).reshape(3)
    return Offsets(float(t[0]), float(t[1]), float(t[2]), a, b)


def offsets_between(rigid: Pose, soft: Pose) -> Offsets:
    """The nudge that maps ``rigid`` to (the roll-free part of) ``soft``: N = G_r⁻¹ G_s."""
    rel = soft.relative_to(rigid)
    return offsets_from_local(rel.wxyz, rel.xyz)


def local_wxyz(offsets: Offsets) -> np.ndarray:
    """wxyz of R_N (for the gizmo)."""
    return matrix_to_quat(offsets.rotation())
