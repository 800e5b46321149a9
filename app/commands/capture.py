"""``softgrasp capture`` — record replay folders and inspect them.

* ``softgrasp capture record OUT_DIR --object NAME [--seed N] [--count K]`` captures K
  frames from the configured camera (``SOFTGRASP_CAMERA``; synthetic by default: frame i
  renders the object with seed N + i) and writes them as a new replay folder (format in
  :mod:`collector.camera.replay`). OUT_DIR must not exist or be empty; it is written to a
  temporary folder and renamed, so an error leaves nothing behind.
* ``softgrasp capture show DIR`` prints, per frame: valid-pixel share, depth range (m),
  object pixel count (from the labels of synthetic frames, else the pixels more than
  5 mm above the RANSAC table plane), and the source.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("capture", help="record or inspect camera frames (replay folders)",
                       description=__doc__.split("\n\n")[0])
    csub = p.add_subparsers(dest="capture_command", metavar="ACTION")
    csub.required = True
    r = csub.add_parser("record", help="capture frames into a new replay folder")
    r.add_argument("out_dir", type=Path, metavar="OUT_DIR")
    r.add_argument("--object", required=True, metavar="NAME",
                   help="object name (see `softgrasp objects`); several: comma-separated")
    r.add_argument("--seed", type=int, default=0, help="first scene seed (default 0)")
    r.add_argument("--count", type=int, default=1, help="number of frames (default 1)")
    r.set_defaults(func=run_record)
    s = csub.add_parser("show", help="summarise a replay folder")
    s.add_argument("dir", type=Path, metavar="DIR")
    s.add_argument("--json", action="store_true", help="machine-readable output")
    s.set_defaults(func=run_show)
    p.set_defaults(func=run_record)


def run_record(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from app.cli import CLIError
    from app.config import get_settings
    from collector.camera import CameraError, FrameError, ReplayError, capture_frame, write_replay
    from collector.objects import UnknownObjectError, get_object

    if args.count < 1 or args.count > 10000:
        raise CLIError(f"--count: must be 1..10000, got {args.count}")
    names = [n.strip() for n in args.object.split(",") if n.strip()]
    if not names:
        raise CLIError("--object: give an object name (see `softgrasp objects`)")
    try:
        for n in names:
            get_object(n)
    except UnknownObjectError as exc:
        raise CLIError(f"--object: {exc}") from None
    out = Path(args.out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CLIError(f"{out}: exists and is not an empty folder (choose a new OUT_DIR)")
    settings = get_settings()
    obj = names if len(names) > 1 else names[0]
    frames = []
    try:
        for i in tqdm(range(args.count), desc="capture", unit="frame", disable=args.count < 2,
                      file=sys.stderr):
            frames.append(capture_frame(settings, obj, args.seed + i))
        write_replay(out, frames, objects=[",".join(names)] * len(frames))
    except (CameraError, ReplayError, FrameError, ValueError) as exc:
        raise CLIError(str(exc)) from None
    print(f"wrote {len(frames)} frame(s) to {out}")
    return 0


def summarize_frame(frame) -> dict:
    """valid share, depth range, object pixel count (labels, else > 5 mm above the table)."""
    import numpy as np

    from collector.scene import fit_table_plane

    d = frame.depth
    valid = d > 0
    z = d[valid].astype(float) * frame.depth_scale
    count = frame.object_pixel_count()
    how = "labels"
    if count is None:
        from collector.scene import depth_to_points

        pts = depth_to_points(d, frame.intrinsics, frame.depth_scale)
        try:
            plane = fit_table_plane(pts[:: max(1, len(pts) // 20000)])
            h = pts.astype(float) @ plane[:3] + plane[3]
            count = int(np.count_nonzero(h > 0.005))
            how = "table plane"
        except ValueError:
            count, how = None, "no table found"
    return {
        "valid_share": float(valid.mean()),
        "depth_min_m": float(z.min()),
        "depth_max_m": float(z.max()),
        "object_pixels": count,
        "object_pixels_from": how,
        "source": frame.source,
        "size": [frame.width, frame.height],
        "object": frame.meta.get("object"),
    }


def run_show(args: argparse.Namespace) -> int:
    import json

    from app.cli import CLIError
    from collector.camera import FrameError, ReplayError, ReplayFolder

    try:
        folder = ReplayFolder(args.dir)
        rows = [summarize_frame(folder.frame(i)) for i in range(len(folder))]
    except (ReplayError, FrameError) as exc:
        raise CLIError(str(exc)) from None
    if args.json:
        print(json.dumps({"dir": str(args.dir), "intrinsics": folder.intrinsics.to_dict(),
                          "depth_scale": folder.depth_scale, "frames": rows}, indent=1))
        return 0
    i = folder.intrinsics
    print(f"{args.dir}: {len(rows)} frame(s), {i.width}x{i.height}, fx {i.fx:.1f} fy {i.fy:.1f}, "
          f"depth scale {folder.depth_scale:g} m")
    for k, r in enumerate(rows):
        obj = f"  object {r['object']}" if r["object"] else ""
        print(f"  [{k}] valid {100 * r['valid_share']:.1f}%  depth {r['depth_min_m']:.3f}–"
              f"{r['depth_max_m']:.3f} m  object pixels {r['object_pixels']} "
              f"({r['object_pixels_from']})  source {r['source']}{obj}")
    return 0


run = run_record
