"""Depth and colour images as PNG bytes.

Depth: 16-bit single-channel PNG, one unit = ``depth_scale`` metres, 0 = invalid.
Colour: 8-bit RGB PNG. A blob that already is a PNG is passed through byte for byte
(so its sha256 — the capture's identity — survives export and import); a ``.npy`` blob is
decoded and encoded as PNG.
"""

from __future__ import annotations

import io

import numpy as np

from app.dataset_io.schema import NPY_MAGIC, PNG_MAGIC, DatasetIOError


def encode_png(image: np.ndarray) -> bytes:
    """Lossless PNG of a uint16 HxW or uint8 HxWx3 (RGB) array."""
    import cv2

    arr = np.ascontiguousarray(image)
    if arr.ndim == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", arr)
    if not ok:  # pragma: no cover - cv2 only fails on unsupported dtypes
        raise DatasetIOError(f"could not encode a {arr.dtype} {arr.shape} image as PNG")
    return buf.tobytes()


def decode_png(data: bytes, field: str = "depth_png") -> np.ndarray:
    """PNG bytes → uint16 HxW (depth) or uint8 HxWx3 RGB; clear error on corrupt data."""
    import cv2

    if not data or not bytes(data[:8]) == PNG_MAGIC:
        raise DatasetIOError(f"{field}: not PNG data")
    arr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if arr is None:
        raise DatasetIOError(f"{field}: corrupt PNG data")
    if arr.ndim == 3:
        arr = cv2.cvtColor(arr[..., :3], cv2.COLOR_BGR2RGB)
    return arr


def blob_to_png(data: bytes, what: str) -> bytes:
    """A stored image blob as PNG bytes (PNG passes through unchanged)."""
    if data[:8] == PNG_MAGIC:
        return data
    if data[:6] == NPY_MAGIC:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
        return encode_png(arr)
    raise DatasetIOError(f"{what}: blob is neither PNG nor .npy; cannot export it")


def depth_blob_to_png(data: bytes, sha: str) -> bytes:
    return blob_to_png(data, f"depth blob {sha}")
