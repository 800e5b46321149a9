"""One-file checkpoints: safetensors weights + a JSON header, as ``bytes``.

Layout: a standard safetensors file. Its ``__metadata__`` holds one key, ``softgrasp``,
whose value is the JSON header::

    {"format": "softgrasp-checkpoint", "format_version": 1, "code_version": "1.0",
     "kind": "autoencoder" | "cfm", "config": {...}, "dataset_fingerprint": "<sha256>",
     "created": "<ISO time>", "metrics": {...}, ...kind-specific keys}

Tensors hold the weights (``net.*``, ``delta.*``) and normalisation statistics
(``<name>.mean`` / ``<name>.std``). Loading checks the format, the format version, the
code version's major number, the kind, and — when the caller builds a model — every
tensor shape (:class:`CheckpointError` names what differs).
"""

from __future__ import annotations

import hashlib
import json
import struct
from datetime import UTC, datetime

import numpy as np
import torch
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

FORMAT = "softgrasp-checkpoint"
FORMAT_VERSION = 1
CODE_VERSION = "1.0"
KINDS = ("autoencoder", "cfm")


class CheckpointError(ValueError):
    """A checkpoint that is unreadable or does not fit what the caller expects."""


def jsonable(obj):
    """Recursively turn numpy/torch scalars and arrays into plain JSON values."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray | torch.Tensor):
        return jsonable(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def checkpoint_sha256(data: bytes) -> str:
    """sha256 hex digest of the checkpoint bytes (the blob store's key)."""
    return hashlib.sha256(data).hexdigest()


def save_checkpoint(kind: str, tensors: dict[str, torch.Tensor], header: dict) -> bytes:
    """Serialise ``tensors`` + ``header`` (format fields are filled in) to bytes."""
    if kind not in KINDS:
        raise CheckpointError(f"kind: {kind!r} is not one of {KINDS}")
    full = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "code_version": CODE_VERSION,
        "kind": kind,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        **jsonable(header),
    }
    full["kind"] = kind
    clean = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
    return st_save(clean, metadata={"softgrasp": json.dumps(full, allow_nan=False)})


def read_header(data: bytes) -> dict:
    """The JSON header only (cheap; no tensors are decoded). Validates format and versions."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise CheckpointError(f"checkpoint: expected bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) < 8:
        raise CheckpointError("checkpoint: too short to be a safetensors file")
    (n,) = struct.unpack("<Q", data[:8])
    if n <= 0 or 8 + n > len(data):
        raise CheckpointError("checkpoint: not a safetensors file (bad header length)")
    try:
        meta = json.loads(data[8 : 8 + n]).get("__metadata__") or {}
        header = json.loads(meta["softgrasp"])
    except (ValueError, KeyError, UnicodeDecodeError):
        raise CheckpointError("checkpoint: not a softgrasp checkpoint (no 'softgrasp' header)") from None
    if header.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint: format {header.get('format')!r} is not {FORMAT!r}")
    if header.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint: format version {header.get('format_version')} is not supported "
            f"(this code reads version {FORMAT_VERSION})"
        )
    cv = str(header.get("code_version", ""))
    if cv.split(".")[0] != CODE_VERSION.split(".")[0]:
        raise CheckpointError(
            f"checkpoint: written by model code version {cv!r}, incompatible with {CODE_VERSION!r}"
        )
    return header


def load_checkpoint(data: bytes, kind: str | None = None) -> tuple[dict, dict[str, torch.Tensor]]:
    """(header, tensors); with ``kind`` the checkpoint must be of that kind."""
    header = read_header(data)
    if kind is not None and header.get("kind") != kind:
        raise CheckpointError(
            f"checkpoint: expected a {kind!r} checkpoint, got kind {header.get('kind')!r}"
        )
    try:
        tensors = st_load(bytes(data))
    except Exception as exc:  # safetensors raises its own error types
        raise CheckpointError(f"checkpoint: corrupt tensor data ({exc})") from None
    return header, tensors


def load_state(module: torch.nn.Module, tensors: dict[str, torch.Tensor], prefix: str) -> None:
    """Load ``prefix.*`` tensors into ``module`` strictly; shape/key mismatches → CheckpointError."""
    state = {k[len(prefix) + 1 :]: v for k, v in tensors.items() if k.startswith(prefix + ".")}
    expected = module.state_dict()
    missing = sorted(set(expected) - set(state))
    extra = sorted(set(state) - set(expected))
    if missing or extra:
        raise CheckpointError(
            f"checkpoint: weights for {prefix!r} do not match the architecture "
            f"(missing {missing[:3]}, unexpected {extra[:3]})"
        )
    for k, v in expected.items():
        if tuple(state[k].shape) != tuple(v.shape):
            raise CheckpointError(
                f"checkpoint: shape mismatch for {prefix}.{k}: checkpoint {tuple(state[k].shape)}, "
                f"model {tuple(v.shape)}"
            )
    module.load_state_dict(state, strict=True)


def prefixed(module: torch.nn.Module, prefix: str) -> dict[str, torch.Tensor]:
    return {f"{prefix}.{k}": v for k, v in module.state_dict().items()}
