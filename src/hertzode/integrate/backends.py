"""The registry of the reference driver's steppers, and what ``"auto"`` stands for.

What each backend can integrate is declared once, for the model layer's checks, in
:data:`hertzode.model.backends.BACKENDS`; this module maps the stepping backends to
their :class:`~hertzode.integrate.stepper.Stepper` classes, each imported when first
used (scikit-sundae's import alone takes about 0.5 s, scipy.optimize with it).
"""

from __future__ import annotations

import importlib

import numpy as np

from ..model.params import ReferenceOptions
from ..model.system import System
from .cvode import direct
from .stepper import Stepper

__all__ = [
    "STEPPERS",
    "make_stepper",
    "resolve_backend",
    "resolve_nonlinear_solver",
    "stepper_class",
]

#: backend name -> "module:class" of its stepper ("clusters" runs its own scheduler)
STEPPERS: dict[str, str] = {
    "sksundae": "hertzode.integrate.cvode.sundae:SundaeStepper",
    "direct": "hertzode.integrate.cvode.direct_stepper:DirectStepper",
}


def stepper_class(backend: str) -> type:
    """The stepper class of ``backend`` (a key of :data:`STEPPERS`), imported here."""
    module, name = STEPPERS[backend].split(":")
    return getattr(importlib.import_module(module), name)


def resolve_backend(backend: str) -> str:
    """The backend ``"auto"`` stands for here: ``"direct"`` if it loads, else ``"sksundae"``."""
    if backend != "auto":
        return backend
    return "direct" if direct.available() else "sksundae"


def resolve_nonlinear_solver(options: ReferenceOptions) -> str:
    """The nonlinear solver ``"auto"`` stands for: fixed point for Adams on the direct
    backend, Newton otherwise."""
    if options.nonlinear_solver != "auto":
        return options.nonlinear_solver
    if options.method == "Adams" and resolve_backend(options.backend) in ("direct", "clusters"):
        return "fixedpoint"
    return "newton"


def make_stepper(
    system: System, options: ReferenceOptions, rtol: float, atol: np.ndarray
) -> Stepper:
    """The stepper of ``options.backend`` ("auto" resolved) for ``system``, for options
    the driver has checked (:func:`hertzode.integrate.reference.integrate_reference`
    refuses what a backend cannot do)."""
    backend = resolve_backend(options.backend)
    stepper = stepper_class(backend)
    return stepper(system, options, rtol, atol, resolve_nonlinear_solver(options))
