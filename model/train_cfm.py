"""Train the CFM velocity field on paired grasps; baselines; held-out evaluation; loading.

Pipeline of :func:`train_cfm`:

1. Encode every capture's depth image with the given autoencoder (eval mode): c (M, 128).
2. Split: ``holdout_objects`` whole objects are held out ("unseen"); of the remaining
   pairs ``val_fraction`` are held out by pair (``split_by="pair"``, or by capture).
3. Standardisation statistics from the training pairs only.
4. Fit v_θ by MSE on straight paths between the given pairs (σ = 0, see
   :mod:`model.flow`), Adam with a cosine learning-rate decay to 5 % over ``epochs``
   (``lr_schedule="constant"`` to switch it off), full preloaded tensors (no DataLoader), near-equal
   batches (none of size one), seeded; early stopping on a fixed-t validation loss,
   keeping the best weights.
5. Baselines on the same split: identity, mean offset, direct Δ regressor (same MLP,
   inputs [G₀, c]), CFM with shuffled conditions.
6. Metrics on the held-out pairs (``val``), the unseen objects (``unseen``) and the
   training pairs (``train``), per object and per category.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from model.checkpoint import (
    CheckpointError,
    checkpoint_sha256,
    load_checkpoint,
    load_state,
    prefixed,
    save_checkpoint,
)
from model.dataset import PairsDataset
from model.evaluation import MeanOffset, compare, derangement, identity_predict
from model.flow import FlowModel
from model.normalization import Standardizer
from model.paths import check_rot_mode, prepare_pairs, quat_canonical, quat_normalize, velocity_dim
from model.train_ae import AEBundle, load_autoencoder
from model.training import (
    CancelFn,
    EarlyStopper,
    ProgressFn,
    Reporter,
    TrainingDataError,
    balanced_batches,
    heap_retained,
    make_adam,
    seeded,
    torch_threads,
)
from model.velocity import MLPArchitecture, VelocityField

VAL_T = 8  # fixed t values per validation pair: (k + 0.5) / VAL_T


@dataclass
class CFMConfig:
    """CFM training configuration (JSON-serialisable; pass a dict of these fields).

    rot_mode        "quat_lerp" (paper) or "so3_geodesic" (slerp path, 6-D velocity)
    hidden, norm    MLP hidden sizes (DESIGN §5: 128-256-256-128) and "batch"|"layer"|"none"
    epochs          maximum passes over the training pairs (paper: 2000)
    batch_size      pairs per step; batches are near-equal, never of one (≥ N → full batch)
    lr, lr_schedule Adam learning rate; "cosine" decay to 5 % over ``epochs`` or "constant"
    weight_decay    Adam L2 term;  cond_noise: std of Gaussian noise on standardised c (0 = off)
    val_fraction    share of each seen object's pairs held out (split_by "pair" or "capture")
    holdout_objects "auto" (1 object when ≥ 4 objects, else 0), a count, or a list of names
    split_seed/seed split and training seeds (training is deterministic for a seed)
    patience        early-stopping patience in epochs on the validation loss (None = off);
                    the validation loss is computed every ``val_every`` epochs at fixed t
    threads         torch threads while training (None: the caller's setting; the worker
                    uses cores − 1 so the web process keeps a core; 2 on an idle 2-core
                    machine is ≈ 1.45× faster than 1)
    engine          "fused" (one TorchScript call per step, see model.fused_step) or
                    "autograd" (loss.backward + torch.optim.Adam); same loss and update
    train_delta     also train the direct-Δ baseline (``delta_epochs``, default ``epochs``)
    eval_method     ODE solver for the held-out metrics ("dopri5" | "euler", ``eval_steps``)
    shuffle_seed    seed of the derangement used by the shuffled-condition baseline
    """

    rot_mode: str = "quat_lerp"
    hidden: tuple[int, ...] = (128, 256, 256, 128)
    norm: str = "batch"
    epochs: int = 2000
    batch_size: int = 256
    lr: float = 1e-3
    lr_schedule: str = "cosine"
    weight_decay: float = 0.0
    cond_noise: float = 0.0
    val_fraction: float = 0.2
    split_by: str = "pair"
    holdout_objects: int | list[str] | str = "auto"
    split_seed: int = 0
    seed: int = 0
    patience: int | None = 400
    val_every: int = 10
    threads: int | None = None
    engine: str = "fused"
    train_delta: bool = True
    delta_epochs: int | None = None
    eval_method: str = "dopri5"
    eval_steps: int = 10
    shuffle_seed: int = 0
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_any(cls, cfg) -> CFMConfig:
        if cfg is None:
            c = cls()
        elif isinstance(cfg, cls):
            c = cfg
        elif isinstance(cfg, dict):
            names = {f.name for f in dataclasses.fields(cls)}
            unknown = sorted(set(cfg) - names)
            if unknown:
                raise ValueError(f"config: unknown CFM option(s) {', '.join(unknown)}")
            d = dict(cfg)
            if "hidden" in d:
                d["hidden"] = tuple(int(h) for h in d["hidden"])
            c = cls(**d)
        else:
            raise TypeError(f"config: expected CFMConfig, dict or None, got {type(cfg).__name__}")
        check_rot_mode(c.rot_mode)
        if c.split_by not in ("pair", "capture"):
            raise ValueError(f"split_by: must be 'pair' or 'capture', got {c.split_by!r}")
        if not 0.0 <= c.val_fraction < 1.0:
            raise ValueError(f"val_fraction: must be in [0, 1), got {c.val_fraction}")
        if c.lr_schedule not in ("cosine", "constant"):
            raise ValueError(f"lr_schedule: must be 'cosine' or 'constant', got {c.lr_schedule!r}")
        if c.epochs < 1:
            raise ValueError(f"epochs: must be ≥ 1, got {c.epochs}")
        if c.engine not in ("fused", "autograd"):
            raise ValueError(f"engine: must be 'fused' or 'autograd', got {c.engine!r}")
        return c

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        return d


# --------------------------------------------------------------------------- splits


def make_splits(ds: PairsDataset, cfg: CFMConfig) -> dict[str, np.ndarray | list[str]]:
    """{"train", "val", "unseen"} pair indices and the list of held-out object names."""
    rng = np.random.default_rng(cfg.split_seed)
    objects = ds.objects()
    ho = cfg.holdout_objects
    if ho == "auto":
        ho = 1 if len(objects) >= 4 else 0
    if isinstance(ho, int | np.integer):
        if ho < 0 or ho >= len(objects):
            raise TrainingDataError(
                f"holdout_objects: cannot hold out {ho} of {len(objects)} objects (need ≥ 1 left to train on)"
            )
        unseen_objs = sorted(rng.choice(objects, size=int(ho), replace=False).tolist()) if ho else []
    elif isinstance(ho, list | tuple):
        unknown = sorted(set(ho) - set(objects))
        if unknown:
            raise TrainingDataError(f"holdout_objects: unknown object(s) {', '.join(unknown)}")
        unseen_objs = sorted(ho)
        if len(unseen_objs) >= len(objects):
            raise TrainingDataError("holdout_objects: all objects held out, none left to train on")
    else:
        raise TrainingDataError(f"holdout_objects: expected 'auto', an int or a list of names, got {ho!r}")
    is_unseen = np.isin(ds.object, unseen_objs)
    seen = np.flatnonzero(~is_unseen)
    val_mask = np.zeros(len(ds), bool)
    if cfg.val_fraction > 0:
        # stratified per object: each seen object gives ≈ val_fraction of its pairs
        for obj in dict.fromkeys(ds.object[seen].tolist()):
            idx = seen[ds.object[seen] == obj]
            if cfg.split_by == "capture":
                caps = np.unique(ds.capture_index[idx])
                rng.shuffle(caps)
                k = int(math.floor(len(caps) * cfg.val_fraction + rng.random()))
                val_mask[idx[np.isin(ds.capture_index[idx], caps[:k])]] = True
            else:
                perm = rng.permutation(idx)
                k = int(math.floor(len(idx) * cfg.val_fraction + rng.random()))
                val_mask[perm[:k]] = True
    train = np.flatnonzero(~is_unseen & ~val_mask)
    val = np.flatnonzero(val_mask)
    if train.size < 2:
        raise TrainingDataError(
            f"pairs: need at least 2 training pairs after the split, got {train.size} "
            f"of {len(ds)} (val {val.size}, unseen {int(is_unseen.sum())})"
        )
    if cfg.val_fraction > 0 and val.size == 0:
        raise TrainingDataError(
            f"pairs: {len(ds)} pairs are too few for a validation split of {cfg.val_fraction:.0%}"
        )
    return {"train": train, "val": val, "unseen": np.flatnonzero(is_unseen), "unseen_objects": unseen_objs}


# --------------------------------------------------------------------------- fitting


def _val_batch(n: int) -> torch.Tensor:
    return ((torch.arange(VAL_T, dtype=torch.float32) + 0.5) / VAL_T).repeat(n)


def distinct_rows(c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(c_u, index) with ``c_u[index] == c``: the distinct conditions (one per capture)."""
    c_u, index = torch.unique(c, dim=0, return_inverse=True)
    return c_u, index


