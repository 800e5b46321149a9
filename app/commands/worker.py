"""``softgrasp worker``: the background training worker (see :mod:`app.worker.runner`).

``serve`` starts one as a child process; run it alone on another machine against the same
database (``DATABASE_URL``; blobs must be on a shared ``SOFTGRASP_DATA_DIR``).
"""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser(
        "worker",
        help="run the background training worker",
        description="Claim queued jobs (retrain, collect) from the database and run them.",
    )
    p.add_argument("--once", action="store_true",
                   help="exit when the queue is empty instead of waiting for jobs")
    p.add_argument("--max-jobs", type=int, default=None, help="exit after this many jobs")
    p.add_argument("--poll", type=float, default=None, metavar="SECONDS",
                   help="how often an idle worker looks for jobs (default 1)")
    p.add_argument("--kind", action="append", default=None,
                   help="only run jobs of this kind (repeatable)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.cli import CLIError
    from app.config import get_settings
    from app.worker.runner import run_worker

    if args.poll is not None and args.poll <= 0:
        raise CLIError("--poll: must be > 0 seconds")
    if args.max_jobs is not None and args.max_jobs < 1:
        raise CLIError("--max-jobs: must be ≥ 1")
    settings = get_settings()
    settings.ensure_dirs()
    run_worker(settings, once=args.once, max_jobs=args.max_jobs, poll_s=args.poll,
               kinds=args.kind)
    return 0
