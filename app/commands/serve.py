"""``softgrasp serve`` — dashboard + REST API (web port) and operator station (operator port)."""

from __future__ import annotations

import argparse


def register(sub) -> None:
    p = sub.add_parser(
        "serve",
        help="run the web server (dashboard, API) and the operator station",
        description="Start FastAPI on SOFTGRASP_WEB_PORT and viser on SOFTGRASP_OPERATOR_PORT.",
    )
    p.add_argument("--host", help="bind address (default: SOFTGRASP_HOST, 127.0.0.1)")
    p.add_argument("--port", type=int, help="web port (default: SOFTGRASP_WEB_PORT, 8000)")
    p.add_argument("--operator-port", type=int, help="viser port (default 8080)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from app.config import load_settings
    from app.serve import run_serve

    overrides = {}
    if args.host:
        overrides["host"] = args.host
    if args.port is not None:
        overrides["web_port"] = args.port
    if args.operator_port is not None:
        overrides["operator_port"] = args.operator_port
    return run_serve(load_settings(**overrides))
