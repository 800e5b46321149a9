"""Preview inference: AE latent per capture, one ODE solve per grasp.

>>> pred = Predictor.from_bytes(ae_bytes, cfm_bytes)
>>> z = pred.encode(depth_uint16, depth_scale)               # (128,), cache per capture
>>> pose7, traj = pred.predict(rigid_pose7, z)                # dopri5, rtol = atol = 1e-5
>>> poses, trajs = pred.predict_batch(rigid (B, 7), z or (B, 128), method="euler", steps=10)

Poses are ``[qw, qx, qy, qz, tx, ty, tz]`` in the capture's camera frame; outputs have a
unit quaternion with w ≥ 0. The network runs in eval mode, so the grasps of a batch do
not influence each other (BatchNorm uses its running statistics). The caller chooses
the torch thread count (``torch.set_num_threads``; 1 is fastest for one grasp).
"""

from __future__ import annotations

import numpy as np
import torch

from collector.geometry import validate_pose7, validate_pose7_rows
from model.checkpoint import CheckpointError
from model.train_ae import AEBundle, load_autoencoder
from model.train_cfm import CFMBundle, load_cfm


class Predictor:
    """AE + CFM loaded from checkpoint bytes; see module docstring."""

    def __init__(self, ae: AEBundle, cfm: CFMBundle) -> None:
        want = cfm.header.get("ae_sha256")
        if want and want != ae.sha256:
            raise CheckpointError(
                f"checkpoint: the CFM was trained on autoencoder {want[:12]}…, "
                f"but autoencoder {ae.sha256[:12]}… was given"
            )
        if ae.latent_dim != cfm.latent_dim:
            raise CheckpointError(
                f"checkpoint: autoencoder latent is {ae.latent_dim}-D, the CFM expects {cfm.latent_dim}-D"
            )
        self.ae, self.cfm = ae, cfm

    @classmethod
    def from_bytes(cls, ae_bytes: bytes, cfm_bytes: bytes, rot_mode: str | None = None) -> Predictor:
        """Load both checkpoints (CheckpointError if they are unreadable or do not belong together)."""
        return cls(load_autoencoder(ae_bytes), load_cfm(cfm_bytes, rot_mode=rot_mode))

    # ------------------------------------------------------------------ properties
    @property
    def rot_mode(self) -> str:
        return self.cfm.rot_mode

    @property
    def latent_dim(self) -> int:
        return self.ae.latent_dim

    @property
    def ae_sha256(self) -> str:
        return self.ae.sha256

    @property
    def cfm_sha256(self) -> str:
        return self.cfm.sha256

    # ------------------------------------------------------------------ encoding
    def encode(self, depth_uint16: np.ndarray, depth_scale: float, intrinsics=None) -> np.ndarray:
        """One depth image (H, W) uint16 → latent (latent_dim,) float32.

        ``intrinsics`` is accepted for interface compatibility; the preprocessing crops by
        image fractions (see :mod:`model.preprocess`), so it is not needed.
        """
        arr = np.asarray(depth_uint16)
        if arr.ndim != 2:
            from model.preprocess import DepthError

            raise DepthError(f"depth: expected one (H, W) image, got shape {arr.shape}")
        return self.ae.encode(arr, depth_scale)[0]

    def encode_batch(self, depth: np.ndarray, depth_scale) -> np.ndarray:
        """(M, H, W) uint16 + scale(s) → (M, latent_dim) float32."""
        return self.ae.encode(depth, depth_scale)

    # ------------------------------------------------------------------ prediction
    def _latents(self, latent, b: int) -> torch.Tensor:
        z = np.asarray(latent, dtype=np.float32)
        if z.ndim == 1:
            z = np.broadcast_to(z, (b, z.shape[0]))
        if z.shape != (b, self.latent_dim):
            raise ValueError(f"latent: expected shape ({self.latent_dim},) or ({b}, {self.latent_dim}), got {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ValueError("latent: contains NaN or inf")
        return torch.from_numpy(np.array(z, dtype=np.float32, copy=True))

    def predict_batch(
        self,
        rigid_poses: np.ndarray,
        latents,
        method: str = "dopri5",
        steps: int = 10,
        rtol: float = 1e-5,
        atol: float = 1e-5,
        n_points: int = 21,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rigid poses (B, 7) + latents (latent_dim,) or (B, latent_dim) → (poses (B, 7), trajectories (B, T, 7)).

        ``method``: ``"dopri5"`` (adaptive; trajectory at ``n_points`` evenly spaced t) or
        ``"euler"`` (``steps`` fixed steps; T = steps + 1).
        """
        rows = validate_pose7_rows(rigid_poses, field="rigid_poses")
        z = self._latents(latents, rows.shape[0])
        final, traj = self.cfm.flow.integrate(
            torch.from_numpy(rows).float(), z, method=method, steps=steps, rtol=rtol, atol=atol, n_points=n_points
        )
        return final.double().numpy(), traj.permute(1, 0, 2).double().numpy()

    def predict(
        self,
        rigid_pose7,
        latent,
        method: str = "dopri5",
        steps: int = 10,
        rtol: float = 1e-5,
        atol: float = 1e-5,
        n_points: int = 21,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One grasp: rigid pose (7,) + latent (latent_dim,) → (pose (7,), trajectory (T, 7))."""
        row = validate_pose7(rigid_pose7, field="rigid_pose")
        poses, trajs = self.predict_batch(row[None], latent, method, steps, rtol, atol, n_points)
        return poses[0], trajs[0]
