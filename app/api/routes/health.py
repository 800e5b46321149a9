"""``GET /api/v1/health`` → ``{"status": "ok", "version": ..., "viser_port": <real port>}``."""

from __future__ import annotations

from fastapi import APIRouter, Request

from app import __version__

router = APIRouter(tags=["health"])


@router.get("/health")
def health(request: Request) -> dict:
    return {
        "status": "ok",
        "version": __version__,
        "viser_port": getattr(request.app.state, "viser_port", None),
    }
