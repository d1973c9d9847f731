"""The direct stepper: one CVODE for the chain through :mod:`hertzode.integrate.cvode.direct`.

The fast paths' checks are looked up on that module at each construction (not bound
here), so that a test can switch one off there.
"""

from __future__ import annotations

import math

import numpy as np

from ...model.params import ReferenceOptions
from ...model.system import System, initial_closed
from ..run import ReferenceSolverError, initial_energy
from . import direct

__all__ = ["DirectStepper"]


class DirectStepper:
    """CVODE called through ctypes with a compiled right-hand side (backend "direct"): a
    :class:`~hertzode.integrate.stepper.Stepper`."""

    def __init__(
        self, system: System, options: ReferenceOptions, rtol, atol, nonlinear_solver: str
    ) -> None:
        if not direct.available():
            direct.build()  # raises SundialsVersionError for a SUNDIALS it cannot drive
            raise ReferenceSolverError(
                f"backend 'direct' is not available: {direct.unavailable_reason()}; "
                "use backend = 'sksundae'"
            )
        n = system.n
        self.params = direct.pack_params(
            system.mass, system.stiffness, initial_closed(system), system.velocity0,
            system.gravity, system.damping, system.damping_law,
        )  # fmt: skip
        self.closed = self.params[1 + 2 * n : 1 + 3 * n]
        #: the velocity anchor the right-hand side reads (a view into ``params``)
        self.velocity0 = self.params[1 + 3 * n : 1 + 4 * n]
        #: the anchor can move without a restart (:meth:`DirectCVODE.shift_state`)
        self.shifts_in_place = True
        solver = nonlinear_solver
        # a damped chain's CVODE vector carries, after the state, the energy each contact
        # has dissipated (J; absolute tolerance rtol E(0)); the driver sees the state
        self.n_state = system.n_state
        self.damped = system.damped
        if self.damped:
            atol = np.concatenate([atol, np.full(n, rtol * initial_energy(system))])
        self._t_start, self._d_start = 0.0, np.zeros(n)
        self.cv = direct.DirectCVODE(
            self.params,
            system.n_sample,
            method=options.method,
            rtol=rtol,
            atol=atol,
            t0=0.0,
            y0=np.zeros(system.n_sample),
            nonlinear_solver=solver,
            max_order=options.order,
            fused_prediction=options.method == "Adams" and direct.fused_prediction_ok(),
            fast_norm=solver == "fixedpoint" and direct.fast_norm_ok(),
            fast_error_weights=direct.fast_error_weights_ok(),
            fused_scale_add=direct.fused_scale_add_ok(),
            fast_scale=direct.fast_scale_ok(),
            fused_fixed_point=solver == "fixedpoint" and direct.fused_fixed_point_ok(),
            local_interp=direct.local_interp_ok(),
        )

    def init(self, t: float, y: np.ndarray) -> None:
        """(Re)start at ``t`` from the state ``y``; the dissipated energies go on from
        their values there."""
        if not self.damped:
            self.cv.reinit(t, y)
            return
        d = self.dissipated(t)
        self.cv.reinit(t, np.concatenate([y, d]))
        self._t_start, self._d_start = t, d

    def shift(self, delta: np.ndarray) -> None:
        """Subtract ``delta`` from the solution, keeping CVODE's history."""
        if self.damped:
            delta = np.concatenate([delta, np.zeros(delta.size // 2)])
        self.cv.shift_state(delta)

    def advance(self, *args):
        """Steps in compiled code: :meth:`DirectCVODE.advance` (the states it returns
        without the dissipated energies)."""
        out = self.cv.advance(*args)
        if not self.damped:
            return out
        m = self.n_state
        return (*out[:5], out[5][:m], out[6][:m])

    def interp(self, t: float) -> np.ndarray:
        y = self.cv.interp(t)
        return y[: self.n_state] if self.damped else y

    def dissipated(self, t: float) -> np.ndarray | None:
        """CVODE's quadratures of the dissipated energies (a damped chain), else None."""
        if not self.damped:
            return None
        if t == self._t_start:  # no step from this (re)start yet
            return self._d_start.copy()
        # (native byte order: the interpolant's buffer is a ctypes array, '<f8')
        return self.cv.interp(t)[self.n_state :].astype(np.float64)

    def locate_maxima_here(self, enabled: bool, t_limit: float = math.inf) -> bool:
        """Let the compiled loop locate force maxima (:meth:`DirectCVODE.advance`)."""
        self.cv.locate_maxima_here(enabled, t_limit)
        return enabled

    def take_maxima(self):
        return self.cv.take_maxima()

    def fast_paths(self) -> str:
        """The fast paths this solver takes (:meth:`DirectCVODE.fast_paths`)."""
        return self.cv.fast_paths()

    @property
    def failed_in(self) -> str:
        """Which SUNDIALS call set the last negative flag of :meth:`advance`."""
        return self.cv.failed_in

    def last_error_text(self) -> str:
        """SUNDIALS' last error message, recorded instead of printed (or ``""``)."""
        return self.cv.last_error_text()

    def rhs_calls(self) -> int:
        return self.cv.rhs_calls()
