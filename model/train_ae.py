"""Train the depth autoencoder; load it back from checkpoint bytes.

Defaults are sized for a 2-core CPU: 64×64 input (the paper used the raw image on a GPU;
128² costs ≈ 4× more per epoch here), five stride-2 stages with 8-16-32-64-128 channels
(2×2×128 before the 128-D latent), batch 16, Adam 2e-3, up to 300 epochs with early
stopping on the validation masked MSE (patience 10 epochs, 1 % relative improvement);
the best epoch's weights are kept. ``bf16`` autocast and ``channels_last`` are options:
on this machine's CPUs (AVX2, no native bf16) bf16 is ≈ 3× *slower*, so both are off.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from model.autoencoder import AEArchitecture, DepthAutoencoder, masked_mse
from model.checkpoint import load_checkpoint, load_state, prefixed, save_checkpoint
from model.preprocess import PreprocessConfig, check_depth, preprocess_depth
from model.training import (
    CancelFn,
    EarlyStopper,
    ProgressFn,
    Reporter,
    TrainingDataError,
    balanced_batches,
    make_adam,
    seeded,
    split_indices,
    torch_threads,
)


@dataclass
class AEConfig:
    """Autoencoder training configuration (all JSON-serialisable; pass a dict of these fields).

    size, channels, latent_dim   input resolution, channels per stride-2 stage, latent size
    skips, skip_drop             U-Net skips (off by default) and the all-skips drop rate
    preprocess                   extra :class:`~model.preprocess.PreprocessConfig` fields
    epochs, batch_size, lr       Adam training; ``weight_decay`` its L2 term
    val_fraction, patience       held-out image share; early-stopping patience in epochs
                                 (None = off) with ``min_delta`` relative improvement
    seed, threads                determinism; torch threads while training
    bf16, channels_last          CPU autocast / memory-format options (off: slower here)
    max_time_s                   optional wall-clock cap (stops after the current epoch)
    """

    size: int = 64
    channels: tuple[int, ...] = (8, 16, 32, 64, 128)
    latent_dim: int = 128
    skips: bool = False
    skip_drop: float = 0.5
    preprocess: dict = field(default_factory=dict)  # extra PreprocessConfig fields
    epochs: int = 300
    batch_size: int = 16
    lr: float = 2e-3
    weight_decay: float = 0.0
    val_fraction: float = 0.1
    patience: int | None = 10
    min_delta: float = 0.01
    seed: int = 0
    threads: int | None = None
    bf16: bool = False
    channels_last: bool = False
    max_time_s: float | None = None

    @classmethod
    def from_any(cls, cfg) -> AEConfig:
        if cfg is None:
            return cls()
        if isinstance(cfg, cls):
            return cfg
        if isinstance(cfg, dict):
            names = {f.name for f in dataclasses.fields(cls)}
            unknown = sorted(set(cfg) - names)
            if unknown:
                raise ValueError(f"config: unknown autoencoder option(s) {', '.join(unknown)}")
            d = dict(cfg)
            if "channels" in d:
                d["channels"] = tuple(int(c) for c in d["channels"])
            return cls(**d)
        raise TypeError(f"config: expected AEConfig, dict or None, got {type(cfg).__name__}")

    def arch(self) -> AEArchitecture:
        return AEArchitecture(
            size=self.size,
            channels=tuple(self.channels),
            latent_dim=self.latent_dim,
            skips=self.skips,
            skip_drop=self.skip_drop,
        ).validate()

    def preprocess_config(self) -> PreprocessConfig:
        return PreprocessConfig(size=self.size, **self.preprocess).validate()

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["channels"] = list(self.channels)
        return d


def coerce_images(images) -> tuple[np.ndarray, np.ndarray]:
    """Accepted forms of ``images`` → (depth (M, H, W) uint16, depth_scale (M,)).

    * a :class:`~model.dataset.PairsDataset` (its depth images),
    * a tuple ``(depth, depth_scale)``: depth (M, H, W) uint16 or a list of (H, W)
      uint16 arrays; depth_scale a float or M floats,
    * a list of ``(depth (H, W) uint16, depth_scale float)`` tuples.
    """
    from model.dataset import PairsDataset

    if isinstance(images, PairsDataset):
        return images.depth, images.depth_scale
    if isinstance(images, tuple) and len(images) == 2 and not isinstance(images[0], tuple):
        depth, scale = images
        if isinstance(depth, list | tuple):
            shapes = {np.asarray(d).shape for d in depth}
            if len(shapes) > 1:
                raise TrainingDataError(f"images: all depth images must share one size, got {sorted(shapes)}")
            depth = np.stack([np.asarray(d) for d in depth]) if len(depth) else np.zeros((0, 0, 0), np.uint16)
        return check_depth(depth, scale, field="images")
    if isinstance(images, list):
        if not images:
            raise TrainingDataError("images: empty list (need depth images to train on)")
        try:
            depth = [np.asarray(d) for d, _ in images]
            scales = [float(s) for _, s in images]
        except (TypeError, ValueError):
            raise TrainingDataError("images: expected a list of (depth, depth_scale) tuples") from None
        shapes = {d.shape for d in depth}
        if len(shapes) > 1:
            raise TrainingDataError(f"images: all depth images must share one size, got {sorted(shapes)}")
        return check_depth(np.stack(depth), np.asarray(scales), field="images")
    raise TrainingDataError(
        f"images: expected a PairsDataset, (depth, depth_scale) or a list of tuples, got {type(images).__name__}"
    )


def images_fingerprint(depth: np.ndarray, scales: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(str(depth.shape).encode())
    h.update(np.ascontiguousarray(depth).tobytes())
    h.update(np.ascontiguousarray(scales, dtype=np.float64).tobytes())
    return h.hexdigest()


def _eval_loss(model: DepthAutoencoder, x: torch.Tensor, cfg: AEConfig, shuffle: bool = False) -> float:
    """Masked MSE over x in eval mode (optionally with latents permuted across the set)."""
    if x.shape[0] == 0:
        return math.nan
    model.eval()
    tot, cnt = 0.0, 0.0
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.bf16):
        z = torch.cat([model.encode(x[i : i + 256]) for i in range(0, x.shape[0], 256)])
        if shuffle:
            z = z.roll(1, 0)
        for i in range(0, x.shape[0], 256):
            xb = x[i : i + 256]
            r = model.decode(z[i : i + 256]).float()
            m = xb[:, 1:2]
            tot += float(((r - xb[:, :1]) ** 2 * m).sum())
            cnt += float(m.sum())
    return tot / max(cnt, 1.0)


def train_autoencoder(
    images,
    config: AEConfig | dict | None = None,
    progress: ProgressFn | None = None,
    should_cancel: CancelFn | None = None,
) -> tuple[bytes, dict]:
    """Train the depth AE. Returns ``(checkpoint bytes, metrics)``.

    ``images``: see :func:`coerce_images`. ``config``: :class:`AEConfig` or a dict of its
    fields. ``progress`` / ``should_cancel``: see :mod:`model.training`.

    Metrics: ``n_images, n_train, n_val, epochs_run, best_epoch, train_loss, val_loss``
    (masked MSE in normalised units), ``val_rmse_mm`` / ``train_rmse_mm`` (masked RMSE
    in millimetres of height), ``val_rmse_shuffled_mm`` (latents permuted across the
    validation set — much larger when the latent carries the geometry), ``time_s``,
    ``history`` (per-epoch losses).
    """
    cfg = AEConfig.from_any(config)
    arch = cfg.arch()
    pcfg = cfg.preprocess_config()
    depth, scales = coerce_images(images)
    n = depth.shape[0]
    if n < 3:
        raise TrainingDataError(f"images: need at least 3 depth images (2 to train, 1 to validate), got {n}")
    t_start = time.perf_counter()
    with torch_threads(cfg.threads), seeded(cfg.seed) as gen:
        x_all = preprocess_depth(depth, scales, pcfg)
        tr, va = split_indices(n, cfg.val_fraction, cfg.seed)
        if tr.size < 2:
            raise TrainingDataError(f"images: need at least 2 training images after the split, got {tr.size}")
        x_tr, x_va = x_all[tr], x_all[va]
        if cfg.channels_last:
            x_tr = x_tr.contiguous(memory_format=torch.channels_last)
        model = DepthAutoencoder(arch)
        if cfg.channels_last:
            model = model.to(memory_format=torch.channels_last)
        opt = make_adam(model.parameters(), cfg.lr, cfg.weight_decay)
        stopper = EarlyStopper(cfg.patience, cfg.min_delta)
        rep = Reporter("autoencoder", cfg.epochs, progress, should_cancel)
        best_state = {k: v.clone() for k, v in model.state_dict().items()}
        history = []
        epoch = 0
        for epoch in range(1, cfg.epochs + 1):
            model.train()
            tot, cnt = 0.0, 0
            for idx in balanced_batches(x_tr.shape[0], cfg.batch_size, gen):
                xb = x_tr[idx]
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.bf16):
                    recon, _ = model(xb)
                loss = masked_mse(recon.float(), xb)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                tot += loss.item() * len(idx)
                cnt += len(idx)
            train_loss = tot / cnt
            val_loss = _eval_loss(model, x_va, cfg) if x_va.shape[0] else train_loss
            history.append({"epoch": epoch, "train_loss": train_loss, "val_loss": val_loss})
            improved, stop = stopper.step(epoch, val_loss)
            if improved:
                best_state = {k: v.clone() for k, v in model.state_dict().items()}
            rep.epoch(epoch, train_loss, val_loss)
            if stop:
                break
            if cfg.max_time_s and time.perf_counter() - t_start > cfg.max_time_s:
                break
        model.load_state_dict(best_state)
        model = model.to(memory_format=torch.contiguous_format)
        scale_mm = pcfg.depth_range_m * 1000.0
        val_best = _eval_loss(model, x_va, cfg)
        train_best = _eval_loss(model, x_tr.contiguous(), cfg)
        val_shuf = _eval_loss(model, x_va, cfg, shuffle=True) if x_va.shape[0] > 1 else math.nan
    metrics = {
        "n_images": int(n),
        "n_train": int(tr.size),
        "n_val": int(va.size),
        "epochs_run": int(epoch),
        "best_epoch": int(stopper.best_epoch),
        "train_loss": train_best,
        "val_loss": val_best,
        "train_rmse_mm": math.sqrt(train_best) * scale_mm,
        "val_rmse_mm": math.sqrt(val_best) * scale_mm if math.isfinite(val_best) else None,
        "val_rmse_shuffled_mm": math.sqrt(val_shuf) * scale_mm if math.isfinite(val_shuf) else None,
        "time_s": time.perf_counter() - t_start,
        "history": history,
    }
    header = {
        "config": {"train": cfg.to_dict(), "arch": arch.to_dict(), "preprocess": pcfg.to_dict()},
        "dataset_fingerprint": images_fingerprint(depth, scales),
        "metrics": {k: v for k, v in metrics.items() if k != "history"},
    }
    data = save_checkpoint("autoencoder", prefixed(model, "net"), header)
    return data, metrics


@dataclass
class AEBundle:
    """A loaded autoencoder: the module (eval mode), its preprocessing, header and sha256."""

    model: DepthAutoencoder
    preprocess: PreprocessConfig
    header: dict
    sha256: str

    @property
    def latent_dim(self) -> int:
        return self.model.arch.latent_dim

    @torch.no_grad()
    def encode(self, depth: np.ndarray, depth_scale, batch: int = 256) -> np.ndarray:
        """Depth (H, W) or (M, H, W) uint16 → latents (M, latent_dim) float32."""
        x = preprocess_depth(depth, depth_scale, self.preprocess)
        self.model.eval()
        z = [self.model.encode(x[i : i + batch]) for i in range(0, x.shape[0], batch)]
        return torch.cat(z).numpy().astype(np.float32)


def load_autoencoder(data: bytes) -> AEBundle:
    """Rebuild the AE from checkpoint bytes (CheckpointError if it does not fit)."""
    from model.checkpoint import CheckpointError, checkpoint_sha256

    header, tensors = load_checkpoint(data, kind="autoencoder")
    try:
        arch = AEArchitecture.from_dict(header["config"]["arch"]).validate()
        pcfg = PreprocessConfig.from_dict(header["config"]["preprocess"]).validate()
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint: bad autoencoder config ({exc})") from None
    model = DepthAutoencoder(arch)
    load_state(model, tensors, "net")
    model.eval()
    return AEBundle(model, pcfg, header, checkpoint_sha256(bytes(data)))
