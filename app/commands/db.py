"""``softgrasp db`` — schema migrations, storage check, operator bootstrap.

* ``db upgrade`` — bring the database (``SOFTGRASP_DATABASE_URL`` / ``<data>/softgrasp.db``)
  to the current schema in place.
* ``db current`` — the stamped and the head revision.
* ``db check [--sweep] [--grace S]`` — ``PRAGMA integrity_check``, rows pointing at missing
  blobs, orphan blobs; ``--sweep`` deletes orphans older than ``--grace`` seconds (default
  3600, so a blob written just before its row is never swept). Exit 1 when unhealthy.
* ``db create-operator NAME [--role admin]`` — add an operator and print its token once.
"""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser("db", help="database: upgrade, check, create-operator",
                       description="Database maintenance (migrations, blob check, operators).")
    dsub = p.add_subparsers(dest="db_command", metavar="SUBCOMMAND")
    dsub.required = True
    up = dsub.add_parser("upgrade", help="apply migrations up to the current schema")
    up.set_defaults(func=run_upgrade)
    cur = dsub.add_parser("current", help="show the database's and the code's revision")
    cur.set_defaults(func=run_current)
    chk = dsub.add_parser("check", help="integrity check, dangling and orphan blobs")
    chk.add_argument("--sweep", action="store_true", help="delete orphan blobs")
    chk.add_argument("--grace", type=float, default=None, metavar="S",
                     help="only orphans older than S seconds count (default 3600)")
    chk.set_defaults(func=run_check)
    co = dsub.add_parser("create-operator", help="add an operator and print its token once")
    co.add_argument("name")
    co.add_argument("--role", choices=("operator", "admin"), default="operator")
    co.set_defaults(func=run_create_operator)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _settings():
    from app.config import load_settings

    return load_settings()


def _engine():
    from db.engine import make_engine

    s = _settings()
    s.ensure_dirs()
    return s, make_engine(s.db_url)


def run_upgrade(args: argparse.Namespace) -> int:
    from app.cli import CLIError
    from db.engine import DatabaseError, current_revision, migrate

    s, engine = _engine()
    try:
        before = current_revision(engine)
        after = migrate(engine)
    except DatabaseError as exc:
        raise CLIError(str(exc)) from None
    finally:
        engine.dispose()
    where = engine.url.render_as_string(hide_password=True)
    print(f"database {where}: {before or '(empty)'} → {after}")
    return 0


def run_current(args: argparse.Namespace) -> int:
    from db.engine import current_revision, head_revision

    _s, engine = _engine()
    try:
        cur = current_revision(engine)
    finally:
        engine.dispose()
    head = head_revision()
    print(f"current: {cur or '(none)'}\nhead:    {head}")
    return 0 if cur == head else 1


def run_check(args: argparse.Namespace) -> int:
    from db.blobs import BlobStore
    from db.engine import current_revision
    from db.queries import SWEEP_GRACE_S, check_storage

    s, engine = _engine()
    try:
        if current_revision(engine) is None:
            from app.cli import CLIError

            raise CLIError(f"{s.db_url}: no softgrasp schema; run `softgrasp db upgrade` first")
        grace = SWEEP_GRACE_S if args.grace is None else max(0.0, args.grace)
        rep = check_storage(engine, BlobStore(s.blob_dir), sweep=args.sweep, grace_s=grace)
    finally:
        engine.dispose()
    print(f"integrity_check: {rep.integrity}")
    print("rows: " + ", ".join(f"{k}={v}" for k, v in rep.rows.items()))
    print(f"blobs: {rep.blobs} stored, {len(rep.dangling)} missing, {len(rep.orphans)} orphan"
          f" (+{len(rep.young_unreferenced)} unreferenced younger than {grace:g} s)")
    for sha, where in rep.dangling.items():
        print(f"  MISSING {sha} referenced by {', '.join(where)}")
    for sha in rep.orphans:
        print(f"  orphan  {sha}{'  (removed)' if sha in rep.swept else ''}")
    if args.sweep:
        print(f"swept {len(rep.swept)} orphan blob(s)")
    elif rep.orphans:
        print("run `softgrasp db check --sweep` to delete the orphans")
    return 0 if rep.ok else 1


def run_create_operator(args: argparse.Namespace) -> int:
    from app.auth import AuthError, create_operator
    from app.cli import CLIError
    from app.context import build_context

    ctx = build_context(_settings())
    try:
        with ctx.transaction() as session:
            op, token = create_operator(session, args.name, args.role)
    except AuthError as exc:
        raise CLIError(str(exc)) from None
    finally:
        ctx.close()
    print(f"operator {op.name!r} (id {op.id}, role {op.role}) created; token (shown once):")
    print(token)
    return 0
