"""The paper's experiment, end to end, in simulation (issue 9).

1. **Collect**: the automatic operator (:mod:`app.autocollect`) makes ``pairs_per_object``
   pairs on each *seen* object, stored in a fresh database under ``out_dir/data``.
2. **Train**: the depth autoencoder on the pair captures' depth images plus
   ``ae_extra_scenes`` extra renders per seen object (the paper pre-trained it on more
   images than it had pairs), then the CFM on the pairs
   (model package; all training objects, no held-out split inside the CFM).
3. **Validate** on new scenes of the seen and of the *unseen* objects
   (scene seeds ``VALIDATION_SEED_BASE + …``, never used for collection): the proposer's
   **middle-ranked** rigid pose of each scene (rank ⌊n/2⌋, as the paper chose on purpose),
   executed three ways — ``rigid_on_finray`` (the rigid pose as is, Fin-ray gripper),
   ``cfm_on_finray`` (the CFM's mapped pose, Fin-ray gripper) and ``rigid_on_rigid`` (the
   rigid pose on the rigid gripper: is the proposer sound?) — plus ``top_rigid_on_rigid``
   (the top-ranked pose on the rigid gripper).
4. **Report**: counts and 95 % Wilson score intervals per condition × {overall, seen,
   unseen} × category; a Markdown table like the paper's, a bar chart like its Fig. 4 and
   JSON. The physics parameters (``collector.robot.params``) are fixed beforehand and are
   not tuned on these results.

Wilson interval for k successes of n at z = 1.96:
``(p + z²/2n ± z·sqrt(p(1−p)/n + z²/4n²)) / (1 + z²/n)``, p = k/n.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.intervals import wilson_interval

VALIDATION_SEED_BASE = 900_000
AE_SEED_BASE = 500_000  # extra depth-only scenes for the autoencoder (the paper pre-trained it
# on 865 images, more than the pair captures)
CONDITIONS = ("rigid_on_finray", "cfm_on_finray", "rigid_on_rigid", "top_rigid_on_rigid")
LABELS = {
    "rigid_on_finray": "rigid pose, Fin-ray",
    "cfm_on_finray": "CFM pose, Fin-ray",
    "rigid_on_rigid": "rigid pose, rigid gripper",
    "top_rigid_on_rigid": "top-ranked rigid pose, rigid gripper",
}
DEFAULT_SEEN = (
    "005_tomato_soup_can", "cylinder_r30_h100",     # cylindrical
    "004_sugar_box", "box_50x50x100",               # rectangular
    "017_orange", "sphere_r35",                     # spherical
    "plate_120x80x10", "026_sponge",                # flat
)
# One per category. Every default fits the 100 mm aperture from above (the first defaults,
# 002_master_chef_can, 008_pudding_box and plate_150x150x8, do not: 0 % in every condition);
# ``softgrasp experiment`` warns about such objects.
DEFAULT_UNSEEN = ("cylinder_r35_h80", "061_foam_brick", "013_apple", "042_adjustable_wrench")


@dataclass
class ExperimentConfig:
    seen: tuple[str, ...] = DEFAULT_SEEN
    unseen: tuple[str, ...] = DEFAULT_UNSEEN
    pairs_per_object: int = 15
    scenes_per_object: int = 10
    seed: int = 0
    ae_epochs: int = 80
    ae_max_time_s: float = 240.0
    cfm_epochs: int = 2000
    ae_extra_scenes: int = 10  # extra depth images per seen object for the autoencoder
    workers: int = 2

    @classmethod
    def quick(cls, seen, unseen, seed: int = 0) -> ExperimentConfig:
        return cls(tuple(seen), tuple(unseen), pairs_per_object=3, scenes_per_object=2,
                   seed=seed, ae_epochs=5, ae_max_time_s=30.0, cfm_epochs=200,
                   ae_extra_scenes=2)


wilson = wilson_interval  # 95 % Wilson score interval, see app.intervals


def _cell(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson(k, n)
    return {"success": k, "n": n, "rate": (k / n) if n else None, "ci95": [lo, hi]}


def _dataset(ctx):
    """PairsDataset of every live pair in the database (+ the capture list)."""
    from sqlmodel import select

    from app.services import load_images
    from collector.objects import get_object
    from db.models import Capture, GraspPair, ObjectInfo
    from model.dataset import PairsDataset

    with ctx.session() as s:
        pairs = list(s.exec(select(GraspPair).where(GraspPair.deleted_at.is_(None))))  # type: ignore[union-attr]
        caps = {c.id: c for c in s.exec(select(Capture))}
        objs = {o.id: o.name for o in s.exec(select(ObjectInfo))}
    cap_ids = sorted({p.capture_id for p in pairs})
    index = {c: i for i, c in enumerate(cap_ids)}
    depth = np.stack([load_images(ctx, caps[c])[0] for c in cap_ids])
    scales = np.array([caps[c].depth_scale for c in cap_ids], dtype=float)
    names = [objs.get(caps[p.capture_id].object_id, "unknown") for p in pairs]
    return PairsDataset(
        rigid=np.array([p.rigid_pose for p in pairs], dtype=float),
        soft=np.array([p.soft_pose for p in pairs], dtype=float),
        capture_index=np.array([index[p.capture_id] for p in pairs]),
        depth=depth,
        depth_scale=scales,
        object=np.array(names),
        category=np.array([get_object(n).category for n in names]),
        pair_id=np.array([p.id for p in pairs]),
        capture_id=np.array(cap_ids),
    )


def run_experiment(
    cfg: ExperimentConfig,
    out_dir: str | Path,
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, Any]:
    """Run the whole experiment; writes ``results.json``, ``results.md``, ``fig4.png``
    into ``out_dir`` and returns the results dict."""
    import torch

    from app.autocollect import auto_collect, normalise_depth
    from app.config import load_settings
    from app.context import build_context
    from collector.camera import make_scene, render_scene
    from collector.geometry import Pose
    from collector.grasping import propose_for_frame
    from collector.objects import get_object
    from collector.robot import params as P
    from collector.robot.parallel import TrialJob, run_trials
    from model.inference import Predictor
    from model.train_ae import train_autoencoder
    from model.train_cfm import train_cfm

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg, frac: None)
    for n in cfg.seen + cfg.unseen:
        get_object(n)
    torch.set_num_threads(1)

    ctx = build_context(load_settings(data_dir=str(out / "data")))
    say("collecting pairs", 0.0)
    rep = auto_collect(
        ctx, list(cfg.seen), cfg.pairs_per_object, seed=cfg.seed,
        progress=lambda p: say(f"collect {p['object']} {p['pairs']}/{p['target']}",
                               0.4 * p["done"] / max(1, p["total"])),
    )
    t_collect = time.perf_counter() - t0
    ds = _dataset(ctx)
    say("training autoencoder", 0.4)
    extra = [render_scene(make_scene([name], AE_SEED_BASE + cfg.seed * 10000 + oi * 100 + k))
             for oi, name in enumerate(cfg.seen) for k in range(cfg.ae_extra_scenes)]
    ae_depth = np.concatenate([ds.depth] + [f.depth[None] for f in extra])
    ae_scale = np.concatenate([ds.depth_scale, [f.depth_scale for f in extra]])
    ae_bytes, ae_metrics = train_autoencoder(
        (ae_depth, ae_scale),
        {"epochs": cfg.ae_epochs, "max_time_s": cfg.ae_max_time_s, "seed": cfg.seed, "threads": 1},
    )
    say("training CFM", 0.55)
    cfm_bytes, cfm_metrics = train_cfm(
        ds, ae_bytes,
        {"epochs": cfg.cfm_epochs, "holdout_objects": 0, "seed": cfg.seed, "train_delta": False,
         "threads": 1, "val_fraction": 0.2},
    )
    pred = Predictor.from_bytes(ae_bytes, cfm_bytes)
    t_train = time.perf_counter() - t0 - t_collect

    say("validation scenes", 0.65)
    jobs: list[TrialJob] = []
    meta: list[tuple[str, str, str, str]] = []  # condition, object, category, split
    pose_log: list[dict[str, Any]] = []
    for split, names in (("seen", cfg.seen), ("unseen", cfg.unseen)):
        for oi, name in enumerate(names):
            cat = get_object(name).category
            for k in range(cfg.scenes_per_object):
                sseed = VALIDATION_SEED_BASE + cfg.seed * 10000 + (oi + (0 if split == "seen"
                                                                       else 100)) * 100 + k
                spec = make_scene([name], sseed)
                frame = render_scene(spec)
                gg = propose_for_frame(frame, top=20)
                if len(gg) == 0:
                    continue
                rows = np.asarray(gg.grasp_group_array if hasattr(gg, "grasp_group_array")
                                  else gg.array)
                mrow, trow = rows[len(rows) // 2], rows[0]
                mid_raw = Pose.from_grasp_row(mrow)  # what the CFM sees (as in training)
                mid = normalise_depth(mid_raw, float(mrow[3]))  # executed as planned
                top = normalise_depth(Pose.from_grasp_row(trow), float(trow[3]))
                z = pred.encode(frame.depth, frame.depth_scale)
                cfm7, _traj = pred.predict(mid_raw.to_array7(), z)
                cfm = Pose.from_array7(cfm7)
                for cond, pose, grip in (
                    ("rigid_on_finray", mid, "finray"), ("cfm_on_finray", cfm, "finray"),
                    ("rigid_on_rigid", mid, "rigid"), ("top_rigid_on_rigid", top, "rigid"),
                ):
                    jobs.append(TrialJob.make(spec, pose, grip, sseed))
                    meta.append((cond, name, cat, split))
                pose_log.append({"object": name, "seed": sseed, "rigid": mid.to_list(),
                                 "cfm": cfm.to_list(), "top": top.to_list()})
    say(f"simulating {len(jobs)} trials", 0.75)
    t_sim0 = time.perf_counter()
    results = run_trials(jobs, workers=cfg.workers,
                         progress=lambda d, n: say(f"trial {d}/{n}", 0.75 + 0.25 * d / n))
    t_sim = time.perf_counter() - t_sim0

    table: dict[str, dict[str, Any]] = {}
    cats = sorted({m[2] for m in meta})
    for cond in CONDITIONS:
        rows_c = [(m, r) for m, r in zip(meta, results, strict=True) if m[0] == cond]
        entry: dict[str, Any] = {}
        for scope in ("overall", "seen", "unseen"):
            sel = [r.success for m, r in rows_c if scope == "overall" or m[3] == scope]
            entry[scope] = _cell(sum(sel), len(sel))
        for cat in cats:
            for split in ("seen", "unseen"):
                sel = [r.success for m, r in rows_c if m[2] == cat and m[3] == split]
                entry[f"{cat}/{split}"] = _cell(sum(sel), len(sel))
        per_obj = {}
        for name in cfg.seen + cfg.unseen:
            sel = [r.success for m, r in rows_c if m[1] == name]
            per_obj[name] = _cell(sum(sel), len(sel))
        entry["per_object"] = per_obj
        table[cond] = entry
    res = {
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.__dict__.items()},
        "physics_params_version": P.PARAMS_VERSION,
        "collection": rep.to_dict(),
        "n_pairs": int(len(ds)),
        "ae_metrics": {k: v for k, v in ae_metrics.items() if k != "history"},
        "cfm_metrics": {k: v for k, v in cfm_metrics.items() if k not in ("history", "eval")},
        "results": table,
        "categories": cats,
        "n_trials": len(jobs),
        "timing_s": {"collect": t_collect, "train": t_train, "simulate": t_sim,
                     "trials_per_s": len(jobs) / t_sim if t_sim > 0 else None,
                     "total": time.perf_counter() - t0},
        "validation_poses": pose_log,
    }
    (out / "results.json").write_text(json.dumps(res, indent=2, default=float))
    (out / "results.md").write_text(markdown_table(res))
    bar_chart(res, out / "fig4.png")
    say("done", 1.0)
    return res


def _pct(c: dict[str, Any]) -> str:
    if not c["n"]:
        return "–"
    return f"{100 * c['rate']:.0f} % ({c['success']}/{c['n']})"


def markdown_table(res: dict[str, Any]) -> str:
    """The paper's table: rows overall/seen/unseen/category seen·unseen; one column per
    condition; cells 'rate (k/n)'."""
    t = res["results"]
    cols = list(CONDITIONS)
    lines = ["| | " + " | ".join(LABELS[c] for c in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for scope in ["overall", "seen", "unseen"] + [f"{c}/{s}" for c in res["categories"]
                                                   for s in ("seen", "unseen")]:
        cells = [t[c][scope] for c in cols]
        if all(x["n"] == 0 for x in cells):
            continue
        lines.append(f"| {scope} | " + " | ".join(_pct(x) for x in cells) + " |")
    lines.append("")
    lines.append(f"{res['n_pairs']} training pairs; {res['n_trials']} simulated trials; "
                 f"95 % Wilson intervals in results.json; physics params v"
                 f"{res['physics_params_version']} (fixed before the run).")
    return "\n".join(lines) + "\n"


def bar_chart(res: dict[str, Any], path: str | Path) -> Path:
    """Fig. 4-like grouped bars: success rate per category (seen | unseen) for the rigid
    pose and the CFM pose on the Fin-ray gripper, with Wilson 95 % error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = res["results"]
    groups = [f"{c}/{s}" for c in res["categories"] for s in ("seen", "unseen")]
    groups = [g for g in groups if t["cfm_on_finray"][g]["n"]] + ["overall"]
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(groups)), 4))
    w = 0.38
    for j, (cond, colour) in enumerate((("rigid_on_finray", "#5a8cdc"),
                                        ("cfm_on_finray", "#eb8c28"))):
        rates = [t[cond][g]["rate"] or 0.0 for g in groups]
        lo = [r - t[cond][g]["ci95"][0] for r, g in zip(rates, groups, strict=True)]
        hi = [t[cond][g]["ci95"][1] - r for r, g in zip(rates, groups, strict=True)]
        x = np.arange(len(groups)) + (j - 0.5) * w
        ax.bar(x, rates, w, yerr=[lo, hi], capsize=3, color=colour, label=LABELS[cond])
    ax.set_xticks(np.arange(len(groups)), groups, rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title("Fin-ray gripper: rigid pose vs CFM (simulated)")
    ax.legend()
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
