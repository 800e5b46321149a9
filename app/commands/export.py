"""``softgrasp export --format hf|npz|csv OUT`` — write the collected pairs to a dataset.

Soft-deleted pairs are never exported. Filters combine with AND; ``--object``,
``--category`` and ``--operator`` may be repeated (OR within one option). Times are ISO
8601 (``2026-12-01`` or ``2026-12-01T14:30:00Z``; naive = UTC), ``--since`` inclusive,
``--until`` exclusive. See ``docs/datasets.md``.
"""

from __future__ import annotations

import argparse

from app.cli import CLIError


def register(sub) -> None:
    p = sub.add_parser(
        "export",
        help="export grasp pairs as a Hugging Face dataset folder, a trainer .npz or a .csv",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--format", "-f", choices=("hf", "npz", "csv"), default="hf",
                   help="hf: datasets-loadable folder (default); npz: trainer pairs file "
                        "(softgrasp train --pairs); csv: one line per pair")
    p.add_argument("out", metavar="OUT", help="destination folder (hf) or file (npz, csv)")
    p.add_argument("--object", action="append", default=[], metavar="NAME",
                   help="only pairs on this object (repeatable)")
    p.add_argument("--category", action="append", default=[], metavar="CATEGORY",
                   help="only this object category (repeatable)")
    p.add_argument("--operator", action="append", default=[], metavar="NAME",
                   help="only pairs saved by this operator (repeatable)")
    p.add_argument("--since", metavar="TIME", help="pairs saved at or after TIME (ISO 8601)")
    p.add_argument("--until", metavar="TIME", help="pairs saved before TIME (ISO 8601)")
    p.add_argument("--success-only", action="store_true",
                   help="only pairs whose latest trial succeeded")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing non-empty OUT (an hf folder keeps unrelated files)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.commands import count_bar
    from app.config import get_settings
    from app.context import build_context
    from app.dataset_io import DatasetIOError, export_dataset, make_filters

    try:
        filters = make_filters(objects=args.object, categories=args.category,
                               operators=args.operator, since=args.since, until=args.until,
                               success_only=args.success_only)
    except DatasetIOError as exc:
        raise CLIError(str(exc)) from None
    ctx = build_context(get_settings())
    try:
        with count_bar("export", args.quiet) as progress:
            result = export_dataset(ctx.engine, ctx.blobs, args.format, args.out, filters,
                                    force=args.force, progress=progress)
    except (DatasetIOError, FileNotFoundError, KeyError) as exc:
        raise CLIError(str(exc)) from None
    finally:
        ctx.close()
    print(f"exported {result.n_pairs} pair(s) on {result.n_captures} capture(s) "
          f"as {args.format} to {result.path}")
    return 0
