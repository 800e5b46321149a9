"""The ``retrain`` job: snapshot → autoencoder (train or reuse) → CFM → evaluation → register.

Steps
-----
1. **Snapshot** the live pairs (:mod:`app.worker.snapshot`) and fingerprint them.
2. **Autoencoder** — reused unless a rule below says retrain. Reuse candidate: the AE of
   the active CFM model, else the newest AE version. Retrain when
   * the job asks for it (``retrain_ae``), or no AE exists, or
   * the capture set changed enough: more than :data:`AE_RETRAIN_FRACTION` (20 %) of
     today's captures are newer than the AE's training set (``config.capture_id_max``).
   A new AE is trained on every capture's depth image (pairs are not needed) and
   registered as ``ModelVersion(kind="autoencoder")``.
3. **CFM** — :func:`model.train_cfm` on the snapshot with the chosen AE: one object held out
   ("unseen", when ≥ 4 objects), 20 % of the remaining pairs held out (``val``), the
   baselines (identity, mean offset, Δ regressor, shuffled-condition CFM) on the same split.
4. **Compare** with the active model on *the same* held-out pairs (val ∪ unseen): its
   predictions are computed here with its own checkpoint.
5. **Register**: the checkpoint blob is written (temp file, fsync, rename) *before* the
   ``ModelVersion`` row that references it is committed, so a crash never leaves a row
   pointing at a partial file; a crash before the commit leaves at most an orphan blob.
6. **Activation rule** (with ``settings.auto_activate``, default on): the new model becomes
   active when no model is active, or when its held-out score is lower than the active
   model's on the same pairs. Score = mean translation error [mm] + mean rotation error
   [deg] over val ∪ unseen (1 mm weighs as 1°). Otherwise an admin activates it from the
   dashboard. Activation loads the checkpoint first (:func:`app.registry.activate_model`).
"""

from __future__ import annotations

import logging
import math
import os
from typing import Any

import numpy as np
from sqlalchemy import select

from app.registry import activate_model, active_model_id
from app.worker.enqueue import RetrainConfig
from app.worker.handlers import JobCancelled, JobRun, register_job_handler
from app.worker.snapshot import all_capture_images, capture_counts, snapshot_pairs
from db.models import ModelVersion

log = logging.getLogger("softgrasp.worker")

AE_RETRAIN_FRACTION = 0.2
METHODS = ("cfm", "identity", "mean_offset", "delta", "cfm_shuffled")


def _progress_cb(run: JobRun):
    def cb(info: dict) -> None:
        run.progress(dict(info))

    return cb


# --------------------------------------------------------------------------- autoencoder
def choose_autoencoder(ctx: Any, cfg: RetrainConfig) -> tuple[ModelVersion | None, str]:
    """(AE version to reuse or None to train one, the reason)."""
    if cfg.retrain_ae:
        return None, "retrain requested"
    with ctx.session() as s:
        active = active_model_id(ctx.engine)
        ae = None
        if active is not None:
            mv = s.get(ModelVersion, active)
            if mv is not None and mv.parent_ae_id is not None:
                ae = s.get(ModelVersion, mv.parent_ae_id)
        if ae is None:
            ae = s.execute(select(ModelVersion).where(ModelVersion.kind == "autoencoder")
                           .order_by(ModelVersion.id.desc())).scalars().first()  # type: ignore[union-attr]
    if ae is None:
        return None, "no autoencoder yet"
    if not ctx.blobs.exists(ae.artifact_blob):
        return None, f"autoencoder {ae.id} checkpoint is missing"
    since = int((ae.config or {}).get("capture_id_max", 0))
    total, new = capture_counts(ctx, since)
    if total and new / total > AE_RETRAIN_FRACTION:
        return None, (f"{new} of {total} captures are newer than autoencoder {ae.id} "
                      f"(> {AE_RETRAIN_FRACTION:.0%})")
    return ae, f"reused autoencoder {ae.id} ({new} of {total} captures new)"


