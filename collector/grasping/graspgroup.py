"""``GraspGroup``: a numpy-only stand-in for graspnetAPI's grasp container.

Each grasp is one row of 17 floats (graspnetAPI layout, DESIGN §3)::

    [score, width, height, depth, R (9, row-major), t (3), object_id]

* ``R``'s columns are the grasp frame axes in the parent (camera) frame:
  x = approach, y = closing (fingers at ±width/2 along y), z = finger thickness.
* ``t`` is the grasp centre between the fingers; ``depth`` is how far the finger tips
  reach past the centre along +x; ``height`` is the finger thickness along z.
* ``score`` is GraspNet-style ``1.1 − μ_min`` (higher is better).

Slicing returns a new ``GraspGroup`` (``gg[0:20]``); an integer index returns a
:class:`Grasp` copy of one row. Optional row-aligned ``extras`` (e.g. the built-in
detector's ``contacts`` ``(N, 2, 3)``: left/right finger contact points, and ``mu``) follow
the rows through slicing, sorting and NMS; they are not written by :meth:`save_npy`. ``nms`` and ``sort_by_score`` return ``self`` after
modifying in place, like graspnetAPI, so ``gg.nms().sort_by_score()[0:20]`` works.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from collector.geometry import GRASP_ROW_LEN, Pose

__all__ = ["GRASP_ROW_LEN", "Grasp", "GraspGroup", "GraspGroupError"]


class GraspGroupError(ValueError):
    """A grasp array with the wrong shape or non-finite values; the message names the input."""


@dataclass(frozen=True)
class Grasp:
    """One grasp row (a copy), with named accessors."""

    row: np.ndarray

    @property
    def score(self) -> float:
        return float(self.row[0])

    @property
    def width(self) -> float:
        return float(self.row[1])

    @property
    def height(self) -> float:
        return float(self.row[2])

    @property
    def depth(self) -> float:
        return float(self.row[3])

    @property
    def rotation_matrix(self) -> np.ndarray:
        return self.row[4:13].reshape(3, 3).copy()

    @property
    def translation(self) -> np.ndarray:
        return self.row[13:16].copy()

    @property
    def object_id(self) -> int:
        return int(self.row[16])

    def to_pose(self) -> Pose:
        return Pose.from_grasp_row(self.row)

    def __repr__(self) -> str:
        t = self.translation
        return (
            f"Grasp(score={self.score:.3f}, width={self.width:.3f}, depth={self.depth:.3f}, "
            f"t=[{t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}])"
        )


def _check_array(arr: np.ndarray, name: str = "grasp_group_array") -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim == 1 and a.size == GRASP_ROW_LEN:
        a = a.reshape(1, GRASP_ROW_LEN)
    if a.size == 0:
        return np.zeros((0, GRASP_ROW_LEN))
    if a.ndim != 2 or a.shape[1] != GRASP_ROW_LEN:
        raise GraspGroupError(f"{name}: expected shape (N, {GRASP_ROW_LEN}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise GraspGroupError(f"{name}: contains NaN or inf")
    return a


class GraspGroup:
    """A set of grasps as an ``(N, 17)`` float64 array (see module docstring)."""

    def __init__(
        self,
        grasp_group_array: np.ndarray | None = None,
        extras: dict[str, np.ndarray] | None = None,
    ) -> None:
        if grasp_group_array is None:
            self.grasp_group_array = np.zeros((0, GRASP_ROW_LEN))
        else:
            self.grasp_group_array = _check_array(grasp_group_array).copy()
        self.extras: dict[str, np.ndarray] = {}
        for key, value in (extras or {}).items():
            arr = np.asarray(value)
            if arr.shape[:1] != (len(self),):
                raise GraspGroupError(
                    f"extras[{key!r}]: expected {len(self)} rows, got shape {arr.shape}"
                )
            self.extras[key] = arr.copy()

    def _take(self, index) -> GraspGroup:
        """Rows (and the row-aligned extras) selected by an index array or slice."""
        arr = self.grasp_group_array[index].reshape(-1, GRASP_ROW_LEN)
        return GraspGroup(arr, {k: v[index] for k, v in self.extras.items()})

    def _reorder(self, index) -> None:
        self.grasp_group_array = self.grasp_group_array[index]
        self.extras = {k: v[index] for k, v in self.extras.items()}

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_components(
        cls,
        scores: np.ndarray,
        widths: np.ndarray,
        heights: np.ndarray,
        depths: np.ndarray,
        rotations: np.ndarray,
        translations: np.ndarray,
        object_ids: np.ndarray | None = None,
    ) -> GraspGroup:
        """Assemble rows from per-field arrays (rotations ``(N,3,3)``, translations ``(N,3)``)."""
        s = np.asarray(scores, dtype=float).reshape(-1)
        n = s.size
        rot = np.asarray(rotations, dtype=float).reshape(n, 9)
        tr = np.asarray(translations, dtype=float).reshape(n, 3)
        oid = np.full(n, -1.0) if object_ids is None else np.asarray(object_ids, float).reshape(n)
        arr = np.column_stack(
            [
                s,
                np.broadcast_to(np.asarray(widths, float), (n,)),
                np.broadcast_to(np.asarray(heights, float), (n,)),
                np.broadcast_to(np.asarray(depths, float), (n,)),
                rot,
                tr,
                oid,
            ]
        )
        return cls(arr)

    @classmethod
    def from_poses(
        cls,
        poses: list[Pose],
        scores: np.ndarray | None = None,
        width: float = 0.08,
        height: float = 0.02,
        depth: float = 0.02,
    ) -> GraspGroup:
        n = len(poses)
        if n == 0:
            return cls()
        sc = np.zeros(n) if scores is None else np.asarray(scores, float)
        rows = [p.to_grasp_row(float(sc[i]), width, height, depth) for i, p in enumerate(poses)]
        return cls(np.stack(rows))

    # ------------------------------------------------------------------ container protocol
    def __len__(self) -> int:
        return int(self.grasp_group_array.shape[0])

    def __getitem__(self, index):
        if isinstance(index, (int, np.integer)):
            return Grasp(self.grasp_group_array[int(index)].copy())
        if isinstance(index, (slice, list, np.ndarray)):
            return self._take(index)
        raise TypeError(f"GraspGroup indices must be int, slice, list or array, not {type(index)}")

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def __repr__(self) -> str:
        head = ", ".join(repr(self[i]) for i in range(min(3, len(self))))
        more = ", ..." if len(self) > 3 else ""
        return f"GraspGroup(n={len(self)}: [{head}{more}])"

    def add(self, other: GraspGroup) -> GraspGroup:
        """Append the rows of ``other`` (in place), return self.

        Extras survive only when both groups carry the same keys (or self is empty).
        """
        if len(self) == 0:
            self.extras = {k: v.copy() for k, v in other.extras.items()}
        elif set(self.extras) == set(other.extras):
            self.extras = {k: np.concatenate([v, other.extras[k]]) for k, v in self.extras.items()}
        else:
            self.extras = {}
        self.grasp_group_array = np.concatenate([self.grasp_group_array, other.grasp_group_array])
        return self

    # ------------------------------------------------------------------ field accessors
    @property
    def scores(self) -> np.ndarray:
        return self.grasp_group_array[:, 0].copy()

    @property
    def widths(self) -> np.ndarray:
        return self.grasp_group_array[:, 1].copy()

    @property
    def heights(self) -> np.ndarray:
        return self.grasp_group_array[:, 2].copy()

    @property
    def depths(self) -> np.ndarray:
        return self.grasp_group_array[:, 3].copy()

    @property
    def rotation_matrices(self) -> np.ndarray:
        """``(N, 3, 3)``; columns are (approach, closing, thickness)."""
        return self.grasp_group_array[:, 4:13].reshape(-1, 3, 3).copy()

    @property
    def translations(self) -> np.ndarray:
        return self.grasp_group_array[:, 13:16].copy()

    @property
    def object_ids(self) -> np.ndarray:
        return self.grasp_group_array[:, 16].astype(np.int64)

    # ------------------------------------------------------------------ operations
    def sort_by_score(self, reverse: bool = False) -> GraspGroup:
        """Sort in place by score, descending (``reverse=True``: ascending). Stable."""
        key = self.grasp_group_array[:, 0]
        order = np.argsort(key if reverse else -key, kind="stable")
        self._reorder(order)
        return self

    def nms(self, translation_thresh: float = 0.03, rotation_thresh: float = np.deg2rad(30.0)):
        """Greedy non-maximum suppression, in place; returns self (sorted by score).

        Visit grasps by descending score; keep one unless an already kept grasp ``k`` has
        both ``‖t − t_k‖ < translation_thresh`` (m) and rotation angle
        ``arccos((tr(R_kᵀ R) − 1)/2) < rotation_thresh`` (rad).
        """
        n = len(self)
        if n == 0:
            return self
        self.sort_by_score()
        t = self.grasp_group_array[:, 13:16]
        r = self.grasp_group_array[:, 4:13].reshape(n, 3, 3)
        r_flat = r.reshape(n, 9)
        cos_thresh = np.cos(rotation_thresh)
        suppressed = np.zeros(n, dtype=bool)
        keep: list[int] = []
        for i in range(n):
            if suppressed[i]:
                continue
            keep.append(i)
            rest = np.arange(i + 1, n)
            rest = rest[~suppressed[rest]]
            if rest.size == 0:
                continue
            dist = np.linalg.norm(t[rest] - t[i], axis=1)
            # tr(R_iᵀ R_j) = Σ_ab R_i[a,b] R_j[a,b]
            cos_ang = (r_flat[rest] @ r_flat[i] - 1.0) / 2.0
            close = (dist < translation_thresh) & (cos_ang > cos_thresh)
            suppressed[rest[close]] = True
        self._reorder(np.asarray(keep))
        return self

    def transform(self, T: Pose | np.ndarray) -> GraspGroup:
        """Apply a rigid transform in place (e.g. camera → base): R' = R_T R, t' = R_T t + t_T."""
        m = T.as_matrix() if isinstance(T, Pose) else np.asarray(T, dtype=float)
        rt, tt = m[:3, :3], m[:3, 3]
        n = len(self)
        r = self.grasp_group_array[:, 4:13].reshape(n, 3, 3)
        self.grasp_group_array[:, 4:13] = np.einsum("ij,njk->nik", rt, r).reshape(n, 9)
        self.grasp_group_array[:, 13:16] = self.grasp_group_array[:, 13:16] @ rt.T + tt
        if "contacts" in self.extras:
            self.extras["contacts"] = self.extras["contacts"] @ rt.T + tt
        return self

    def to_poses(self) -> list[Pose]:
        """One :class:`~collector.geometry.Pose` per row (grasp frame in the parent frame)."""
        return [Pose.from_grasp_row(row) for row in self.grasp_group_array]

    def to_dicts(self) -> list[dict]:
        """JSON-friendly rows: rank, score, width, height, depth, pose ``[qw,qx,qy,qz,tx,ty,tz]``."""
        out = []
        for i, (row, pose) in enumerate(zip(self.grasp_group_array, self.to_poses(), strict=True)):
            out.append(
                {
                    "rank": i + 1,
                    "score": float(row[0]),
                    "width": float(row[1]),
                    "height": float(row[2]),
                    "depth": float(row[3]),
                    "pose": pose.to_list(),
                    "object_id": int(row[16]),
                }
            )
        return out

    def copy(self) -> GraspGroup:
        return GraspGroup(self.grasp_group_array, self.extras)

    # ------------------------------------------------------------------ persistence
    def save_npy(self, path: str | Path) -> None:
        """Write the ``(N, 17)`` array with :func:`numpy.save`."""
        np.save(Path(path), self.grasp_group_array)

    @classmethod
    def from_npy(cls, path: str | Path) -> GraspGroup:
        """Read a file written by :meth:`save_npy` (or graspnetAPI); validates shape."""
        p = Path(path)
        try:
            arr = np.load(p, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise GraspGroupError(f"{p}: cannot read grasp array ({exc})") from None
        try:
            return cls(arr)
        except GraspGroupError as exc:
            raise GraspGroupError(f"{p}: {exc}") from None

    def load_npy(self, path: str | Path) -> GraspGroup:
        """graspnetAPI-style in-place load; returns self."""
        self.grasp_group_array = GraspGroup.from_npy(path).grasp_group_array
        return self
