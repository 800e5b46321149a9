"""`softgrasp experiment paper` — the paper's experiment in simulation (see app.experiment).

Collects pairs on the seen objects with the automatic operator, trains the autoencoder and
the CFM, validates middle-ranked rigid poses on new scenes of seen and unseen objects
(rigid as is vs CFM on the Fin-ray gripper; rigid on the rigid gripper), and writes
results.md (table), fig4.png (bar chart) and results.json (counts, 95 % Wilson intervals).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from app.cli import CLIError


def register(sub) -> None:
    p = sub.add_parser("experiment", help="run the paper's experiment in simulation",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    s = p.add_subparsers(dest="experiment_command", metavar="SUBCOMMAND")
    s.required = True
    e = s.add_parser("paper", help="seen/unseen objects, rigid vs CFM on the Fin-ray gripper")
    e.add_argument("--seen", help="comma-separated training objects (default: 8, 2 per category)")
    e.add_argument("--unseen", help="comma-separated held-out objects")
    e.add_argument("--json", metavar="OUT", help="also write the results JSON here")
    e.add_argument("--out-dir", help="folder for results.md / fig4.png / results.json / data")
    e.add_argument("--quick", action="store_true",
                   help="tiny sizes (3 pairs/object, 2 scenes/object, short training)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--pairs-per-object", type=int)
    e.add_argument("--scenes-per-object", type=int)
    e.add_argument("--workers", type=int, default=2)
    e.set_defaults(func=run)


def _names(text: str | None, default, flag: str) -> tuple[str, ...]:
    from collector.objects import UnknownObjectError, get_object

    names = tuple(default) if text is None else tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise CLIError(f"{flag}: give at least one object name")
    for n in names:
        try:
            get_object(n)
        except UnknownObjectError as exc:
            raise CLIError(f"{flag}: {exc}") from exc
        too_wide = footprint_too_wide(n)
        if too_wide:
            print(f"softgrasp experiment: warning: {flag} {n}: {too_wide}", file=sys.stderr)
    return names


def footprint_too_wide(name: str) -> str | None:
    """Why ``name`` cannot be grasped across from above, or None.

    A top-down parallel grasp closes across the footprint, so for a (nearly) convex object
    — volume ≥ 85 % of its convex hull's — the narrowest horizontal extent of the resting
    pose must fit the jaw aperture ``collector.grasping.grippers.MAX_WIDTH``. Non-convex or
    open meshes (a wrench's handle fits where its head does not) are not judged.
    """
    import numpy as np

    from collector.grasping.grippers import MAX_WIDTH
    from collector.objects import get_object, resting_pose

    mesh = get_object(name).mesh()
    if not mesh.is_watertight or mesh.volume < 0.85 * mesh.convex_hull.volume:
        return None
    verts = resting_pose(name).transform_points(mesh.vertices)
    ext = np.ptp(verts[:, :2], axis=0)
    if float(ext.min()) <= MAX_WIDTH:
        return None
    return (f"its footprint ({ext[0] * 1000:.0f} × {ext[1] * 1000:.0f} mm) is wider than the "
            f"grippers' {MAX_WIDTH * 1000:.0f} mm aperture: no top-down grasp can succeed")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from app.experiment import DEFAULT_SEEN, DEFAULT_UNSEEN, ExperimentConfig, run_experiment

    seen = _names(args.seen, DEFAULT_SEEN, "--seen")
    unseen = _names(args.unseen, DEFAULT_UNSEEN, "--unseen")
    cfg = (ExperimentConfig.quick(seen, unseen, args.seed) if args.quick
           else ExperimentConfig(seen, unseen, seed=args.seed))
    if args.pairs_per_object:
        cfg.pairs_per_object = args.pairs_per_object
    if args.scenes_per_object:
        cfg.scenes_per_object = args.scenes_per_object
    cfg.workers = max(1, args.workers)
    tmp = None
    if args.out_dir:
        out = Path(args.out_dir)
        if (out / "data").exists():
            raise CLIError(f"--out-dir: {out}/data already exists; use a fresh folder")
    else:
        tmp = tempfile.mkdtemp(prefix="softgrasp-exp-")
        out = Path(tmp)
    bar = tqdm(total=1000, desc="experiment", bar_format="{l_bar}{bar}| {elapsed} {postfix}")

    def progress(msg: str, frac: float) -> None:
        bar.n = int(frac * 1000)
        bar.set_postfix_str(msg)
        bar.refresh()

    try:
        res = run_experiment(cfg, out, progress)
    finally:
        bar.close()
    print((out / "results.md").read_text())
    print(f"wrote {out / 'results.md'}, {out / 'fig4.png'}, {out / 'results.json'}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, default=float))
        print(f"wrote {args.json}")
    if tmp is not None:
        shutil.rmtree(Path(tmp) / "data", ignore_errors=True)
    return 0
