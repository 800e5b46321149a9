"""``softgrasp serve``: uvicorn (FastAPI) and viser (operator station) in one process.

viser is not ASGI: it runs its own thread and asyncio loop on the operator port, beside
uvicorn on the web port. Both sockets are bound before anything is printed, so the URLs
shown are the real ports (viser silently moves to port+1 when busy; port 0 picks a free
one). uvicorn owns SIGINT/SIGTERM; on its exit the viser server is stopped.
"""

from __future__ import annotations

import signal
import socket
import sys
from dataclasses import dataclass

from app.config import Settings


@dataclass
class ServeHandles:
    web_port: int
    viser_port: int


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket on host:port (port 0 = ephemeral); clear error when busy."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise RuntimeError(
            f"cannot bind web server to {host}:{port} ({exc.strerror}); "
            "set SOFTGRASP_WEB_PORT to a free port"
        ) from None
    sock.listen(2048)
    return sock


def start_viser(settings: Settings):
    import viser

    return viser.ViserServer(host=settings.host, port=settings.operator_port, verbose=False)


def run_serve(settings: Settings) -> int:
    import uvicorn

    from app.web import create_app

    settings.ensure_dirs()
    sock = bind_socket(settings.host, settings.web_port)
    web_port = sock.getsockname()[1]
    from app.context import build_context
    from app.operator import OperatorStation

    ctx = build_context(settings)
    viser_server = start_viser(settings)
    viser_port = viser_server.get_port()
    station = OperatorStation(viser_server, ctx).attach()
    try:
        app = create_app(settings, viser_port=viser_port, context=ctx)
        shown = "localhost" if settings.host in ("127.0.0.1", "::1") else settings.host
        print(f"softgrasp dashboard:        http://{shown}:{web_port}/", flush=True)
        print(f"softgrasp operator station: http://{shown}:{viser_port}/", flush=True)
        config = uvicorn.Config(app, log_level=settings.log_level, access_log=False)
        # uvicorn captures SIGINT/SIGTERM, shuts down gracefully, then re-raises the signal
        # to the previous handler; a no-op handler there makes a requested stop exit 0.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: None)
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        station.stop()
        viser_server.stop()
        ctx.close()
        sock.close()
        print("softgrasp: stopped", file=sys.stderr, flush=True)
    return 0
