"""``softgrasp propose DIR [--top 20] [--json]`` — rank rigid grasps on a replay folder.

Runs the configured proposer (``SOFTGRASP_PROPOSER``: ``builtin`` or ``anygrasp``) on every
frame of the replay folder DIR (format in :mod:`collector.camera.replay`) through
:func:`collector.grasping.propose_for_frame` (crop, ``get_grasp``, NMS, sort, top N) and
prints per frame the ranked grasps: rank, score, width (m), depth (m) and the pose in the
frame's camera frame as ``[qw, qx, qy, qz, tx, ty, tz]``. ``--json`` prints one JSON
document ``{"dir", "proposer", "frames": [{"index", "grasps": [...]}]}`` instead.
``--frame I`` limits the run to frame I.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser(
        "propose",
        help="rank rigid grasps on a replay folder with the configured proposer",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("dir", type=Path, metavar="DIR", help="replay folder")
    p.add_argument("--top", type=int, default=20, help="grasps per frame (default 20)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--frame", type=int, default=None, metavar="I", help="only frame I")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from app.cli import CLIError
    from app.config import get_settings
    from collector.camera import ReplayError, ReplayFolder
    from collector.grasping import AnyGraspUnavailable, propose_for_frame, proposer_from_settings

    if not 1 <= args.top <= 1000:
        raise CLIError(f"--top: must be 1..1000, got {args.top}")
    try:
        folder = ReplayFolder(args.dir)
    except ReplayError as exc:
        raise CLIError(str(exc)) from None
    indices = list(range(len(folder)))
    if args.frame is not None:
        if not 0 <= args.frame < len(folder):
            raise CLIError(f"--frame: {args.frame} is not in 0..{len(folder) - 1} ({args.dir})")
        indices = [args.frame]
    settings = get_settings()
    try:
        proposer = proposer_from_settings(settings)
    except AnyGraspUnavailable as exc:
        raise CLIError(f"SOFTGRASP_PROPOSER=anygrasp: {exc}") from None
    results = []
    for i in tqdm(indices, desc="propose", unit="frame", disable=len(indices) < 2,
                  file=sys.stderr):
        try:
            frame = folder.frame(i)
        except ReplayError as exc:
            raise CLIError(str(exc)) from None
        gg = propose_for_frame(frame, proposer, top=args.top)
        results.append({"index": i, "grasps": gg.to_dicts()})
    if args.json:
        doc = {"dir": str(args.dir), "proposer": getattr(proposer, "name", "?"), "frames": results}
        print(json.dumps(doc, indent=1))
        return 0
    for res in results:
        print(f"frame {res['index']}: {len(res['grasps'])} grasps")
        if not res["grasps"]:
            continue
        print(f"{'rank':>4}  {'score':>6}  {'width':>6}  {'depth':>6}  pose [qw,qx,qy,qz,tx,ty,tz]")
        for g in res["grasps"]:
            pose = ", ".join(f"{v:.4f}" for v in g["pose"])
            print(f"{g['rank']:>4}  {g['score']:6.3f}  {g['width']:6.3f}  {g['depth']:6.3f}  [{pose}]")
    return 0
