"""FastAPI application factory: REST API under ``/api/v1`` and the dashboard at ``/``.

* Routers: every ``router`` in a module of :mod:`app.api.routes` (auto-discovered).
* State: ``app.state.context`` (:class:`app.context.AppContext`), ``app.state.settings``,
  ``app.state.viser_port``.
* Errors: every 4xx body is ``{"detail": "<field>: <message>", "field": "<field>"}``;
  request validation errors add ``"errors": [{"field", "message"}, ...]``. Service errors
  (:mod:`app.services.errors`) and ``PoseError`` map to 404/403/409/413/422.
* CORS is closed (no CORS headers) unless ``settings.cors_origins`` lists origins.
* Request bodies larger than ``settings.max_upload_bytes`` get 413 before any handler runs.
"""

from __future__ import annotations

import importlib
import pkgutil
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import DBAPIError, OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from app import __version__
from app.config import Settings
from static import static_dir

API_PREFIX = "/api/v1"


def discover_routers() -> list:
    """Every ``router`` defined by a module in :mod:`app.api.routes` (sorted by module name)."""
    import app.api.routes as routes_pkg

    routers = []
    for info in sorted(pkgutil.iter_modules(routes_pkg.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{routes_pkg.__name__}.{info.name}")
        if hasattr(module, "router"):
            routers.append(module.router)
    return routers


# --------------------------------------------------------------------------- body size limit


class BodySizeLimit:
    """Pure ASGI middleware: 413 for bodies over ``max_bytes`` (Content-Length or streamed)."""

    def __init__(self, app, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None:
            try:
                too_big = int(length) > self.max_bytes
            except ValueError:
                too_big = False
            if too_big:
                await self._reject(send)
                return
            await self.app(scope, receive, send)
            return
        if scope.get("method") in ("GET", "HEAD", "OPTIONS", "DELETE"):
            await self.app(scope, receive, send)
            return
        # Chunked body: read it here (bounded), then replay it to the app.
        chunks, total, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                await self.app(scope, receive, send)  # disconnect
                return
            body = message.get("body", b"")
            total += len(body)
            if total > self.max_bytes:
                await self._reject(send)
                return
            chunks.append(body)
            more = message.get("more_body", False)
        data = b"".join(chunks)
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _reject(self, send) -> None:
        mb = self.max_bytes / (1024 * 1024)
        resp = JSONResponse(
            {"detail": f"body: request body exceeds the upload limit of {mb:g} MB "
                       "(SOFTGRASP_MAX_UPLOAD_MB)", "field": "body"},
            status_code=413)
        await resp({"type": "http"}, None, send)


# --------------------------------------------------------------------------- error handlers


def _loc_field(loc) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path", "header", "cookie")]
    return ".".join(parts) or (str(loc[-1]) if loc else "request")


def _validation_handler(_request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = []
    for err in exc.errors():
        msg = str(err.get("msg", "invalid"))
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        errors.append({"field": _loc_field(err.get("loc", ())), "message": msg})
    detail = "; ".join(f"{e['field']}: {e['message']}" for e in errors) or "invalid request"
    return JSONResponse({"detail": detail, "field": errors[0]["field"] if errors else None,
                         "errors": errors}, status_code=422)


def _service_handler(_request: Request, exc) -> JSONResponse:
    field = getattr(exc, "field", None)
    return JSONResponse({"detail": str(exc), "field": field},
                        status_code=getattr(exc, "status_code", 422))


def _http_handler(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
    detail = exc.detail
    field = None
    if isinstance(detail, str) and ": " in detail:
        head = detail.split(": ", 1)[0]
        if head and " " not in head:
            field = head
    return JSONResponse({"detail": detail, "field": field}, status_code=exc.status_code,
                        headers=getattr(exc, "headers", None))


def _overflow_handler(_request: Request, exc: OverflowError) -> JSONResponse:
    # SQLite raises OverflowError for integers beyond 64 bits (e.g. an id path parameter
    # a route forgot to bound): bad input, not a server fault.
    return JSONResponse({"detail": "value out of range: integers must fit in 64 bits",
                         "field": None}, status_code=422)


def _busy_handler(_request: Request, exc: Exception) -> JSONResponse:
    text = str(exc)
    if isinstance(exc, DBAPIError) and "locked" not in text and "busy" not in text.lower():
        raise exc
    return JSONResponse({"detail": "database: busy, retry shortly", "field": None},
                        status_code=503, headers={"Retry-After": "1"})


def install_error_handlers(app: FastAPI) -> None:
    from app.auth import AuthError
    from app.services.errors import ServiceError
    from collector.geometry import PoseError
    from db.blobs import BlobError
    from db.engine import DatabaseBusy

    app.add_exception_handler(RequestValidationError, _validation_handler)
    app.add_exception_handler(StarletteHTTPException, _http_handler)
    app.add_exception_handler(ServiceError, _service_handler)
    app.add_exception_handler(PoseError, _service_handler)
    app.add_exception_handler(AuthError, _service_handler)
    app.add_exception_handler(BlobError, _service_handler)
    app.add_exception_handler(OverflowError, _overflow_handler)
    app.add_exception_handler(DatabaseBusy, _busy_handler)
    app.add_exception_handler(OperationalError, _busy_handler)


# --------------------------------------------------------------------------- factory


def create_app(settings: Settings, viser_port: int | None = None, context=None) -> FastAPI:
    """Build the web app. ``viser_port`` is the operator station's real port (for health).

    ``context`` is an :class:`app.context.AppContext`; when None one is built from
    ``settings`` (migrating the database) and disposed when the app shuts down.
    """
    from app.context import build_context

    owned = context is None
    ctx = build_context(settings) if owned else context

    @asynccontextmanager
    async def lifespan(_app: FastAPI):
        try:
            yield
        finally:
            if owned:
                ctx.close()

    app = FastAPI(title="softgrasp", version=__version__, docs_url="/api/docs",
                  openapi_url="/api/openapi.json", lifespan=lifespan)
    app.state.settings = settings
    app.state.viser_port = viser_port
    app.state.context = ctx
    install_error_handlers(app)
    for router in discover_routers():
        app.include_router(router, prefix=API_PREFIX)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_upload_bytes)
    if settings.cors_origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(CORSMiddleware, allow_origins=list(settings.cors_origins),
                           allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
                           allow_headers=["Authorization", "Content-Type"])
    app.mount("/", StaticFiles(directory=static_dir(), html=True), name="static")
    return app


def app_from_env() -> FastAPI:
    """``uvicorn --factory app.web:app_from_env``: the API from ``SOFTGRASP_*`` settings
    (no operator station; used by the crash test and the API benchmark)."""
    from app.config import load_settings

    return create_app(load_settings())
