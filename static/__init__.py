"""Dashboard assets (HTML, CSS, JS modules), served by FastAPI at ``/``.

A package only so that the files ship in wheels; locate them with :func:`static_dir`.
"""

from importlib.resources import files
from pathlib import Path


def static_dir() -> Path:
    """Directory holding index.html and friends (editable install or wheel)."""
    return Path(str(files(__name__)))
