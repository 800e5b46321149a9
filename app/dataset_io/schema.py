"""Export formats, their version numbers and the errors of :mod:`app.dataset_io`.

Every export carries a format name and a schema version:

* ``hf``  — folder; ``softgrasp_export.json`` (manifest) and the Arrow schema metadata of
  every parquet shard hold ``{"format": "softgrasp-hf", "schema_version": N}``.
* ``npz`` — one ``.npz`` file; its ``manifest`` entry holds ``{"format": "softgrasp-npz", ...}``.
* ``csv`` — one line per pair, export only (spreadsheets; not importable).

:data:`SCHEMA_VERSION` is bumped whenever a column is added, removed or changes meaning.
An importer refuses a newer version (written by a newer softgrasp) with a clear message.
"""

from __future__ import annotations

SCHEMA_VERSION = 1
HF_FORMAT = "softgrasp-hf"
NPZ_FORMAT = "softgrasp-npz"
CSV_FORMAT = "softgrasp-csv"
FORMATS = ("hf", "npz", "csv")
MANIFEST_NAME = "softgrasp_export.json"
PARQUET_META_KEY = b"softgrasp"
SHARD_ROWS = 500  # pairs per parquet shard (a depth PNG is ~100-400 kB)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
NPY_MAGIC = b"\x93NUMPY"


class DatasetIOError(ValueError):
    """A user-facing export/import error; the message names the file or field."""


class ExportExistsError(DatasetIOError):
    """The export destination exists and is not empty (pass ``force=True`` / ``--force``)."""


class UnsupportedExportError(DatasetIOError):
    """The input is not a softgrasp export, is of another format or of a newer schema."""