def cosine_lr(lr: float, epoch: int, epochs: int, floor: float = 0.05) -> float:
    """Learning rate of 0-based ``epoch``: η_min + (η − η_min)(1 + cos(π e / E)) / 2, η_min = floor·η.

    The closed form of ``torch.optim.lr_scheduler.CosineAnnealingLR(T_max=E, eta_min=η_min)``
    stepped once per epoch.
    """
    eta_min = lr * floor
    return eta_min + (lr - eta_min) * (1.0 + math.cos(math.pi * epoch / max(1, epochs))) / 2.0


def fit_network(
    net: VelocityField,
    sample,
    n_train: int,
    val_sample,
    cfg: CFMConfig,
    gen: torch.Generator,
    reporter: Reporter,
    epochs: int,
) -> dict:
    """Adam on ``sample(idx, t) -> (x, t, c, target)``; returns the training record.

    ``sample(idx, t)`` returns the inputs and target for the training pairs ``idx`` (None:
    all pairs in their stored order) at times ``t``; ``val_sample()`` the same for the
    validation set (fixed t), or None. ``c`` is a (B, D) tensor or a pair ``(c_u, index)``
    of distinct conditions and each sample's row in ``c_u`` (see :mod:`model.fused_step`).

    Engine (``cfg.engine``): ``"fused"`` (default) runs each step as one
    :class:`~model.fused_step.FusedTrainer` call (forward, hand-written backward and Adam,
    no autograd); ``"autograd"`` runs ``loss.backward()`` + ``torch.optim.Adam``. Both
    minimise the same loss with the same update rule and agree to float round-off.
    With one batch per epoch (``batch_size`` ≥ the training pairs) the pairs are not
    permuted: the loss and BatchNorm are invariant to the order within a batch.
    """
    with heap_retained():
        return _fit_network(net, sample, n_train, val_sample, cfg, gen, reporter, epochs)


