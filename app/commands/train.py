"""`softgrasp train` — not implemented yet (filled by a later issue)."""

from __future__ import annotations

from app.commands import not_implemented


def register(sub) -> None:
    p = sub.add_parser("train", help="(not implemented yet)", description="Not implemented yet.")
    p.set_defaults(func=not_implemented("train"))
