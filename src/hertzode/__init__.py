"""hertzode: event-located CVODE reference solutions for Hertzian chains on a wall.

The names most scripts need are available here and load on first use, so that
``import hertzode`` stays light::

    import hertzode as hz

    case = hz.Case(chain=hz.Chain.mono(20, 5e-3, hz.STEEL), wall=hz.Wall(material=hz.STEEL),
                   initial=hz.InitialState(velocity=0.1))
    ds = hz.solve_reference(case)
"""

import sys as _sys

from ._jit_cache import keep_consistent as _keep_consistent
from ._moved import MovedFinder as _MovedFinder
from ._version import __version__

# before any compiled kernel loads: drop numba's cache of hertzode if a source changed
_keep_consistent()
# the module paths of hertzode 0.1 (hertzode.reference, ...) forward, with a warning
if not any(isinstance(f, _MovedFinder) for f in _sys.meta_path):
    _sys.meta_path.append(_MovedFinder())


#: public name -> the submodule that defines it (loaded on first use)
_LAZY = {
    "Case": "model.params",
    "Chain": "model.params",
    "Grain": "model.params",
    "InitialState": "model.params",
    "Material": "model.params",
    "OutputOptions": "model.params",
    "ReferenceOptions": "model.params",
    "STEEL": "model.params",
    "Wall": "model.params",
    "load_case": "io.cases",
    "solve": "api",
    "run_to_archive": "api",
    "solve_reference": "api",
    "solve_verlet": "api",
}

_SUBPACKAGES = ("model", "integrate", "io", "studies", "cli", "api")

__all__ = ["__version__", *sorted(_LAZY)]


def __getattr__(name: str):
    import importlib

    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    # Subpackages load on first use (``hertzode.studies`` pulls in dask for sweeps).
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY, *_SUBPACKAGES})