def train_new_autoencoder(run: JobRun, cfg: RetrainConfig) -> ModelVersion:
    from model import train_autoencoder

    ctx = run.ctx
    run.progress(stage="autoencoder", epoch=0, epochs=cfg.ae_epochs, force=True)
    depth, scales, cap_max, _ = all_capture_images(ctx)
    ae_cfg = {"epochs": cfg.ae_epochs, "seed": cfg.seed}
    ae_bytes, metrics = train_autoencoder((depth, scales), ae_cfg, progress=_progress_cb(run),
                                          should_cancel=run.should_cancel)
    sha = ctx.blobs.put(ae_bytes)  # durable before the row that references it
    from model import read_header

    header = read_header(ae_bytes)
    with ctx.transaction() as s:
        mv = ModelVersion(
            kind="autoencoder", artifact_blob=sha,
            config={"train": ae_cfg, "capture_id_max": cap_max, "n_images": int(depth.shape[0]),
                    "image_shape": list(depth.shape[1:])},
            metrics={k: v for k, v in metrics.items() if k != "history"},
            dataset_fingerprint=str(header.get("dataset_fingerprint", ""))[:64],
            job_id=run.job_id, active=False,
        )
        s.add(mv)
        s.flush()
        s.refresh(mv)
    return mv


# --------------------------------------------------------------------------- evaluation
def _split_summary(evals: dict, split: str) -> dict | None:
    e = evals.get(split)
    if not e:
        return None
    methods = {}
    for m in METHODS:
        if m in e and e[m].get("n"):
            methods[m] = {"pos_mm": e[m]["trans_mm_mean"], "rot_deg": e[m]["rot_deg_mean"],
                          "within_1cm_10deg": e[m]["within_1cm_10deg"]}
    n = next((v["n"] for v in e.values() if isinstance(v, dict) and "n" in v), 0)
    return {"n": int(n), "methods": methods}


def heldout_indices(ds: Any, header: dict) -> dict[str, np.ndarray]:
    """Pair indices of the new model's held-out splits: ``val``, ``unseen`` and their union."""
    split = header.get("split", {})
    val = np.isin(ds.pair_id, split.get("val_pair_ids", []))
    unseen = np.isin(ds.object, split.get("unseen_objects", []))
    return {"val": np.flatnonzero(val), "unseen": np.flatnonzero(unseen),
            "all": np.flatnonzero(val | unseen)}


def score_of(errors_mm: np.ndarray, errors_deg: np.ndarray) -> float:
    """Held-out score (lower is better): mean translation error [mm] + mean rotation error [deg]."""
    return float(np.mean(errors_mm) + np.mean(errors_deg))


def evaluate_model_on(ctx: Any, model_id: int, ds: Any,
                      splits: dict[str, np.ndarray]) -> dict | None:
    """Errors of model ``model_id`` on each index set of ``splits`` (None if it won't load)."""
    from app.registry import ModelLoadError, load_predictor
    from model.evaluation import pose_errors

    try:
        pred, _ = load_predictor(ctx, model_id)
    except (ModelLoadError, ValueError) as exc:
        log.warning("cannot compare with the active model: %s", exc)
        return None
    latents = pred.encode_batch(ds.depth, ds.depth_scale)
    out: dict[str, Any] = {"model_id": model_id}
    for name, idx in splits.items():
        if idx.size == 0:
            continue
        poses, _ = pred.predict_batch(ds.rigid[idx], latents[ds.capture_index[idx]], n_points=2)
        et, er = pose_errors(poses, ds.soft[idx])
        out[name] = {"n": int(idx.size), "pos_mm": float(et.mean()), "rot_deg": float(er.mean()),
                     "within_1cm_10deg": float(np.mean((et <= 10) & (er <= 10))),
                     "score": score_of(et, er)}
    return out if "all" in out else None


def new_model_score(evals: dict) -> float | None:
    """Score of the new CFM over val ∪ unseen from its per-split means (n-weighted)."""
    tot_t = tot_r = n = 0.0
    for split in ("val", "unseen"):
        m = evals.get(split, {}).get("cfm")
        if m and m.get("n"):
            tot_t += m["trans_mm_mean"] * m["n"]
            tot_r += m["rot_deg_mean"] * m["n"]
            n += m["n"]
    return (tot_t + tot_r) / n if n else None


