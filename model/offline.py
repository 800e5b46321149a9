"""Offline evaluation of saved checkpoints on a pairs dataset (``softgrasp eval``).

Reports every method of :mod:`model.evaluation` (cfm, identity, mean_offset from the
checkpoint's training split, delta regressor stored in the checkpoint, cfm_shuffled) on
all pairs of the dataset; when the dataset is the one the CFM was trained on (same
fingerprint), also on its held-out pairs (``val``), unseen objects (``unseen``) and
training pairs (``train``) as recorded in the checkpoint.
"""

from __future__ import annotations

import numpy as np

from model.dataset import PairsDataset
from model.train_ae import load_autoencoder
from model.train_cfm import evaluate_all, load_cfm


def evaluate_checkpoint(
    pairs: PairsDataset,
    ae_bytes: bytes,
    cfm_bytes: bytes,
    method: str = "dopri5",
    steps: int = 10,
    shuffle_seed: int = 0,
) -> dict:
    """``{"all": {method: summary}, ("val", "unseen", "train" when the dataset matches)}``."""
    from model.inference import Predictor

    pred = Predictor(load_autoencoder(ae_bytes), load_cfm(cfm_bytes))
    cfm = pred.cfm
    latents = pred.encode_batch(pairs.depth, pairs.depth_scale)
    out = {
        "all": evaluate_all(
            cfm.flow, cfm.delta, cfm.mean_offset, pairs, np.arange(len(pairs)), latents, method, steps, shuffle_seed
        )
    }
    header = cfm.header
    if header.get("dataset_fingerprint") == pairs.fingerprint():
        split = header.get("split", {})
        ids = pairs.pair_id
        groups = {
            "val": np.flatnonzero(np.isin(ids, split.get("val_pair_ids", []))),
            "unseen": np.flatnonzero(np.isin(pairs.object, split.get("unseen_objects", []))),
            "train": np.flatnonzero(np.isin(ids, split.get("train_pair_ids", []))),
        }
        for name, idx in groups.items():
            r = evaluate_all(cfm.flow, cfm.delta, cfm.mean_offset, pairs, idx, latents, method, steps, shuffle_seed)
            if r:
                out[name] = r
    return out
