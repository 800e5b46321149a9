"""``GET /api/v1/export`` — download the pairs as a dataset (the dashboard's Export button).

Query: ``format`` = ``hf`` (default; a ``.zip`` of the Hugging Face folder — unzip it and
``datasets.load_dataset(folder)``), ``npz`` (the trainer's pairs file) or ``csv``; filters
as the CLI: ``object``, ``category``, ``operator`` (each repeatable), ``since``,
``until`` (ISO 8601, UTC when naive) and ``success_only``. Any authenticated operator may
export (reading only). Bad filters → 422 naming the field. The file is built in a
temporary folder that is removed once the response has been sent. The export runs in the
web process's thread pool (≈ 1 s per 100 pairs for hf); very large exports belong on the CLI.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from app.dataset_io import DatasetIOError, export_dataset, make_filters
from app.deps import ContextDep, CurrentOperator

router = APIRouter(tags=["export"])

MEDIA = {"hf": "application/zip", "npz": "application/octet-stream", "csv": "text/csv"}


def zip_folder(folder: Path, dest: Path) -> None:
    """Zip ``folder``'s files under a top-level folder of the same name (fixed dates)."""
    with zipfile.ZipFile(dest, "w", compression=zipfile.ZIP_STORED) as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file():
                info = zipfile.ZipInfo(f"{folder.name}/{p.relative_to(folder).as_posix()}",
                                       date_time=(1980, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                zf.writestr(info, p.read_bytes())


@router.get("/export", response_class=FileResponse,
            responses={200: {"content": {m: {} for m in MEDIA.values()},
                             "description": "the export file"}})
def export_pairs(
    ctx: ContextDep,
    operator: CurrentOperator,
    format: Literal["hf", "npz", "csv"] = "hf",
    object: list[str] = Query(default=[]),  # noqa: A002 - the public query name
    category: list[str] = Query(default=[]),
    operator_name: list[str] = Query(default=[], alias="operator"),
    since: str | None = None,
    until: str | None = None,
    success_only: bool = False,
) -> FileResponse:
    try:
        filters = make_filters(objects=object, categories=category, operators=operator_name,
                               since=since, until=until, success_only=success_only)
    except DatasetIOError as exc:
        raise HTTPException(422, detail=str(exc)) from None
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    tmp = Path(tempfile.mkdtemp(prefix="softgrasp-export-"))
    try:
        name = f"softgrasp-{format}-{stamp}"
        if format == "hf":
            export_dataset(ctx.engine, ctx.blobs, "hf", tmp / name, filters)
            path = tmp / f"{name}.zip"
            zip_folder(tmp / name, path)
        else:
            path = tmp / f"{name}.{format}"
            export_dataset(ctx.engine, ctx.blobs, format, path, filters)
    except DatasetIOError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise HTTPException(422, detail=str(exc)) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return FileResponse(path, media_type=MEDIA[format], filename=path.name,
                        background=BackgroundTask(shutil.rmtree, tmp, ignore_errors=True))
