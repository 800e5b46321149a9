"""`softgrasp train ae|cfm` — train the depth autoencoder or the CFM model.

Data: ``--pairs FILE`` (a pairs ``.npz``, format in :mod:`model.dataset`) or, by
default, the database (through :func:`database_pairs`, wired by the application).

    softgrasp train ae  --pairs pairs.npz --out ae.pt
    softgrasp train cfm --pairs pairs.npz --out model.pt            # trains an AE first → model.ae.pt
    softgrasp train cfm --pairs pairs.npz --ae ae.pt --out model.pt --epochs 2000 --json

Outputs are written atomically (temporary file, then rename); nothing is written when
training fails or is interrupted. ``--json`` prints the metrics summary as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from app.cli import CLIError


def register(sub) -> None:
    p = sub.add_parser("train", help="train the depth autoencoder or the CFM model", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    tsub = p.add_subparsers(dest="what", metavar="ae|cfm")
    tsub.required = True

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--pairs", type=Path, help="pairs .npz file (default: the database)")
        q.add_argument("--out", type=Path, required=True, help="checkpoint file to write")
        q.add_argument("--epochs", type=int, help="maximum number of epochs")
        q.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
        q.add_argument("--threads", type=int, help="torch threads during training")
        q.add_argument("--config", type=str, help="JSON object of extra config fields")
        q.add_argument("--json", action="store_true", help="print the metrics summary as JSON")
        q.add_argument("--quiet", action="store_true", help="no progress bar")

    ae = tsub.add_parser("ae", help="train the depth autoencoder")
    common(ae)
    ae.add_argument("--size", type=int, help="input resolution (default 64)")
    ae.set_defaults(func=run_ae)

    cfm = tsub.add_parser("cfm", help="train the CFM velocity field (+ baselines, held-out metrics)")
    common(cfm)
    cfm.add_argument("--ae", type=Path, help="autoencoder checkpoint (default: train one → <out>.ae.pt)")
    cfm.add_argument("--ae-out", type=Path, help="where a newly trained AE goes (default <out stem>.ae.pt)")
    cfm.add_argument("--ae-epochs", type=int, help="epochs for a newly trained AE")
    cfm.add_argument("--rot-mode", choices=["quat_lerp", "so3_geodesic"], help="rotation path (default quat_lerp)")
    cfm.add_argument("--val-fraction", type=float, help="held-out pair fraction (default 0.2)")
    cfm.add_argument("--holdout-objects", type=str,
                     help="'auto', a number, or comma-separated names of objects held out as unseen")
    cfm.set_defaults(func=run_cfm)


# --------------------------------------------------------------------------- helpers


def database_pairs(args: argparse.Namespace):
    """The pairs dataset from the database (default data source).

    Uses the worker's snapshot (``app.worker.snapshot.snapshot_pairs(ctx).dataset``: the
    live, non-deleted pairs); the lead may point this at another builder.
    """
    try:
        from app.worker.snapshot import snapshot_pairs
    except ImportError as exc:
        raise CLIError(
            f"reading pairs from the database is not available ({exc}); pass --pairs FILE.npz"
        ) from None
    from app.config import get_settings
    from app.context import build_context
    from model import TrainingDataError

    try:
        return snapshot_pairs(build_context(get_settings())).dataset
    except TrainingDataError as exc:
        raise CLIError(str(exc)) from None


def load_pairs(args: argparse.Namespace):
    from model import DatasetError, PairsDataset

    if args.pairs is None:
        return database_pairs(args)
    try:
        return PairsDataset.from_npz(args.pairs)
    except DatasetError as exc:
        raise CLIError(str(exc)) from None


def parse_config(text: str | None) -> dict:
    if not text:
        return {}
    try:
        cfg = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CLIError(f"--config: not valid JSON ({exc})") from None
    if not isinstance(cfg, dict):
        raise CLIError("--config: must be a JSON object")
    return cfg


def write_atomic(path: Path, data: bytes) -> None:
    """temp file in the same folder → fsync → rename."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        raise CLIError(f"--out: folder {path.parent} does not exist")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


