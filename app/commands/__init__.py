"""One module per ``softgrasp`` sub-command; see :mod:`app.cli`."""
