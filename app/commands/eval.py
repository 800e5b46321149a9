"""`softgrasp eval` — offline metrics of a CFM checkpoint and its baselines.

    softgrasp eval --pairs pairs.npz --cfm model.pt [--ae model.ae.pt] [--method euler --steps 10] [--json]

Reports, for every method (cfm, identity, mean_offset, delta, cfm_shuffled): mean and
median translation error (mm), geodesic rotation error (deg) and the share within 1 cm
and 10°, overall, per object and per category. ``all`` = every pair of the file; when
the file is the training dataset (same fingerprint) also ``val`` (held-out pairs),
``unseen`` (held-out objects) and ``train``. Without ``--pairs`` the pairs come from the
database (:func:`app.commands.train.database_pairs`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.cli import CLIError

METHOD_ORDER = ("cfm", "delta", "mean_offset", "identity", "cfm_shuffled")


def register(sub) -> None:
    p = sub.add_parser("eval", help="offline metrics of a CFM model and its baselines", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pairs", type=Path, help="pairs .npz file (default: the database)")
    p.add_argument("--cfm", type=Path, required=True, help="CFM checkpoint")
    p.add_argument("--ae", type=Path, help="autoencoder checkpoint (default <cfm stem>.ae.pt)")
    p.add_argument("--method", choices=["dopri5", "euler"], default="dopri5", help="ODE solver")
    p.add_argument("--steps", type=int, default=10, help="Euler steps (default 10)")
    p.add_argument("--per-object", action="store_true", help="also print the per-object table")
    p.add_argument("--json", action="store_true", help="print all metrics as JSON")
    p.set_defaults(func=run)


def print_table(evals: dict, per_object: bool = False) -> None:
    """Human-readable summary: one block per split, one row per method."""
    for split, methods in evals.items():
        print(f"\n[{split}]  {'method':<13} {'n':>4} {'trans mm':>9} {'rot deg':>8} {'≤1cm&10°':>9}")
        for name in METHOD_ORDER:
            m = methods.get(name)
            if not m or not m.get("n"):
                continue
            print(f"{'':9}{name:<13} {m['n']:>4} {m['trans_mm_mean']:>9.1f} {m['rot_deg_mean']:>8.1f} "
                  f"{m['within_1cm_10deg']:>9.0%}")
        groups = [("per_category", "category")] + ([("per_object", "object")] if per_object else [])
        cfm = methods.get("cfm", {})
        for key, label in groups:
            for g, m in cfm.get(key, {}).items():
                print(f"{'':9}cfm {label} {g:<16} n={m['n']:<4} {m['trans_mm_mean']:.1f} mm "
                      f"{m['rot_deg_mean']:.1f}° {m['within_1cm_10deg']:.0%}")


def run(args: argparse.Namespace) -> int:
    from app.commands.train import load_pairs
    from model import CheckpointError, evaluate_checkpoint
    from model.preprocess import DepthError

    ae_path = args.ae or args.cfm.with_name(args.cfm.stem + ".ae" + (args.cfm.suffix or ".pt"))
    for flag, path in (("--cfm", args.cfm), ("--ae", ae_path)):
        if not path.is_file():
            raise CLIError(f"{flag}: no such file {path}")
    pairs = load_pairs(args)
    try:
        result = evaluate_checkpoint(pairs, ae_path.read_bytes(), args.cfm.read_bytes(), args.method, args.steps)
    except (CheckpointError, DepthError, ValueError) as exc:
        raise CLIError(str(exc)) from None
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_table(result, per_object=args.per_object)
    return 0
