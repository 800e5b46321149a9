"""`softgrasp sim lift` — one simulated lift trial (MuJoCo), printed as text or JSON.

The pose is ``qw,qx,qy,qz,tx,ty,tz`` (wxyz, metres) in the **camera frame of the scene
made by** ``collector.camera.make_scene([NAME], seed)`` — the same scene a synthetic
capture of NAME with that seed shows, so a proposal from ``softgrasp propose`` can be
pasted in. Grasp frame: x = approach, y = closing, origin between the fingers, tips 2 cm
past it. ``--video OUT.mp4`` / ``--strip OUT.png`` render the full trial (MUJOCO_GL=egl).

Examples::

    softgrasp sim lift --object 005_tomato_soup_can --pose 1,0,0,0,0,0,0.3 --gripper rigid --json
"""

from __future__ import annotations

import argparse
import json

from app.cli import CLIError


def register(sub) -> None:
    p = sub.add_parser("sim", help="simulated robot trials (MuJoCo)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    s = p.add_subparsers(dest="sim_command", metavar="SUBCOMMAND")
    s.required = True
    lift = s.add_parser("lift", help="one lift trial: pre-grasp, approach, close, lift, hold 5 s")
    lift.add_argument("--object", required=True, help="object-library name (softgrasp objects)")
    lift.add_argument("--pose", required=True, help="qw,qx,qy,qz,tx,ty,tz in the camera frame")
    lift.add_argument("--gripper", choices=("finray", "rigid"), default="finray")
    lift.add_argument("--seed", type=int, default=0, help="scene seed (also jitters physics)")
    lift.add_argument("--json", action="store_true", help="print the result as JSON")
    g = lift.add_mutually_exclusive_group()
    g.add_argument("--video", metavar="OUT.mp4", help="write an MP4 of the full trial")
    g.add_argument("--strip", metavar="OUT.png", help="write a PNG frame strip of the trial")
    lift.set_defaults(func=run)


def parse_pose(text: str):
    from collector.geometry import Pose, PoseError

    try:
        vals = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError as exc:
        raise CLIError(f"--pose: expected 7 comma-separated numbers, got {text!r}") from exc
    if len(vals) != 7:
        raise CLIError(f"--pose: expected 7 numbers qw,qx,qy,qz,tx,ty,tz, got {len(vals)}")
    try:
        return Pose.from_array7(vals, "pose")
    except PoseError as exc:
        raise CLIError(f"--pose: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    from collector.camera import make_scene
    from collector.objects import UnknownObjectError, get_object

    pose = parse_pose(args.pose)
    try:
        get_object(args.object)
    except UnknownObjectError as exc:
        raise CLIError(f"--object: {exc}") from exc
    spec = make_scene([args.object], args.seed)
    if args.video or args.strip:
        from collector.robot.render import record_trial, write_strip, write_video

        res, frames = record_trial(spec, pose, args.gripper, args.seed)
        out = write_video(frames, args.video) if args.video else write_strip(frames, args.strip)
        res.measurements["rendered"] = str(out)
    else:
        from collector.robot import simulate_lift

        res = simulate_lift(spec, pose, args.gripper, args.seed)
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
    else:
        m = res.measurements
        print(f"{res.outcome.upper()}  ({args.gripper} gripper, {args.object}, seed {args.seed})")
        print(f"  lift height {m['lift_height'] * 1000:.1f} mm   slip {m['slip'] * 1000:.1f} mm   "
              f"rotation slip {m['rot_slip']:.3f} rad   contacts {m['contact_count']}")
        if m.get("early_stop"):
            print(f"  stopped early: {m['early_stop']}")
        if "rendered" in m:
            print(f"  wrote {m['rendered']}")
    return 0
