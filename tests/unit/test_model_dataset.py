"""PairsDataset validation and the .npz format."""

from __future__ import annotations

import numpy as np
import pytest

from model.dataset import DatasetError, PairsDataset
from model.synthetic import make_pairs


def _small() -> PairsDataset:
    return make_pairs(objects_per_category=1, captures_per_object=2, pairs_per_capture=2, image_size=16, seed=3)


def _fields(ds: PairsDataset) -> dict:
    return dict(rigid=ds.rigid, soft=ds.soft, capture_index=ds.capture_index, depth=ds.depth,
                depth_scale=ds.depth_scale, object=ds.object, category=ds.category)


def test_npz_round_trip_keeps_everything(tmp_path):
    ds = _small()
    path = ds.to_npz(tmp_path / "pairs.npz")
    back = PairsDataset.from_npz(path)
    assert len(back) == len(ds) == 12 and back.n_images == 6
    for key in ("rigid", "soft", "capture_index", "depth", "depth_scale", "object", "category", "pair_id"):
        assert np.array_equal(getattr(back, key), getattr(ds, key)), key
    assert back.depth.dtype == np.uint16
    assert back.fingerprint() == ds.fingerprint()
    z = np.load(path)
    assert {"rigid", "soft", "capture_index", "depth", "depth_scale", "object", "category"} <= set(z.files)


def test_fingerprint_changes_with_the_data():
    ds = _small()
    f = _fields(ds)
    f["soft"] = ds.soft.copy()
    f["soft"][0, 6] += 0.001
    assert PairsDataset(**f).fingerprint() != ds.fingerprint()


def test_subset_remaps_capture_index():
    ds = _small()
    sub = ds.subset(np.array([4, 5, 11]))
    assert len(sub) == 3 and sub.n_images == 2
    assert np.array_equal(sub.depth[sub.capture_index], ds.depth[ds.capture_index[[4, 5, 11]]])


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda f: f.update(rigid=f["rigid"][:0], soft=f["soft"][:0], capture_index=f["capture_index"][:0],
                            object=f["object"][:0], category=f["category"][:0]), "empty"),
        (lambda f: f["rigid"].__setitem__((1, 5), np.nan), r"rigid\[1\].*NaN"),
        (lambda f: f["soft"].__setitem__((2, 0), 3.0), r"soft\[2\].*norm"),
        (lambda f: f.update(depth=f["depth"].astype(np.float32)), "depth.*uint16"),
        (lambda f: f.update(depth=f["depth"][:, 0]), r"depth.*\(M, H, W\)"),
        (lambda f: f["capture_index"].__setitem__(0, 99), "capture_index"),
        (lambda f: f.update(depth_scale=f["depth_scale"][:2]), "depth_scale"),
        (lambda f: f.update(object=f["object"][:3]), "object"),
        (lambda f: f.update(rigid=f["rigid"][:, :6]), r"rigid.*\(N, 7\)"),
    ],
)
def test_bad_input_is_rejected_with_the_field_named(mutate, match):
    f = {k: np.array(v, copy=True) for k, v in _fields(_small()).items()}
    mutate(f)
    with pytest.raises(DatasetError, match=match):
        PairsDataset(**f)


def test_bad_files_name_the_file_and_key(tmp_path):
    with pytest.raises(DatasetError, match="no such file"):
        PairsDataset.from_npz(tmp_path / "missing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(DatasetError, match="junk.npz"):
        PairsDataset.from_npz(junk)
    f = _fields(_small())
    del f["category"]
    np.savez(tmp_path / "nocat.npz", **f)
    with pytest.raises(DatasetError, match="missing key.*category"):
        PairsDataset.from_npz(tmp_path / "nocat.npz")
