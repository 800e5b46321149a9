"""hf export: ``datasets.load_dataset`` reads it and every value equals the database."""

from __future__ import annotations

import json
from datetime import timedelta

import numpy as np
import pytest

from app.dataset_io import (
    DatasetIOError,
    ExportExistsError,
    export_dataset,
    make_filters,
)
from app.dataset_io.images import decode_png
from tests.integration.dataset_io_helpers import T0, db_truth, make_ctx, seed_station


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    ctx = make_ctx(tmp_path_factory.mktemp("station"))
    info = seed_station(ctx, seed=1)
    yield ctx, info
    ctx.close()


def _load(out):
    """load_dataset with a fresh cache: datasets' cache does not notice a re-export into
    the same folder (observed with datasets 5.2), and tests must not write to ~/.cache."""
    import uuid

    import datasets

    cache = out.parent / f".hf-cache-{uuid.uuid4().hex[:8]}"
    return datasets.load_dataset(str(out), split="train", cache_dir=str(cache))


def _as_utc(v):
    from datetime import UTC

    if hasattr(v, "to_pydatetime"):
        v = v.to_pydatetime()
    return v.replace(tzinfo=UTC) if v.tzinfo is None else v.astimezone(UTC)


def test_load_dataset_matches_every_value_in_the_database(station, tmp_path):
    ctx, info = station
    out = tmp_path / "hf"
    result = export_dataset(ctx.engine, ctx.blobs, "hf", out)
    truth = db_truth(ctx)
    assert info["deleted_uid"] not in truth
    assert result.n_pairs == len(truth) == 7  # 8 saved, 1 soft-deleted

    ds = _load(out)
    assert len(ds) == len(truth)
    assert info["deleted_uid"] not in ds["pair_uid"]
    times = [_as_utc(t) for t in ds["pair_created_at"]]
    assert times == sorted(times)  # export order = save order
    for row in ds:
        t = truth[row["pair_uid"]]
        pair, cap, prop, obj = t["pair"], t["capture"], t["proposal"], t["object"]
        assert _as_utc(row["pair_created_at"]) == pair.created_at
        assert row["pair_operator"] == t["operator"]
        assert row["object"] == obj.name and row["category"] == obj.category
        assert row["object_mesh_ref"] == obj.mesh_ref and row["object_mass"] == obj.mass
        assert row["rigid_pose"] == pair.rigid_pose
        assert row["soft_pose"] == pair.soft_pose
        assert row["proposal_rank"] == prop.rank
        assert row["proposal_score"] == prop.score
        assert row["proposal_width"] == prop.width and row["proposal_depth"] == prop.depth
        assert row["proposal_height"] == prop.height and row["proposer"] == prop.proposer
        assert row["proposal_pose"] == prop.pose
        assert row["outcome"] == t["outcome"]
        assert row["n_trials"] == len(t["trials"])
        for rt, dt in zip(row["trials"], t["trials"], strict=True):
            assert rt["outcome"] == dt.outcome and rt["pose"] == dt.pose
            assert json.loads(rt["measurements"]) == dt.measurements
            assert _as_utc(rt["created_at"]) == dt.created_at
        assert row["capture_sha"] == cap.depth_blob
        assert _as_utc(row["capture_created_at"]) == cap.created_at
        assert row["capture_operator"] == t["capture_operator"]
        assert row["capture_source"] == cap.source and row["capture_seed"] == cap.seed
        assert (row["width"], row["height"]) == (cap.width, cap.height)
        assert row["depth_scale"] == cap.depth_scale
        assert row["intrinsics"] == cap.intrinsics
        assert row["T_base_camera"] == cap.T_base_camera
        assert row["object_pose"] == cap.object_pose
        assert (json.loads(row["scene_spec"]) if row["scene_spec"] else None) == cap.scene_spec
        depth = decode_png(row["depth_png"])
        assert depth.dtype == np.uint16
        np.testing.assert_array_equal(depth, t["depth"])
        assert row["color_png"] == t["color_blob"]

    card = (out / "README.md").read_text()
    assert card.startswith("---\nconfigs:\n") and "path: data/train-*.parquet" in card
    manifest = json.loads((out / "softgrasp_export.json").read_text())
    assert manifest["format"] == "softgrasp-hf" and manifest["schema_version"] == 1
    assert manifest["n_pairs"] == 7 and len(manifest["files"]) == 1


