"""The registry of the reference driver's steppers, and what ``"auto"`` stands for.

What each backend can integrate is declared once, for the model layer's checks, in
:data:`hertzode.model.backends.BACKENDS`; this module maps the stepping backends to
their :class:`~hertzode.integrate.stepper.Stepper` classes.
"""

from __future__ import annotations

import numpy as np

from ..model.params import ReferenceOptions
from ..model.system import System
from .cvode import direct
from .cvode.direct_stepper import DirectStepper
from .cvode.sundae import SundaeStepper
from .stepper import Stepper

__all__ = ["STEPPERS", "make_stepper", "resolve_backend", "resolve_nonlinear_solver"]

#: backend name -> its stepper class ("clusters" runs its own scheduler)
STEPPERS: dict[str, type] = {"sksundae": SundaeStepper, "direct": DirectStepper}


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
    return STEPPERS[backend](system, options, rtol, atol, resolve_nonlinear_solver(options))
