"""Per-dimension standardisation ``x = (v − μ) / σ`` from training statistics.

σ is floored at ``min_std`` so a dimension that never varies in the training set (for
example qx of perfectly top-down grasps) does not blow up. The statistics are saved with
every checkpoint (as tensors ``<name>.mean`` / ``<name>.std``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class Standardizer:
    """Affine per-dimension map. ``mean`` and ``std`` are float32 tensors of shape (D,)."""

    mean: torch.Tensor
    std: torch.Tensor

    @classmethod
    def fit(cls, values: torch.Tensor, min_std: float = 1e-3) -> Standardizer:
        """μ, σ over the rows of ``values`` (N, D); σ = max(std, min_std)."""
        if values.dim() != 2 or values.shape[0] == 0:
            raise ValueError(f"standardizer: need a non-empty (N, D) array, got {tuple(values.shape)}")
        v = values.double()
        mean = v.mean(0)
        std = v.std(0, unbiased=False).clamp_min(min_std)
        return cls(mean.float(), std.float())

    @classmethod
    def identity(cls, dim: int) -> Standardizer:
        return cls(torch.zeros(dim), torch.ones(dim))

    @property
    def dim(self) -> int:
        return int(self.mean.shape[0])

    def forward(self, v: torch.Tensor) -> torch.Tensor:
        """(v − μ) / σ."""
        return (v - self.mean) / self.std

    def inverse(self, x: torch.Tensor) -> torch.Tensor:
        """x σ + μ."""
        return x * self.std + self.mean

    def scale_inverse(self, dx: torch.Tensor) -> torch.Tensor:
        """A difference (velocity) back to raw units: dx σ."""
        return dx * self.std

    def tensors(self, name: str) -> dict[str, torch.Tensor]:
        return {f"{name}.mean": self.mean.contiguous(), f"{name}.std": self.std.contiguous()}

    @classmethod
    def from_tensors(cls, tensors: dict[str, torch.Tensor], name: str) -> Standardizer:
        try:
            return cls(tensors[f"{name}.mean"].float(), tensors[f"{name}.std"].float())
        except KeyError as exc:
            raise KeyError(f"checkpoint lacks normalisation statistics {exc.args[0]!r}") from None