def _fit_network(net, sample, n_train, val_sample, cfg: CFMConfig, gen, reporter: Reporter, epochs: int) -> dict:
    from model.fused_step import FusedTrainer

    use_fused = cfg.engine == "fused" and FusedTrainer.supports(net)
    if use_fused:
        trainer = FusedTrainer(net, cfg.weight_decay)
    else:
        opt = make_adam(net.parameters(), cfg.lr, cfg.weight_decay)

    def split(c):
        return c if isinstance(c, tuple) else (c, None)

    def per_sample(c):
        cu, ci = split(c)
        return cu if ci is None else cu.index_select(0, ci)

    def mse(x, tt, c, u) -> float:  # eval mode
        if use_fused:
            out = trainer.forward_eval(net.state_inputs(x, tt), *split(c))
        else:
            out = net(x, tt, per_sample(c))
        return torch.mean((out - u) ** 2).item()

    checks = None if cfg.patience is None else max(1, math.ceil(cfg.patience / max(1, cfg.val_every)))
    stopper = EarlyStopper(checks, 0.0)  # patience counted in validation checks
    val_data = val_sample() if val_sample is not None else None
    best = None
    history = []
    val_loss = None
    epoch = 0
    one_batch = math.ceil(n_train / max(2, int(cfg.batch_size))) <= 1
    try:
        for epoch in range(1, epochs + 1):
            lr = cosine_lr(cfg.lr, epoch - 1, epochs) if cfg.lr_schedule == "cosine" else cfg.lr
            if not net.training:  # Module.train() walks every submodule: ≈ 0.3 ms, so only on a switch
                net.train()
            tot = 0.0
            batches = [None] if one_batch else balanced_batches(n_train, cfg.batch_size, gen)
            for idx in batches:
                nb = n_train if idx is None else int(idx.shape[0])
                t = torch.rand(nb, generator=gen)
                x, tt, c, u = sample(idx, t)
                if use_fused:
                    loss_v = trainer.step(net.state_inputs(x, tt), *split(c), u, lr)
                else:
                    for group in opt.param_groups:
                        group["lr"] = lr
                    loss = torch.mean((net(x, tt, per_sample(c)) - u) ** 2)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    loss_v = loss.item()
                tot += loss_v * nb
            train_loss = tot / n_train
            stop = False
            if epoch % max(1, cfg.val_every) == 0 or epoch == epochs:
                if val_data is not None:
                    net.eval()
                    with torch.no_grad():
                        val_loss = mse(*val_data)
                    metric = val_loss
                else:
                    metric = train_loss
                improved, stop = stopper.step(epoch, metric)
                if improved:
                    best = {k: v.clone() for k, v in net.state_dict().items()}
                history.append({"epoch": epoch, "train_loss": train_loss, "val_loss": val_loss})
            reporter.epoch(epoch, train_loss, val_loss)
            if stop:
                break
    finally:
        if use_fused:
            trainer.release()
    if best is not None:
        net.load_state_dict(best)
    net.eval()
    return {
        "epochs_run": epoch,
        "best_epoch": stopper.best_epoch,
        "best_val_loss": stopper.best if val_data is not None else None,
        "train_loss": train_loss,
        "history": history,
    }


