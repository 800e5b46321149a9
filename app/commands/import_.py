"""``softgrasp import FILE_OR_DIR`` — merge an ``hf`` export folder or an ``npz`` export.

Idempotent: pairs already present (same ``pair_uid``) are skipped, captures with the same
depth image are reused, so two stations can exchange exports in both directions. The
whole file is validated first and written in one transaction: on any error the
database is unchanged. ``csv`` exports cannot be imported. See ``docs/datasets.md``.
"""

from __future__ import annotations

import argparse

from app.cli import CLIError


def register(sub) -> None:
    p = sub.add_parser(
        "import",
        help="import an hf export folder or an npz export into the database (idempotent)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("path", metavar="FILE_OR_DIR", help="hf export folder, .parquet shard or .npz")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.commands import count_bar
    from app.config import get_settings
    from app.context import build_context
    from app.dataset_io import DatasetIOError, import_dataset

    ctx = build_context(get_settings())
    try:
        with count_bar("import", args.quiet) as progress:
            result = import_dataset(ctx.engine, ctx.blobs, args.path, progress=progress)
    except DatasetIOError as exc:
        raise CLIError(str(exc)) from None
    finally:
        ctx.close()
    print(f"imported {result.path} ({result.format}, {result.pairs_in_file} pair(s) in file): "
          + result.summary())
    return 0
