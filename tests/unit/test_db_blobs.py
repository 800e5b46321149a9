"""BlobStore: content addressing, durability steps, bad input."""

from __future__ import annotations

import hashlib
import os

import pytest

from db.blobs import BlobError, BlobNotFound, BlobStore


def test_put_get_layout_and_dedup(tmp_path):
    store = BlobStore(tmp_path / "blobs")
    data = b"depth" * 1000
    sha = store.put(data)
    assert sha == hashlib.sha256(data).hexdigest()
    assert store.path(sha) == tmp_path / "blobs" / sha[:2] / sha
    assert store.get(sha) == data and store.exists(sha) and store.verify(sha)
    assert store.put(data) == sha  # identical content stored once
    assert list(store.iter_shas()) == [sha] and store.count() == 1
    assert not list((tmp_path / "blobs").glob("*/.tmp-*"))  # no temp file left


def test_put_fsyncs_file_and_folder_before_returning(tmp_path, monkeypatch):
    synced = []
    real = os.fsync

    def spy(fd):
        synced.append(os.path.realpath(f"/proc/self/fd/{fd}"))
        return real(fd)

    monkeypatch.setattr(os, "fsync", spy)
    store = BlobStore(tmp_path)
    sha = store.put(b"label")
    assert any(".tmp-" in p for p in synced)  # the temp file, before the rename
    assert str(store.path(sha).parent) in synced  # the folder, after the rename


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    store = BlobStore(tmp_path)

    def boom(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError, match="disk full"):
        store.put(b"never")
    monkeypatch.undo()
    assert store.count() == 0
    assert not list(tmp_path.glob("*/.tmp-*"))


def test_bad_sha_and_missing_blob(tmp_path):
    store = BlobStore(tmp_path)
    with pytest.raises(BlobError) as exc:
        store.path("../../etc/passwd")
    assert exc.value.field == "sha"
    with pytest.raises(BlobNotFound):
        store.get("0" * 64)
    assert not store.exists("f" * 64)
    with pytest.raises(BlobError) as exc:
        store.put("text")  # type: ignore[arg-type]
    assert exc.value.field == "data"


def test_temp_files_are_not_blobs(tmp_path):
    store = BlobStore(tmp_path)
    sha = store.put(b"x")
    (store.path(sha).parent / ".tmp-deadbeef").write_bytes(b"partial")
    assert list(store.iter_shas()) == [sha]
    assert [p.name for p in store.iter_temp_files()] == [".tmp-deadbeef"]
    assert store.delete(sha) and not store.exists(sha) and not store.delete(sha)
