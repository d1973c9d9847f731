"""Options of the reference integrator and of the output (frozen, validated)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .backends import BACKENDS, unsupported
from .checks import (
    check_positive,
    names_text,
    show,
)

__all__ = [
    "OutputOptions",
    "ReferenceOptions",
]


@dataclass(frozen=True)
class ReferenceOptions:
    """Options of the CVODE reference integrator.

    Parameters
    ----------
    rtol : float
        Relative tolerance (default 1e-12), in [1e-13, 1e-3].  A target for the global
        error of the velocities in units of the largest initial speed: CVODE is given
        ``rtol * 3e-4`` (:data:`hertzode.integrate.reference.CVODE_SAFETY`; less on chains longer
        than 20 grains), never below 2.5e-16, so that tightening below about 1e-12
        gains little (docs, "Tolerances").
    atol_overlap : float, optional
        Absolute tolerance of the overlaps, m.  Default ``rtol * L`` with
        L = (5 m v0^2 / (4 k_g))^(2/5) the chain's overlap scale.
    atol_velocity : float, optional
        Absolute tolerance of the velocities, m/s.  Default ``rtol * v0``.
    method : {"Adams", "BDF"}
        CVODE's linear multistep family; Adams suits this non-stiff problem.
    max_events : int
        Safety limit on contact events before the run stops with an error.
    backend : {"auto", "sksundae", "direct", "clusters"}
        How CVODE is called: through scikit-sundae's Python interface, or directly
        through ctypes with a compiled right-hand side and step loop (the same SUNDIALS
        library shipped with scikit-sundae; with the same settings bit-identical
        results, 2-5x faster; see :mod:`hertzode.integrate.cvode.direct`).  ``"auto"`` (default)
        chooses from the case before solving: ``"clusters"`` on long chains, ``"direct"``
        on shorter ones, ``"sksundae"`` where the direct backend does not load
        (:func:`hertzode.integrate.backends.choose_backend`; the result records which
        and why).
        ``"clusters"``: the direct backend's CVODE, one per cluster of grains in
        contact, free grains in closed form (:mod:`hertzode.integrate.cvode.clusters`); the same
        events and numbers within the tolerance, faster on long chains that break up
        (2.5x on 2000 grains, docs, "Performance"); whatever the direct backend
        integrates (gravity, event states, BDF, Newton).  With
        ``nonlinear_solver = "auto"`` the two backends differ in their solver (fixed
        point against Newton), so their numbers agree within the tolerance, not bit for
        bit; archives record what ran and ``hertzode verify`` re-runs with it.
    nonlinear_solver : {"auto", "fixedpoint", "newton"}
        How CVODE solves each step's corrector equation.  ``"newton"``: Newton with a
        banded (tridiagonal) difference-quotient Jacobian, the only choice of
        scikit-sundae.  ``"fixedpoint"``: functional iteration, the classical partner of
        Adams on non-stiff problems; no Jacobian and no linear solve, about half the
        cost per step (direct and clusters backends).  ``"auto"`` (default): ``"fixedpoint"``
        for Adams on the direct and clusters backends, else ``"newton"``.
    max_order : int, optional
        Largest order CVODE may use: 1-12 for Adams, 1-5 for BDF.  Default 8 for Adams
        (measured as fast as 12 or faster at these tolerances, with a cheaper Nordsieck
        predictor per step) and 5 for BDF.
    """

    rtol: float = 1e-12
    atol_overlap: float | None = None
    atol_velocity: float | None = None
    method: str = "Adams"
    max_events: int = 10_000_000
    backend: str = "auto"
    nonlinear_solver: str = "auto"
    max_order: int | None = None

    def __post_init__(self) -> None:
        r = check_positive(self.rtol, "rtol")
        if not 1e-13 <= r <= 1e-3:
            raise ValueError(f"`rtol` must lie in [1e-13, 1e-3], got {show(self.rtol)}")
        object.__setattr__(self, "rtol", r)
        for name in ("atol_overlap", "atol_velocity"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, check_positive(v, name))
        if self.backend != "auto" and self.backend not in BACKENDS:
            *first, last = (repr(b) for b in ("auto", *BACKENDS))
            raise ValueError(
                f"`backend` must be {', '.join(first)} or {last}, got {show(self.backend)}"
            )
        if self.method not in ("Adams", "BDF"):
            raise ValueError(f"`method` must be 'Adams' or 'BDF', got {show(self.method)}")
        if (
            isinstance(self.max_events, bool)
            or not isinstance(self.max_events, int)
            or (self.max_events < 1)
        ):
            raise ValueError(f"`max_events` must be an integer >= 1, got {show(self.max_events)}")
        if self.nonlinear_solver not in ("auto", "fixedpoint", "newton"):
            raise ValueError(
                "`nonlinear_solver` must be 'auto', 'fixedpoint' or 'newton', "
                f"got {show(self.nonlinear_solver)}"
            )
        problems = unsupported(
            self.backend, method=self.method, nonlinear_solver=self.nonlinear_solver
        )
        if problems:
            raise ValueError("; ".join(problems))
        top = 12 if self.method == "Adams" else 5
        if self.max_order is not None and (
            isinstance(self.max_order, bool)
            or not isinstance(self.max_order, int)
            or not 1 <= self.max_order <= top
        ):
            raise ValueError(
                f"`max_order` must be an integer in [1, {top}] for {self.method}, "
                f"got {show(self.max_order)}"
            )

    @property
    def order(self) -> int:
        """The largest order CVODE may use (``max_order`` or its default)."""
        if self.max_order is not None:
            return self.max_order
        return 8 if self.method == "Adams" else 5


@dataclass(frozen=True)
class OutputOptions:
    """What to sample.

    Exactly one of ``samples`` (evenly spaced over the run, both ends included),
    ``interval`` (s) or ``times`` (s, increasing) applies; default 1000 samples.

    Parameters
    ----------
    samples : int, optional
        Number of evenly spaced sample times, >= 2.
    interval : float, optional
        Spacing of sample times from t = 0, s.
    times : sequence of float, optional
        Explicit sample times, s, >= 0 and strictly increasing.
    event_states : bool
        Also store the full state at every event.
    """

    samples: int | None = None
    interval: float | None = None
    times: tuple[float, ...] | None = None
    event_states: bool = False

    def __post_init__(self) -> None:
        given = [n for n in ("samples", "interval", "times") if getattr(self, n) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of `samples`, `interval`, `times`, got {names_text(given)}")
        if not given:
            object.__setattr__(self, "samples", 1000)
        if self.samples is not None and (
            isinstance(self.samples, bool)
            or not isinstance(self.samples, numbers.Integral)
            or self.samples < 2
        ):
            raise ValueError(f"`samples` must be an integer >= 2, got {show(self.samples)}")
        if self.interval is not None:
            object.__setattr__(self, "interval", check_positive(self.interval, "interval"))
        if self.times is not None:
            if isinstance(self.times, np.ndarray):
                object.__setattr__(self, "times", tuple(self.times.tolist()))
            if not isinstance(self.times, Sequence) or isinstance(self.times, str):
                raise ValueError(f"`times` must be a list of times in s, got {show(self.times)}")
            t = []
            for i, x in enumerate(self.times):
                if isinstance(x, bool) or not isinstance(x, numbers.Real):
                    raise ValueError(f"`times` entry {i} must be a number, got {show(x)}")
                t.append(float(x))
            t = tuple(t)
            if len(t) == 0:
                raise ValueError("`times` must hold at least one time")
            for i, x in enumerate(t):
                if not math.isfinite(x) or x < 0:
                    raise ValueError(f"`times` entry {i} must be finite and >= 0, got {show(x)}")
                if i and x <= t[i - 1]:
                    raise ValueError(
                        f"`times` must be strictly increasing, got {show(t[i - 1])} then {show(x)}"
                    )
            object.__setattr__(self, "times", t)
