"""The registry of the reference driver's steppers, and what ``"auto"`` stands for.

What each backend can integrate is declared once, for the model layer's checks, in
:data:`hertzode.model.backends.BACKENDS`; this module maps the stepping backends to
their :class:`~hertzode.integrate.stepper.Stepper` classes, each imported when first
used (scikit-sundae's import alone takes about 0.5 s, scipy.optimize with it).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np

from ..model.backends import unsupported
from ..model.params import ReferenceOptions
from ..model.system import System
from .cvode import direct
from .stepper import Stepper

__all__ = [
    "CLUSTERS_FROM",
    "STEPPERS",
    "BackendChoice",
    "chain_kind",
    "choose_backend",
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
    """The backend ``"auto"`` stands for when nothing is known of the chain: ``"direct"``
    if it loads, else ``"sksundae"`` (:func:`choose_backend` decides for a chain)."""
    if backend != "auto":
        return backend
    return "direct" if direct.available() else "sksundae"


#: ``"auto"`` takes ``"clusters"`` for chains of at least this many grains, by kind of
#: chain (:func:`chain_kind`): where it was faster than ``"direct"`` at that length and
#: every longer one measured (benchmarks/backend_choice.py; docs, "Performance")
CLUSTERS_FROM = {
    "barely touching": 300,
    "precompressed": 300,
    "gaps": 1000,
    "mixed speeds": 1000,
}


@dataclass(frozen=True)
class BackendChoice:
    """The backend a run takes and why (a result's ``cvode_backend`` and
    ``cvode_backend_reason``)."""

    name: str
    reason: str


def chain_kind(system: System) -> str:
    """The kind of chain :data:`CLUSTERS_FROM` is measured on: ``"precompressed"`` (a
    contact starts with an overlap), ``"gaps"`` (a contact starts open), ``"mixed
    speeds"`` (grains start at different speeds), else ``"barely touching"``."""
    z = system.overlap0 if system.wall else system.overlap0[1:]  # (no wall: 0 is far open)
    if (z > 0.0).any():
        return "precompressed"
    if (z < 0.0).any():
        return "gaps"
    if system.velocity0.size and np.ptp(system.velocity0) > 0.0:
        return "mixed speeds"
    return "barely touching"


def choose_backend(
    system: System, options: ReferenceOptions, event_states: bool = False
) -> BackendChoice:
    """The backend of a run: the one asked for, or for ``"auto"`` the fastest for this
    chain that can run it, decided from the case alone before solving.

    ``"auto"``: scikit-sundae if the direct backend does not load here; else
    ``"clusters"`` if it supports everything asked (gravity, event states, method,
    nonlinear solver: :func:`hertzode.model.backends.unsupported`) and the chain has at
    least :data:`CLUSTERS_FROM` grains for its kind (:func:`chain_kind`); else
    ``"direct"``.
    """
    if options.backend != "auto":
        return BackendChoice(options.backend, f"asked for (backend = {options.backend!r})")
    if not direct.available():
        return BackendChoice(
            "sksundae", f"the direct backend does not load here ({direct.unavailable_reason()})"
        )
    kind = chain_kind(system)
    limit = CLUSTERS_FROM[kind]
    if system.n < limit:
        return BackendChoice(
            "direct",
            f"{system.n} grains, {kind}: one CVODE for the chain is faster below {limit}",
        )
    cannot = unsupported(
        "clusters", gravity=system.gravity, event_states=event_states,
        method=options.method, nonlinear_solver=options.nonlinear_solver,
        damped=system.damped, wall=system.wall,
    )  # fmt: skip
    if cannot or not direct.local_interp_ok():
        why = "; ".join(cannot) or "CVODE's Nordsieck array is not known here"
        return BackendChoice(
            "direct", f"{system.n} grains, {kind}: 'clusters' would be faster but cannot ({why})"
        )
    return BackendChoice(
        "clusters",
        f"{system.n} grains, {kind}: one CVODE per cluster is faster from {limit} grains",
    )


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
