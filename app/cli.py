"""``softgrasp`` command line. One module per command under :mod:`app.commands`.

Each command module exposes ``register(subparsers)``, which adds its parser and sets
``func`` (called with the parsed args, returns the exit code). Errors meant for the user
are raised as :class:`CLIError` and printed without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from app import __version__

COMMANDS: tuple[str, ...] = (
    "serve",
    "worker",
    "demo",
    "objects",
    "capture",
    "propose",
    "train",
    "eval",
    "sim",
    "collect",
    "experiment",
    "db",
    "export",
    "import",
)


class CLIError(RuntimeError):
    """A user-facing error: printed as ``softgrasp: error: <message>``, exit code 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="softgrasp",
        description="Teleoperated rigid→Fin-ray grasp collection and CFM training.",
    )
    parser.add_argument("--version", action="version", version=f"softgrasp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"app.commands.{name.replace('import', 'import_')}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    import app.cli as cli_module  # the importable module, also when run as __main__
    from app.config import SettingsError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args.func(args)
    except (cli_module.CLIError, SettingsError) as exc:
        print(f"softgrasp: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `softgrasp objects | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("softgrasp: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
