"""Content-addressed blob store: ``<root>/<sha256[:2]>/<sha256>``.

A blob is written to a temporary file in its final folder, ``fsync``-ed, renamed into
place (atomic on POSIX) and the folder ``fsync``-ed, all before the row that references it
is committed — so after a crash at any moment a row never points at a missing or partial
file; the worst case is an orphan file, which ``softgrasp db check --sweep`` removes.
Identical content is stored once. Temporary names start with ``.tmp-`` and are never
valid shas.
"""

from __future__ import annotations

import hashlib
import os
import re
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

SHA_RE = re.compile(r"^[0-9a-f]{64}$")


class BlobError(ValueError):
    """A bad sha (``field`` names the input) or a missing blob."""

    def __init__(self, message: str, field: str = "sha") -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


class BlobNotFound(BlobError, KeyError):
    pass


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class BlobStore:
    """Files keyed by the sha256 of their content under ``root``."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    @staticmethod
    def check_sha(sha: str, field: str = "sha") -> str:
        if not isinstance(sha, str) or not SHA_RE.match(sha):
            raise BlobError("not a sha256 hex digest (64 lowercase hex characters)", field)
        return sha

    def path(self, sha: str) -> Path:
        """Where the blob ``sha`` lives (whether or not it exists)."""
        self.check_sha(sha)
        return self.root / sha[:2] / sha

    def exists(self, sha: str) -> bool:
        return self.path(sha).is_file()

    def put(self, data: bytes) -> str:
        """Store ``data`` durably; return its sha256. Idempotent for identical content."""
        if not isinstance(data, bytes | bytearray | memoryview):
            raise BlobError(f"expected bytes, got {type(data).__name__}", "data")
        data = bytes(data)
        sha = sha256_hex(data)
        final = self.path(sha)
        if final.is_file() and final.stat().st_size == len(data):
            return sha
        folder = final.parent
        folder_is_new = not folder.exists()
        folder.mkdir(parents=True, exist_ok=True)
        if folder_is_new:
            _fsync_dir(self.root)
        tmp = folder / f".tmp-{uuid.uuid4().hex}"
        try:
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, final)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(folder)
        return sha

    def get(self, sha: str) -> bytes:
        try:
            return self.path(sha).read_bytes()
        except FileNotFoundError:
            raise BlobNotFound(f"blob {sha} is missing from {self.root}", "sha") from None

    def size(self, sha: str) -> int:
        try:
            return self.path(sha).stat().st_size
        except FileNotFoundError:
            raise BlobNotFound(f"blob {sha} is missing from {self.root}", "sha") from None

    def verify(self, sha: str) -> bool:
        """True when the file exists and its content still hashes to ``sha``."""
        try:
            return sha256_hex(self.get(sha)) == sha
        except BlobNotFound:
            return False

    def delete(self, sha: str) -> bool:
        """Remove a blob (only for orphan sweeps); True when a file was removed."""
        p = self.path(sha)
        try:
            p.unlink()
        except FileNotFoundError:
            return False
        _fsync_dir(p.parent)
        return True

    def iter_shas(self) -> Iterator[str]:
        """Every stored sha (temporary files skipped)."""
        if not self.root.is_dir():
            return
        for folder in sorted(self.root.iterdir()):
            if not folder.is_dir() or len(folder.name) != 2:
                continue
            for f in sorted(folder.iterdir()):
                if SHA_RE.match(f.name) and f.name[:2] == folder.name:
                    yield f.name

    def iter_temp_files(self, min_age_s: float = 0.0) -> Iterator[Path]:
        """Leftover ``.tmp-*`` files from writes interrupted by a crash."""
        now = time.time()
        if not self.root.is_dir():
            return
        for f in self.root.glob("*/.tmp-*"):
            try:
                if now - f.stat().st_mtime >= min_age_s:
                    yield f
            except FileNotFoundError:
                continue

    def age_s(self, sha: str) -> float:
        return time.time() - self.path(sha).stat().st_mtime

    def count(self) -> int:
        return sum(1 for _ in self.iter_shas())
