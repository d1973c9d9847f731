"""hertzode: event-located CVODE reference solutions for Hertzian chains on a wall."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hertzode")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"
