"""Poses, quaternions and frames — the conventions of DESIGN §3, in one place.

Conventions
-----------
* Units: metres and radians.
* Quaternions are ``[w, x, y, z]`` (wxyz, as viser uses), Hamilton product, active
  rotation: ``v' = q ⊗ (0, v) ⊗ q*``.
* A pose ``T_a_b`` maps points of frame *b* into frame *a*: ``p_a = R p_b + t``.
  ``T_a_b @ T_b_c == T_a_c``.
* Grasp frame (GraspNet/AnyGrasp): columns of R are x = approach, y = closing
  (fingers at ±width/2 along y), z = finger thickness; t is the grasp centre.
* A grasp pose is stored and learned as 7 numbers ``[qw, qx, qy, qz, tx, ty, tz]`` in the
  camera frame of its capture. Canonical sign: qw ≥ 0.
* graspnetAPI grasp rows are 17 floats:
  ``[score, width, height, depth, R (9, row-major), t (3), object_id]``.

Every boundary validates with :func:`validate_pose7`: finite values, and a quaternion
whose norm is 1 within :data:`UNIT_TOL` (1e-3). Values inside tolerance are
renormalised exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

UNIT_TOL = 1e-3
PREGRASP_DISTANCE = 0.15
GRASP_ROW_LEN = 17

ArrayLike = np.ndarray | Sequence[float]


class PoseError(ValueError):
    """A pose, quaternion or grasp row that violates DESIGN §3. ``field`` names the input."""

    def __init__(self, message: str, field: str = "pose") -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.reason = message


# --------------------------------------------------------------------------- quaternions


def quat_mul(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Hamilton product a ⊗ b of wxyz quaternions (broadcasts over leading axes)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: ArrayLike) -> np.ndarray:
    """Conjugate (= inverse for unit q): (w, −x, −y, −z)."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_canonical(q: ArrayLike) -> np.ndarray:
    """q or −q, whichever has w ≥ 0 (ties at w = 0 broken by the first non-zero component)."""
    q = np.asarray(q, dtype=float).copy()
    flat = q.reshape(-1, 4)
    for row in flat:
        nz = np.flatnonzero(np.abs(row) > 1e-12)
        if nz.size and row[nz[0]] < 0:
            row *= -1.0
    return flat.reshape(q.shape)


