"""The paired-grasp dataset and its ``.npz`` file format.

A :class:`PairsDataset` holds N rigid→soft grasp pairs over M captures (depth images).
Pairs of one capture share its depth image (``capture_index``).

``.npz`` keys (written by :meth:`PairsDataset.to_npz`, read by :meth:`from_npz`)
------------------------------------------------------------------------------
=================  ============  =========================================================
key                shape/dtype   meaning
=================  ============  =========================================================
``rigid``          (N, 7) f8     rigid (AnyGrasp-style) pose ``[qw,qx,qy,qz,tx,ty,tz]``,
                                 camera frame of its capture, metres
``soft``           (N, 7) f8     the operator's Fin-ray pose, same frame
``capture_index``  (N,) i8       row of ``depth`` each pair belongs to (0 ≤ i < M)
``depth``          (M, H, W) u2  depth images, 0 = invalid
``depth_scale``    (M,) f8       metres per depth unit (RealSense 0.001)
``object``         (N,) str      object name of each pair
``category``       (N,) str      cylindrical / rectangular / spherical / flat / other
``pair_id``        (N,) i8       optional; database id (default 0..N−1)
``capture_id``     (M,) i8       optional; database id of each capture (default 0..M−1)
``intrinsics``     (M,) str      optional; JSON of the capture's intrinsics ("" if unknown)
``format``         () str        ``"softgrasp-pairs-1"``
=================  ============  =========================================================

Every pose is validated (:func:`collector.geometry.validate_pose7`: finite, unit
quaternion within 1e-3); errors name the key and the row. All images share one size H×W
(the storage side resizes or pads if a lab mixes cameras).
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from collector.geometry import PoseError, validate_pose7

NPZ_FORMAT = "softgrasp-pairs-1"
REQUIRED_KEYS = ("rigid", "soft", "capture_index", "depth", "depth_scale", "object", "category")


class DatasetError(ValueError):
    """A pairs dataset or file that is malformed; the message names the key/file."""


def _poses(name: str, a: np.ndarray) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 2 or arr.shape[1] != 7:
        raise DatasetError(f"{name}: expected shape (N, 7), got {arr.shape}")
    out = np.empty(arr.shape, dtype=np.float64)
    for i, row in enumerate(arr):
        try:
            v = validate_pose7(row, field=f"{name}[{i}]")
        except PoseError as exc:
            raise DatasetError(str(exc)) from None
        # keep rows that are unit to round-off as given (exact .npz round trips)
        out[i] = row if abs(np.linalg.norm(row[:4]) - 1.0) < 1e-12 else v
    return out


@dataclass
class PairsDataset:
    """N rigid→soft pairs over M depth images. Construct → validated (``DatasetError``)."""

    rigid: np.ndarray
    soft: np.ndarray
    capture_index: np.ndarray
    depth: np.ndarray
    depth_scale: np.ndarray
    object: np.ndarray
    category: np.ndarray
    pair_id: np.ndarray | None = None
    capture_id: np.ndarray | None = None
    intrinsics: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.rigid = _poses("rigid", self.rigid)
        self.soft = _poses("soft", self.soft)
        n = self.rigid.shape[0]
        if n == 0:
            raise DatasetError("rigid: the dataset is empty (0 pairs)")
        if self.soft.shape[0] != n:
            raise DatasetError(f"soft: {self.soft.shape[0]} rows, but rigid has {n}")
        depth = np.asarray(self.depth)
        if depth.ndim != 3:
            raise DatasetError(f"depth: expected shape (M, H, W), got {depth.shape}")
        if depth.dtype != np.uint16:
            raise DatasetError(f"depth: expected dtype uint16 (0 = invalid), got {depth.dtype}")
        if min(depth.shape) == 0:
            raise DatasetError(f"depth: empty image array {depth.shape}")
        m = depth.shape[0]
        self.depth = depth
        ds = np.asarray(self.depth_scale, dtype=np.float64).reshape(-1)
        if ds.shape != (m,):
            raise DatasetError(f"depth_scale: expected {m} values (one per image), got {ds.size}")
        if not np.all(np.isfinite(ds)) or np.any(ds <= 0):
            raise DatasetError("depth_scale: must be finite and > 0 (metres per unit)")
        self.depth_scale = ds
        ci = np.asarray(self.capture_index)
        if ci.shape != (n,) or not np.issubdtype(ci.dtype, np.integer):
            raise DatasetError(f"capture_index: expected {n} integers, got {ci.shape} {ci.dtype}")
        if ci.size and (ci.min() < 0 or ci.max() >= m):
            raise DatasetError(f"capture_index: values must lie in [0, {m}), got {ci.min()}..{ci.max()}")
        self.capture_index = ci.astype(np.int64)
        for key in ("object", "category"):
            v = np.asarray(getattr(self, key)).astype(str)
            if v.shape != (n,):
                raise DatasetError(f"{key}: expected {n} strings, got shape {v.shape}")
            setattr(self, key, v)
        self.pair_id = (
            np.arange(n, dtype=np.int64) if self.pair_id is None else np.asarray(self.pair_id, np.int64)
        )
        if self.pair_id.shape != (n,):
            raise DatasetError(f"pair_id: expected {n} integers, got {self.pair_id.shape}")
        self.capture_id = (
            np.arange(m, dtype=np.int64)
            if self.capture_id is None
            else np.asarray(self.capture_id, np.int64)
        )
        if self.capture_id.shape != (m,):
            raise DatasetError(f"capture_id: expected {m} integers, got {self.capture_id.shape}")
        self.intrinsics = (
            np.array([""] * m) if self.intrinsics is None else np.asarray(self.intrinsics).astype(str)
        )
        if self.intrinsics.shape != (m,):
            raise DatasetError(f"intrinsics: expected {m} strings, got {self.intrinsics.shape}")

    # ------------------------------------------------------------------ views
    def __len__(self) -> int:
        return int(self.rigid.shape[0])

    @property
    def n_images(self) -> int:
        return int(self.depth.shape[0])

    @property
    def image_shape(self) -> tuple[int, int]:
        return int(self.depth.shape[1]), int(self.depth.shape[2])

    def objects(self) -> list[str]:
        """Distinct object names in first-seen order."""
        return list(dict.fromkeys(self.object.tolist()))

    def subset(self, idx: np.ndarray) -> PairsDataset:
        """The pairs ``idx`` with only the images they use (capture_index remapped)."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size == 0:
            raise DatasetError("subset: no pairs selected")
        used, inv = np.unique(self.capture_index[idx], return_inverse=True)
        return PairsDataset(
            rigid=self.rigid[idx],
            soft=self.soft[idx],
            capture_index=inv.astype(np.int64),
            depth=self.depth[used],
            depth_scale=self.depth_scale[used],
            object=self.object[idx],
            category=self.category[idx],
            pair_id=self.pair_id[idx],
            capture_id=self.capture_id[used],
            intrinsics=self.intrinsics[used],
            meta=dict(self.meta),
        )

    def fingerprint(self) -> str:
        """sha256 over poses, indices, images, scales and labels: equal data ⇔ equal hash."""
        h = hashlib.sha256()
        for arr in (self.rigid, self.soft, self.capture_index, self.depth, self.depth_scale):
            a = np.ascontiguousarray(arr)
            h.update(str(a.shape).encode())
            h.update(a.tobytes())
        h.update(json.dumps([self.object.tolist(), self.category.tolist()]).encode())
        return h.hexdigest()

    # ------------------------------------------------------------------ npz
    def to_npz(self, path: str | Path) -> Path:
        """Write the documented ``.npz`` (compressed). Returns the path."""
        path = Path(path)
        np.savez_compressed(
            path,
            rigid=self.rigid,
            soft=self.soft,
            capture_index=self.capture_index,
            depth=self.depth,
            depth_scale=self.depth_scale,
            object=self.object,
            category=self.category,
            pair_id=self.pair_id,
            capture_id=self.capture_id,
            intrinsics=self.intrinsics,
            format=np.array(NPZ_FORMAT),
        )
        # numpy appends .npz when missing
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def from_npz(cls, path: str | Path) -> PairsDataset:
        """Read and validate a pairs file; ``DatasetError`` names the file and the key."""
        path = Path(path)
        if not path.is_file():
            raise DatasetError(f"{path}: no such file")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in REQUIRED_KEYS if k not in z.files]
                if missing:
                    raise DatasetError(f"{path}: missing key(s) {', '.join(missing)}")
                fmt = str(z["format"]) if "format" in z.files else NPZ_FORMAT
                if fmt != NPZ_FORMAT:
                    raise DatasetError(f"{path}: format {fmt!r} is not {NPZ_FORMAT!r}")
                data = {k: z[k] for k in z.files if k != "format"}
        except DatasetError:
            raise
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise DatasetError(f"{path}: not a readable .npz file ({exc})") from None
        known = set(REQUIRED_KEYS) | {"pair_id", "capture_id", "intrinsics"}
        try:
            return cls(**{k: v for k, v in data.items() if k in known})
        except DatasetError as exc:
            raise DatasetError(f"{path}: {exc}") from None
