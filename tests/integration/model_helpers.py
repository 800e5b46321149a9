"""Shared, cheap training set-ups for the model tests (procedural depth, see model.synthetic)."""

from __future__ import annotations

from functools import lru_cache

import torch

from model import synthetic, train_autoencoder, train_cfm

# Small and fast: 32×32 images, a 3-stage AE, the full DESIGN §5 MLP for a few hundred epochs.
AE_CFG = {"size": 32, "channels": [8, 16, 32], "epochs": 40, "patience": None, "batch_size": 8,
          "lr": 3e-3, "val_fraction": 0.15, "threads": 1}
CFM_CFG = {"epochs": 200, "holdout_objects": 0, "patience": None, "batch_size": 256,
           "eval_method": "euler", "eval_steps": 10, "threads": 1}


@lru_cache(maxsize=1)
def learned():
    """(dataset, ae_bytes, ae_metrics, cfm_bytes, cfm_metrics), trained once per session."""
    torch.set_num_threads(1)
    # 8 pairs per capture: with 4, no method (CFM, Δ regressor) learned the box tilt rule on
    # held-out pairs for 3 of 4 seeds; with 8 the CFM removes about half of it for every seed.
    ds = synthetic.make_pairs(objects_per_category=2, captures_per_object=8, pairs_per_capture=8,
                              image_size=32, seed=0)
    ae, ae_m = train_autoencoder(ds, AE_CFG)
    cfm, cfm_m = train_cfm(ds, ae, CFM_CFG)
    return ds, ae, ae_m, cfm, cfm_m


@lru_cache(maxsize=1)
def tiny():
    """A barely trained AE + CFM pair for API/format tests (a second or two)."""
    torch.set_num_threads(1)
    ds = synthetic.make_pairs(objects_per_category=2, captures_per_object=2, pairs_per_capture=3,
                              image_size=16, seed=1)
    ae, _ = train_autoencoder(ds, {"size": 16, "channels": [8, 16], "epochs": 2, "patience": None,
                                   "threads": 1})
    cfm, _ = train_cfm(ds, ae, {"epochs": 3, "holdout_objects": 1, "hidden": [16, 16], "threads": 1,
                                "eval_method": "euler", "eval_steps": 2})
    return ds, ae, cfm
