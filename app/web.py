"""FastAPI application factory: REST API under ``/api/v1`` and the dashboard at ``/``."""

from __future__ import annotations

import importlib
import pkgutil

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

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


def create_app(settings: Settings, viser_port: int | None = None) -> FastAPI:
    """Build the web app. ``viser_port`` is the operator station's real port (for health)."""
    app = FastAPI(title="softgrasp", version=__version__, docs_url="/api/docs",
                  openapi_url="/api/openapi.json")
    app.state.settings = settings
    app.state.viser_port = viser_port
    for router in discover_routers():
        app.include_router(router, prefix=API_PREFIX)
    app.mount("/", StaticFiles(directory=static_dir(), html=True), name="static")
    return app
