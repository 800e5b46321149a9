"""Depth autoencoder: (2, S, S) normalised depth + mask → 128-D latent → (1, S, S) height.

U-Net shaped (a stride-2 conv pyramid and its mirror), but by default **without skip
connections**: skips let the decoder copy the input past the bottleneck, and then the
latent carries no geometry (shuffling latents would change nothing). With ``skips=True``
the encoder features are concatenated into the decoder, and in training all skips are
dropped together (zeroed) with probability ``skip_drop``; :meth:`encode` never uses them.

Encoder stage k: Conv3×3 stride 2 → BatchNorm → SiLU (→ Conv3×3 → BN → SiLU for k > 0).
Bottleneck: flatten → Linear → latent (no activation). Decoder stage: ConvTranspose4×4
stride 2 → BN → SiLU (→ Conv3×3 → BN → SiLU except at full resolution); head Conv3×3 →
1 channel, linear. The full-resolution layers are kept thin because on a CPU they
dominate the cost (64² input ≈ 30 M multiply-adds per image forward).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class AEArchitecture:
    size: int = 64
    in_channels: int = 2
    channels: tuple[int, ...] = (8, 16, 32, 64, 128)
    latent_dim: int = 128
    skips: bool = False
    skip_drop: float = 0.5

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> AEArchitecture:
        d = dict(d)
        d["channels"] = tuple(int(c) for c in d["channels"])
        return cls(**d)

    def validate(self) -> AEArchitecture:
        k = len(self.channels)
        if k == 0 or self.size % (2**k) != 0 or self.size // 2**k < 1:
            raise ValueError(
                f"size: {self.size} must be divisible by 2^{k} (one halving per channel stage)"
            )
        if self.latent_dim < 1:
            raise ValueError("latent_dim: must be ≥ 1")
        return self


def _up(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(
        nn.ConvTranspose2d(cin, cout, 4, stride=2, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.SiLU(),
    )


def _block(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.SiLU(),
    )


class DepthAutoencoder(nn.Module):
    """See module docstring. ``forward(x) -> (recon (B,1,S,S), latent (B,D))``."""

    def __init__(self, arch: AEArchitecture | None = None) -> None:
        super().__init__()
        self.arch = (arch or AEArchitecture()).validate()
        a = self.arch
        chans = list(a.channels)
        self.enc = nn.ModuleList()
        cin = a.in_channels
        for i, c in enumerate(chans):
            layers = [_block(cin, c, 2)] + ([_block(c, c, 1)] if i > 0 else [])
            self.enc.append(nn.Sequential(*layers))
            cin = c
        self.bottom = a.size // 2 ** len(chans)
        flat = chans[-1] * self.bottom * self.bottom
        self.to_latent = nn.Linear(flat, a.latent_dim)
        self.from_latent = nn.Linear(a.latent_dim, flat)
        self.dec = nn.ModuleList()
        rev = chans[::-1]
        for i, c in enumerate(rev):
            last = i + 1 == len(rev)
            cout = chans[0] if last else rev[i + 1]
            cin_d = c + (c if a.skips else 0)
            layers = [_up(cin_d, cout)] + ([] if last else [_block(cout, cout, 1)])
            self.dec.append(nn.Sequential(*layers))
        self.head = nn.Conv2d(chans[0], 1, 3, padding=1)

    def _encode_feats(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        feats = []
        for stage in self.enc:
            x = stage(x)
            feats.append(x)
        return self.to_latent(x.flatten(1)), feats

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 2, S, S) → (B, latent_dim)."""
        return self._encode_feats(x)[0]

    def decode(self, z: torch.Tensor, feats: list[torch.Tensor] | None = None) -> torch.Tensor:
        """(B, latent_dim) → (B, 1, S, S). ``feats`` only with ``skips=True``."""
        c = self.arch.channels[-1]
        x = self.from_latent(z).view(z.shape[0], c, self.bottom, self.bottom)
        for i, stage in enumerate(self.dec):
            if self.arch.skips:
                f = feats[-1 - i] if feats is not None else torch.zeros_like(x)
                x = torch.cat([x, f], 1)
            x = stage(x)
        return self.head(x)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z, feats = self._encode_feats(x)
        use = None
        if self.arch.skips:
            drop = self.training and bool(torch.rand(()) < self.arch.skip_drop)
            use = None if drop else feats
        return self.decode(z, use), z


def masked_mse(recon: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Σ m (r − h)² / Σ m over valid pixels (m = channel 1 of the input, h = channel 0)."""
    h, m = x[:, :1], x[:, 1:2]
    return ((recon - h) ** 2 * m).sum() / m.sum().clamp_min(1.0)
