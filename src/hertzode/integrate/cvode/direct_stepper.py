"""The direct stepper: one CVODE for the chain through :mod:`hertzode.integrate.cvode.direct`.

The fast paths' checks are looked up on that module at each construction (not bound
here), so that a test can switch one off there.
"""

from __future__ import annotations

import math

import numpy as np

from ...model.params import ReferenceOptions
from ...model.system import System, initial_closed
from ..run import ReferenceSolverError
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
        self.cv = direct.DirectCVODE(
            self.params,
            system.n_state,
            method=options.method,
            rtol=rtol,
            atol=atol,
            t0=0.0,
            y0=np.zeros(system.n_state),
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
        self.cv.reinit(t, y)

    def shift(self, delta: np.ndarray) -> None:
        """Subtract ``delta`` from the solution, keeping CVODE's history."""
        self.cv.shift_state(delta)

    def advance(self, *args):
        """Steps in compiled code: :meth:`DirectCVODE.advance`."""
        return self.cv.advance(*args)

    def interp(self, t: float) -> np.ndarray:
        return self.cv.interp(t)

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