def build_flow(rigid: torch.Tensor, soft: torch.Tensor, cond: torch.Tensor, cfg: CFMConfig) -> FlowModel:
    """A fresh FlowModel with statistics fitted on these (training) pairs and conditions."""
    g0, g1 = prepare_pairs(rigid, soft)
    pose_stats = Standardizer.fit(torch.cat([g0, g1], 0))
    cond_stats = Standardizer.fit(cond)
    omega_stats = None
    if cfg.rot_mode == "so3_geodesic":
        from model.paths import body_rotvec

        omega_stats = Standardizer.fit(body_rotvec(g0[:, :4], g1[:, :4]))
    arch = MLPArchitecture(
        state_dim=7,
        cond_dim=int(cond.shape[1]),
        out_dim=velocity_dim(cfg.rot_mode),
        hidden=tuple(cfg.hidden),
        norm=cfg.norm,
    )
    return FlowModel(VelocityField(arch), cfg.rot_mode, pose_stats, cond_stats, omega_stats)


def fit_flow(
    flow: FlowModel,
    rigid: torch.Tensor,
    soft: torch.Tensor,
    cond: torch.Tensor,
    val: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None,
    cfg: CFMConfig,
    gen: torch.Generator,
    reporter: Reporter,
) -> dict:
    """Train ``flow.net`` on preloaded tensors (raw poses, raw latents)."""
    data = flow.training_tensors(rigid, soft)
    c_hat = flow.cond_stats.forward(cond)
    c_u, c_i = distinct_rows(c_hat)

    def sample(idx, t):
        x, u = flow.sample_path(data, idx, t)
        if cfg.cond_noise > 0:  # Gaussian noise on the standardised condition (regulariser)
            c = c_hat if idx is None else c_hat[idx]
            return x, t, c + cfg.cond_noise * torch.randn(c.shape, generator=gen), u
        return x, t, (c_u, c_i if idx is None else c_i[idx]), u

    val_sample = None
    if val is not None and val[0].shape[0] > 0:

        def val_sample():
            vd = flow.training_tensors(val[0], val[1])
            nv = val[0].shape[0]
            idx = torch.arange(nv).repeat_interleave(VAL_T)
            t = _val_batch(nv)
            x, u = flow.sample_path(vd, idx, t)
            v_u, v_i = distinct_rows(flow.cond_stats.forward(val[2]))
            return x, t, (v_u, v_i[idx]), u

    return fit_network(flow.net, sample, rigid.shape[0], val_sample, cfg, gen, reporter, cfg.epochs)


