"""``export_dataset`` — one entry point for the ``hf``, ``npz`` and ``csv`` exports.

An ``hf`` or ``npz`` export of zero pairs is refused (``datasets`` cannot load a parquet
file without rows; the trainer rejects an empty npz); a ``csv`` export then holds only the
header. Destination rules: ``out`` must not exist, or be empty, unless ``force=True``. With
``force`` an ``hf`` folder loses only what an export writes (``README.md``,
``softgrasp_export.json``, ``data/*.parquet``); other files in it are kept. Everything is
first written to a temporary sibling and moved into place at the end, so a failed export
leaves the destination as it was. The database is only read.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy.engine import Engine

from app.dataset_io.filters import ExportFilters
from app.dataset_io.records import iter_records
from app.dataset_io.schema import (
    CSV_FORMAT,
    FORMATS,
    HF_FORMAT,
    MANIFEST_NAME,
    NPZ_FORMAT,
    SCHEMA_VERSION,
    DatasetIOError,
    ExportExistsError,
)

FORMAT_NAMES = {"hf": HF_FORMAT, "npz": NPZ_FORMAT, "csv": CSV_FORMAT}


@dataclass
class ExportResult:
    format: str
    path: Path
    n_pairs: int
    n_captures: int
    manifest: dict


def _check_destination(out: Path, fmt: str, force: bool) -> None:
    if fmt == "hf":
        if out.exists() and not out.is_dir():
            raise DatasetIOError(f"{out}: exists and is not a folder (an hf export is a folder)")
        if out.is_dir() and any(out.iterdir()) and not force:
            raise ExportExistsError(f"{out}: folder exists and is not empty; "
                                    "choose another path or pass --force to overwrite")
    else:
        if out.is_dir():
            raise DatasetIOError(f"{out}: is a folder; a {fmt} export is one file")
        if out.exists() and out.stat().st_size > 0 and not force:
            raise ExportExistsError(f"{out}: file exists; choose another path or pass "
                                    "--force to overwrite")
    if out.parent.exists() and not out.parent.is_dir():
        raise DatasetIOError(f"{out.parent}: is not a folder")


def _remove_previous_hf(out: Path) -> None:
    for name in ("README.md", MANIFEST_NAME):
        (out / name).unlink(missing_ok=True)
    data = out / "data"
    if data.is_dir():
        for p in data.glob("*.parquet"):
            p.unlink()
        if not any(data.iterdir()):
            data.rmdir()


def export_dataset(
    engine: Engine,
    blobs,
    fmt: str,
    out: str | os.PathLike,
    filters: ExportFilters | None = None,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> ExportResult:
    """Export the pairs selected by ``filters`` as ``fmt`` (hf / npz / csv) to ``out``.

    Raises :class:`ExportExistsError` for a non-empty destination without ``force`` and
    :class:`DatasetIOError` for other bad input, before anything is written.
    """
    from app import __version__

    if fmt not in FORMATS:
        raise DatasetIOError(f"format: {fmt!r} is not one of {', '.join(FORMATS)}")
    out = Path(out)
    filters = filters or ExportFilters()
    _check_destination(out, fmt, force)
    records = list(iter_records(engine, blobs, filters, with_images=fmt != "csv",
                                progress=progress))
    if not records and fmt != "csv":
        # datasets cannot load a parquet file without rows, the trainer rejects an empty npz
        raise DatasetIOError(f"{fmt} export: no pairs match the filters "
                             f"({filters.to_dict() if not filters.is_empty() else 'none'}); "
                             "nothing was written")
    manifest = {
        "format": FORMAT_NAMES[fmt],
        "schema_version": SCHEMA_VERSION,
        "softgrasp_version": __version__,
        "exported_at": datetime.now(UTC).isoformat(),
        "filters": filters.to_dict(),
        "n_pairs": len(records),
        "n_captures": len({r["capture_sha"] for r in records}),
    }
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        if fmt == "hf":
            from app.dataset_io.export_hf import write_hf

            manifest = write_hf(records, tmp, manifest)
            if out.is_dir():
                _remove_previous_hf(out)
                for item in sorted(tmp.iterdir()):
                    target = out / item.name
                    if item.is_dir() and target.is_dir():
                        for sub in sorted(item.iterdir()):
                            os.replace(sub, target / sub.name)
                    else:
                        os.replace(item, target)
                shutil.rmtree(tmp)
            else:
                os.replace(tmp, out)
        elif fmt == "npz":
            from app.dataset_io.export_npz import build_arrays, write_npz

            write_npz(build_arrays(records, manifest), tmp)
            os.replace(tmp, out)
        else:
            from app.dataset_io.export_csv import write_csv

            write_csv(records, tmp)
            os.replace(tmp, out)
    finally:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()
    return ExportResult(fmt, out, manifest["n_pairs"], manifest["n_captures"], manifest)
