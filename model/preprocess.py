"""Depth image → autoencoder input: crop, masked resize, normalise, mask channel.

Convention (:class:`PreprocessConfig`)
--------------------------------------
1. ``d = depth · depth_scale`` in metres; a pixel is valid iff ``depth > 0``.
2. Crop to the workspace. ``crop="center_square"`` (default) keeps the central square of
   the image (the top-down wrist camera is centred on the workspace); a tuple
   ``(top, bottom, left, right)`` of fractions in [0, 1] keeps that box instead.
3. Masked area resize to ``size × size``: each output pixel is the mean of the valid
   input pixels it covers; it is valid when at least half of them are valid.
4. Normalise to the height above a reference plane, in units of ``depth_range_m``:
   ``h = (ref − d) / depth_range_m``, clipped to ±``clip``. ``reference="table"`` uses
   the ``table_percentile``-th percentile of the valid depths (the table is the farthest
   large surface); ``"median"`` uses the valid-pixel median.
5. Output ``(2, size, size)`` float32: channel 0 = h with invalid pixels set to 0,
   channel 1 = validity mask (1/0). The reconstruction loss is masked by channel 1.

An error in the inputs raises :class:`DepthError` naming the field (``depth``,
``depth_scale``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn.functional as F


class DepthError(ValueError):
    """A depth image or scale of the wrong shape, dtype or value."""


@dataclass(frozen=True)
class PreprocessConfig:
    size: int = 64
    crop: str | tuple[float, float, float, float] = "center_square"
    reference: str = "table"
    table_percentile: float = 90.0
    depth_range_m: float = 0.10
    clip: float = 4.0
    min_valid_fraction: float = 0.5

    def to_dict(self) -> dict:
        d = asdict(self)
        if isinstance(self.crop, tuple):
            d["crop"] = list(self.crop)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> PreprocessConfig:
        d = dict(d)
        if isinstance(d.get("crop"), list):
            d["crop"] = tuple(float(v) for v in d["crop"])
        return cls(**d)

    def validate(self) -> PreprocessConfig:
        if self.size < 8:
            raise ValueError(f"size: must be ≥ 8 pixels, got {self.size}")
        if self.reference not in ("table", "median"):
            raise ValueError(f"reference: must be 'table' or 'median', got {self.reference!r}")
        if self.depth_range_m <= 0:
            raise ValueError("depth_range_m: must be > 0")
        if isinstance(self.crop, str) and self.crop != "center_square":
            raise ValueError(f"crop: 'center_square' or (top, bottom, left, right), got {self.crop!r}")
        return self


def _crop_box(h: int, w: int, crop) -> tuple[int, int, int, int]:
    if crop == "center_square":
        s = min(h, w)
        top, left = (h - s) // 2, (w - s) // 2
        return top, top + s, left, left + s
    t, b, lft, r = (float(v) for v in crop)
    if not (0 <= t < b <= 1 and 0 <= lft < r <= 1):
        raise ValueError(f"crop: fractions must satisfy 0 ≤ top < bottom ≤ 1 and 0 ≤ left < right ≤ 1, got {crop}")
    y0, y1 = int(round(t * h)), max(int(round(b * h)), int(round(t * h)) + 1)
    x0, x1 = int(round(lft * w)), max(int(round(r * w)), int(round(lft * w)) + 1)
    return y0, y1, x0, x1


def check_depth(depth: np.ndarray, depth_scale, field: str = "depth") -> tuple[np.ndarray, np.ndarray]:
    """Validate a uint16 depth image (H, W) or stack (M, H, W) and its scale(s).

    Returns ``(depth (M, H, W) uint16, scales (M,) float64)``.
    """
    arr = np.asarray(depth)
    if arr.dtype != np.uint16:
        raise DepthError(f"{field}: expected dtype uint16 (0 = invalid), got {arr.dtype}")
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or min(arr.shape) == 0:
        raise DepthError(f"{field}: expected shape (H, W) or (M, H, W), got {np.asarray(depth).shape}")
    if min(arr.shape[1:]) < 8:
        raise DepthError(f"{field}: image {arr.shape[1:]} is too small (need ≥ 8×8)")
    sc = np.asarray(depth_scale, dtype=np.float64).reshape(-1)
    if sc.size == 1:
        sc = np.repeat(sc, arr.shape[0])
    if sc.shape != (arr.shape[0],):
        raise DepthError(f"depth_scale: expected 1 or {arr.shape[0]} values, got {sc.size}")
    if not np.all(np.isfinite(sc)) or np.any(sc <= 0):
        raise DepthError(f"depth_scale: must be finite and > 0 (metres per unit), got {sc[:4]}")
    return arr, sc


def preprocess_depth(
    depth: np.ndarray, depth_scale, config: PreprocessConfig | None = None, chunk: int = 128
) -> torch.Tensor:
    """Depth (H, W) or (M, H, W) uint16 → (M, 2, S, S) float32 (see module docstring)."""
    cfg = (config or PreprocessConfig()).validate()
    arr, sc = check_depth(depth, depth_scale)
    _, h, w = arr.shape
    y0, y1, x0, x1 = _crop_box(h, w, cfg.crop)
    outs = []
    for s in range(0, arr.shape[0], chunk):
        raw = torch.from_numpy(arr[s : s + chunk, y0:y1, x0:x1].astype(np.float32))
        scale = torch.from_numpy(sc[s : s + chunk].astype(np.float32)).view(-1, 1, 1)
        valid = (raw > 0).float()
        d = raw * scale
        num = F.adaptive_avg_pool2d((d * valid).unsqueeze(1), cfg.size)
        frac = F.adaptive_avg_pool2d(valid.unsqueeze(1), cfg.size)
        d_r = num / frac.clamp_min(1e-6)
        mask = (frac >= cfg.min_valid_fraction).float()
        flat = torch.where(mask > 0, d_r, torch.nan).flatten(1)
        q = cfg.table_percentile / 100.0 if cfg.reference == "table" else 0.5
        ref = torch.nanquantile(flat, q, dim=1)
        ref = torch.nan_to_num(ref, nan=0.0).view(-1, 1, 1, 1)
        hgt = ((ref - d_r) / cfg.depth_range_m).clamp(-cfg.clip, cfg.clip) * mask
        outs.append(torch.cat([hgt, mask], dim=1))
    return torch.cat(outs, 0).contiguous()