def fit_delta(
    flow: FlowModel,
    rigid: torch.Tensor,
    soft: torch.Tensor,
    cond: torch.Tensor,
    val,
    cfg: CFMConfig,
    gen: torch.Generator,
    reporter: Reporter,
) -> VelocityField:
    """Direct Δ regressor: MLP([x₀, ĉ]) → x₁ − x₀ in the flow's standardised pose coordinates."""
    arch = dataclasses.replace(flow.net.arch, out_dim=7, time_input=False)
    net = VelocityField(arch)
    g0, g1 = prepare_pairs(rigid, soft)
    x0, x1 = flow.pose_stats.forward(g0), flow.pose_stats.forward(g1)
    c_hat = flow.cond_stats.forward(cond)

    d01 = x1 - x0

    c_u, c_i = distinct_rows(c_hat)

    def sample(idx, t):
        if cfg.cond_noise > 0:
            c = c_hat if idx is None else c_hat[idx]
            c = c + cfg.cond_noise * torch.randn(c.shape, generator=gen)
        else:
            c = (c_u, c_i if idx is None else c_i[idx])
        if idx is None:
            return x0, None, c, d01
        return x0[idx], None, c, d01[idx]

    val_sample = None
    if val is not None and val[0].shape[0] > 0:

        def val_sample():
            v0, v1 = prepare_pairs(val[0], val[1])
            a, b = flow.pose_stats.forward(v0), flow.pose_stats.forward(v1)
            return a, None, distinct_rows(flow.cond_stats.forward(val[2])), b - a

    epochs = cfg.delta_epochs or cfg.epochs
    fit_network(net, sample, rigid.shape[0], val_sample, cfg, gen, reporter, epochs)
    return net


@torch.no_grad()
def delta_predict(net: VelocityField, flow: FlowModel, rigid: np.ndarray, latents: np.ndarray) -> np.ndarray:
    """Δ-regressor prediction: G₀ ⊕ Δ in standardised coordinates, quaternion renormalised."""
    net.eval()
    r = torch.as_tensor(rigid, dtype=torch.float32)
    g0 = torch.cat([quat_canonical(r[:, :4]), r[:, 4:]], 1)
    x0 = flow.pose_stats.forward(g0)
    c_hat = flow.cond_stats.forward(torch.as_tensor(latents, dtype=torch.float32))
    g = flow.pose_stats.inverse(x0 + net(x0, None, c_hat))
    q = quat_canonical(quat_normalize(g[:, :4]))
    return torch.cat([q, g[:, 4:]], 1).double().numpy()


def flow_predict(flow: FlowModel, rigid: np.ndarray, latents: np.ndarray, method: str, steps: int) -> np.ndarray:
    final, _ = flow.integrate(
        torch.as_tensor(rigid, dtype=torch.float32),
        torch.as_tensor(latents, dtype=torch.float32),
        method=method,
        steps=steps,
        n_points=2,
    )
    return final.double().numpy()


def shuffled_latents(capture_index: np.ndarray, latents_by_capture: np.ndarray, seed: int) -> np.ndarray | None:
    """Each pair gets the latent of a *different* capture (a derangement over captures)."""
    caps = np.unique(capture_index)
    if caps.size < 2:
        return None
    perm = derangement(caps.size, seed)
    remap = dict(zip(caps.tolist(), caps[perm].tolist(), strict=True))
    return latents_by_capture[[remap[c] for c in capture_index.tolist()]]


def evaluate_all(
    flow: FlowModel,
    delta: VelocityField | None,
    offset: MeanOffset | None,
    ds: PairsDataset,
    idx: np.ndarray,
    latents_by_capture: np.ndarray,
    method: str = "dopri5",
    steps: int = 10,
    shuffle_seed: int = 0,
) -> dict:
    """Metrics of every method on the pairs ``idx`` of ``ds``."""
    if idx.size == 0:
        return {}
    rigid, soft = ds.rigid[idx], ds.soft[idx]
    ci = ds.capture_index[idx]
    lat = latents_by_capture[ci]
    preds = {
        "cfm": flow_predict(flow, rigid, lat, method, steps),
        "identity": identity_predict(rigid),
    }
    if offset is not None:
        preds["mean_offset"] = offset.predict(rigid)
    if delta is not None:
        preds["delta"] = delta_predict(delta, flow, rigid, lat)
    sh = shuffled_latents(ci, latents_by_capture, shuffle_seed)
    if sh is not None:
        preds["cfm_shuffled"] = flow_predict(flow, rigid, sh, method, steps)
    return compare(preds, soft, ds.object[idx], ds.category[idx])


def _coerce_pairs(pairs_dataset) -> PairsDataset:
    if isinstance(pairs_dataset, PairsDataset):
        return pairs_dataset
    if isinstance(pairs_dataset, str) or hasattr(pairs_dataset, "__fspath__"):
        return PairsDataset.from_npz(pairs_dataset)
    raise TrainingDataError(
        f"pairs_dataset: expected a PairsDataset or a path to a pairs .npz, got {type(pairs_dataset).__name__}"
    )


