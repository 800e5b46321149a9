"""Dataset export (``hf`` / ``npz`` / ``csv``) and import (``hf`` / ``npz``).

Public interface::

    export_dataset(engine, blobs, fmt, out, filters=None, force=False, progress=None)
        -> ExportResult
    import_dataset(engine, blobs, path, progress=None) -> ImportResult
    make_filters(objects=(), categories=(), operators=(), since=None, until=None,
                 success_only=False) -> ExportFilters

``engine`` / ``blobs`` are an :class:`app.context.AppContext`'s ``engine`` and ``blobs``.
Errors for the user are :class:`DatasetIOError` (a ``ValueError``) with a message naming
the file, row or field; nothing is written when one is raised.
"""

from app.dataset_io.exporter import ExportResult, export_dataset
from app.dataset_io.filters import ExportFilters, make_filters, parse_time
from app.dataset_io.importer import ImportResult, detect_format, import_dataset
from app.dataset_io.schema import (
    FORMATS,
    SCHEMA_VERSION,
    DatasetIOError,
    ExportExistsError,
    UnsupportedExportError,
)

__all__ = [
    "FORMATS", "SCHEMA_VERSION", "DatasetIOError", "ExportExistsError", "ExportFilters",
    "ExportResult", "ImportResult", "UnsupportedExportError", "detect_format",
    "export_dataset", "import_dataset", "make_filters", "parse_time",
]
