"""Predictor, checkpoints, callbacks, determinism and bad input of the model package."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import torch

from collector.geometry import PoseError, geodesic_angle
from model import (
    CheckpointError,
    DepthError,
    PairsDataset,
    Predictor,
    TrainingCancelled,
    TrainingDataError,
    evaluate_checkpoint,
    load_autoencoder,
    load_cfm,
    read_header,
    synthetic,
    train_autoencoder,
    train_cfm,
)
from model.checkpoint import save_checkpoint
from tests.integration.model_helpers import learned, tiny


def test_predictor_encode_and_predict_shapes_and_trajectory():
    ds, ae, _, cfm, _ = learned()
    p = Predictor.from_bytes(ae, cfm)
    z = p.encode(ds.depth[3], float(ds.depth_scale[3]))
    assert z.shape == (128,) and z.dtype == np.float32
    pose, traj = p.predict(ds.rigid[12], z)
    assert pose.shape == (7,) and traj.shape == (21, 7)
    assert np.isclose(np.linalg.norm(pose[:4]), 1.0) and pose[0] >= 0
    assert np.allclose(np.linalg.norm(traj[:, :4], axis=1), 1.0)
    assert np.allclose(traj[0, 4:], ds.rigid[12, 4:], atol=1e-6)  # starts at the rigid pose
    assert geodesic_angle(traj[0, :4], ds.rigid[12, :4]) < 1e-4
    assert np.allclose(traj[-1], pose)
    pe, te = p.predict(ds.rigid[12], z, method="euler", steps=5)
    assert te.shape == (6, 7)
    pe50, _ = p.predict(ds.rigid[12], z, method="euler", steps=100)
    assert np.linalg.norm(pe50[4:] - pose[4:]) < 1e-3  # Euler converges to dopri5
    assert np.linalg.norm(pose[4:] - ds.rigid[12, 4:]) > 1e-3  # and it actually moved


def test_batch_prediction_equals_single_predictions():
    ds, ae, _, cfm, _ = learned()
    p = Predictor.from_bytes(ae, cfm)
    lat = p.encode_batch(ds.depth, ds.depth_scale)
    idx = np.arange(0, 60, 3)
    poses, trajs = p.predict_batch(ds.rigid[idx], lat[ds.capture_index[idx]])
    assert poses.shape == (20, 7) and trajs.shape == (20, 21, 7)
    for k in (0, 7, 19):
        single, _ = p.predict(ds.rigid[idx[k]], lat[ds.capture_index[idx[k]]])
        assert np.allclose(single, poses[k], atol=1e-4)
    assert np.allclose(p.encode(ds.depth[5], ds.depth_scale[5]), lat[5], atol=1e-5)


def test_predict_rejects_bad_input():
    ds, ae, cfm = tiny()
    p = Predictor.from_bytes(ae, cfm)
    z = p.encode(ds.depth[0], 0.001)
    with pytest.raises(PoseError, match="norm"):
        p.predict([2.0, 0, 0, 0, 0, 0, 0.4], z)
    with pytest.raises(PoseError, match="NaN"):
        p.predict([1.0, 0, 0, 0, np.nan, 0, 0.4], z)
    with pytest.raises(ValueError, match="latent"):
        p.predict(ds.rigid[0], z[:64])
    with pytest.raises(ValueError, match="method"):
        p.predict(ds.rigid[0], z, method="rk4")
    with pytest.raises(DepthError, match="uint16"):
        p.encode(ds.depth[0].astype(np.float32), 0.001)
    with pytest.raises(DepthError, match="shape"):
        p.encode(ds.depth[:2], 0.001)


def test_checkpoints_round_trip_and_carry_their_metadata():
    ds, ae, cfm = tiny()
    h = read_header(cfm)
    assert h["kind"] == "cfm" and h["config"]["rot_mode"] == "quat_lerp"
    assert h["dataset_fingerprint"] == ds.fingerprint()
    assert h["ae_sha256"] == load_autoencoder(ae).sha256
    assert len(h["split"]["val_pair_ids"]) > 0 and len(h["split"]["unseen_objects"]) == 1
    b = load_cfm(cfm)
    assert b.flow.pose_stats.dim == 7 and b.delta is not None and b.mean_offset is not None
    assert read_header(ae)["config"]["arch"]["latent_dim"] == 128


def _tamper(data: bytes, **changes) -> bytes:
    (n,) = struct.unpack("<Q", data[:8])
    head = json.loads(data[8 : 8 + n])
    meta = json.loads(head["__metadata__"]["softgrasp"])
    meta.update(changes)
    head["__metadata__"]["softgrasp"] = json.dumps(meta)
    raw = json.dumps(head).encode()
    raw += b" " * ((8 - len(raw) % 8) % 8)
    return struct.pack("<Q", len(raw)) + raw + data[8 + n :]


def test_loading_rejects_mismatched_kind_mode_version_and_shape():
    ds, ae, cfm = tiny()
    with pytest.raises(CheckpointError, match="expected a 'cfm' checkpoint"):
        load_cfm(ae)
    with pytest.raises(CheckpointError, match="expected a 'autoencoder'"):
        load_autoencoder(cfm)
    with pytest.raises(CheckpointError, match="rot_mode is 'quat_lerp', expected 'so3_geodesic'"):
        Predictor.from_bytes(ae, cfm, rot_mode="so3_geodesic")
    with pytest.raises(CheckpointError, match="format version 99"):
        load_cfm(_tamper(cfm, format_version=99))
    with pytest.raises(CheckpointError, match="code version"):
        load_cfm(_tamper(cfm, code_version="7.0"))
    h = read_header(cfm)
    cfg = dict(h["config"])
    cfg["arch"] = dict(cfg["arch"], hidden=[32, 16])
    with pytest.raises(CheckpointError, match="shape mismatch"):
        load_cfm(_tamper(cfm, config=cfg))
    cfg2 = dict(h["config"], rot_mode="so3_geodesic")
    with pytest.raises(CheckpointError, match="6"):
        load_cfm(_tamper(cfm, config=cfg2))
    with pytest.raises(CheckpointError, match="not a safetensors|too short"):
        load_cfm(b"garbage")
    other = save_checkpoint("autoencoder", {}, {"config": {}})
    with pytest.raises(CheckpointError, match="autoencoder config"):
        load_autoencoder(other)


def test_cfm_refuses_a_different_autoencoder():
    ds, ae, cfm = tiny()
    ae2, _ = train_autoencoder(ds, {"size": 16, "channels": [8, 16], "epochs": 1, "seed": 5, "threads": 1})
    with pytest.raises(CheckpointError, match="trained on autoencoder"):
        Predictor.from_bytes(ae2, cfm)


def test_training_is_deterministic_for_a_seed():
    ds, ae, _ = tiny()
    cfg = {"epochs": 4, "holdout_objects": 0, "hidden": [16, 16], "threads": 1, "eval_method": "euler",
           "eval_steps": 2, "train_delta": False}
    a, ma = train_cfm(ds, ae, cfg)
    b, mb = train_cfm(ds, ae, cfg)
    c, _ = train_cfm(ds, ae, dict(cfg, seed=1))
    wa, wb, wc = (load_cfm(x).flow.net.state_dict() for x in (a, b, c))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    assert ma["history"] == mb["history"]


def test_progress_and_cancel_callbacks():
    ds, ae, _ = tiny()
    seen = []
    train_cfm(ds, ae, {"epochs": 5, "hidden": [16, 16], "threads": 1, "eval_method": "euler",
                       "eval_steps": 2, "val_every": 1}, progress=seen.append)
    cfm_ticks = [s for s in seen if s["stage"] == "cfm"]
    assert [s["epoch"] for s in cfm_ticks] == [1, 2, 3, 4, 5]
    assert set(cfm_ticks[0]) == {"stage", "epoch", "epochs", "train_loss", "val_loss", "eta_s"}
    assert cfm_ticks[-1]["eta_s"] == 0.0 and cfm_ticks[0]["epochs"] == 5
    assert {s["stage"] for s in seen} >= {"encode", "cfm", "delta", "evaluate"}
    seen2 = []
    with pytest.raises(TrainingCancelled, match="cfm: cancelled at epoch 4/50"):
        train_cfm(ds, ae, {"epochs": 50, "hidden": [16, 16], "threads": 1}, progress=seen2.append,
                  should_cancel=lambda: sum(s["stage"] == "cfm" for s in seen2) >= 3)
    assert not any(s["stage"] == "delta" for s in seen2)  # stopped: nothing after the CFM stage
    ticks = []
    with pytest.raises(TrainingCancelled):
        train_autoencoder(ds, {"size": 16, "channels": [8, 16], "epochs": 50, "threads": 1},
                          progress=ticks.append, should_cancel=lambda: len(ticks) >= 2)
    assert len(ticks) == 2 and ticks[0]["stage"] == "autoencoder"


def test_so3_geodesic_mode_trains_and_predicts():
    ds, ae, _ = tiny()
    cfm, m = train_cfm(ds, ae, {"rot_mode": "so3_geodesic", "epochs": 5, "hidden": [16, 16], "threads": 1,
                                "eval_method": "euler", "eval_steps": 4})
    assert m["rot_mode"] == "so3_geodesic"
    p = Predictor.from_bytes(ae, cfm, rot_mode="so3_geodesic")
    assert p.cfm.flow.net.head.out_features == 6
    pose, traj = p.predict(ds.rigid[0], p.encode(ds.depth[0], 0.001))
    assert np.isclose(np.linalg.norm(pose[:4]), 1.0) and traj.shape == (21, 7)


def test_bad_training_input_is_rejected_clearly():
    ds, ae, _ = tiny()
    with pytest.raises(TrainingDataError, match="at least 3 pairs"):
        train_cfm(ds.subset(np.array([0, 1])), ae)
    with pytest.raises(TrainingDataError, match="holdout_objects"):
        train_cfm(ds, ae, {"holdout_objects": ["no_such_object"]})
    with pytest.raises(ValueError, match="unknown CFM option"):
        train_cfm(ds, ae, {"epoch": 3})
    with pytest.raises(ValueError, match="rot_mode"):
        train_cfm(ds, ae, {"rot_mode": "matrix"})
    with pytest.raises(TrainingDataError, match="pairs_dataset"):
        train_cfm([1, 2, 3], ae)
    with pytest.raises(CheckpointError):
        train_cfm(ds, b"not a checkpoint")
    with pytest.raises(TrainingDataError, match="at least 3 depth images"):
        train_autoencoder((ds.depth[:2], 0.001))
    with pytest.raises(DepthError, match="uint16"):
        train_autoencoder((ds.depth.astype(np.int32), 0.001))
    with pytest.raises(TrainingDataError, match="share one size"):
        train_autoencoder([(ds.depth[0], 0.001), (ds.depth[1][:8], 0.001), (ds.depth[2], 0.001)])


def test_evaluate_checkpoint_reports_splits_of_the_training_set(tmp_path):
    ds, ae, cfm = tiny()
    res = evaluate_checkpoint(ds, ae, cfm, method="euler", steps=2)
    assert {"all", "val", "unseen", "train"} <= set(res)
    assert res["all"]["cfm"]["n"] == len(ds)
    assert set(res["all"]) == {"cfm", "identity", "mean_offset", "delta", "cfm_shuffled"}
    other = synthetic.make_pairs(objects_per_category=1, captures_per_object=2, pairs_per_capture=2,
                                 image_size=16, seed=9)
    res2 = evaluate_checkpoint(other, ae, cfm, method="euler", steps=2)
    assert set(res2) == {"all"}  # a different dataset: no split breakdown
    assert isinstance(PairsDataset.from_npz(other.to_npz(tmp_path / "o.npz")), PairsDataset)
