"""``script_or_eager(fn)``: ``torch.jit.script(fn)``, or ``fn`` itself where scripting fails.

TorchScript is deprecated in recent torch but still compiles on the pinned 2.13; the hot
functions of the training step and the ODE right-hand side use it to cut per-operation
Python overhead. Should a future torch drop it, the same functions run eagerly: the same
results, somewhat slower.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import TypeVar

import torch

F = TypeVar("F", bound=Callable)


def script_or_eager(fn: F) -> F:
    """``torch.jit.script(fn)`` with its DeprecationWarning silenced; ``fn`` if that raises."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            return torch.jit.script(fn)
    except Exception:  # pragma: no cover - only if a future torch drops TorchScript
        return fn
