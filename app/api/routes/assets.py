"""Dashboard assets that ship inside Python packages (works offline).

``GET /assets/plotly.min.js`` serves ``plotly/package_data/plotly.min.js`` from the
installed ``plotly`` package (cached by the browser for a day). No authorization: it is a
public library file.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse

router = APIRouter(tags=["assets"])


@lru_cache(maxsize=1)
def plotly_js_path() -> Path:
    try:
        import plotly
    except ImportError:  # pragma: no cover - plotly is a dependency
        raise FileNotFoundError("the plotly package is not installed (pip install plotly)") from None
    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing from the plotly package")
    return path


@router.get("/assets/plotly.min.js", include_in_schema=False)
def plotly_js() -> FileResponse:
    try:
        path = plotly_js_path()
    except FileNotFoundError as exc:
        raise HTTPException(404, detail=str(exc)) from None
    return FileResponse(path, media_type="application/javascript",
                        headers={"Cache-Control": "public, max-age=86400"})
