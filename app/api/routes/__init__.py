"""Route modules; each exposes ``router`` (an ``APIRouter``)."""
