"""REST API under ``/api/v1``: one module per resource in :mod:`app.api.routes`."""
