"""The contract between the reference driver and a CVODE backend.

:class:`hertzode.integrate.driver.SteppedRun` (run by
:func:`hertzode.integrate.reference.integrate_reference`) is one driver for every
stepping backend: it scans steps for events, locates them, restarts, samples and decides
the end.  What it needs of a backend is a :class:`Stepper`, made by the backend's
registry entry (:data:`hertzode.integrate.backends.STEPPERS`), which
:mod:`hertzode.model.backends` describes for users (what each can integrate).  The
"clusters" backend is not a stepper: it runs many CVODE memories under its own compiled
scheduler (:mod:`hertzode.integrate.cvode.clusters`) with the same event definitions,
driven by :class:`hertzode.integrate.clusters_run.ClusterRun`, which samples, ends and
reports with the same :mod:`hertzode.integrate.records`.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from . import events as ev

__all__ = ["Stepper"]


class Stepper(Protocol):
    """One CVODE integration of the whole chain, stepped by the driver.

    A stepper is made as ``Stepper(system, options, rtol, atol, nonlinear_solver)``:
    the :class:`~hertzode.model.system.System`, the
    :class:`~hertzode.model.params.ReferenceOptions`, CVODE's scalar relative
    tolerance, the absolute tolerances (ndarray, shape (2 N + 1,)) and the resolved
    nonlinear solver (``"fixedpoint"`` or ``"newton"``).

    Attributes
    ----------
    closed : ndarray of int8, shape (N,)
        Contact modes read by the right-hand side: the driver writes a mode here to
        switch it (then calls :meth:`init`).
    velocity0 : ndarray, shape (N,)
        The velocity anchor the state is measured from, read by the right-hand side.
    shifts_in_place : bool
        Whether :meth:`shift` can move the anchor keeping CVODE's history (else the
        driver restarts with :meth:`init`).
    failed_in : str
        The SUNDIALS call behind the last negative flag of :meth:`advance`.
    """

    closed: np.ndarray
    velocity0: np.ndarray
    shifts_in_place: bool
    failed_in: str

    def init(self, t: float, y: np.ndarray) -> None:
        """(Re)start CVODE at ``t`` from state ``y`` (shape (2 N + 1,)): order 1, no
        history (the start, and every restart after an opening or closing)."""

    def advance(
        self, t_start: float, t_out: float, t_stop: float, max_steps: int,
        drift_limit: float, scan: ev.Scan,
    ) -> tuple:  # fmt: skip
        """Take internal steps until the scan finds a candidate, ``t_stop`` is reached,
        a velocity component exceeds ``drift_limit`` or ``max_steps`` were taken.

        Returns ``(steps, candidates, flag, t_step_start, t_step_end, y_start, y_end)``:
        steps taken, candidates the scan wrote (:func:`hertzode.integrate.events.scan_step`),
        a SUNDIALS flag (negative: failure), the last step's start and end and the
        states there.
        """

    def interp(self, t: float) -> np.ndarray:
        """CVODE's interpolant of the last step at ``t`` (CVodeGetDky, k = 0)."""

    def dissipated(self, t: float) -> np.ndarray | None:
        """The energy each contact of a damped chain has dissipated by ``t`` (inside the
        last step), J, shape (N,); None if the stepper does not integrate it."""

    def shift(self, delta: np.ndarray) -> None:
        """Subtract ``delta`` from the solution, keeping the history (only where
        :attr:`shifts_in_place`)."""

    def locate_maxima_here(self, enabled: bool, t_limit: float = ...) -> bool:
        """Whether the stepper locates force maxima itself before ``t_limit`` (then
        the driver takes them with :meth:`take_maxima`); False leaves them to the
        driver."""

    def take_maxima(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The force maxima located since the last call (only where
        :meth:`locate_maxima_here` said True): times (s), contacts, forces (N), each of
        shape (n,), and the interpolations their location took."""

    def last_error_text(self) -> str:
        """SUNDIALS' last error message, or ``""``."""

    def fast_paths(self) -> str:
        """The compiled fast paths this stepper takes, for the record (``"none"``)."""

    def rhs_calls(self) -> int:
        """Right-hand-side evaluations so far."""