class TqdmProgress:
    """A ``progress`` callback drawing one tqdm bar per stage."""

    def __init__(self, disable: bool) -> None:
        self.disable, self.bar, self.stage = disable, None, None

    def __call__(self, info: dict) -> None:
        if self.disable:
            return
        from tqdm import tqdm

        if info["stage"] != self.stage:
            self.close()
            self.stage = info["stage"]
            self.bar = tqdm(total=info["epochs"], desc=info["stage"], unit="ep", file=sys.stderr, leave=False)
        post = {"train": info["train_loss"]}
        if info.get("val_loss") is not None:
            post["val"] = info["val_loss"]
        self.bar.set_postfix({k: f"{v:.4g}" for k, v in post.items() if v is not None}, refresh=False)
        self.bar.update(info["epoch"] - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _train_ae(images, args, cfg: dict, epochs: int | None, progress) -> tuple[bytes, dict]:
    from model import TrainingDataError, train_autoencoder
    from model.preprocess import DepthError

    cfg = dict(cfg)
    cfg.setdefault("seed", args.seed)
    if epochs:
        cfg["epochs"] = epochs
    if getattr(args, "size", None):
        cfg["size"] = args.size
    if args.threads:
        cfg["threads"] = args.threads
    try:
        return train_autoencoder(images, cfg, progress=progress)
    except (TrainingDataError, DepthError, ValueError, TypeError) as exc:
        raise CLIError(f"autoencoder: {exc}") from None


def _summary(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in ("history",)}


# --------------------------------------------------------------------------- commands


def run_ae(args: argparse.Namespace) -> int:
    cfg = parse_config(args.config)
    ds = load_pairs(args)
    bar = TqdmProgress(args.quiet or args.json)
    try:
        data, metrics = _train_ae(ds, args, cfg, args.epochs, bar)
    finally:
        bar.close()
    write_atomic(args.out, data)
    summary = {"out": str(args.out), "autoencoder": _summary(metrics)}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        def mm(v):
            return "n/a" if v is None else f"{v:.1f} mm"

        print(
            f"autoencoder → {args.out}: {metrics['n_images']} images, {metrics['epochs_run']} epochs "
            f"(best {metrics['best_epoch']}), val masked RMSE {mm(metrics['val_rmse_mm'])} "
            f"(latents shuffled: {mm(metrics['val_rmse_shuffled_mm'])}), {metrics['time_s']:.0f} s"
        )
    return 0


def _holdout(text: str | None):
    if text is None:
        return None
    if text == "auto":
        return "auto"
    if text.isdigit():
        return int(text)
    return [s.strip() for s in text.split(",") if s.strip()]


def run_cfm(args: argparse.Namespace) -> int:
    from model import CheckpointError, TrainingDataError, train_cfm

    cfg = parse_config(args.config)
    cfg.setdefault("seed", args.seed)
    for key, val in (
        ("epochs", args.epochs),
        ("rot_mode", args.rot_mode),
        ("val_fraction", args.val_fraction),
        ("holdout_objects", _holdout(args.holdout_objects)),
        ("threads", args.threads),
    ):
        if val is not None:
            cfg[key] = val
    ds = load_pairs(args)
    bar = TqdmProgress(args.quiet or args.json)
    summary: dict = {"out": str(args.out)}
    try:
        ae_out = None
        if args.ae is not None:
            if not args.ae.is_file():
                raise CLIError(f"--ae: no such file {args.ae}")
            ae_bytes = args.ae.read_bytes()
        else:
            ae_bytes, ae_metrics = _train_ae(ds, args, {}, args.ae_epochs, bar)
            ae_out = args.ae_out or args.out.with_name(args.out.stem + ".ae" + (args.out.suffix or ".pt"))
            summary["autoencoder"] = _summary(ae_metrics)
        try:
            data, metrics = train_cfm(ds, ae_bytes, cfg, progress=bar)
        except (TrainingDataError, CheckpointError, ValueError, TypeError) as exc:
            raise CLIError(f"cfm: {exc}") from None
    finally:
        bar.close()
    if ae_out is not None:
        write_atomic(ae_out, ae_bytes)
        summary["ae_out"] = str(ae_out)
    write_atomic(args.out, data)
    summary["cfm"] = _summary(metrics)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        if ae_out is not None:
            print(f"autoencoder → {ae_out}")
        print(f"cfm → {args.out}: {metrics['n_train']} train / {metrics['n_val']} val / "
              f"{metrics['n_unseen']} unseen pairs, {metrics['epochs_run']} epochs, {metrics['fit_time_s']:.1f} s fit")
        from app.commands.eval import print_table

        print_table(metrics["eval"])
    return 0
