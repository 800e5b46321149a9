"""Offline metrics and the simple baselines reported beside every CFM.

Errors between a predicted pose P and the operator's soft pose S (camera frame):

* translation error ``e_t = ‖t_P − t_S‖`` in **mm**;
* rotation error ``e_R = 2·arccos |⟨q_P, q_S⟩|`` (geodesic angle) in **degrees**;
* ``within_1cm_10deg``: share of pairs with e_t ≤ 10 mm **and** e_R ≤ 10°.

Baselines (all predict the soft pose from the rigid pose):

* ``identity`` — execute the rigid pose unchanged.
* ``mean_offset`` — one rigid-body offset in the gripper frame, fitted on the training
  pairs: ``Δ = mean(T_rigid⁻¹ T_soft)`` (translation: arithmetic mean of the local
  offsets; rotation: normalised mean of the sign-aligned local quaternions), applied
  as ``T_rigid @ Δ``.
* ``delta`` — a direct Δ regressor with the same inputs as the CFM ([G₀, c], no t),
  trained by MSE to x₁ − x₀ (see :mod:`model.train_cfm`).
* ``cfm_shuffled`` — the CFM with conditions permuted across the evaluated pairs; a large
  gap to ``cfm`` shows that the depth condition is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector.geometry import (
    geodesic_angle,
    quat_align,
    quat_canonical,
    quat_conj,
    quat_mul,
    quat_to_matrix,
)

WITHIN_MM = 10.0
WITHIN_DEG = 10.0


def pose_errors(pred: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translation error mm (N,), geodesic rotation error deg (N,)) of (N, 7) pose arrays."""
    pred = np.asarray(pred, dtype=float).reshape(-1, 7)
    true = np.asarray(true, dtype=float).reshape(-1, 7)
    et = np.linalg.norm(pred[:, 4:] - true[:, 4:], axis=1) * 1000.0
    er = np.degrees(np.atleast_1d(geodesic_angle(pred[:, :4], true[:, :4])))
    return et, er


def _stats(et: np.ndarray, er: np.ndarray) -> dict:
    if et.size == 0:
        return {"n": 0}
    ok = (et <= WITHIN_MM) & (er <= WITHIN_DEG)
    return {
        "n": int(et.size),
        "trans_mm_mean": float(et.mean()),
        "trans_mm_median": float(np.median(et)),
        "rot_deg_mean": float(er.mean()),
        "rot_deg_median": float(np.median(er)),
        "within_1cm_10deg": float(ok.mean()),
    }


def summarize(pred: np.ndarray, true: np.ndarray, objects=None, categories=None) -> dict:
    """Overall stats plus ``per_object`` and ``per_category`` breakdowns."""
    et, er = pose_errors(pred, true)
    out = _stats(et, er)
    for key, labels in (("per_object", objects), ("per_category", categories)):
        if labels is None:
            continue
        labels = np.asarray(labels).astype(str)
        out[key] = {str(v): _stats(et[labels == v], er[labels == v]) for v in dict.fromkeys(labels.tolist())}
    return out


def compare(predictions: dict[str, np.ndarray], true: np.ndarray, objects=None, categories=None) -> dict:
    """``{method: summarize(...)}`` for several methods on the same pairs."""
    return {name: summarize(p, true, objects, categories) for name, p in predictions.items()}


def identity_predict(rigid: np.ndarray) -> np.ndarray:
    """The identity baseline: the rigid pose itself (canonical sign)."""
    r = np.asarray(rigid, dtype=float).reshape(-1, 7).copy()
    r[:, :4] = quat_canonical(r[:, :4])
    return r


@dataclass
class MeanOffset:
    """A fixed offset ``Δ = (q, t)`` in the gripper frame: prediction = T_rigid @ Δ."""

    quat: np.ndarray
    xyz: np.ndarray

    @classmethod
    def fit(cls, rigid: np.ndarray, soft: np.ndarray) -> MeanOffset:
        rigid = np.asarray(rigid, float).reshape(-1, 7)
        soft = np.asarray(soft, float).reshape(-1, 7)
        if rigid.shape[0] == 0:
            raise ValueError("mean offset: need at least one pair")
        qr_inv = quat_conj(rigid[:, :4])
        q_rel = quat_mul(qr_inv, soft[:, :4])
        q_rel = quat_align(q_rel, np.array([1.0, 0, 0, 0]))
        q = q_rel.mean(0)
        q = q / np.linalg.norm(q)
        rot_inv = quat_to_matrix(qr_inv)  # (N, 3, 3)
        t_rel = np.einsum("nij,nj->ni", rot_inv, soft[:, 4:] - rigid[:, 4:])
        return cls(quat=quat_canonical(q), xyz=t_rel.mean(0))

    def predict(self, rigid: np.ndarray) -> np.ndarray:
        rigid = np.asarray(rigid, float).reshape(-1, 7)
        q = quat_canonical(quat_mul(rigid[:, :4], self.quat[None]))
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        t = rigid[:, 4:] + np.einsum("nij,j->ni", quat_to_matrix(rigid[:, :4]), self.xyz)
        return np.concatenate([q, t], 1)

    def to_dict(self) -> dict:
        return {"quat": [float(v) for v in self.quat], "xyz": [float(v) for v in self.xyz]}

    @classmethod
    def from_dict(cls, d: dict) -> MeanOffset:
        return cls(np.asarray(d["quat"], float), np.asarray(d["xyz"], float))


def derangement(n: int, seed: int = 0) -> np.ndarray:
    """A seeded permutation of range(n) with no fixed point (n ≥ 2); identity for n < 2."""
    if n < 2:
        return np.arange(n)
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    return np.roll(perm, 1)[np.argsort(perm)]
