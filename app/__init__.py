"""softgrasp application layer: config, web API, operator station, worker, CLI."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("softgrasp")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+src"