def _uids(ctx, tmp_path, name, **kw):
    out = tmp_path / name
    export_dataset(ctx.engine, ctx.blobs, "hf", out, make_filters(**kw))
    return set(_load(out)["pair_uid"])


def test_filters_select_exactly_the_matching_pairs(station, tmp_path):
    ctx, _ = station
    truth = db_truth(ctx)

    def expect(pred):
        return {uid for uid, t in truth.items() if pred(t)}

    assert _uids(ctx, tmp_path, "obj", objects=["013_apple", "lab_mug"]) == expect(
        lambda t: t["object"].name in ("013_apple", "lab_mug"))
    assert _uids(ctx, tmp_path, "cat", categories=["cylindrical"]) == expect(
        lambda t: t["object"].category == "cylindrical")
    assert _uids(ctx, tmp_path, "op", operators=["bob"]) == expect(
        lambda t: t["operator"] == "bob")
    since, until = T0 + timedelta(hours=2), T0 + timedelta(hours=6)
    assert _uids(ctx, tmp_path, "time", since=since.isoformat(), until=until.isoformat()) == \
        expect(lambda t: since <= t["pair"].created_at < until)
    ok = _uids(ctx, tmp_path, "succ", success_only=True)
    assert ok == expect(lambda t: t["outcome"] == "success")
    assert 0 < len(ok) < len(truth)
    # success followed by a failure: the latest trial decides
    assert any([tr.outcome for tr in t["trials"]] == ["success", "failure"]
               and uid not in ok for uid, t in truth.items())
    assert _uids(ctx, tmp_path, "combo", categories=["cylindrical"], operators=["alice"]) == \
        expect(lambda t: t["object"].category == "cylindrical" and t["operator"] == "alice")


def test_bad_filters_are_refused_naming_the_field():
    with pytest.raises(DatasetIOError, match="category"):
        make_filters(categories=["squishy"])
    with pytest.raises(DatasetIOError, match="since"):
        make_filters(since="yesterday")
    with pytest.raises(DatasetIOError, match="before until"):
        make_filters(since="2026-12-02", until="2026-12-01")


def test_non_empty_destination_needs_force(station, tmp_path):
    ctx, _ = station
    out = tmp_path / "hf"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(ExportExistsError, match="--force"):
        export_dataset(ctx.engine, ctx.blobs, "hf", out)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]  # nothing written

    export_dataset(ctx.engine, ctx.blobs, "hf", out, force=True)
    assert len(_load(out)) == 7
    # a second forced export with a filter replaces the shards, keeps the unrelated file
    export_dataset(ctx.engine, ctx.blobs, "hf", out, make_filters(operators=["alice"]),
                   force=True)
    assert set(_load(out)["pair_operator"]) == {"alice"}
    assert (out / "notes.txt").read_text() == "keep me"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".hf.tmp")]

    f = tmp_path / "pairs.csv"
    f.write_text("x")
    with pytest.raises(ExportExistsError):
        export_dataset(ctx.engine, ctx.blobs, "csv", f)
    assert f.read_text() == "x"
    with pytest.raises(DatasetIOError, match="is a folder"):
        export_dataset(ctx.engine, ctx.blobs, "npz", out)


def test_empty_selection_is_refused_for_hf_and_npz(station, tmp_path):
    ctx, _ = station
    none = make_filters(objects=["no_such_object"])
    for fmt, out in (("hf", tmp_path / "hf"), ("npz", tmp_path / "p.npz")):
        with pytest.raises(DatasetIOError, match="no pairs match the filters"):
            export_dataset(ctx.engine, ctx.blobs, fmt, out, none)
        assert not out.exists()
    assert list(tmp_path.iterdir()) == []
    export_dataset(ctx.engine, ctx.blobs, "csv", tmp_path / "p.csv", none)
    assert (tmp_path / "p.csv").read_text().count("\n") == 1  # the header only
