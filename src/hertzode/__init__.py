"""hertzode: event-located CVODE reference solutions for Hertzian chains on a wall."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hertzode")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"


def __getattr__(name: str):
    # Submodules with heavy optional imports load on first use: ``hertzode.sweep``.
    if name == "sweep":
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
