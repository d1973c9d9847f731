"""The scikit-sundae stepper: CVODE through scikit-sundae's public Python interface."""

from __future__ import annotations

import math

import numpy as np
from sksundae.cvode import CVODE

from ...model.params import ReferenceOptions
from ...model.system import System, closing_rates, initial_closed, overlaps_and_speeds, rhs
from .. import events as ev

__all__ = ["SundaeStepper"]


class SundaeStepper:
    """CVODE through scikit-sundae's Python interface (backend "sksundae"): a
    :class:`~hertzode.integrate.stepper.Stepper`."""

    def __init__(
        self, system: System, options: ReferenceOptions, rtol, atol, nonlinear_solver: str
    ) -> None:
        self.closed = initial_closed(system)
        #: the velocity anchor the state is measured from (see :func:`integrate_reference`)
        self.velocity0 = system.velocity0.copy()
        #: scikit-sundae gives no access to CVODE's history: a shift needs a restart
        self.shifts_in_place = False
        self._calls = 0
        mass, stiffness, v0, g = system.mass, system.stiffness, self.velocity0, system.gravity
        closed, damping, law = self.closed, system.damping, system.damping_law

        def rhsfn(t, y, yp):
            self._calls += 1
            rhs(t, y, yp, mass, stiffness, closed, v0, g, damping, law)

        def rates(t, y, out):
            closing_rates(t, y, mass, stiffness, closed, v0, g, damping, law, out)

        #: the closing speeds' rates of a state into an array (the scan's)
        self.rates = rates
        self.solver = CVODE(
            rhsfn,
            method=options.method,
            max_order=options.order,
            rtol=rtol,
            atol=atol,
            linsolver="band",
            lband=1,
            uband=1,
            max_num_steps=100_000,
        )

    def _check(self, r):
        if r.status < 0:
            raise RuntimeError(f"status {r.status} ({r.message})")
        return r

    def init(self, t: float, y: np.ndarray) -> None:
        self._check(self.solver.init_step(t, y))
        self._t, self._y = float(t), np.array(y, dtype=np.float64)

    def advance(self, t_start, t_out, t_stop, max_steps, drift_limit, scan: ev.Scan):
        """One-step CVODE calls until a candidate, ``t_stop``, a velocity component
        larger than ``drift_limit`` or ``max_steps``.

        The Python twin of :meth:`hertzode.integrate.cvode.direct.DirectCVODE.advance`; same
        arguments, same return value (steps, candidates, flag, start of the last step,
        its end, the states there).
        """
        steps, nc = 0, 0
        t0, y_start = self._t, self._y
        while steps < max_steps:
            t0, y_start = self._t, self._y
            r = self._check(self.solver.step(t_out, method="onestep"))
            if r.t <= t0:
                continue  # scikit-sundae hands back tn once more after an interpolation
            steps += 1
            self._t, self._y = float(r.t), r.y
            overlaps_and_speeds(self._t, r.y, scan.velocity0, scan.gravity, scan.z[1], scan.s[1])
            # (scikit-sundae gives no interpolant slope: the rates of the state itself)
            self.rates(self._t, r.y, scan.r[1])
            nc = scan.run()
            if nc or self._t >= t_stop:
                break
            if drift_limit < math.inf and np.abs(r.y[2::2]).max() > drift_limit:
                break
            scan.z[0] = scan.z[1]
            scan.s[0] = scan.s[1]
            scan.r[0] = scan.r[1]
        return steps, nc, 0, t0, self._t, y_start, self._y

    def interp(self, t: float) -> np.ndarray:
        return self._check(self.solver.step(t, method="normal")).y

    def dissipated(self, t: float) -> None:
        """None: scikit-sundae offers no quadratures, so a damped chain's dissipated
        energies are not integrated here."""
        return None

    #: the SUNDIALS call behind a negative flag of :meth:`advance`
    failed_in = "CVode"

    def last_error_text(self) -> str:
        """``""``: scikit-sundae prints SUNDIALS' messages itself (on stdout)."""
        return ""

    def locate_maxima_here(self, enabled: bool, t_limit: float = math.inf) -> bool:
        """Force maxima are always located by the Python driver here: False."""
        return False

    def fast_paths(self) -> str:
        """None of the direct backend's fast paths: "none"."""
        return "none"

    def rhs_calls(self) -> int:
        return self._calls
