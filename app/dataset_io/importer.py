"""``import_dataset`` — an ``hf`` folder or an ``npz`` export back into a database.

Idempotent merge, keyed by station-independent identities:

* pair    — ``pair_uid``: a pair already present is skipped (with its trials);
* capture — sha256 of its depth PNG (``Capture.depth_blob``): reused when present;
* proposal— same capture, rank, proposer and pose: reused when present;
* object, operator — by name. A missing operator is created **disabled** with an
  unusable token hash (it only attributes the imported rows; an admin can enable it).

Everything is read and validated first (format, schema version, parquet integrity, every
pose, every image); then all rows are written in **one** transaction, so a bad file
leaves the database unchanged. Blob files are written before the rows that reference
them; a failure after that leaves at most orphan blobs, which ``softgrasp db check
--sweep`` removes.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from sqlalchemy.engine import Engine
from sqlalchemy.exc import SQLAlchemyError
from sqlmodel import select

from app.dataset_io.filters import parse_time
from app.dataset_io.images import decode_png
from app.dataset_io.schema import (
    HF_FORMAT,
    MANIFEST_NAME,
    NPZ_FORMAT,
    PARQUET_META_KEY,
    SCHEMA_VERSION,
    DatasetIOError,
    UnsupportedExportError,
)

REQUIRED = (
    "pair_uid", "pair_created_at", "rigid_pose", "soft_pose", "proposal_rank",
    "proposal_score", "proposal_width", "proposal_height", "proposal_depth", "capture_sha",
    "width", "height", "depth_scale", "intrinsics", "T_base_camera", "depth_png",
)


@dataclass
class ImportResult:
    path: Path
    format: str
    pairs_in_file: int = 0
    pairs_added: int = 0
    pairs_skipped: int = 0
    captures_added: int = 0
    captures_reused: int = 0
    proposals_added: int = 0
    trials_added: int = 0
    objects_added: list[str] = field(default_factory=list)
    operators_added: list[str] = field(default_factory=list)

    def summary(self) -> str:
        return (f"{self.pairs_added} pair(s) added, {self.pairs_skipped} already present; "
                f"{self.captures_added} capture(s) added, {self.captures_reused} reused; "
                f"{self.trials_added} trial(s); new objects: {len(self.objects_added)}, "
                f"new operators: {len(self.operators_added)}")


# --------------------------------------------------------------------------- reading


def _check_version(where: str, fmt: str | None, version, expected_fmt: str) -> None:
    if fmt != expected_fmt:
        raise UnsupportedExportError(f"{where}: format {fmt!r} is not {expected_fmt!r}")
    try:
        v = int(version)
    except (TypeError, ValueError):
        raise UnsupportedExportError(f"{where}: schema_version {version!r} is not an integer") \
            from None
    if v > SCHEMA_VERSION:
        raise UnsupportedExportError(
            f"{where}: schema version {v} is newer than this softgrasp supports "
            f"({SCHEMA_VERSION}); upgrade softgrasp to import it")
    if v < 1:
        raise UnsupportedExportError(f"{where}: schema version {v} is not valid")


def detect_format(path: Path) -> str:
    """``"hf"`` for an export folder or a parquet shard, ``"npz"`` for an npz file."""
    if path.is_dir():
        if (path / MANIFEST_NAME).is_file() or any((path / "data").glob("*.parquet")):
            return "hf"
        raise UnsupportedExportError(
            f"{path}: folder holds neither {MANIFEST_NAME} nor data/*.parquet; "
            "not a softgrasp hf export")
    if not path.exists():
        raise DatasetIOError(f"{path}: no such file or folder")
    with open(path, "rb") as f:
        head = f.read(4)
    if head == b"PAR1":
        return "hf"
    if head[:2] == b"PK":
        return "npz"
    if path.suffix.lower() == ".csv":
        raise UnsupportedExportError(
            f"{path}: csv exports are for spreadsheets and cannot be imported; "
            "import the hf folder or the npz file instead")
    raise UnsupportedExportError(
        f"{path}: not a softgrasp export (expected an hf folder, a .parquet shard or an .npz)")


def _read_parquet(path: Path, expected_sha: str | None) -> list[dict]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    if expected_sha is not None:
        h = hashlib.sha256(path.read_bytes()).hexdigest()
        if h != expected_sha:
            raise DatasetIOError(
                f"{path}: corrupt parquet file (sha256 {h[:12]}… does not match the "
                f"manifest's {expected_sha[:12]}…)")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise DatasetIOError(f"{path}: corrupt or unreadable parquet file ({exc})") from None
    meta = (table.schema.metadata or {}).get(PARQUET_META_KEY)
    if meta is None:
        raise UnsupportedExportError(f"{path}: parquet file without softgrasp metadata; "
                                     "not a softgrasp hf export")
    try:
        info = json.loads(meta)
    except ValueError:
        raise UnsupportedExportError(f"{path}: unreadable softgrasp metadata") from None
    _check_version(str(path), info.get("format"), info.get("schema_version"), HF_FORMAT)
    missing = [c for c in REQUIRED if c not in table.column_names]
    if missing:
        raise DatasetIOError(f"{path}: missing column(s) {', '.join(missing)}")
    return table.to_pylist()


def read_hf(path: Path) -> list[dict]:
    if path.is_file():
        return _read_parquet(path, None)
    manifest_path = path / MANIFEST_NAME
    shas: dict[str, str] = {}
    if manifest_path.is_file():
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise DatasetIOError(f"{manifest_path}: not valid JSON ({exc})") from None
        _check_version(str(manifest_path), manifest.get("format"),
                       manifest.get("schema_version"), HF_FORMAT)
        files = [path / f["name"] for f in manifest.get("files", [])]
        shas = {f["name"]: f.get("sha256") for f in manifest.get("files", [])}
        for p in files:
            if not p.is_file():
                raise DatasetIOError(f"{p}: listed in {MANIFEST_NAME} but missing")
    else:
        files = sorted((path / "data").glob("*.parquet"))
    records: list[dict] = []
    for p in files:
        records += _read_parquet(p, shas.get(p.relative_to(path).as_posix()))
    return records


def read_npz(path: Path) -> list[dict]:
    import zipfile

    try:
        z = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise DatasetIOError(f"{path}: not a readable .npz file ({exc})") from None
    with z:
        keys = set(z.files)
        if "export_format" not in keys:
            fmt = str(z["format"]) if "format" in keys else None
            raise UnsupportedExportError(
                f"{path}: npz without softgrasp export records (format {fmt!r}); only files "
                "written by `softgrasp export --format npz` can be imported")
        try:
            _check_version(str(path), str(z["export_format"]), z["export_schema_version"],
                           NPZ_FORMAT)
            need = ("records", "capture_index", "depth_png", "depth_png_offsets",
                    "color_png", "color_png_offsets")
            missing = [k for k in need if k not in keys]
            if missing:
                raise DatasetIOError(f"{path}: missing key(s) {', '.join(missing)}")
            texts = z["records"].tolist()
            ci = z["capture_index"].astype(np.int64)
            dbytes, doff = z["depth_png"].tobytes(), z["depth_png_offsets"].astype(np.int64)
            cbytes, coff = z["color_png"].tobytes(), z["color_png_offsets"].astype(np.int64)
        except (ValueError, zipfile.BadZipFile, OSError) as exc:
            raise DatasetIOError(f"{path}: corrupt npz entry ({exc})") from None
    if len(texts) != len(ci):
        raise DatasetIOError(f"{path}: records has {len(texts)} rows, capture_index {len(ci)}")
    records = []
    for i, text in enumerate(texts):
        try:
            rec = json.loads(text)
        except ValueError:
            raise DatasetIOError(f"{path}: records[{i}] is not valid JSON") from None
        j = int(ci[i])
        if not 0 <= j < len(doff) - 1:
            raise DatasetIOError(f"{path}: capture_index[{i}] = {j} out of range")
        rec["depth_png"] = dbytes[doff[j]:doff[j + 1]]
        color = cbytes[coff[j]:coff[j + 1]]
        rec["color_png"] = color or None
        records.append(rec)
    return records


# --------------------------------------------------------------------------- validation


#: longest value of each text field the tables accept (db/models.py max_length)
MAX_LEN = {
    "pair_uid": 36, "pair_operator": 64, "capture_operator": 64, "object": 128,
    "category": 16, "object_mesh_ref": 256, "proposer": 32, "capture_source": 16,
}
TRIAL_MAX_LEN = {"pose_source": 16, "gripper": 16, "outcome": 16, "outcome_source": 16,
                 "suggested_outcome": 16, "operator": 64}


def _check_text(tag: str, name: str, value, limit: int) -> None:
    if value is None:
        return
    least = 1 if name == "pair_uid" else 0
    if not isinstance(value, str) or not least <= len(value) <= limit:
        raise DatasetIOError(f"{tag}: {name} must be a text of {least}–{limit} characters, "
                             f"got {value!r:.80}")


def _validate(records: list[dict], where: Path) -> list[dict]:
    from collector.geometry import PoseError, validate_pose7
    from db.models import CATEGORY_VALUES, OUTCOME_VALUES

    out = []
    checked: dict[tuple[bytes, int, int], None] = {}  # depth PNGs decoded once per capture
    for i, r in enumerate(records):
        tag = f"{where}: row {i}"
        missing = [k for k in REQUIRED if r.get(k) is None]
        if missing:
            raise DatasetIOError(f"{tag}: missing value(s) for {', '.join(missing)}")
        for name, limit in MAX_LEN.items():
            _check_text(tag, name, r.get(name), limit)
        for t_i, t in enumerate(r.get("trials") or []):
            for name, limit in TRIAL_MAX_LEN.items():
                _check_text(tag, f"trials[{t_i}].{name}", t.get(name), limit)
        try:
            for k in ("rigid_pose", "soft_pose", "T_base_camera"):
                validate_pose7(r[k], field=k)
            for k in ("proposal_pose", "object_pose"):
                if r.get(k) is not None:
                    validate_pose7(r[k], field=k)
            for t_i, t in enumerate(r.get("trials") or []):
                validate_pose7(t["pose"], field=f"trials[{t_i}].pose")
                if t.get("outcome") not in OUTCOME_VALUES:
                    raise DatasetIOError(f"{tag}: trials[{t_i}].outcome {t.get('outcome')!r} "
                                         f"is not one of {OUTCOME_VALUES}")
        except PoseError as exc:
            raise DatasetIOError(f"{tag}: {exc}") from None
        if r.get("category") is not None and r["category"] not in CATEGORY_VALUES:
            raise DatasetIOError(f"{tag}: category {r['category']!r} is not one of "
                                 f"{CATEGORY_VALUES}")
        key = (hashlib.sha256(bytes(r["depth_png"])).digest(), int(r["height"]),
               int(r["width"]))
        if key not in checked:
            depth = decode_png(bytes(r["depth_png"]), f"row {i} depth_png")
            if depth.dtype != np.uint16 or depth.shape != key[1:]:
                raise DatasetIOError(
                    f"{tag}: depth_png is {depth.dtype} {depth.shape}, expected uint16 "
                    f"({r['height']}, {r['width']})")
            checked[key] = None
        if not (float(r["depth_scale"]) > 0 and np.isfinite(float(r["depth_scale"]))):
            raise DatasetIOError(f"{tag}: depth_scale must be finite and > 0")
        rec = dict(r)
        for k in ("pair_created_at", "capture_created_at"):
            rec[k] = parse_time(r.get(k), k)
        rec["trials"] = [
            dict(t, created_at=parse_time(t.get("created_at"), "trials.created_at"),
                 labelled_at=parse_time(t.get("labelled_at"), "trials.labelled_at"))
            for t in (r.get("trials") or [])
        ]
        out.append(rec)
    return out


# --------------------------------------------------------------------------- writing


def _intrinsics_dict(s: dict) -> dict:
    return {k: s.get(k) for k in ("fx", "fy", "ppx", "ppy", "width", "height", "model",
                                  "coeffs")}


def import_dataset(
    engine: Engine,
    blobs,
    path: str | os.PathLike,
    progress: Callable[[int, int], None] | None = None,
) -> ImportResult:
    """Merge the export at ``path`` into the database (see module docstring)."""
    path = Path(path)
    fmt = detect_format(path)
    raw = read_hf(path) if fmt == "hf" else read_npz(path)
    records = _validate(raw, path)
    result = ImportResult(path=path, format=fmt, pairs_in_file=len(records))

    try:
        _write(engine, blobs, records, result, progress)
    except SQLAlchemyError as exc:
        reason = getattr(exc, "orig", None) or exc
        raise DatasetIOError(f"{path}: the database refused the import, nothing was "
                             f"imported ({str(reason).strip().splitlines()[0]})") from None
    return result


def _write(engine: Engine, blobs, records: list[dict], result: ImportResult,
           progress: Callable[[int, int], None] | None) -> None:
    """All rows of ``records`` in one transaction (rolled back on any error)."""
    from db.engine import transaction
    from db.models import Capture, GraspPair, ObjectInfo, Operator, Proposal, Trial

    seen: set[str] = set()
    with transaction(engine) as s:
        uids = [r["pair_uid"] for r in records]
        present: set[str] = set()
        for k in range(0, len(uids), 500):
            present |= set(s.exec(select(GraspPair.uid).where(
                GraspPair.uid.in_(uids[k:k + 500]))).all())  # type: ignore[attr-defined]
        operators: dict[str, int] = {}
        objects: dict[str, int] = {}
        captures: dict[str, int] = {}

        def operator_id(name: str | None) -> int | None:
            if name is None:
                return None
            if name not in operators:
                op = s.exec(select(Operator).where(Operator.name == name)).first()
                if op is None:
                    op = Operator(name=name, role="operator", disabled=True,
                                  token_hash=hashlib.sha256(os.urandom(32)).hexdigest())
                    s.add(op)
                    s.flush()
                    result.operators_added.append(name)
                operators[name] = op.id  # type: ignore[assignment]
            return operators[name]

        def object_id(r: dict) -> int | None:
            name = r.get("object")
            if name is None:
                return None
            if name not in objects:
                obj = s.exec(select(ObjectInfo).where(ObjectInfo.name == name)).first()
                if obj is None:
                    obj = ObjectInfo(name=name, category=r.get("category") or "other",
                                     mesh_ref=r.get("object_mesh_ref") or "",
                                     mass=r.get("object_mass"))
                    s.add(obj)
                    s.flush()
                    result.objects_added.append(name)
                objects[name] = obj.id  # type: ignore[assignment]
            return objects[name]

        def capture_id(r: dict) -> int:
            png = bytes(r["depth_png"])
            sha = hashlib.sha256(png).hexdigest()
            if sha in captures:
                return captures[sha]
            cap = s.exec(select(Capture).where(Capture.depth_blob == sha)
                         .order_by(Capture.id)).first()
            if cap is None:
                blobs.put(png)
                color_sha = blobs.put(bytes(r["color_png"])) if r.get("color_png") else None
                spec = r.get("scene_spec")
                cap = Capture(
                    object_id=object_id(r),
                    operator_id=operator_id(r.get("capture_operator")),
                    source=r.get("capture_source") or "import",
                    depth_blob=sha, color_blob=color_sha,
                    width=int(r["width"]), height=int(r["height"]),
                    intrinsics=_intrinsics_dict(r["intrinsics"]),
                    depth_scale=float(r["depth_scale"]),
                    T_base_camera=[float(x) for x in r["T_base_camera"]],
                    object_pose=(None if r.get("object_pose") is None
                                 else [float(x) for x in r["object_pose"]]),
                    scene_spec=None if spec is None else json.loads(spec),
                    seed=r.get("capture_seed"),
                )
                if r.get("capture_created_at") is not None:
                    cap.created_at = r["capture_created_at"]
                s.add(cap)
                s.flush()
                result.captures_added += 1
            else:
                result.captures_reused += 1
            captures[sha] = cap.id  # type: ignore[assignment]
            return captures[sha]

        def proposal_id(r: dict, cap_id: int) -> int:
            pose = [float(x) for x in (r.get("proposal_pose") or r["rigid_pose"])]
            proposer = r.get("proposer") or "builtin"
            for p in s.exec(select(Proposal).where(
                    Proposal.capture_id == cap_id, Proposal.rank == int(r["proposal_rank"]),
                    Proposal.proposer == proposer)).all():
                if np.allclose(p.pose, pose, atol=1e-12, rtol=0):
                    return p.id  # type: ignore[return-value]
            p = Proposal(capture_id=cap_id, rank=int(r["proposal_rank"]),
                         score=float(r["proposal_score"]), width=float(r["proposal_width"]),
                         height=float(r["proposal_height"]), depth=float(r["proposal_depth"]),
                         pose=pose, proposer=proposer)
            s.add(p)
            s.flush()
            result.proposals_added += 1
            return p.id  # type: ignore[return-value]

        for i, r in enumerate(records):
            uid = r["pair_uid"]
            if uid in present or uid in seen:
                result.pairs_skipped += 1
            else:
                seen.add(uid)
                cap_id = capture_id(r)
                pair = GraspPair(
                    uid=uid, capture_id=cap_id, proposal_id=proposal_id(r, cap_id),
                    rigid_pose=[float(x) for x in r["rigid_pose"]],
                    soft_pose=[float(x) for x in r["soft_pose"]],
                    operator_id=operator_id(r.get("pair_operator")),
                    created_at=r["pair_created_at"],
                )
                s.add(pair)
                s.flush()
                for t in r["trials"]:
                    trial = Trial(
                        capture_id=cap_id, pair_id=pair.id,
                        pose_source=t.get("pose_source") or "manual",
                        gripper=t.get("gripper") or "finray",
                        pose=[float(x) for x in t["pose"]],
                        outcome=t["outcome"], outcome_source=t.get("outcome_source"),
                        suggested_outcome=t.get("suggested_outcome"),
                        measurements=(None if t.get("measurements") is None
                                      else json.loads(t["measurements"])),
                        blind=bool(t.get("blind")),
                        operator_id=operator_id(t.get("operator")),
                        labelled_at=t.get("labelled_at"),
                    )
                    if t.get("created_at") is not None:
                        trial.created_at = t["created_at"]
                    s.add(trial)
                    result.trials_added += 1
                result.pairs_added += 1
            if progress:
                progress(i + 1, len(records))


