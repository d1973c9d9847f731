"""Module paths of hertzode before its layer packages, kept for one release.

``import hertzode.reference`` still works: :class:`MovedFinder` (on ``sys.meta_path``
once hertzode is imported) makes a module whose every name warns
(:class:`DeprecationWarning`) and comes from the new module.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import warnings

__all__ = ["MOVED", "MOVED_NAMES", "MovedFinder"]

#: old module path -> new module path
MOVED = {
    "hertzode.params": "hertzode.model.params",
    "hertzode.contact": "hertzode.model.contact",
    "hertzode.events": "hertzode.integrate.events",
    "hertzode.reference": "hertzode.integrate.reference",
    "hertzode.verlet": "hertzode.integrate.verlet",
    "hertzode.trajectory": "hertzode.io.dataset",
    "hertzode.cases": "hertzode.io.cases",
    "hertzode.archive": "hertzode.io.archive",
    "hertzode.lammps": "hertzode.io.lammps",
    "hertzode.progress": "hertzode.io.progress",
    "hertzode.analysis": "hertzode.studies.analysis",
    "hertzode.verify": "hertzode.studies.verify",
    "hertzode.audit": "hertzode.studies.audit",
    "hertzode.paper": "hertzode.studies.paper",
    "hertzode.sweep": "hertzode.studies.sweep",
    "hertzode.plot": "hertzode.studies.plot",
}


#: names that went elsewhere than the rest of their module: (old path, name) -> new path
MOVED_NAMES = {
    ("hertzode.reference", "solve_reference"): "hertzode.api",
    ("hertzode.reference", "RunInterrupted"): "hertzode.integrate.run",
    ("hertzode.verlet", "solve_verlet"): "hertzode.api",
    ("hertzode.trajectory", "RawRun"): "hertzode.integrate.run",
    ("hertzode.trajectory", "SampleStream"): "hertzode.integrate.run",
    ("hertzode.trajectory", "sample_variables"): "hertzode.integrate.run",
    ("hertzode.trajectory", "initial_energy"): "hertzode.integrate.run",
}


class MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the old module paths of :data:`MOVED` and loads forwarding modules."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname in MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        return None  # the default module

    def exec_module(self, module) -> None:
        old, default = module.__name__, MOVED[module.__name__]
        module.__doc__ = f"Moved to :mod:`{default}`; this path goes in hertzode 0.3."

        def __getattr__(name: str):
            if name.startswith("__"):
                raise AttributeError(name)
            new = MOVED_NAMES.get((old, name), default)
            warnings.warn(
                f"{old} moved to {new}: import {name} from {new} (the old path goes in "
                "hertzode 0.3)",
                DeprecationWarning,
                stacklevel=2,
            )
            return getattr(importlib.import_module(new), name)

        def __dir__() -> list[str]:
            names = set(dir(importlib.import_module(default)))
            return sorted(names | {n for (o, n) in MOVED_NAMES if o == old})

        module.__getattr__ = __getattr__
        module.__dir__ = __dir__
