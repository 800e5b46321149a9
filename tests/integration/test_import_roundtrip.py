"""Import: export → import into an empty database → export again gives identical files;
re-importing adds nothing; two stations merge; the npz export feeds the trainer."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.dataset_io import export_dataset, import_dataset
from tests.integration.dataset_io_helpers import db_truth, make_ctx, seed_station, table_counts


@pytest.fixture(scope="module")
def station_a(tmp_path_factory):
    ctx = make_ctx(tmp_path_factory.mktemp("station_a"))
    seed_station(ctx, seed=2)
    yield ctx
    ctx.close()


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _manifest_without_time(raw: bytes) -> dict:
    m = json.loads(raw)
    assert m.pop("exported_at")
    return m


def test_hf_round_trip_gives_identical_files(station_a, tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    export_dataset(station_a.engine, station_a.blobs, "hf", first)
    empty = make_ctx(tmp_path / "empty")
    try:
        res = import_dataset(empty.engine, empty.blobs, first)
        assert res.pairs_added == 7 and res.pairs_skipped == 0
        assert res.captures_added == 4 and sorted(res.operators_added) == ["alice", "bob"]
        export_dataset(empty.engine, empty.blobs, "hf", second)
        a, b = _files(first), _files(second)
        assert a.keys() == b.keys()
        for name in a:
            if name == "softgrasp_export.json":
                assert _manifest_without_time(a[name]) == _manifest_without_time(b[name])
            else:
                assert a[name] == b[name], f"{name} differs after export → import → export"
        # the rebuilt database holds the same values (not only the same files)
        ta, tb = db_truth(station_a), db_truth(empty)
        assert ta.keys() == tb.keys()
        for uid in ta:
            assert [t.outcome for t in ta[uid]["trials"]] == [t.outcome for t in tb[uid]["trials"]]
            assert ta[uid]["capture"].scene_spec == tb[uid]["capture"].scene_spec
            np.testing.assert_array_equal(ta[uid]["depth"], tb[uid]["depth"])
        # imported operators cannot log in
        from db.models import Operator
        with empty.session() as s:
            assert all(o.disabled for o in s.exec(__import__("sqlmodel").select(Operator)))
    finally:
        empty.close()


def test_reimport_adds_nothing_and_two_stations_merge(station_a, tmp_path):
    b = make_ctx(tmp_path / "station_b")
    try:
        seed_station(b, seed=3, prefix="b_")
        export_a, export_b = tmp_path / "a", tmp_path / "b"
        export_dataset(station_a.engine, station_a.blobs, "hf", export_a)
        export_dataset(b.engine, b.blobs, "hf", export_b)

        before = table_counts(b)
        own = set(db_truth(b))
        res = import_dataset(b.engine, b.blobs, export_b)  # its own export: nothing new
        assert res.pairs_added == 0 and res.pairs_skipped == 7
        assert table_counts(b) == before

        res = import_dataset(b.engine, b.blobs, export_a)
        assert res.pairs_added == 7 and res.captures_added == 4
        merged = table_counts(b)
        assert merged["grasppair"] == before["grasppair"] + 7
        assert import_dataset(b.engine, b.blobs, export_a).pairs_added == 0
        assert table_counts(b) == merged
        assert set(db_truth(b)) == set(db_truth(station_a)) | own
    finally:
        b.close()


def test_npz_feeds_the_trainer_and_round_trips(station_a, tmp_path):
    from model.dataset import PairsDataset

    first = tmp_path / "pairs.npz"
    res = export_dataset(station_a.engine, station_a.blobs, "npz", first)
    ds = PairsDataset.from_npz(first)  # the trainer's reader accepts the export
    truth = db_truth(station_a)
    assert len(ds) == res.n_pairs == len(truth)
    assert ds.n_images == 4
    with np.load(first) as z:
        records = [json.loads(t) for t in z["records"]]
        raw_rigid, raw_soft = z["rigid"], z["soft"]
    for i, rec in enumerate(records):
        t = truth[rec["pair_uid"]]
        np.testing.assert_array_equal(raw_rigid[i], t["pair"].rigid_pose)  # exact in the file
        np.testing.assert_array_equal(raw_soft[i], t["pair"].soft_pose)
        # the trainer's reader renormalises quaternions (1-ulp changes)
        np.testing.assert_allclose(ds.soft[i], t["pair"].soft_pose, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(ds.depth[ds.capture_index[i]], t["depth"])
        assert ds.depth_scale[ds.capture_index[i]] == t["capture"].depth_scale
        assert ds.object[i] == t["object"].name and ds.category[i] == t["object"].category

    empty = make_ctx(tmp_path / "empty")
    try:
        assert import_dataset(empty.engine, empty.blobs, first).pairs_added == len(truth)
        assert import_dataset(empty.engine, empty.blobs, first).pairs_added == 0
        second = tmp_path / "again.npz"
        export_dataset(empty.engine, empty.blobs, "npz", second)
        with np.load(first) as za, np.load(second) as zb:
            assert set(za.files) == set(zb.files)
            for key in za.files:
                if key in ("manifest", "pair_id", "capture_id"):  # time; local ids
                    continue
                np.testing.assert_array_equal(za[key], zb[key], err_msg=key)
        # hf from the npz-built database equals hf from the original (npz loses nothing)
        export_dataset(station_a.engine, station_a.blobs, "hf", tmp_path / "hf_a")
        export_dataset(empty.engine, empty.blobs, "hf", tmp_path / "hf_b")
        fa, fb = _files(tmp_path / "hf_a"), _files(tmp_path / "hf_b")
        assert {k: v for k, v in fa.items() if k.endswith(".parquet")} == \
            {k: v for k, v in fb.items() if k.endswith(".parquet")}
    finally:
        empty.close()


def test_csv_has_one_line_per_pair_with_pose_columns(station_a, tmp_path):
    import csv

    out = tmp_path / "pairs.csv"
    export_dataset(station_a.engine, station_a.blobs, "csv", out)
    rows = list(csv.DictReader(out.open()))
    truth = db_truth(station_a)
    assert len(rows) == len(truth)
    for row in rows:
        t = truth[row["pair_uid"]]
        soft = [float(row[f"soft_{k}"]) for k in ("qw", "qx", "qy", "qz", "tx", "ty", "tz")]
        rigid = [float(row[f"rigid_{k}"]) for k in ("qw", "qx", "qy", "qz", "tx", "ty", "tz")]
        assert soft == t["pair"].soft_pose and rigid == t["pair"].rigid_pose  # lossless
        assert row["object"] == t["object"].name
        assert row["outcome"] == (t["outcome"] or "")


def test_cli_export_then_import(station_a, tmp_path):
    src = station_a.settings.data_dir
    out = tmp_path / "cli_hf"
    env = {"SOFTGRASP_DATA_DIR": str(src), "PATH": "/usr/bin:/bin",
           "HF_DATASETS_OFFLINE": "1", "HF_HUB_OFFLINE": "1"}
    cmd = [str(Path(sys.executable).with_name("softgrasp"))]  # the installed entry point
    r = subprocess.run([*cmd, "export", "--format", "hf", str(out), "--category",
                        "cylindrical", "-q"], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    n = json.loads((out / "softgrasp_export.json").read_text())["n_pairs"]
    assert f"exported {n} pair(s)" in r.stdout and n > 0
    r = subprocess.run([*cmd, "export", "--format", "hf", str(out)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "not empty" in r.stderr and "--force" in r.stderr
    env2 = dict(env, SOFTGRASP_DATA_DIR=str(tmp_path / "dst"))
    r = subprocess.run([*cmd, "import", str(out), "-q"], env=env2, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"{n} pair(s) added, 0 already present" in r.stdout
