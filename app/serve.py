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
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from app.config import Settings, SettingsError

if TYPE_CHECKING:
    from app.context import AppContext


@dataclass
class ServeHandles:
    web_port: int
    viser_port: int
    shown_host: str = "localhost"

    @property
    def web_url(self) -> str:
        return f"http://{self.shown_host}:{self.web_port}/"

    @property
    def operator_url(self) -> str:
        return f"http://{self.shown_host}:{self.viser_port}/"


def display_host(host: str) -> str:
    """The host to print in URLs: ``localhost`` for loopback and wildcard binds."""
    return "localhost" if host in ("127.0.0.1", "::1", "0.0.0.0", "::", "localhost") else host


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket on host:port (port 0 = ephemeral); clear error when busy."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise SettingsError(
            f"cannot bind web server to {host}:{port} ({exc.strerror}); "
            "set SOFTGRASP_WEB_PORT to a free port"
        ) from None
    sock.listen(2048)
    return sock


def start_viser(settings: Settings):
    import viser

    return viser.ViserServer(host=settings.host, port=settings.operator_port, verbose=False)


def run_serve(
    settings: Settings,
    ctx: AppContext | None = None,
    *,
    banner: Callable[[ServeHandles], list[str]] | None = None,
    on_started: Callable[[ServeHandles], None] | None = None,
    supervise_worker: bool | None = None,
) -> int:
    """Run both servers until SIGINT/SIGTERM; returns the exit code (0 on a requested stop).

    Order: data folders + migrations (:func:`app.context.build_context`), the bind check
    (a non-loopback host needs an admin, DESIGN §8), both sockets, the operator station,
    the supervised training worker (``settings.worker``), then uvicorn in this thread.
    ``banner`` returns extra lines printed under the URLs (the demo's login links);
    ``on_started`` runs once the URLs are printed.
    """
    import uvicorn

    from app.auth import BindRefused, ensure_bind_allowed
    from app.context import build_context
    from app.operator import OperatorStation
    from app.web import create_app

    own_ctx = ctx is None
    ctx = ctx or build_context(settings)
    try:
        with ctx.session() as session:
            ensure_bind_allowed(session, settings.host)
    except BindRefused as exc:
        if own_ctx:
            ctx.close()
        raise SettingsError(str(exc)) from None
    sock = bind_socket(settings.host, settings.web_port)
    web_port = sock.getsockname()[1]
    viser_server = start_viser(settings)
    viser_port = viser_server.get_port()
    station = OperatorStation(viser_server, ctx).attach()
    supervisor = None
    if settings.worker if supervise_worker is None else supervise_worker:
        from app.worker.supervisor import WorkerSupervisor

        supervisor = WorkerSupervisor(settings).start()
    try:
        app = create_app(settings, viser_port=viser_port, context=ctx)
        handles = ServeHandles(web_port=web_port, viser_port=viser_port,
                               shown_host=display_host(settings.host))
        print(f"softgrasp dashboard:        {handles.web_url}", flush=True)
        print(f"softgrasp operator station: {handles.operator_url}", flush=True)
        for line in banner(handles) if banner else []:
            print(line, flush=True)
        if on_started:
            on_started(handles)
        config = uvicorn.Config(app, log_level=settings.log_level, access_log=False)
        # uvicorn captures SIGINT/SIGTERM, shuts down gracefully, then re-raises the signal
        # to the previous handler; a no-op handler there makes a requested stop exit 0.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: None)
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        if supervisor is not None:
            supervisor.stop()
        station.stop()
        viser_server.stop()
        if own_ctx:
            ctx.close()
        sock.close()
        print("softgrasp: stopped", file=sys.stderr, flush=True)
    return 0