# --------------------------------------------------------------------------- the job
def run_retrain(run: JobRun) -> dict[str, Any]:
    """Handler of ``retrain`` jobs (see module docstring)."""
    import torch

    import model

    ctx = run.ctx
    cfg = RetrainConfig(**run.config)
    torch.set_num_threads(int(getattr(ctx.settings, "worker_torch_threads", 0) or
                              max(1, (os.cpu_count() or 2) - 1)))
    try:
        run.progress(stage="snapshot", force=True)
        snap = snapshot_pairs(ctx)
        ds = snap.dataset
        fingerprint = snap.fingerprint
        run.check_cancel()
        ae_mv, ae_reason = choose_autoencoder(ctx, cfg)
        if ae_mv is None:
            ae_mv = train_new_autoencoder(run, cfg)
            ae_reason = f"trained autoencoder {ae_mv.id} ({ae_reason})"
        ae_bytes = ctx.blobs.get(ae_mv.artifact_blob)
        run.check_cancel()
        cfm_cfg = {"rot_mode": cfg.rot_mode, "epochs": cfg.epochs, "batch_size": cfg.batch_size,
                   "seed": cfg.seed, "split_seed": cfg.seed, "patience": cfg.patience or None}
        cfm_bytes, metrics = model.train_cfm(ds, ae_bytes, cfm_cfg, progress=_progress_cb(run),
                                             should_cancel=run.should_cancel)
    except model.TrainingCancelled as exc:
        raise JobCancelled(str(exc)) from None
    run.check_cancel()
    header = model.read_header(cfm_bytes)
    evals = metrics.get("eval", {})
    score = new_model_score(evals)
    run.progress(stage="compare", force=True)
    active_id = active_model_id(ctx.engine)
    active_eval = (evaluate_model_on(ctx, active_id, ds, heldout_indices(ds, header))
                   if active_id is not None else None)
    active_score = active_eval["all"]["score"] if active_eval else None
    unseen = list(metrics.get("unseen_objects", []))
    train_objects = sorted(set(ds.objects()) - set(unseen))
    heldout = {}
    for split, name in (("val", "pairs"), ("unseen", "objects")):
        summary = _split_summary(evals, split)
        if summary:
            if name == "objects":
                summary["objects"] = unseen
            if active_eval and split in active_eval:  # the active model, same pairs
                a = active_eval[split]
                summary["methods"]["active"] = {k: a[k] for k in
                                                ("pos_mm", "rot_deg", "within_1cm_10deg")}
            heldout[name] = summary
    auto = bool(getattr(ctx.settings, "auto_activate", True))
    if active_id is None:
        beats, why = True, "no model was active"
    elif active_eval is None:
        beats, why = False, f"active model {active_id} could not be evaluated"
    elif score is None:
        beats, why = False, "no held-out pairs to compare on"
    else:
        beats = score < active_score
        why = (f"held-out score {score:.2f} {'<' if beats else '≥'} {active_score:.2f} "
               f"of active model {active_id} (mm + deg, same {active_eval['all']['n']} pairs)")
    run.progress(stage="register", force=True)
    sha = ctx.blobs.put(cfm_bytes)  # fsynced + renamed before the row is committed
    stored = {
        "n_pairs": metrics.get("n_pairs"), "n_train": metrics.get("n_train"),
        "n_val": metrics.get("n_val"), "n_unseen": metrics.get("n_unseen"),
        "score": score, "heldout": heldout, "headline": metrics.get("headline", {}),
        "active_model_id": active_id, "active_score": active_score,
        "active_on_heldout": active_eval, "eval": evals,
        "epochs_run": metrics.get("epochs_run"), "best_epoch": metrics.get("best_epoch"),
        "time_s": metrics.get("time_s"), "autoencoder": ae_reason,
    }
    with ctx.transaction() as s:
        mv = ModelVersion(
            kind="cfm", artifact_blob=sha,
            config={"rot_mode": cfg.rot_mode, "epochs": cfg.epochs, "batch_size": cfg.batch_size,
                    "patience": cfg.patience,
                    "seed": cfg.seed, "train_objects": train_objects, "unseen_objects": unseen,
                    "max_pair_id": snap.max_pair_id, "job": run.config},
            metrics=_jsonable(stored), dataset_fingerprint=fingerprint[:64],
            parent_ae_id=ae_mv.id, job_id=run.job_id, active=False,
        )
        s.add(mv)
        s.flush()
        s.refresh(mv)
    new_id = int(mv.id)
    activated = False
    if auto and beats:
        try:
            activate_model(ctx, new_id)
            activated = True
        except Exception as exc:  # noqa: BLE001 - a model that fails to load stays inactive
            why = f"{why}; activation failed: {exc}"
    decision = (f"auto-activated: {why}" if activated
                else f"not activated: {why}" if auto else f"auto-activation off; {why}")
    with ctx.transaction() as s:
        row = s.get(ModelVersion, new_id)
        row.metrics = {**(row.metrics or {}), "activation": decision}
    msg = (f"model {new_id} registered ({len(ds)} pairs, {ae_reason}); {decision}")
    return {"result_model_id": new_id, "message": msg}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    return obj


register_job_handler("retrain", run_retrain)
