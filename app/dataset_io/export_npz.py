"""``npz`` export: the trainer's pairs file (:mod:`model.dataset`, format ``softgrasp-pairs-1``)
plus what :mod:`app.dataset_io.importer` needs to rebuild a database from it.

Keys read by ``PairsDataset.from_npz`` (``softgrasp train --pairs FILE``)::

    rigid (N,7) f8, soft (N,7) f8, capture_index (N,) i8, depth (M,H,W) u2,
    depth_scale (M,) f8, object (N,) str, category (N,) str, pair_id (N,) i8,
    capture_id (M,) i8, intrinsics (M,) str (JSON), format () str = "softgrasp-pairs-1"

Extra keys (ignored by the trainer)::

    export_schema_version () i8      = schema.SCHEMA_VERSION
    export_format         () str     = "softgrasp-npz"
    records               (N,) str   JSON of each pair's record without images
                                     (see app.dataset_io.records)
    depth_png, depth_png_offsets     the exact depth PNG bytes of capture j are
                                     depth_png[offsets[j]:offsets[j+1]] (u1 / i8 (M+1,))
    color_png, color_png_offsets     same for colour (an empty slice = no colour)
    manifest              () str     JSON: exported_at, filters, counts (only key with a time)

``pair_id``/``capture_id`` are this database's ids. All depth images must share one size
(the trainer stacks them); a mixed-size selection is refused with the sizes found.
The zip entries are written with a fixed date, so equal content gives equal bytes except
``manifest.npy``; PNG entries are stored, the others deflated at level 1.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from app.dataset_io.images import decode_png
from app.dataset_io.schema import NPZ_FORMAT, SCHEMA_VERSION, DatasetIOError

TRAINER_FORMAT = "softgrasp-pairs-1"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def record_json(rec: dict) -> str:
    """A record without images and local ids, as canonical JSON (datetimes ISO 8601)."""
    out = {}
    for k, v in rec.items():
        if k.startswith("_") or k in ("depth_png", "color_png"):
            continue
        out[k] = v
    return json.dumps(out, sort_keys=True, separators=(",", ":"), default=_iso)


def _iso(v):
    if hasattr(v, "isoformat"):
        return v.isoformat()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _concat(chunks: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.zeros(len(chunks) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(c) for c in chunks])
    return np.frombuffer(b"".join(chunks), dtype=np.uint8).copy(), offsets


def build_arrays(records: list[dict], manifest: dict) -> dict[str, np.ndarray]:
    """The npz arrays for ``records`` (captures in first-use order)."""
    if not records:  # (export_dataset refuses this earlier with the filters named)
        raise DatasetIOError("npz export: no pairs (the trainer format cannot be empty)")
    cap_index: dict[str, int] = {}
    caps: list[dict] = []
    for r in records:
        if r["capture_sha"] not in cap_index:
            cap_index[r["capture_sha"]] = len(caps)
            caps.append(r)
    sizes = sorted({(int(c["height"]), int(c["width"])) for c in caps})
    if len(sizes) > 1:
        raise DatasetIOError(
            f"npz export: depth images of different sizes {sizes}; filter to one camera "
            "or use --format hf"
        )
    depth = np.stack([decode_png(c["depth_png"], f"capture {c['capture_sha']}")
                      for c in caps]).astype(np.uint16)
    depth_png, depth_off = _concat([c["depth_png"] for c in caps])
    color_png, color_off = _concat([c["color_png"] or b"" for c in caps])
    return {
        "rigid": np.array([r["rigid_pose"] for r in records], dtype=np.float64),
        "soft": np.array([r["soft_pose"] for r in records], dtype=np.float64),
        "capture_index": np.array([cap_index[r["capture_sha"]] for r in records], np.int64),
        "depth": depth,
        "depth_scale": np.array([c["depth_scale"] for c in caps], dtype=np.float64),
        "object": np.array([r["object"] or "" for r in records]).astype(str),
        "category": np.array([r["category"] or "other" for r in records]).astype(str),
        "pair_id": np.array([r.get("_pair_id", i) for i, r in enumerate(records)], np.int64),
        "capture_id": np.array([c.get("_capture_id", j) for j, c in enumerate(caps)], np.int64),
        "intrinsics": np.array([json.dumps(c["intrinsics"], sort_keys=True)
                                for c in caps]).astype(str),
        "format": np.array(TRAINER_FORMAT),
        "export_format": np.array(NPZ_FORMAT),
        "export_schema_version": np.array(SCHEMA_VERSION, dtype=np.int64),
        "records": np.array([record_json(r) for r in records]).astype(str),
        "depth_png": depth_png,
        "depth_png_offsets": depth_off,
        "color_png": color_png,
        "color_png_offsets": color_off,
        "manifest": np.array(json.dumps(manifest, sort_keys=True)),
    }


#: entries holding PNG bytes are already compressed: stored as they are
STORED_KEYS = ("depth_png", "color_png")


def write_npz(arrays: dict[str, np.ndarray], path: Path) -> None:
    """A ``.npz`` readable by ``np.load``, with fixed entry dates: PNG entries stored,
    the rest deflated at level 1 (fast; depth arrays still shrink ≈ 2–4×)."""
    with zipfile.ZipFile(path, "w") as zf:
        for key in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(arrays[key]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=ZIP_DATE)
            info.external_attr = 0o644 << 16
            if key in STORED_KEYS:
                info.compress_type = zipfile.ZIP_STORED
                zf.writestr(info, buf.getvalue())
            else:
                info.compress_type = zipfile.ZIP_DEFLATED
                zf.writestr(info, buf.getvalue(), compresslevel=1)