def train_cfm(
    pairs_dataset,
    ae_bytes: bytes,
    config: CFMConfig | dict | None = None,
    progress: ProgressFn | None = None,
    should_cancel: CancelFn | None = None,
) -> tuple[bytes, dict]:
    """Train the CFM (and its baselines) on ``pairs_dataset`` with the AE ``ae_bytes``.

    ``pairs_dataset``: a :class:`~model.dataset.PairsDataset` or a path to its ``.npz``.
    ``config``: :class:`CFMConfig` or a dict of its fields. ``progress`` /
    ``should_cancel``: see :mod:`model.training`.

    Returns ``(checkpoint bytes, metrics)``. Metrics (JSON-serialisable)::

        n_pairs, n_train, n_val, n_unseen, unseen_objects, rot_mode,
        epochs_run, best_epoch, best_val_loss, train_loss, fit_time_s, time_s,
        headline: {val_trans_mm, val_rot_deg, val_within_1cm_10deg, (same for unseen)},
        eval: {"val" | "unseen" | "train": {method: {n, trans_mm_mean, trans_mm_median,
               rot_deg_mean, rot_deg_median, within_1cm_10deg, per_object, per_category}}},
        history: [{epoch, train_loss, val_loss}, ...]

    Methods: ``cfm``, ``identity``, ``mean_offset``, ``delta``, ``cfm_shuffled``.
    """
    t_start = time.perf_counter()
    cfg = CFMConfig.from_any(config)
    ds = _coerce_pairs(pairs_dataset)
    if len(ds) < 3:
        raise TrainingDataError(f"pairs: need at least 3 pairs to train and validate, got {len(ds)}")
    ae: AEBundle = load_autoencoder(ae_bytes)
    if ae.preprocess.size > min(ds.image_shape):
        pass  # upsampling is allowed by the preprocessing; nothing to check
    splits = make_splits(ds, cfg)
    tr, va, un = splits["train"], splits["val"], splits["unseen"]
    with torch_threads(cfg.threads), seeded(cfg.seed) as gen:
        rep_enc = Reporter("encode", 1, progress, should_cancel)
        latents = ae.encode(ds.depth, ds.depth_scale)  # (M, D)
        rep_enc.epoch(1, math.nan, None)
        lat_t = torch.from_numpy(latents)
        ci = torch.from_numpy(ds.capture_index)
        rigid = torch.from_numpy(ds.rigid).float()
        soft = torch.from_numpy(ds.soft).float()
        cond = lat_t[ci]
        trt, vat = torch.from_numpy(tr), torch.from_numpy(va)
        flow = build_flow(rigid[trt], soft[trt], cond[trt], cfg)
        val = (rigid[vat], soft[vat], cond[vat]) if va.size else None
        t_fit = time.perf_counter()
        record = fit_flow(
            flow, rigid[trt], soft[trt], cond[trt], val, cfg, gen, Reporter("cfm", cfg.epochs, progress, should_cancel)
        )
        fit_time = time.perf_counter() - t_fit
        delta = None
        if cfg.train_delta:
            delta = fit_delta(
                flow,
                rigid[trt],
                soft[trt],
                cond[trt],
                val,
                cfg,
                gen,
                Reporter("delta", cfg.delta_epochs or cfg.epochs, progress, should_cancel),
            )
        offset = MeanOffset.fit(ds.rigid[tr], ds.soft[tr])
        rep_ev = Reporter("evaluate", 1, progress, should_cancel)
        evals = {}
        for name, idx in (("val", va), ("unseen", un), ("train", tr)):
            r = evaluate_all(flow, delta, offset, ds, idx, latents, cfg.eval_method, cfg.eval_steps, cfg.shuffle_seed)
            if r:
                evals[name] = r
        rep_ev.epoch(1, record["train_loss"], record["best_val_loss"])
    headline = {}
    for name in ("val", "unseen"):
        if name in evals:
            m = evals[name]["cfm"]
            headline[f"{name}_trans_mm"] = m["trans_mm_mean"]
            headline[f"{name}_rot_deg"] = m["rot_deg_mean"]
            headline[f"{name}_within_1cm_10deg"] = m["within_1cm_10deg"]
    metrics = {
        "n_pairs": len(ds),
        "n_train": int(tr.size),
        "n_val": int(va.size),
        "n_unseen": int(un.size),
        "unseen_objects": list(splits["unseen_objects"]),
        "rot_mode": cfg.rot_mode,
        "epochs_run": record["epochs_run"],
        "best_epoch": record["best_epoch"],
        "best_val_loss": record["best_val_loss"],
        "train_loss": record["train_loss"],
        "fit_time_s": fit_time,
        "time_s": time.perf_counter() - t_start,
        "headline": headline,
        "eval": evals,
        "history": record["history"],
    }
    tensors = {**prefixed(flow.net, "net"), **flow.pose_stats.tensors("pose"), **flow.cond_stats.tensors("cond")}
    if flow.omega_stats is not None:
        tensors.update(flow.omega_stats.tensors("omega"))
    if delta is not None:
        tensors.update(prefixed(delta, "delta"))
    header = {
        "config": {
            "train": cfg.to_dict(),
            "arch": flow.net.arch.to_dict(),
            "delta_arch": delta.arch.to_dict() if delta is not None else None,
            "rot_mode": cfg.rot_mode,
        },
        "latent_dim": ae.latent_dim,
        "ae_sha256": ae.sha256,
        "ae_dataset_fingerprint": ae.header.get("dataset_fingerprint", ""),
        "dataset_fingerprint": ds.fingerprint(),
        "mean_offset": offset.to_dict(),
        "split": {
            "train_pair_ids": ds.pair_id[tr].tolist(),
            "val_pair_ids": ds.pair_id[va].tolist(),
            "unseen_objects": list(splits["unseen_objects"]),
        },
        "metrics": {k: v for k, v in metrics.items() if k not in ("history", "eval")},
    }
    from model.checkpoint import jsonable

    metrics = jsonable(metrics)
    return save_checkpoint("cfm", tensors, header), metrics


