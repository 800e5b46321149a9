"""A tiny end-to-end run of the paper's experiment (collect → train → validate → report)."""

from __future__ import annotations

import json

import numpy as np
from PIL import Image

from app.experiment import CONDITIONS, ExperimentConfig, run_experiment


def test_tiny_experiment_writes_consistent_reports(tmp_path):
    import torch

    torch.set_num_threads(1)
    cfg = ExperimentConfig(seen=("cylinder_r30_h100",), unseen=("box_50x50x100",),
                           pairs_per_object=5, scenes_per_object=1, ae_epochs=2, ae_extra_scenes=1,
                           ae_max_time_s=10, cfm_epochs=40, workers=1)
    stages = []
    res = run_experiment(cfg, tmp_path, progress=lambda msg, frac: stages.append(frac))
    assert stages[-1] == 1.0 and stages == sorted(stages)
    assert res["n_pairs"] == 5
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["results"] == json.loads(json.dumps(res["results"]))
    n_scenes = len(res["validation_poses"])
    assert n_scenes == 2 and res["n_trials"] == 4 * n_scenes
    for cond in CONDITIONS:
        cell = res["results"][cond]
        assert cell["overall"]["n"] == n_scenes
        assert cell["seen"]["n"] + cell["unseen"]["n"] == n_scenes
        lo, hi = cell["overall"]["ci95"]
        assert 0.0 <= lo <= cell["overall"]["rate"] <= hi <= 1.0
    # the CFM moved the rigid pose (it is not the identity)
    for v in res["validation_poses"]:
        assert not np.allclose(v["rigid"], v["cfm"], atol=1e-4)
    md = (tmp_path / "results.md").read_text()
    assert md.startswith("| |") and "overall" in md and "CFM pose, Fin-ray" in md
    img = Image.open(tmp_path / "fig4.png")
    assert img.size[0] > 300 and img.size[1] > 200
