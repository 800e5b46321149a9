"""Fixtures for the operator-station tests: a real SQLite context and operators."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.config import load_settings
from app.context import AppContext, build_context

#: A scene the built-in proposer finds grasps on quickly (synthetic camera, fixed seed).
OBJECT = "005_tomato_soup_can"
SEED = 3


@dataclass
class Station:
    ctx: AppContext
    admin: Any
    admin_token: str
    operator: Any
    operator_token: str


def make_context(tmp_path: Path, **overrides: Any) -> Station:
    """A migrated SQLite database under ``tmp_path`` with one admin and one operator."""
    from app.auth import create_operator

    settings = load_settings(data_dir=tmp_path / "data", **overrides)
    ctx = build_context(settings)
    with ctx.transaction() as s:
        admin, admin_token = create_operator(s, "ada", "admin")
        op, op_token = create_operator(s, "olga", "operator")
    return Station(ctx, admin, admin_token, op, op_token)

