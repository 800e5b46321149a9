"""`softgrasp train ae|cfm` and `softgrasp eval` on a pairs .npz (no database)."""

from __future__ import annotations

import json

import pytest

from app.cli import main
from model import Predictor, read_header, synthetic


@pytest.fixture(scope="module")
def pairs_file(tmp_path_factory):
    ds = synthetic.make_pairs(objects_per_category=2, captures_per_object=2, pairs_per_capture=3,
                              image_size=16, seed=2)
    return ds.to_npz(tmp_path_factory.mktemp("cli") / "pairs.npz"), ds


def test_train_cfm_from_pairs_file_writes_model_and_ae(pairs_file, tmp_path, capsys):
    path, ds = pairs_file
    out = tmp_path / "model.pt"
    small = json.dumps({"hidden": [16, 16], "eval_method": "euler", "eval_steps": 2})
    rc = main(["train", "cfm", "--pairs", str(path), "--out", str(out), "--epochs", "5", "--ae-epochs", "2",
               "--config", small, "--threads", "1", "--json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    ae_out = tmp_path / "model.ae.pt"
    assert summary["ae_out"] == str(ae_out) and out.is_file() and ae_out.is_file()
    assert summary["cfm"]["n_pairs"] == len(ds) and "val" in summary["cfm"]["eval"]
    assert read_header(out.read_bytes())["dataset_fingerprint"] == ds.fingerprint()
    p = Predictor.from_bytes(ae_out.read_bytes(), out.read_bytes())
    pose, _ = p.predict(ds.rigid[0], p.encode(ds.depth[0], 0.001), method="euler")
    assert pose.shape == (7,)

    rc = main(["eval", "--pairs", str(path), "--cfm", str(out), "--method", "euler", "--steps", "2", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["all"]["cfm"]["n"] == len(ds) and "identity" in res["all"] and "unseen" in res
    rc = main(["eval", "--pairs", str(path), "--cfm", str(out), "--method", "euler", "--steps", "2"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "[all]" in text and "mean_offset" in text and "cfm_shuffled" in text


def test_train_ae_then_cfm_with_given_ae(pairs_file, tmp_path, capsys):
    path, ds = pairs_file
    ae = tmp_path / "ae.pt"
    assert main(["train", "ae", "--pairs", str(path), "--out", str(ae), "--epochs", "2", "--size", "16",
                 "--config", '{"channels": [8, 16]}', "--quiet"]) == 0
    assert "val masked RMSE" in capsys.readouterr().out
    out = tmp_path / "m.pt"
    assert main(["train", "cfm", "--pairs", str(path), "--ae", str(ae), "--out", str(out), "--epochs", "3",
                 "--rot-mode", "so3_geodesic", "--holdout-objects", "0", "--quiet",
                 "--config", '{"hidden": [16, 16], "eval_method": "euler", "eval_steps": 2}']) == 0
    assert read_header(out.read_bytes())["config"]["rot_mode"] == "so3_geodesic"
    assert not (tmp_path / "m.ae.pt").exists()  # the given AE is used, none trained


def test_bad_input_gives_a_clear_error_and_writes_nothing(pairs_file, tmp_path, capsys):
    path, _ = pairs_file
    out = tmp_path / "never.pt"
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"nope")
    assert main(["train", "cfm", "--pairs", str(junk), "--out", str(out)]) == 2
    assert "junk.npz" in capsys.readouterr().err
    assert main(["train", "cfm", "--pairs", str(path), "--ae", str(tmp_path / "none.pt"), "--out", str(out)]) == 2
    assert "--ae: no such file" in capsys.readouterr().err
    assert main(["train", "cfm", "--pairs", str(path), "--ae", str(junk), "--out", str(out), "--quiet"]) == 2
    assert "cfm:" in capsys.readouterr().err
    assert main(["train", "cfm", "--pairs", str(path), "--out", str(out), "--config", "[1]"]) == 2
    assert "--config" in capsys.readouterr().err
    assert main(["train", "cfm", "--pairs", str(path), "--out", str(out), "--ae-epochs", "1", "--quiet",
                 "--holdout-objects", "nosuch"]) == 2
    assert "holdout_objects" in capsys.readouterr().err
    assert main(["eval", "--pairs", str(path), "--cfm", str(out)]) == 2
    assert not out.exists() and not (tmp_path / "never.ae.pt").exists()
    assert list(tmp_path.glob(".*.tmp")) == []
