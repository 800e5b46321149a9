"""`softgrasp collect --auto` — the automatic operator (see :mod:`app.autocollect`).

Synthetic captures → ranked proposals (high and low ranks) → the paper's adjustments
(deeper 1–7 cm, top-down, re-centred) judged by the Fin-ray simulation → the first success
is saved as a GraspPair by operator ``auto`` in the configured database.
"""

from __future__ import annotations

import argparse
import json

from app.cli import CLIError


def register(sub) -> None:
    p = sub.add_parser("collect", help="collect grasp pairs (automatic operator)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--auto", action="store_true", required=True,
                   help="use the automatic operator (the only mode on the command line)")
    p.add_argument("--objects", required=True, help="comma-separated object names")
    p.add_argument("--pairs-per-object", type=int, default=15)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--data-dir", default=None, help="override the data directory")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from app.autocollect import auto_collect
    from app.config import load_settings
    from app.context import build_context
    from collector.objects import UnknownObjectError, get_object

    names = [n.strip() for n in args.objects.split(",") if n.strip()]
    if not names:
        raise CLIError("--objects: give at least one object name")
    for n in names:
        try:
            get_object(n)
        except UnknownObjectError as exc:
            raise CLIError(f"--objects: {exc}") from exc
    if args.pairs_per_object < 1:
        raise CLIError("--pairs-per-object: must be ≥ 1")
    settings = load_settings(**({"data_dir": args.data_dir} if args.data_dir else {}))
    ctx = build_context(settings)
    bar = tqdm(total=args.pairs_per_object * len(names), unit="pair", desc="auto-collect")

    def progress(p: dict) -> None:
        bar.n = p["done"]
        bar.set_postfix(object=p["object"], sims=p["sim_trials"])
        bar.refresh()

    try:
        rep = auto_collect(ctx, names, args.pairs_per_object, seed=args.seed, progress=progress)
    finally:
        bar.close()
    if args.json:
        print(json.dumps(rep.to_dict(), indent=2))
    else:
        print(f"saved {sum(rep.pairs.values())} pairs from {rep.captures} captures "
              f"({rep.sim_trials} simulated lifts, {rep.proposals_skipped} proposals skipped)")
        for n, c in rep.pairs.items():
            print(f"  {n}: {c}")
    return 0
