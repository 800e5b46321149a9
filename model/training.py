"""Shared training plumbing: progress/cancel callbacks, thread control, seeding, batches.

Callbacks (used by :func:`model.train_autoencoder` and :func:`model.train_cfm`):

* ``progress(info: dict)`` is called once per epoch with
  ``{"stage", "epoch", "epochs", "train_loss", "val_loss", "eta_s"}`` (``stage`` is
  ``"autoencoder"``, ``"encode"``, ``"cfm"``, ``"delta"`` or ``"evaluate"``; ``val_loss``
  may be ``None``; ``eta_s`` is the estimated remaining seconds of that stage).
* ``should_cancel() -> bool`` is polled once per epoch; when it returns True the training
  stops and :class:`TrainingCancelled` is raised (nothing is returned or written).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator

import numpy as np
import torch

ProgressFn = Callable[[dict], None]
CancelFn = Callable[[], bool]


class TrainingCancelled(RuntimeError):
    """``should_cancel()`` returned True; the training was stopped."""


class TrainingDataError(ValueError):
    """Too little or malformed training data (the message says what and how much)."""


class Reporter:
    """Calls ``progress`` and polls ``should_cancel`` once per epoch; estimates the ETA."""

    def __init__(self, stage: str, epochs: int, progress: ProgressFn | None, should_cancel: CancelFn | None):
        self.stage, self.epochs = stage, int(epochs)
        self.progress, self.should_cancel = progress, should_cancel
        self.t0 = time.perf_counter()

    def epoch(self, epoch: int, train_loss: float, val_loss: float | None) -> None:
        """Report epoch ``epoch`` (1-based); raise TrainingCancelled if asked to stop."""
        if self.should_cancel is not None and self.should_cancel():
            raise TrainingCancelled(f"{self.stage}: cancelled at epoch {epoch}/{self.epochs}")
        if self.progress is not None:
            el = time.perf_counter() - self.t0
            eta = el / max(epoch, 1) * max(self.epochs - epoch, 0)
            self.progress(
                {
                    "stage": self.stage,
                    "epoch": int(epoch),
                    "epochs": self.epochs,
                    "train_loss": _num(train_loss),
                    "val_loss": _num(val_loss),
                    "eta_s": float(eta),
                }
            )


def _num(v: float | None) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Temporarily ``torch.set_num_threads(n)`` (None: leave as is)."""
    if not n:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc mallopt parameters
_GLIBC_DEFAULT_THRESHOLD = 128 * 1024


def _libc():
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallopt  # noqa: B018 - glibc only
        libc.malloc_trim  # noqa: B018
        return libc
    except (OSError, AttributeError):
        return None


@contextlib.contextmanager
def heap_retained(mmap_threshold: int = 32 * 1024 * 1024, trim_threshold: int = 512 * 1024 * 1024) -> Iterator[None]:
    """Keep freed blocks in the process heap while training (glibc only; no-op elsewhere).

    A training step allocates and frees the same few hundred kB activations every step.
    glibc serves blocks ≥ its mmap threshold (128 kB at start) with fresh ``mmap`` pages and
    trims the heap top above 128 kB, so each step page-faults the memory back in: ≈ 200
    minor faults per CFM step, ≈ 7 % of a 2-thread step here. Inside this context
    ``M_MMAP_THRESHOLD`` and ``M_TRIM_THRESHOLD`` are raised (process-wide); on exit both go
    back to glibc's initial 128 kB and ``malloc_trim(0)`` hands the free memory back.
    """
    libc = _libc()
    if libc is None:
        yield
        return
    libc.mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold))
    libc.mallopt(_M_TRIM_THRESHOLD, int(trim_threshold))
    try:
        yield
    finally:
        libc.mallopt(_M_MMAP_THRESHOLD, _GLIBC_DEFAULT_THRESHOLD)
        libc.mallopt(_M_TRIM_THRESHOLD, _GLIBC_DEFAULT_THRESHOLD)
        libc.malloc_trim(0)


@contextlib.contextmanager
def seeded(seed: int) -> Iterator[torch.Generator]:
    """Fork the global torch RNG, seed it, yield a seeded generator for sampling."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        g = torch.Generator().manual_seed(int(seed) + 1)
        yield g


def balanced_batches(n: int, batch_size: int, gen: torch.Generator) -> list[torch.Tensor]:
    """A random permutation of range(n) cut into ⌈n / batch_size⌉ near-equal batches.

    Batches differ in size by at most one, so with n ≥ 2 no batch has a single sample
    (BatchNorm in training mode needs ≥ 2). Requires n ≥ 2.
    """
    if n < 2:
        raise TrainingDataError(f"need at least 2 training samples for BatchNorm, got {n}")
    k = max(1, math.ceil(n / max(2, int(batch_size))))
    k = min(k, n // 2)
    perm = torch.randperm(n, generator=gen)
    return list(torch.tensor_split(perm, k))


def make_adam(params, lr: float, weight_decay: float = 0.0) -> torch.optim.Optimizer:
    """Adam with the fused CPU kernel when this torch build has it (≈ 2 ms less per step of
    the CFM MLP than the per-parameter loop); same update rule."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)


class EarlyStopper:
    """Stop after ``patience`` epochs without a relative improvement of ``min_delta``."""

    def __init__(self, patience: int | None, min_delta: float = 0.0) -> None:
        self.patience, self.min_delta = patience, min_delta
        self.best = math.inf
        self.best_epoch = 0
        self.bad = 0

    def step(self, epoch: int, value: float) -> tuple[bool, bool]:
        """→ (improved, stop)."""
        improved = value < self.best * (1.0 - self.min_delta) or (
            not math.isfinite(self.best) and math.isfinite(value)
        )
        if improved:
            self.best, self.best_epoch, self.bad = value, epoch, 0
        else:
            self.bad += 1
        stop = self.patience is not None and self.patience > 0 and self.bad >= self.patience
        return improved, stop


def split_indices(n: int, val_fraction: float, seed: int, groups: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Seeded train/val split of range(n); with ``groups`` each group is kept on one side."""
    rng = np.random.default_rng(seed)
    if groups is None:
        perm = rng.permutation(n)
        nv = int(round(n * val_fraction))
        nv = min(max(nv, 1 if val_fraction > 0 and n > 2 else 0), n - 2) if n >= 2 else 0
        return np.sort(perm[nv:]), np.sort(perm[:nv])
    uniq = np.unique(groups)
    rng.shuffle(uniq)
    nv = int(round(len(uniq) * val_fraction))
    nv = min(max(nv, 1 if val_fraction > 0 and len(uniq) > 1 else 0), len(uniq) - 1)
    val_groups = set(uniq[:nv].tolist())
    is_val = np.array([g in val_groups for g in groups])
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)
