"""Import refuses other formats, newer schema versions, corrupt parquet and bad rows with a
clear error, and the database (rows and blob files) is unchanged."""

from __future__ import annotations

import json
import shutil

import pyarrow.parquet as pq
import pytest

from app.dataset_io import DatasetIOError, UnsupportedExportError, export_dataset, import_dataset
from tests.integration.dataset_io_helpers import make_ctx, seed_station, table_counts


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_inputs")
    src = make_ctx(root / "src")
    seed_station(src, seed=4)
    export_dataset(src.engine, src.blobs, "hf", root / "hf")
    export_dataset(src.engine, src.blobs, "npz", root / "pairs.npz")
    export_dataset(src.engine, src.blobs, "csv", root / "pairs.csv")
    src.close()
    return root


@pytest.fixture
def target(tmp_path):
    """A station with data of its own: what must survive a failed import."""
    ctx = make_ctx(tmp_path / "target")
    seed_station(ctx, seed=5, prefix="t_")
    yield ctx
    ctx.close()


def _copy_hf(exports, tmp_path):
    dst = tmp_path / "hf"
    shutil.copytree(exports / "hf", dst)
    return dst, sorted((dst / "data").glob("*.parquet"))[0]


def _refused(target, path, exc, match):
    before = table_counts(target)
    with pytest.raises(exc, match=match):
        import_dataset(target.engine, target.blobs, path)
    assert table_counts(target) == before


def test_newer_schema_version_is_refused(exports, target, tmp_path):
    hf, shard = _copy_hf(exports, tmp_path)
    m = json.loads((hf / "softgrasp_export.json").read_text())
    m["schema_version"] = 99
    (hf / "softgrasp_export.json").write_text(json.dumps(m))
    _refused(target, hf, UnsupportedExportError, "schema version 99 is newer")

    # a lone shard carries its version in the parquet metadata
    table = pq.read_table(shard)
    meta = dict(table.schema.metadata)
    meta[b"softgrasp"] = json.dumps({"format": "softgrasp-hf", "schema_version": 7}).encode()
    lone = tmp_path / "lone.parquet"
    pq.write_table(table.replace_schema_metadata(meta), lone)
    _refused(target, lone, UnsupportedExportError, "schema version 7 is newer")


def test_other_formats_are_refused(exports, target, tmp_path):
    from model.dataset import PairsDataset

    _refused(target, exports / "pairs.csv", UnsupportedExportError, "csv exports .* cannot")
    junk = tmp_path / "notes.txt"
    junk.write_text("hello")
    _refused(target, junk, UnsupportedExportError, "not a softgrasp export")
    empty_dir = tmp_path / "empty"
    empty_dir.mkdir()
    _refused(target, empty_dir, UnsupportedExportError, "not a softgrasp hf export")
    # a trainer-only pairs file (no export records) cannot rebuild a database
    trainer = PairsDataset.from_npz(exports / "pairs.npz").to_npz(tmp_path / "trainer.npz")
    _refused(target, trainer, UnsupportedExportError, "only files written by `softgrasp export")
    # a parquet file that is not ours
    plain = tmp_path / "plain.parquet"
    pq.write_table(pq.read_table(sorted((exports / "hf" / "data").glob("*.parquet"))[0])
                   .replace_schema_metadata({}), plain)
    _refused(target, plain, UnsupportedExportError, "without softgrasp metadata")
    hf, _ = _copy_hf(exports, tmp_path / "fmt")
    m = json.loads((hf / "softgrasp_export.json").read_text())
    m["format"] = "softgrasp-npz"
    (hf / "softgrasp_export.json").write_text(json.dumps(m))
    _refused(target, hf, UnsupportedExportError, "format 'softgrasp-npz' is not 'softgrasp-hf'")


def test_corrupt_parquet_is_refused(exports, target, tmp_path):
    hf, shard = _copy_hf(exports, tmp_path)
    data = bytearray(shard.read_bytes())
    data[len(data) // 2: len(data) // 2 + 64] = b"\0" * 64
    shard.write_bytes(bytes(data))
    _refused(target, hf, DatasetIOError, "corrupt parquet file .*sha256")
    # without the manifest's checksum the parquet reader itself must notice
    (hf / "softgrasp_export.json").unlink()
    shard.write_bytes(bytes(data[: len(data) // 3]))
    _refused(target, hf, DatasetIOError, "corrupt or unreadable parquet")


def test_bad_rows_are_refused_and_nothing_is_written(exports, target, tmp_path):
    hf, shard = _copy_hf(exports, tmp_path)
    (hf / "softgrasp_export.json").unlink()
    table = pq.read_table(shard)
    rows = table.to_pylist()
    rows[-1]["soft_pose"] = [0.9, 0.1, 0.0, 0.0, 0.0, 0.0, 0.5]  # not a unit quaternion
    pq.write_table(type(table).from_pylist(rows, schema=table.schema), shard)
    _refused(target, hf, DatasetIOError, f"row {len(rows) - 1}: soft_pose: quaternion norm")
    rows[-1]["soft_pose"] = rows[0]["soft_pose"]
    rows[2]["depth_png"] = b"\x89PNG\r\n\x1a\n" + b"garbage"
    pq.write_table(type(table).from_pylist(rows, schema=table.schema), shard)
    _refused(target, hf, DatasetIOError, "row 2 depth_png: corrupt PNG")
    rows[2]["depth_png"] = rows[0]["depth_png"]
    rows[1]["pair_uid"] = "x" * 40  # longer than the column (PostgreSQL would refuse it)
    pq.write_table(type(table).from_pylist(rows, schema=table.schema), shard)
    _refused(target, hf, DatasetIOError, "row 1: pair_uid must be a text of 1–36 characters")


def test_corrupt_npz_is_refused(exports, target, tmp_path):
    bad = tmp_path / "bad.npz"
    raw = (exports / "pairs.npz").read_bytes()
    bad.write_bytes(raw[: len(raw) // 2])
    _refused(target, bad, DatasetIOError, "not a readable .npz|corrupt npz")


def test_cli_import_of_a_bad_file_exits_2_with_the_message(exports, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    env = {"SOFTGRASP_DATA_DIR": str(tmp_path / "data"), "PATH": "/usr/bin:/bin"}
    exe = str(Path(sys.executable).with_name("softgrasp"))
    r = subprocess.run([exe, "import", str(exports / "pairs.csv"), "-q"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.startswith("softgrasp: error: ") and "cannot be imported" in r.stderr
    assert "Traceback" not in r.stderr
