"""``csv`` export: one line per pair for spreadsheets (export only; import hf or npz).

Columns: ``pair_uid, pair_created_at (ISO 8601 UTC), pair_operator, object, category,
capture_sha, capture_created_at, proposal_rank, proposal_score, proposal_width,
proposer, outcome (latest trial; empty = no trial), n_trials``, then the poses as
``rigid_qw … rigid_tz`` and ``soft_qw … soft_tz`` (camera frame of the capture, metres),
then ``T_base_camera_qw … T_base_camera_tz``. Floats are written with ``repr`` (shortest
round-trip form), so the file is lossless for the poses.
"""

from __future__ import annotations

import csv
from pathlib import Path

POSE_SUFFIXES = ("qw", "qx", "qy", "qz", "tx", "ty", "tz")
SCALAR_COLUMNS = (
    "pair_uid", "pair_created_at", "pair_operator", "object", "category", "capture_sha",
    "capture_created_at", "proposal_rank", "proposal_score", "proposal_width", "proposer",
    "outcome", "n_trials",
)
POSE_COLUMNS = ("rigid_pose", "soft_pose", "T_base_camera")


def header() -> list[str]:
    cols = list(SCALAR_COLUMNS)
    for p in POSE_COLUMNS:
        prefix = p.removesuffix("_pose")
        cols += [f"{prefix}_{s}" for s in POSE_SUFFIXES]
    return cols


def _cell(v) -> str:
    if v is None:
        return ""
    if hasattr(v, "isoformat"):
        return v.isoformat()
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(records: list[dict], path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header())
        for r in records:
            row = [_cell(r[k]) for k in SCALAR_COLUMNS]
            for p in POSE_COLUMNS:
                row += [_cell(float(x)) for x in r[p]]
            w.writerow(row)