def quat_align(target: ArrayLike, source: ArrayLike) -> np.ndarray:
    """Sign-align ``target`` to ``source``: return ±target with dot(±target, source) ≥ 0.

    Needed before interpolating in R⁴ (q ≡ −q; the long way passes near zero norm).
    """
    t = np.asarray(target, dtype=float)
    s = np.asarray(source, dtype=float)
    sign = np.where(np.sum(t * s, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return t * sign


def quat_to_matrix(q: ArrayLike) -> np.ndarray:
    """Rotation matrix of a unit wxyz quaternion (broadcasts: (...,4) → (...,3,3))."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    r = np.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return r.reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(r: ArrayLike) -> np.ndarray:
    """Canonical (w ≥ 0) unit quaternion of a rotation matrix (Shepperd's method).

    The input is first projected onto SO(3) with an SVD, so slightly non-orthogonal
    matrices (float32 round-off) are accepted.
    """
    m = np.asarray(r, dtype=float)
    if m.shape != (3, 3):
        raise PoseError(f"expected a 3×3 rotation matrix, got shape {m.shape}", "rotation")
    if not np.all(np.isfinite(m)):
        raise PoseError("rotation matrix contains NaN or inf", "rotation")
    u, _, vt = np.linalg.svd(m)
    m = u @ vt
    if np.linalg.det(m) < 0:
        raise PoseError("matrix is a reflection (det < 0), not a rotation", "rotation")
    tr = np.trace(m)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return quat_canonical(q / np.linalg.norm(q))


def quat_from_axis_angle(axis: ArrayLike, angle: float) -> np.ndarray:
    """q = (cos θ/2, sin θ/2 · â)."""
    a = np.asarray(axis, dtype=float)
    n = np.linalg.norm(a)
    if n < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    a = a / n
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])


def quat_log(q: ArrayLike) -> np.ndarray:
    """Rotation vector ω (axis·angle, angle ∈ [0, π]) with exp(ω) = q (up to sign)."""
    q = quat_canonical(np.asarray(q, dtype=float))
    w = np.clip(q[..., :1], -1.0, 1.0)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2 * np.arctan2(s, w)
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 2.0)
    return v * scale


def quat_exp(omega: ArrayLike) -> np.ndarray:
    """Unit quaternion of a rotation vector ω: (cos |ω|/2, sin |ω|/2 · ω/|ω|)."""
    w = np.asarray(omega, dtype=float)
    th = np.linalg.norm(w, axis=-1, keepdims=True)
    half = th / 2
    k = np.where(th > 1e-12, np.sin(half) / np.maximum(th, 1e-12), 0.5)
    return np.concatenate([np.cos(half), w * k], axis=-1)


def quat_slerp(q0: ArrayLike, q1: ArrayLike, t: float | np.ndarray) -> np.ndarray:
    """Geodesic interpolation q(t) = q0 ⊗ exp(t · log(q0* ⊗ q1)), shortest way."""
    q0 = np.asarray(q0, dtype=float)
    q1 = quat_align(q1, q0)
    rel = quat_mul(quat_conj(q0), q1)
    t = np.asarray(t, dtype=float)[..., None]
    return quat_mul(q0, quat_exp(t * quat_log(rel)))


def geodesic_angle(qa: ArrayLike, qb: ArrayLike) -> float | np.ndarray:
    """Rotation angle between two orientations: θ = 2·arccos(|⟨qa, qb⟩|) ∈ [0, π]."""
    qa = np.asarray(qa, dtype=float)
    qb = np.asarray(qb, dtype=float)
    qa = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    d = np.abs(np.sum(qa * qb, axis=-1))
    out = 2 * np.arccos(np.clip(d, 0.0, 1.0))
    return float(out) if np.ndim(out) == 0 else out


# --------------------------------------------------------------------------- validation


def validate_quat(q: ArrayLike, field: str = "wxyz") -> np.ndarray:
    """Return q renormalised, or raise :class:`PoseError` (wrong length, non-finite, not unit)."""
    arr = np.asarray(q, dtype=float).reshape(-1)
    if arr.shape != (4,):
        raise PoseError(f"expected 4 numbers (w, x, y, z), got {arr.size}", field)
    if not np.all(np.isfinite(arr)):
        raise PoseError("contains NaN or inf", field)
    n = float(np.linalg.norm(arr))
    if abs(n - 1.0) > UNIT_TOL:
        raise PoseError(f"quaternion norm is {n:.6f}, must be 1 within {UNIT_TOL:g}", field)
    return arr / n


def validate_pose7(a: ArrayLike, field: str = "pose") -> np.ndarray:
    """Validate ``[qw, qx, qy, qz, tx, ty, tz]``; return it with the quaternion renormalised."""
    try:
        arr = np.asarray(a, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise PoseError(f"not a list of numbers ({exc})", field) from None
    if arr.shape != (7,):
        raise PoseError(f"expected 7 numbers [qw, qx, qy, qz, tx, ty, tz], got {arr.size}", field)
    if not np.all(np.isfinite(arr)):
        raise PoseError("contains NaN or inf", field)
    out = arr.copy()
    out[:4] = validate_quat(arr[:4], field)
    return out


def validate_pose7_rows(a: ArrayLike, field: str = "poses") -> np.ndarray:
    """Validate an (N, 7) array of poses at once (N ≥ 1); quaternions renormalised.

    Same rules and messages as :func:`validate_pose7`, with the row named
    (``field[i]``); the all-valid case is one vectorised check.
    """
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PoseError(f"not an array of numbers ({exc})", field) from None
    if arr.ndim != 2 or arr.shape[1] != 7 or arr.shape[0] == 0:
        raise PoseError(f"expected shape (N, 7) with N ≥ 1, got {arr.shape}", field)
    norms = np.linalg.norm(arr[:, :4], axis=1)
    if not (np.all(np.isfinite(arr)) and np.all(np.abs(norms - 1.0) <= UNIT_TOL)):
        for i, row in enumerate(arr):  # find the first bad row for the message
            validate_pose7(row, field=f"{field}[{i}]")
    out = arr.copy()
    out[:, :4] /= norms[:, None]
    return out


# --------------------------------------------------------------------------- Pose


@dataclass(frozen=True, eq=False)
class Pose:
    """A rigid transform T = (R(q), t); q is wxyz and unit, t in metres.

    Read ``Pose`` as ``T_a_b`` (frame b expressed in frame a). ``a @ b`` composes.
    Construction validates; use :meth:`identity`, :meth:`from_matrix`, :meth:`from_rt`,
    :meth:`from_array7`, :meth:`from_grasp_row` to build one.
    """

    wxyz: np.ndarray
    xyz: np.ndarray

    def __post_init__(self) -> None:
        q = validate_quat(self.wxyz, "wxyz")
        t = np.asarray(self.xyz, dtype=float).reshape(-1)
        if t.shape != (3,):
            raise PoseError(f"expected 3 numbers (x, y, z), got {t.size}", "xyz")
        if not np.all(np.isfinite(t)):
            raise PoseError("contains NaN or inf", "xyz")
        q.setflags(write=False)
        t = t.copy()
        t.setflags(write=False)
        object.__setattr__(self, "wxyz", q)
        object.__setattr__(self, "xyz", t)

    # ---- constructors
    @classmethod
    def identity(cls) -> Pose:
        return cls(np.array([1.0, 0, 0, 0]), np.zeros(3))

    @classmethod
    def from_array7(cls, a: ArrayLike, field: str = "pose") -> Pose:
        arr = validate_pose7(a, field)
        return cls(arr[:4], arr[4:])

    @classmethod
    def from_rt(cls, rotation: ArrayLike, translation: ArrayLike) -> Pose:
        return cls(matrix_to_quat(rotation), np.asarray(translation, dtype=float))

    @classmethod
    def from_matrix(cls, T: ArrayLike) -> Pose:
        m = np.asarray(T, dtype=float)
        if m.shape != (4, 4):
            raise PoseError(f"expected a 4×4 matrix, got shape {m.shape}", "matrix")
        if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-9):
            raise PoseError("last row must be [0, 0, 0, 1]", "matrix")
        return cls.from_rt(m[:3, :3], m[:3, 3])

    @classmethod
    def from_grasp_row(cls, row: ArrayLike) -> Pose:
        """Pose of a graspnetAPI 17-float row (R row-major at [4:13], t at [13:16])."""
        r = np.asarray(row, dtype=float).reshape(-1)
        if r.shape != (GRASP_ROW_LEN,):
            raise PoseError(f"expected {GRASP_ROW_LEN} floats, got {r.size}", "grasp_row")
        return cls.from_rt(r[4:13].reshape(3, 3), r[13:16])

    # ---- views
    @property
    def rotation(self) -> np.ndarray:
        """3×3 rotation matrix; for a grasp its columns are (approach, closing, thickness)."""
        return quat_to_matrix(self.wxyz)

    @property
    def approach(self) -> np.ndarray:
        return self.rotation[:, 0]

    @property
    def closing(self) -> np.ndarray:
        return self.rotation[:, 1]

    def as_matrix(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.xyz
        return m

    def to_array7(self) -> np.ndarray:
        """``[qw, qx, qy, qz, tx, ty, tz]`` with the canonical sign qw ≥ 0."""
        return np.concatenate([quat_canonical(self.wxyz), self.xyz])

    def to_list(self) -> list[float]:
        return [float(v) for v in self.to_array7()]

    def to_grasp_row(
        self,
        score: float = 0.0,
        width: float = 0.08,
        height: float = 0.02,
        depth: float = 0.02,
        object_id: int = -1,
    ) -> np.ndarray:
        """graspnetAPI row ``[score, width, height, depth, R(9), t(3), object_id]``."""
        return np.concatenate(
            [[score, width, height, depth], self.rotation.reshape(-1), self.xyz, [object_id]]
        )

    # ---- algebra
    def __matmul__(self, other: Pose) -> Pose:
        """Composition: (self @ other) maps other's child frame into self's parent frame."""
        q = quat_mul(self.wxyz, other.wxyz)
        t = self.rotation @ other.xyz + self.xyz
        return Pose(q / np.linalg.norm(q), t)

    def inverse(self) -> Pose:
        """T⁻¹ = (R(q*), −R(q*) t)."""
        qi = quat_conj(self.wxyz)
        return Pose(qi, -(quat_to_matrix(qi) @ self.xyz))

    def transform_points(self, points: ArrayLike) -> np.ndarray:
        """p' = R p + t for an (N, 3) array."""
        p = np.asarray(points, dtype=float)
        return p @ self.rotation.T + self.xyz

    def canonical(self) -> Pose:
        return Pose(quat_canonical(self.wxyz), self.xyz)

    def aligned_to(self, source: Pose) -> np.ndarray:
        """7-vector of self with its quaternion sign-aligned to ``source`` (dot ≥ 0)."""
        return np.concatenate([quat_align(self.wxyz, source.wxyz), self.xyz])

    def angle_to(self, other: Pose) -> float:
        """Geodesic rotation angle to ``other`` in radians."""
        return float(geodesic_angle(self.wxyz, other.wxyz))

    def distance_to(self, other: Pose) -> float:
        """Euclidean distance between translations, metres."""
        return float(np.linalg.norm(self.xyz - other.xyz))

    def pregrasp(self, distance: float = PREGRASP_DISTANCE) -> Pose:
        """The same orientation, moved ``distance`` back along −x (the approach axis)."""
        return Pose(self.wxyz, self.xyz - distance * self.approach)

    def offset_local(self, dxyz: ArrayLike = (0, 0, 0), rotvec: ArrayLike = (0, 0, 0)) -> Pose:
        """Right-multiply a local offset: self @ (exp(rotvec), dxyz) — a nudge in the grasp frame."""
        return self @ Pose(quat_exp(np.asarray(rotvec, dtype=float)), np.asarray(dxyz, dtype=float))

    def relative_to(self, reference: Pose) -> Pose:
        """reference⁻¹ @ self: self expressed in reference's frame (e.g. soft pose in rigid frame)."""
        return reference.inverse() @ self

    def isclose(self, other: Pose, atol: float = 1e-9, rtol_angle: float = 1e-7) -> bool:
        return self.distance_to(other) <= atol and self.angle_to(other) <= max(rtol_angle, atol)

    def __repr__(self) -> str:
        a = self.to_array7()
        return "Pose(wxyz=[{:.4f}, {:.4f}, {:.4f}, {:.4f}], xyz=[{:.4f}, {:.4f}, {:.4f}])".format(*a)


def camera_to_base(pose_camera: Pose, T_base_camera: Pose) -> Pose:
    """A pose in the camera frame → base frame: T_base_pose = T_base_camera @ T_camera_pose."""
    return T_base_camera @ pose_camera


def base_to_camera(pose_base: Pose, T_base_camera: Pose) -> Pose:
    """A pose in the base frame → camera frame: T_camera_pose = T_base_camera⁻¹ @ T_base_pose."""
    return T_base_camera.inverse() @ pose_base


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0, 1, 0)) -> Pose:
    """T_base_camera of an OpenCV camera at ``eye`` looking at ``target``.

    Camera z points at the target, y is "down" in the image; ``up`` is the base-frame
    direction that should appear towards the top of the image (−y of the camera).
    """
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    z /= np.linalg.norm(z)
    up_v = np.asarray(up, dtype=float)
    x = np.cross(-up_v, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return Pose.from_rt(np.stack([x, y, z], axis=1), eye)


def poses_to_array7(poses: Sequence[Pose]) -> np.ndarray:
    """(N, 7) array of canonical 7-vectors."""
    if not poses:
        return np.zeros((0, 7))
    return np.stack([p.to_array7() for p in poses])
