"""Proof that it learns: the correction depends on geometry seen only in the depth image.

Synthetic pairs (model.synthetic): cylinders need +3 cm along the approach, boxes need the
tilt removed, spheres need re-centring over the centroid. The CFM must clearly beat the
identity and mean-offset baselines on held-out pairs, and the CFM with conditions shuffled
across captures must be clearly worse than the CFM (the condition is used). The AE's latent
must carry the geometry: shuffling latents makes reconstruction clearly worse.
"""

from __future__ import annotations

import json

from tests.integration.model_helpers import learned


def test_cfm_beats_identity_and_mean_offset_on_held_out_pairs():
    _, _, _, _, m = learned()
    val = m["eval"]["val"]
    assert val["cfm"]["n"] >= 30
    cfm, ident, mean = val["cfm"], val["identity"], val["mean_offset"]
    assert cfm["trans_mm_mean"] < 0.75 * ident["trans_mm_mean"], json.dumps({k: v["trans_mm_mean"] for k, v in val.items()})
    assert cfm["trans_mm_mean"] < 0.75 * mean["trans_mm_mean"]
    assert cfm["within_1cm_10deg"] > ident["within_1cm_10deg"] + 0.1
    assert cfm["within_1cm_10deg"] > mean["within_1cm_10deg"] + 0.1
    # boxes: the tilt is largely removed (identity keeps all of it); seeds 0–3 gave
    # 0.46–0.60 of the identity's rotation error
    box_cfm = cfm["per_category"]["rectangular"]["rot_deg_mean"]
    box_id = ident["per_category"]["rectangular"]["rot_deg_mean"]
    assert box_cfm < 0.75 * box_id, (box_cfm, box_id)
    # cylinders get deeper: identity is 30 mm off, the CFM much less
    assert cfm["per_category"]["cylindrical"]["trans_mm_mean"] < 0.6 * ident["per_category"]["cylindrical"]["trans_mm_mean"]


def test_shuffled_conditions_are_clearly_worse():
    _, _, _, _, m = learned()
    for split in ("val", "train"):
        ev = m["eval"][split]
        assert ev["cfm_shuffled"]["trans_mm_mean"] > 1.4 * ev["cfm"]["trans_mm_mean"], split
        assert ev["cfm_shuffled"]["within_1cm_10deg"] < ev["cfm"]["within_1cm_10deg"] - 0.15, split


def test_metrics_report_every_baseline_per_object_and_category():
    ds, _, _, _, m = learned()
    assert set(m["eval"]["val"]) == {"cfm", "identity", "mean_offset", "delta", "cfm_shuffled"}
    assert set(m["eval"]["val"]["cfm"]["per_category"]) == {"cylindrical", "rectangular", "spherical"}
    assert set(m["eval"]["val"]["delta"]["per_object"]) <= set(ds.objects())
    assert m["n_train"] + m["n_val"] + m["n_unseen"] == len(ds)
    assert m["history"] and m["history"][-1]["val_loss"] is not None
    json.dumps(m, allow_nan=False)  # storable as a JSON column


def test_autoencoder_latent_carries_the_geometry():
    _, _, ae_m, _, _ = learned()
    assert ae_m["val_rmse_shuffled_mm"] > 1.8 * ae_m["val_rmse_mm"], ae_m
    assert ae_m["val_rmse_mm"] < 25.0  # heights up to 120 mm; an all-table guess is far worse
