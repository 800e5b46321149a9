"""``softgrasp demo`` — the whole loop on the embedded defaults, for a newcomer's first minutes.

On a fresh data directory (``SOFTGRASP_DATA_DIR``, default ``./data``):

1. creates the local admin ``admin`` (a second run gives it a fresh token: only token
   hashes are stored, so the old one cannot be shown again);
2. queues a ``collect`` job — the automatic operator makes (rigid, Fin-ray) pairs on a few
   synthetic objects in the simulated lift test — which, when done, queues a ``retrain``
   job (autoencoder + CFM + offline evaluation); the first model that trains is activated
   (auto-activation, see ``app.worker.retrain``). Both jobs show on the dashboard;
3. runs ``serve`` (dashboard + API, operator station, supervised training worker) and prints
   both URLs and a login link for each page.

A second run reuses the data: it queues nothing when the dataset already has the pairs and
a model is active, and re-queues only what is missing. ``--fresh`` deletes the data
directory first (only one that holds a softgrasp database, or is empty).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

DEMO_OBJECTS = ("cylinder_r30_h120", "box_60x40x120", "sphere_r35", "005_tomato_soup_can")
DEMO_PAIRS_PER_OBJECT = 8
DEMO_RETRAIN = {"epochs": 1500, "ae_epochs": 25, "rot_mode": "quat_lerp", "retrain_ae": False}


def register(sub) -> None:
    p = sub.add_parser(
        "demo",
        help="set up a local admin, collect a first dataset, train, and serve everything",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--fresh", action="store_true", help="delete the data directory first")
    p.add_argument("--objects", default=",".join(DEMO_OBJECTS),
                   help="comma-separated object names for the automatic operator")
    p.add_argument("--pairs-per-object", type=int, default=DEMO_PAIRS_PER_OBJECT)
    p.add_argument("--epochs", type=int, default=DEMO_RETRAIN["epochs"],
                   help="CFM epochs of the first model")
    p.add_argument("--no-collect", action="store_true",
                   help="queue nothing; just serve the existing data")
    p.add_argument("--port", type=int, help="web port (default SOFTGRASP_WEB_PORT, 8000)")
    p.add_argument("--operator-port", type=int, help="viser port (default 8080)")
    p.set_defaults(func=run)


def _wipe(data_dir: Path) -> None:
    from app.cli import CLIError

    if not data_dir.exists():
        return
    entries = list(data_dir.iterdir())
    if entries and not (data_dir / "softgrasp.db").exists():
        raise CLIError(
            f"--fresh: {data_dir} is not empty and holds no softgrasp.db; refusing to delete it"
        )
    shutil.rmtree(data_dir)


def _admin_token(ctx) -> str:
    """Create the local admin, or give the existing one a new token; return the token."""
    from sqlmodel import select

    from app.auth import create_operator, rotate_token
    from db.models import Operator

    with ctx.transaction() as session:
        admin = session.exec(select(Operator).where(Operator.name == "admin")).first()
        if admin is None:
            _, token = create_operator(session, "admin", "admin")
        else:
            token = rotate_token(session, admin)
    return token


def plan_jobs(ctx, objects: list[str], pairs_per_object: int, retrain: dict) -> list[str]:
    """Queue what the demo still lacks; returns human-readable lines describing it."""
    from sqlalchemy import func
    from sqlmodel import select

    from app.worker.enqueue import dataset_counts, enqueue_job
    from db.models import ModelVersion, Operator, TrainingJob

    with ctx.session() as session:
        pairs, _ = dataset_counts(session)
        active = session.exec(
            select(func.count()).select_from(ModelVersion).where(ModelVersion.active)
        ).one()
        pending = session.exec(
            select(TrainingJob).where(TrainingJob.state.in_(("queued", "running")))
        ).all()
        admin = session.exec(select(Operator).where(Operator.name == "admin")).first()
    kinds = {j.kind for j in pending}
    lines: list[str] = []
    target = pairs_per_object * len(objects)
    if active and pairs:
        return [f"dataset: {pairs} pairs, a model is active — nothing to queue"]
    if pairs < target and "collect" not in kinds:
        job = enqueue_job(ctx, "collect", {
            "objects": objects, "pairs_per_object": pairs_per_object, "seed": 0,
            "then_retrain": retrain,
        }, admin)
        lines.append(f"queued job {job.id}: automatic operator, {target} pairs on "
                     f"{', '.join(objects)} (then a retrain job)")
    elif not active and "retrain" not in kinds and "collect" not in kinds:
        job = enqueue_job(ctx, "retrain", retrain, admin)
        lines.append(f"queued job {job.id}: retrain on the existing {pairs} pairs")
    else:
        lines.append("jobs already queued: " + ", ".join(sorted(kinds)))
    return lines


def run(args: argparse.Namespace) -> int:
    from app.cli import CLIError
    from app.config import load_settings
    from app.context import build_context
    from app.operator.station import login_url
    from app.serve import run_serve
    from collector.objects import UnknownObjectError, get_object

    overrides: dict = {}
    if args.port is not None:
        overrides["web_port"] = args.port
    if args.operator_port is not None:
        overrides["operator_port"] = args.operator_port
    settings = load_settings(**overrides)
    objects = [o.strip() for o in args.objects.split(",") if o.strip()]
    try:
        for name in objects:
            get_object(name)
    except UnknownObjectError as exc:
        raise CLIError(f"--objects: {exc}") from None
    if args.pairs_per_object < 2:
        raise CLIError("--pairs-per-object: must be at least 2")
    if args.fresh:
        _wipe(settings.data_dir)
    ctx = build_context(settings)
    token = _admin_token(ctx)
    retrain = dict(DEMO_RETRAIN, epochs=args.epochs)
    lines = [] if args.no_collect else plan_jobs(ctx, objects, args.pairs_per_object, retrain)
    if not settings.worker and not args.no_collect:
        print("softgrasp demo: SOFTGRASP_WORKER is off — queued jobs wait for a "
              "`softgrasp worker`", file=sys.stderr)

    def banner(h) -> list[str]:
        return [
            "",
            f"log in as the local admin (token shown once): {token}",
            f"  operator station: {login_url(h.shown_host, h.viser_port, token)}",
            f"  dashboard:        {h.web_url}?token={token}",
            *("  " + line for line in lines),
            "Press Ctrl+C to stop.",
        ]

    try:
        return run_serve(settings, ctx, banner=banner)
    finally:
        ctx.close()
