"""``hf`` export: a Hugging Face ``datasets``-loadable folder.

Layout::

    OUT/
      README.md                      dataset card; its YAML ``configs`` block points
                                     ``datasets.load_dataset(OUT)`` at data/*.parquet
      softgrasp_export.json          manifest: format, schema_version, exported_at,
                                     filters, pair count, shards with sha256
      data/train-00000-of-0000N.parquet   one row per pair (:data:`ARROW_SCHEMA`)

Every parquet file also carries ``{"format": "softgrasp-hf", "schema_version": N}`` in its
Arrow schema metadata (key ``softgrasp``), so a lone shard is still recognisable. Only the
manifest holds the export time: re-exporting the same database gives byte-identical
parquet files and README.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from app.dataset_io.schema import (
    HF_FORMAT,
    MANIFEST_NAME,
    PARQUET_META_KEY,
    SCHEMA_VERSION,
    SHARD_ROWS,
)

POSE7 = pa.list_(pa.float64(), 7)
TS = pa.timestamp("us", tz="UTC")

INTRINSICS_TYPE = pa.struct([
    ("fx", pa.float64()), ("fy", pa.float64()), ("ppx", pa.float64()), ("ppy", pa.float64()),
    ("width", pa.int32()), ("height", pa.int32()), ("model", pa.string()),
    ("coeffs", pa.list_(pa.float64())),
])
TRIAL_TYPE = pa.struct([
    ("pose_source", pa.string()), ("gripper", pa.string()), ("pose", POSE7),
    ("outcome", pa.string()), ("outcome_source", pa.string()),
    ("suggested_outcome", pa.string()), ("measurements", pa.string()),
    ("blind", pa.bool_()), ("operator", pa.string()),
    ("created_at", TS), ("labelled_at", TS),
])

#: column → (Arrow type, description). Order = column order in the files.
COLUMNS: dict[str, tuple[pa.DataType, str]] = {
    "pair_uid": (pa.string(), "uuid4 of the pair; unique across stations (import key)"),
    "pair_created_at": (TS, "when the pair was saved (UTC)"),
    "pair_operator": (pa.string(), "name of the operator who saved the pair"),
    "object": (pa.string(), "object-library name of the captured object"),
    "category": (pa.string(), "cylindrical / rectangular / spherical / flat / other"),
    "object_mesh_ref": (pa.string(), "mesh reference, e.g. ycb:005_tomato_soup_can"),
    "object_mass": (pa.float64(), "object mass in kg (if known)"),
    "rigid_pose": (POSE7, "rigid-gripper grasp [qw,qx,qy,qz,tx,ty,tz], camera frame, m"),
    "soft_pose": (POSE7, "operator's Fin-ray grasp [qw,qx,qy,qz,tx,ty,tz], camera frame, m"),
    "proposal_rank": (pa.int32(), "rank of the rigid proposal on its capture (0 = best)"),
    "proposal_score": (pa.float64(), "proposer score of the rigid grasp"),
    "proposal_width": (pa.float64(), "rigid gripper opening width, m"),
    "proposal_height": (pa.float64(), "finger height, m (graspnet layout)"),
    "proposal_depth": (pa.float64(), "finger depth past the grasp centre along +x, m"),
    "proposal_pose": (POSE7, "the proposal's stored pose (normally = rigid_pose)"),
    "proposer": (pa.string(), "proposer name (builtin / anygrasp)"),
    "outcome": (pa.string(), "outcome of the latest trial of the pair (null: no trial)"),
    "n_trials": (pa.int32(), "number of trials of the pair"),
    "trials": (pa.list_(TRIAL_TYPE), "all trials of the pair, oldest first"),
    "capture_sha": (pa.string(), "sha256 of the depth blob: the capture's identity"),
    "capture_created_at": (TS, "when the depth image was captured (UTC)"),
    "capture_operator": (pa.string(), "operator who took the capture"),
    "capture_source": (pa.string(), "synthetic / replay / realsense / upload / import"),
    "capture_seed": (pa.int64(), "scene seed of a synthetic capture"),
    "width": (pa.int32(), "depth image width, px"),
    "height": (pa.int32(), "depth image height, px"),
    "depth_scale": (pa.float64(), "metres per depth unit"),
    "intrinsics": (INTRINSICS_TYPE, "pinhole intrinsics of the depth image"),
    "T_base_camera": (POSE7, "camera pose in the base frame (z up, table z=0)"),
    "object_pose": (POSE7, "T_base_object when known (simulation)"),
    "scene_spec": (pa.string(), "JSON SceneSpec of a synthetic capture"),
    "depth_png": (pa.binary(), "16-bit PNG depth image (units of depth_scale, 0 = invalid)"),
    "color_png": (pa.binary(), "8-bit RGB PNG colour image (null if none)"),
}


def arrow_schema() -> pa.Schema:
    meta = {PARQUET_META_KEY: json.dumps({"format": HF_FORMAT,
                                          "schema_version": SCHEMA_VERSION}).encode()}
    return pa.schema([(k, t) for k, (t, _) in COLUMNS.items()], metadata=meta)


ARROW_SCHEMA = arrow_schema()


def records_to_table(records: list[dict]) -> pa.Table:
    cols = {k: [r[k] for r in records] for k in COLUMNS}
    return pa.Table.from_pydict(cols, schema=ARROW_SCHEMA)


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_hf(records: list[dict], out: Path, manifest: dict) -> dict:
    """Write ``records`` as the folder above into ``out`` (which must be empty / absent).

    Returns the manifest written (with ``files``).
    """
    data = out / "data"
    data.mkdir(parents=True, exist_ok=True)
    n_shards = max(1, -(-len(records) // SHARD_ROWS))
    files = []
    for i in range(n_shards):
        chunk = records[i * SHARD_ROWS:(i + 1) * SHARD_ROWS]
        name = f"data/train-{i:05d}-of-{n_shards:05d}.parquet"
        path = out / name
        pq.write_table(records_to_table(chunk), path, compression="zstd",
                       row_group_size=100)
        files.append({"name": name, "rows": len(chunk), "sha256": _sha256_file(path)})
    manifest = dict(manifest, files=files)
    (out / "README.md").write_text(dataset_card(records, manifest), encoding="utf-8")
    (out / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n",
                                     encoding="utf-8")
    return manifest


def dataset_card(records: list[dict], manifest: dict) -> str:
    """README.md with the YAML front matter ``datasets`` reads (no export timestamp)."""
    objects: dict[str, int] = {}
    outcomes: dict[str, int] = {}
    for r in records:
        objects[r["object"] or "(none)"] = objects.get(r["object"] or "(none)", 0) + 1
        outcomes[r["outcome"] or "no trial"] = outcomes.get(r["outcome"] or "no trial", 0) + 1
    filters = manifest.get("filters") or {}
    active = {k: v for k, v in filters.items() if v not in (None, [], False)}
    lines = [
        "---",
        "configs:",
        "- config_name: default",
        "  data_files:",
        "  - split: train",
        "    path: data/train-*.parquet",
        "tags:",
        "- robotics",
        "- grasping",
        "- soft-gripper",
        "- flow-matching",
        "pretty_name: softgrasp rigid-to-Fin-ray grasp pairs",
        "---",
        "",
        "# softgrasp grasp pairs",
        "",
        "Pairs of a rigid parallel-jaw grasp (proposed by a grasp detector) and the grasp a",
        "human operator adjusted it to for a soft Fin-ray gripper, each with the depth image",
        "it was made on. Exported by softgrasp "
        f"(format `{manifest['format']}`, schema version {manifest['schema_version']}).",
        "",
        "```python",
        "import datasets",
        'ds = datasets.load_dataset("path/to/this/folder", split="train")',
        "```",
        "",
        f"- pairs: {len(records)}",
        "- objects: " + (", ".join(f"{k} ({v})" for k, v in sorted(objects.items())) or "none"),
        "- latest trial outcome: "
        + (", ".join(f"{k} ({v})" for k, v in sorted(outcomes.items())) or "none"),
        "- filters: " + (json.dumps(active, sort_keys=True) if active else "none (all pairs "
                         "that are not deleted)"),
        "",
        "## Conventions",
        "",
        "- Poses are 7 numbers `[qw, qx, qy, qz, tx, ty, tz]` (unit quaternion wxyz, qw >= 0,",
        "  metres). Grasp poses are in the OpenCV camera frame of their capture (x right,",
        "  y down, z forward); `T_base_camera` maps camera to base coordinates (base z up,",
        "  table at z = 0).",
        "- Grasp frame (GraspNet/AnyGrasp): x = approach, y = closing direction, z = finger",
        "  thickness; the translation is the centre between the fingers.",
        "- `depth_png` is a 16-bit PNG; metres = value * `depth_scale`; 0 = no reading.",
        "- Local database ids are not exported: a pair is identified by `pair_uid`, a capture",
        "  by `capture_sha` (sha256 of its depth blob).",
        "- Re-import with `softgrasp import <this folder>` (idempotent: pairs already present",
        "  are skipped).",
        "",
        "## Columns",
        "",
        "| column | type | meaning |",
        "|---|---|---|",
    ]
    for k, (t, desc) in COLUMNS.items():
        lines.append(f"| `{k}` | `{t}` | {desc} |")
    return "\n".join(lines) + "\n"