# --------------------------------------------------------------------------- loading


@dataclass
class CFMBundle:
    """A loaded CFM checkpoint: flow (eval mode), Δ baseline, mean offset, header, sha256."""

    flow: FlowModel
    delta: VelocityField | None
    mean_offset: MeanOffset | None
    header: dict
    sha256: str

    @property
    def rot_mode(self) -> str:
        return self.flow.rot_mode

    @property
    def latent_dim(self) -> int:
        return self.flow.net.arch.cond_dim


def load_cfm(data: bytes, rot_mode: str | None = None) -> CFMBundle:
    """Rebuild the CFM from checkpoint bytes; ``rot_mode`` (if given) must match."""
    header, tensors = load_checkpoint(data, kind="cfm")
    try:
        mode = header["config"]["rot_mode"]
        arch = MLPArchitecture.from_dict(header["config"]["arch"])
        check_rot_mode(mode)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint: bad CFM config ({exc})") from None
    if rot_mode is not None and rot_mode != mode:
        raise CheckpointError(f"checkpoint: rot_mode is {mode!r}, expected {rot_mode!r}")
    if arch.out_dim != velocity_dim(mode):
        raise CheckpointError(
            f"checkpoint: velocity head has {arch.out_dim} outputs, rot_mode {mode!r} needs {velocity_dim(mode)}"
        )
    net = VelocityField(arch)
    load_state(net, tensors, "net")
    try:
        pose = Standardizer.from_tensors(tensors, "pose")
        cond = Standardizer.from_tensors(tensors, "cond")
        omega = Standardizer.from_tensors(tensors, "omega") if mode == "so3_geodesic" else None
    except KeyError as exc:
        raise CheckpointError(str(exc.args[0])) from None
    if pose.dim != 7 or cond.dim != arch.cond_dim:
        raise CheckpointError(
            f"checkpoint: statistics shapes pose {pose.dim}, cond {cond.dim} do not fit the network "
            f"(7, {arch.cond_dim})"
        )
    delta = None
    if header["config"].get("delta_arch"):
        delta = VelocityField(MLPArchitecture.from_dict(header["config"]["delta_arch"]))
        load_state(delta, tensors, "delta")
        delta.eval()
    net.eval()
    offset = MeanOffset.from_dict(header["mean_offset"]) if header.get("mean_offset") else None
    return CFMBundle(FlowModel(net, mode, pose, cond, omega).freeze(), delta, offset, header, checkpoint_sha256(bytes(data)))
