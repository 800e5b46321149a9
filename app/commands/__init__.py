"""One module per ``softgrasp`` sub-command; see :mod:`app.cli`."""

from __future__ import annotations

import argparse
import sys


def not_implemented(name: str):
    """A ``func`` for a command whose parts are not built yet: says so, exits 3."""

    def run(args: argparse.Namespace) -> int:
        print(f"softgrasp {name}: not implemented yet", file=sys.stderr)
        return 3

    return run
