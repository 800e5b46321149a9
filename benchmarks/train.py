"""Model performance figures (DESIGN §7): CFM training, ODE inference, preview, AE training.

    .venv/bin/python benchmarks/train.py            # full: 2000 epochs, 865 AE images to plateau
    .venv/bin/python benchmarks/train.py --quick    # a short run (fewer epochs/images; figures scaled)
    .venv/bin/python benchmarks/train.py --only cfm,ode   # sections: cfm, ode, ae

Sections
--------
cfm  254 synthetic pairs (80/20 split → 203 train), 2000 epochs, validation every 10 epochs.
     Ours: model.train_cfm.fit_flow (preloaded tensors, one full batch per epoch), with the
     fused engine (model.fused_step) on 2 and on 1 thread, and with the autograd engine.
     Reference, measured in the same run: a plain loop (TensorDataset + DataLoader, batch 64,
     shuffle, default threads; and on 1 thread), without validation. Prints the times, the
     ratios and the peak RSS of each training process (a child process, so the figure is
     the training's own).
ode  dopri5 (rtol = atol = 1e-5) for 20 grasps in one batch; one preview (one grasp via
     Predictor.predict with a cached latent): median and p95 over repetitions, 1 thread.
     Reference: torchdiffeq.odeint on the network's plain module forward. Also: the same
     Predictor path with solver="torchdiffeq", Euler-10, one bound network evaluation, and
     the number of function evaluations of both dopri5 implementations.
ae   the default autoencoder on 865 synthetic 96×96 depth images (64² input) to its
     validation plateau (early stopping): epochs, time, masked RMSE (mm), and the RMSE
     with latents shuffled.

Budgets: CFM ≤ 10 s, ratio ≥ 2×; dopri5 20 grasps ≤ 15 ms; preview ≤ 20 ms p95; AE ≤ 10 min;
CFM peak memory ≤ 1.5 GB. Times are wall-clock on whatever else the machine is running.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing as mp
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402


def _pairs(n: int = 254, seed: int = 0):
    from model import synthetic

    ds = synthetic.make_pairs(objects_per_category=3, captures_per_object=5, pairs_per_capture=6,
                              image_size=32, seed=seed)
    return ds.subset(np.arange(n))


def _tensors(ds, seed=0):
    g = torch.Generator().manual_seed(seed)
    lat = torch.randn(ds.n_images, 128, generator=g)
    rigid = torch.from_numpy(ds.rigid).float()
    soft = torch.from_numpy(ds.soft).float()
    cond = lat[torch.from_numpy(ds.capture_index)]
    n_tr = int(round(len(ds) * 0.8))
    return rigid, soft, cond, n_tr


def _ours(epochs: int, batch_size: int, threads: int, engine: str, q) -> None:
    from model.train_cfm import CFMConfig, build_flow, fit_flow
    from model.training import Reporter, seeded, torch_threads

    ds = _pairs()
    rigid, soft, cond, n = _tensors(ds)
    cfg = CFMConfig(epochs=epochs, batch_size=batch_size, patience=None, threads=threads, val_every=10,
                    engine=engine)
    with torch_threads(threads), seeded(0) as gen:
        flow = build_flow(rigid[:n], soft[:n], cond[:n], cfg)
        fit_flow(flow, rigid[:n], soft[:n], cond[:n], None, dataclasses.replace(cfg, epochs=3), gen,
                 Reporter("warm-up", 3, None, None))  # one-time kernel set-up, not timed
        flow = build_flow(rigid[:n], soft[:n], cond[:n], cfg)
        t0, c0 = time.perf_counter(), time.process_time()
        rec = fit_flow(flow, rigid[:n], soft[:n], cond[:n], (rigid[n:], soft[n:], cond[n:]), cfg, gen,
                       Reporter("cfm", epochs, None, None))
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
    q.put({"time_s": dt, "cpu_s": dc, "train_loss": rec["train_loss"], "val_loss": rec["best_val_loss"],
           "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})


def _reference(epochs: int, threads: int | None, q) -> None:
    """The plain loop: DataLoader, batch 64, default threads (or ``threads``), per-batch t ~ U(0, 1)."""
    from torch.utils.data import DataLoader, TensorDataset

    if threads:
        torch.set_num_threads(threads)
    from model.paths import prepare_pairs
    from model.velocity import VelocityField

    torch.manual_seed(0)
    ds = _pairs()
    rigid, soft, cond, n = _tensors(ds)
    g0, g1 = prepare_pairs(rigid[:n], soft[:n])
    mu, sd = torch.cat([g0, g1]).mean(0), torch.cat([g0, g1]).std(0).clamp_min(1e-3)
    loader = DataLoader(TensorDataset((g0 - mu) / sd, (g1 - mu) / sd, cond[:n]), batch_size=64, shuffle=True,
                        drop_last=True)
    net = VelocityField()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(epochs):
        net.train()
        for x0, x1, c in loader:
            t = torch.rand(x0.shape[0], 1)
            xt = (1 - t) * x0 + t * x1
            loss = torch.mean((net(xt, t[:, 0], c) - (x1 - x0)) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    q.put({"time_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0, "train_loss": loss.item(),
           "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})


def _child(fn, *args) -> dict:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=fn, args=(*args, q))
    p.start()
    out = q.get()
    p.join()
    return out


def bench_cfm(epochs: int) -> None:
    print(f"\n== CFM training: 254 pairs (203 train) × {epochs} epochs, validation every 10 ==")
    runs = {}
    for label, args in {
        "ours, fused, 2 threads": (256, 2, "fused"),
        "ours, fused, 1 thread": (256, 1, "fused"),
        "ours, autograd, 2 threads": (256, 2, "autograd"),
    }.items():
        runs[label] = _child(_ours, epochs, *args)
    ref = _child(_reference, epochs, None)
    ref1 = _child(_reference, epochs, 1)
    scale = 2000 / epochs
    print(f"  {'reference, 1 thread':<30} wall {ref1['time_s']:7.2f} s cpu {ref1['cpu_s']:7.2f} s"
          f"  (→ wall {ref1['time_s'] * scale:6.1f} s per 2000 ep)")
    print(f"  {'reference: DataLoader, batch 64':<30} wall {ref['time_s']:7.2f} s cpu {ref['cpu_s']:7.2f} s"
          f"  (→ wall {ref['time_s'] * scale:6.1f} s per 2000 ep)  loss {ref['train_loss']:.4f}"
          f"  peak RSS {ref['maxrss_mb']:.0f} MB")
    for label, r in runs.items():
        print(f"  {label:<30} wall {r['time_s']:7.2f} s cpu {r['cpu_s']:7.2f} s"
              f"  (→ wall {r['time_s'] * scale:6.1f} s per 2000 ep)  loss {r['train_loss']:.4f}"
              f"  val {r['val_loss']:.4f}  peak RSS {r['maxrss_mb']:.0f} MB"
              f"  ratio vs reference: wall {ref['time_s'] / r['time_s']:.2f}×"
              f"; vs 1-thread reference: wall {ref1['time_s'] / r['time_s']:.2f}×")
    print("  (cpu = process CPU seconds; with 2 threads the second core's spin-waits count too)")
    print("  budget: ≤ 10 s per 2000 epochs, ratio ≥ 2×, peak memory ≤ 1.5 GB")


def _timeit(fn, reps: int) -> tuple[float, float]:
    fn()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1000)
    ts.sort()
    return statistics.median(ts), ts[min(len(ts) - 1, int(0.95 * len(ts)))]


def bench_ode(reps: int) -> None:
    from torchdiffeq import odeint

    from model import Predictor, train_autoencoder, train_cfm
    from model.dopri5 import solve_dopri5

    print("\n== ODE inference (1 thread, as the web process runs previews) ==")
    torch.set_num_threads(1)
    ds = _pairs()
    ae, _ = train_autoencoder(ds, {"size": 32, "channels": [8, 16, 32], "epochs": 2, "patience": None})
    cfm, _ = train_cfm(ds, ae, {"epochs": 300, "patience": None, "train_delta": False, "eval_method": "euler"})
    p = Predictor.from_bytes(ae, cfm)
    lat = p.encode_batch(ds.depth, ds.depth_scale)
    idx = np.arange(20)
    r20, l20 = ds.rigid[idx], lat[ds.capture_index[idx]]
    flow = p.cfm.flow
    c_hat = flow.cond_stats.forward(torch.from_numpy(l20))
    x0 = flow.pose_stats.forward(torch.from_numpy(r20).float())
    fast_rhs = flow._rhs(c_hat)
    nfe = [0]

    def plain_rhs(t, x):  # the network as a module call, like a plain torchdiffeq user would
        nfe[0] += 1
        return flow.net(x, t, c_hat)

    ts2 = torch.tensor([0.0, 1.0])

    def raw():
        with torch.no_grad():
            odeint(plain_rhs, x0, ts2, method="dopri5", rtol=1e-5, atol=1e-5)

    nfe[0] = 0
    raw()
    n_td = nfe[0]
    _, n_ours = solve_dopri5(fast_rhs, x0, [0.0, 1.0])
    g_ours, _ = p.predict_batch(r20, l20)
    g_td = flow.integrate(torch.from_numpy(r20).float(), torch.from_numpy(l20), solver="torchdiffeq")[0].numpy()
    rows = {
        "reference: odeint + module forward, 20 grasps": _timeit(raw, reps),
        "Predictor dopri5, 20 grasps (21 traj. points)": _timeit(lambda: p.predict_batch(r20, l20), reps),
        "  same, solver=torchdiffeq": _timeit(
            lambda: flow.integrate(torch.from_numpy(r20).float(), torch.from_numpy(l20), solver="torchdiffeq"), reps),
        "Predictor euler-10, 20 grasps": _timeit(lambda: p.predict_batch(r20, l20, method="euler", steps=10), reps),
        "preview: 1 grasp dopri5": _timeit(lambda: p.predict(ds.rigid[0], lat[0]), reps),
        "preview: 1 grasp euler-10": _timeit(lambda: p.predict(ds.rigid[0], lat[0], method="euler"), reps),
        "one network evaluation, 20 grasps (bound RHS)": _timeit(lambda: fast_rhs(0.5, x0), reps),
        "encode one 32² capture (cached per capture)": _timeit(lambda: p.encode(ds.depth[0], 0.001), reps),
    }
    base = rows["reference: odeint + module forward, 20 grasps"][0]
    for k, (med, p95) in rows.items():
        print(f"  {k:<47} median {med:7.2f} ms  p95 {p95:7.2f} ms  ratio vs reference {base / med:5.2f}×")
    print(f"  dopri5 function evaluations (20 grasps): ours {n_ours}, torchdiffeq {n_td}; "
          f"max |pose difference| ours vs torchdiffeq {np.abs(g_ours - g_td).max():.2e}")
    print("  budget: dopri5 20 grasps ≤ 15 ms; preview ≤ 20 ms p95")


def bench_ae(n_images: int, max_epochs: int | None) -> None:
    from model import synthetic, train_autoencoder

    print(f"\n== Autoencoder: {n_images} synthetic 96×96 depth images, default config (64² input) ==")
    depth, scales = synthetic.make_depth_images(n_images, image_size=96, seed=0)
    cfg = {} if max_epochs is None else {"epochs": max_epochs}
    ticks = []
    data, m = train_autoencoder((depth, scales), cfg, progress=ticks.append)
    per_epoch = m["time_s"] / max(1, m["epochs_run"])
    print(f"  threads {torch.get_num_threads()}; epochs run {m['epochs_run']} (best {m['best_epoch']}), "
          f"time {m['time_s']:.1f} s ({per_epoch:.2f} s/epoch → {per_epoch * 865 / n_images:.2f} s per 865-image epoch)")
    print(f"  masked RMSE: val {m['val_rmse_mm']:.2f} mm, train {m['train_rmse_mm']:.2f} mm; "
          f"latents shuffled {m['val_rmse_shuffled_mm']:.2f} mm (ratio {m['val_rmse_shuffled_mm'] / m['val_rmse_mm']:.2f})")
    print(f"  checkpoint {len(data) / 1e6:.2f} MB; stopped early: {m['epochs_run'] < (max_epochs or 300)}")
    print("  budget: to the validation plateau ≤ 10 min (paper: 35 min on a laptop GPU for 5000 epochs)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short run (CFM 200 epochs, AE 200 images × 5 epochs)")
    ap.add_argument("--only", default="cfm,ode,ae", help="comma-separated sections: cfm, ode, ae")
    args = ap.parse_args()
    only = set(args.only.split(","))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} default threads, load avg {Path('/proc/loadavg').read_text().split()[:3]}")
    if "cfm" in only:
        bench_cfm(200 if args.quick else 2000)
    if "ode" in only:
        bench_ode(30 if args.quick else 100)
    if "ae" in only:
        if args.quick:
            bench_ae(200, 5)
        else:
            bench_ae(865, None)


if __name__ == "__main__":
    main()
