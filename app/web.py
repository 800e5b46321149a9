"""FastAPI application factory: REST API under ``/api/v1`` and the dashboard at ``/``."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from app import __version__
from app.config import Settings
from static import static_dir

API_PREFIX = "/api/v1"


def create_app(settings: Settings, viser_port: int | None = None) -> FastAPI:
    """Build the web app. ``viser_port`` is the operator station's real port (for health)."""
    from app.api.routes import health

    app = FastAPI(title="softgrasp", version=__version__, docs_url="/api/docs",
                  openapi_url="/api/openapi.json")
    app.state.settings = settings
    app.state.viser_port = viser_port
    app.include_router(health.router, prefix=API_PREFIX)
    app.mount("/", StaticFiles(directory=static_dir(), html=True), name="static")
    return app
