"""One CVODE memory with the compiled right-hand side: :class:`DirectCVODE`, the solver
of the direct backend and of each cluster of the clusters backend; with the probe it is
checked on (:func:`probe_cvode`) and the check of its interpolation on a few rows
(:func:`local_interp_ok`).  The fast paths are switched on by its arguments; whether
each is safe here is for :mod:`hertzode.integrate.cvode.checks` to say.
"""

from __future__ import annotations

import ctypes

import numpy as np

from . import callbacks, handle, nonlinear, nvector, prediction
from .interpolant import interp_rows
from .nordsieck import Q_FUSED
from .stepping import advance
from .sundials import (
    CV_ADAMS,
    CV_BDF,
    CV_ONE_STEP,
    available,
    disk_cached,
    error_recorder,
    last_step,
    lib,
    warnings_to_stderr,
)

__all__ = ["DirectCVODE", "local_interp_ok", "probe_cvode", "probe_steps"]


class DirectCVODE:
    """CVODE (Adams or BDF; fixed-point iteration, or Newton with a banded
    difference-quotient Jacobian).

    Parameters
    ----------
    params : ndarray
        Packed parameters (:func:`~hertzode.integrate.cvode.callbacks.pack_params`);
        kept by reference, so writing ``closed`` into it switches modes.
    n_state : int
        2 N + 1; for a damped parameter block 3 N + 1: the state, then the energy each
        contact has dissipated (:func:`~hertzode.integrate.cvode.callbacks.rhs_damped_c`).
    method : {"Adams", "BDF"}
    rtol : float
    atol : ndarray, shape (n_state,)
    nonlinear_solver : {"newton", "fixedpoint"}
        Newton with the tridiagonal band solver, or functional iteration (SUNDIALS'
        ``SUNNonlinSol_FixedPoint`` without acceleration).
    max_order : int
        Largest order of the method.
    fused_prediction : bool
        Predict in one pass (Adams only; see
        :func:`~hertzode.integrate.cvode.checks.fused_prediction_ok`).
    fast_norm : bool
        Sum the weighted RMS norm in eight partial sums
        (:func:`~hertzode.integrate.cvode.callbacks.wrms_norm_c`).
    fast_error_weights : bool
        Compute the error weights in one pass
        (:func:`~hertzode.integrate.cvode.callbacks.ewt_c`, see
        :func:`~hertzode.integrate.cvode.checks.fast_error_weights_ok`); needs the
        tolerance words of ``callbacks.pack_params``, which this solver then claims (another
        solver with other tolerances cannot share ``params``: it falls back on SUNDIALS'
        weights).
    fused_scale_add : bool
        Apply each step's correction to the Nordsieck array in one pass
        (:func:`~hertzode.integrate.cvode.callbacks.scale_add_multi`, see
        :func:`~hertzode.integrate.cvode.checks.fused_scale_add_ok`).
    fast_scale : bool
        N_VScale compiled here (:func:`~hertzode.integrate.cvode.callbacks.scale_c`, see
        :func:`~hertzode.integrate.cvode.checks.fast_scale_ok`).
    fused_fixed_point : bool
        The fixed-point iteration in two passes over the state per iteration (four
        without ``fused_prediction`` and ``fast_scale``) instead of six (hertzode's
        SUNNonlinearSolver,
        :class:`~hertzode.integrate.cvode.nonlinear.FixedPointSolver`, see
        :func:`~hertzode.integrate.cvode.checks.fused_fixed_point_ok`); fixed point only.
    local_interp : bool, optional
        Locate force maxima on the five rows of the interpolant they read
        (:func:`~hertzode.integrate.cvode.interpolant.interp_rows`); by default if
        :func:`local_interp_ok`.  Taken only where the Nordsieck array is found.
    fixed_step_bounds : tuple of float, optional
        ``(eta_min_fx, eta_max_fx)`` of ``CVodeSetEtaFixedStepBounds``: after a
        successful step CVODE keeps its step size while the ratio of the step it could
        take to the current one lies in this interval.  Default
        :attr:`FIXED_STEP_BOUNDS` for Adams with fixed-point iteration, SUNDIALS' own
        (0, 1.5) otherwise (Newton's Jacobian is kept while the step does not change).
    rhs : numba cfunc, optional
        Another right-hand side (a ``CVRhsFn``: ``int(double t, void *y, void *ydot,
        void *user_data)``, its ``.address`` handed to CVodeInit) on the same state
        layout and parameter block, which it may extend after the words the solver
        reads (:func:`~hertzode.integrate.cvode.callbacks.pack_params`): for example a
        part of a chain coupled to another solver through a boundary force (an extended
        block leaves the error weights to SUNDIALS: ``fast_error_weights`` needs the
        block's own size).  Default:
        the chain's own (:func:`~hertzode.integrate.cvode.callbacks.rhs_c`, or
        :func:`~hertzode.integrate.cvode.callbacks.rhs_damped_c` for a damped block).
    """

    #: The fixed-step bounds of Adams with fixed-point iteration: the step grows as soon
    #: as it may grow by 10 % (SUNDIALS keeps it until it may grow 1.5 times).  Nothing
    #: is set up again when the step changes (no Jacobian), and after each opening or
    #: closing the step climbs back sooner: barely touching chains of 20 to 2000 grains
    #: take 0.82 to 0.87 of the steps and 0.91 to 0.96 of the right-hand sides, at the
    #: same distance from the independent integrator (benchmarks/long_chain_oracle.py;
    #: docs, "Performance").  1.0 saves 1-2 % more steps for 4-13 % more right-hand
    #: sides.
    FIXED_STEP_BOUNDS = (0.0, 1.1)
    #: Smallest capacity of the buffers of force maxima located in compiled code.
    MAXIMA_BUFFER = 4096
    #: How many vectors made from the template are recorded (CVODE, its nonlinear and
    #: linear solvers make about 30).
    REGISTRY_CAPACITY = 128

    def __init__(
        self,
        params,
        n_state,
        *,
        method,
        rtol,
        atol,
        t0,
        y0,
        nonlinear_solver="newton",
        max_order=12,
        fused_prediction=False,
        fast_norm=False,
        fast_error_weights=False,
        fused_scale_add=False,
        fast_scale=False,
        fused_fixed_point=False,
        local_interp=None,
        fixed_step_bounds=None,
        rhs=None,
    ) -> None:
        sun = self.lib = lib()
        self.params = params
        self.n_state = n_state
        #: N, the number of grains (the first word of ``params``)
        self.n_grains = int(params[0])
        self.mem = None
        #: the fixed-point solver is hertzode's (:mod:`~hertzode.integrate.cvode.nonlinear`)
        self.fused_fp = False
        #: its state (:data:`~hertzode.integrate.cvode.nonlinear.FP_WORDS`), or None
        self.fp_state = None
        self._fp: nonlinear.FixedPointSolver | None = None
        self.A = self.LS = self.NLS = self.y = self.dky = self.atol = None
        self.ctx = ctypes.c_void_p()
        if sun["SUNContext_Create"](0, ctypes.byref(self.ctx)) != 0:
            raise RuntimeError("SUNContext_Create failed")
        #: SUNDIALS' error messages, most recent last
        #: (:func:`~hertzode.integrate.cvode.sundials.error_recorder`)
        self.errors: list[str] = []
        self._error_handler = error_recorder(self.errors)  # kept alive with the context
        sun["SUNContext_ClearErrHandlers"](self.ctx)
        sun["SUNContext_PushErrHandler"](self.ctx, self._error_handler, None)
        warnings_to_stderr(sun, self.ctx)
        #: the vectors made from the template ``y`` (CVODE's among them), in order
        self.registry = nvector.Registry(self.REGISTRY_CAPACITY)
        #: the template is a hertzode N_Vector (:mod:`~hertzode.integrate.cvode.nvector`):
        #: its operations are set here before CVODE clones it
        self.own_vector = nvector.layout_ok()
        self.y = self._template(n_state)
        own = self.own_vector
        #: the weighted RMS norm in eight partial sums is in use
        self.fast_norm = bool(fast_norm and own)
        #: N_VScaleAddMulti is the one-pass correction
        self.fused_scale_add = bool(fused_scale_add and own and callbacks.scale_add_multi_c)
        #: N_VScale is compiled here
        self.fast_scale = bool(fast_scale and own)
        self._fused_sum = bool(fused_prediction and own and method == "Adams")
        for on, name, fn in (
            (self.fast_norm, "WrmsNorm", callbacks.wrms_norm_c),
            (self.fused_scale_add, "ScaleAddMulti", callbacks.scale_add_multi_c),
            (self.fast_scale, "Scale", callbacks.scale_c),
            (self._fused_sum, "LinearSum", prediction.zn_linear_sum_c),
        ):
            if on:
                nvector.set_op(self.y, name, fn.address)
        self.fused_fp = bool(
            nonlinear_solver == "fixedpoint"
            and fused_fixed_point
            and nonlinear.layout() is not None
        )
        if self.fused_fp:
            # the end of CVODE's system function deferred to the solver's pass (needs
            # the linear sum and N_VScale of hertzode's vector; set before any clone)
            defer = self.fast_scale and self._fused_sum
            if defer:
                nvector.set_op(self.y, "Scale", nonlinear.SCALE_C.address)
            self._fp = nonlinear.FixedPointSolver(
                self.ctx.value, self.y, self.registry if own else None,
                callbacks.scale_c.address if defer else 0,
            )  # fmt: skip
            self.fp_state = self._fp.state
        self.dky = sun["N_VNew_Serial"](n_state, self.ctx)
        self.atol = sun["N_VNew_Serial"](n_state, self.ctx)
        self.y_view = self._view(self.y)
        self.dky_view = self._view(self.dky)
        self._view(self.atol)[:] = atol
        self.y_view[:] = y0
        self.mem = ctypes.c_void_p(
            sun["CVodeCreate"](CV_ADAMS if method == "Adams" else CV_BDF, self.ctx)
        )
        #: the damping prefactors (a view into ``params``) and law of the contact law
        self._damping, self._law = callbacks.damping_words(params)
        if n_state != (3 if self._law else 2) * self.n_grains + 1:
            raise ValueError(
                f"`n_state` must be {'3' if self._law else '2'} N + 1 for this parameter block "
                f"(N = {self.n_grains}), got {n_state}"
            )
        f = rhs if rhs is not None else callbacks.rhs_damped_c if self._law else callbacks.rhs_c
        self._check(sun["CVodeInit"](self.mem, f.address, t0, self.y), "CVodeInit")
        self._check(sun["CVodeSVtolerances"](self.mem, rtol, self.atol), "CVodeSVtolerances")
        #: the error weights are computed in one pass (CVodeWFtolerances)
        self.fast_ewt = bool(fast_error_weights and self._fast_error_weights(rtol, atol))
        self._check(
            sun["CVodeSetUserData"](self.mem, params.ctypes.data_as(ctypes.c_void_p)),
            "CVodeSetUserData",
        )
        if nonlinear_solver == "fixedpoint":
            if self.fused_fp:
                self.NLS = self._fp.nls
            else:
                self.NLS = sun["SUNNonlinSol_FixedPoint"](self.y, 0, self.ctx)
            if not self.NLS:
                raise RuntimeError("SUNNonlinSol_FixedPoint failed")
            self._check(
                sun["CVodeSetNonlinearSolver"](self.mem, self.NLS), "CVodeSetNonlinearSolver"
            )
        else:
            self.A = sun["SUNBandMatrix"](n_state, 1, 1, self.ctx)
            self.LS = sun["SUNLinSol_Band"](self.y, self.A, self.ctx) if self.A else None
            if not self.A or not self.LS:
                raise RuntimeError("SUNBandMatrix or SUNLinSol_Band failed")
            self._check(
                sun["CVodeSetLinearSolver"](self.mem, self.LS, self.A), "CVodeSetLinearSolver"
            )
        self._check(sun["CVodeSetMaxNumSteps"](self.mem, 100_000), "CVodeSetMaxNumSteps")
        self._check(sun["CVodeSetMaxOrd"](self.mem, int(max_order)), "CVodeSetMaxOrd")
        if fixed_step_bounds is None and method == "Adams" and nonlinear_solver == "fixedpoint":
            fixed_step_bounds = self.FIXED_STEP_BOUNDS
        if fixed_step_bounds is not None:
            lo, hi = (float(b) for b in fixed_step_bounds)
            self._check(
                sun["CVodeSetEtaFixedStepBounds"](self.mem, lo, hi), "CVodeSetEtaFixedStepBounds"
            )
        #: (eta_min_fx, eta_max_fx) set, or None for SUNDIALS' own
        self.fixed_step_bounds = fixed_step_bounds
        self._tret = ctypes.c_double()
        self.failed_in = "CVode"  #: the SUNDIALS call behind a negative flag of advance()
        self._calls_before = 0
        self._tbuf = np.zeros(2)
        self._out = np.zeros(4, dtype=np.int64)
        self._y_start = np.empty(n_state)
        n = self.n_grains
        cap = max(self.MAXIMA_BUFFER, 4 * n)
        self._m_t = np.empty(cap)
        self._m_j = np.empty(cap, dtype=np.int64)
        self._m_f = np.empty(cap)
        self._m_n = np.zeros(3, dtype=np.int64)
        self._mass = np.ascontiguousarray(params[1 : 1 + n])
        self._stiffness = np.ascontiguousarray(params[1 + n : 1 + 2 * n])
        self.t_limit = np.inf
        #: CVODE's Nordsieck vectors zn[0..12] (Adams) or zn[0..5] (BDF), addresses,
        #: from the registry (:meth:`_nordsieck`); empty if they are not known
        self.zn = self._nordsieck(13 if method == "Adams" else 6)
        #: the data addresses of the Nordsieck vectors zn[0..max_order] (empty if the
        #: vectors are not known): force maxima are then located on CVodeGetDky
        self.zn_data = np.array(
            [self.registry.data_of(v) for v in self.zn[: int(max_order) + 1]], dtype=np.uint64
        )
        if local_interp is None:
            local_interp = local_interp_ok()
        #: force maxima are located on five rows of the interpolant
        self.local_interp = bool(local_interp and self.zn_data.size > 0)
        #: this solver as compiled code sees it (:mod:`~hertzode.integrate.cvode.handle`);
        #: its Nordsieck columns are zeros unless :attr:`zn_data` is known
        self.handle = np.zeros(handle.NH, dtype=np.uint64)
        atol_data = ctypes.cast(sun["N_VGetArrayPointer_Serial"](self.atol), ctypes.c_void_p)
        self.handle[: handle.H_ZN] = (
            self.mem.value, self.y, self.y_view.ctypes.data, params.ctypes.data, self.atol,
            atol_data.value, n,
        )  # fmt: skip
        self.handle[handle.H_ZN : handle.H_ZN + self.zn_data.size] = self.zn_data
        self.hq = np.zeros(2)  #: scratch of :func:`~hertzode.integrate.cvode.sundials.last_step`
        #: the state of the fused prediction (see :meth:`_fuse_prediction`), or None
        self.zn_state = None
        if fused_prediction:
            if method != "Adams" or not self._fuse_prediction():
                raise RuntimeError("the fused prediction needs Adams and the Nordsieck array")

    def fast_paths(self) -> str:
        """Which fast paths this solver takes (a result's ``cvode_fast_paths``)."""
        paths = []
        if self.zn_state is not None:
            paths.append(f"fused Nordsieck prediction up to order {Q_FUSED}")
        if self.local_interp:
            paths.append("force maxima on five rows of the interpolant")
        if self.fast_norm:
            paths.append("weighted RMS norm in eight partial sums")
        if self.fast_ewt:
            paths.append("error weights in one pass")
        if self.fused_scale_add:
            paths.append("Nordsieck correction in one pass")
        if self.fast_scale:
            paths.append("N_VScale compiled here")
        if self.fused_fp:
            deferred = self.fp_state[nonlinear.DEFER] != 0
            paths.append(f"fixed-point iteration in {'two' if deferred else 'four'} passes")
        return "; ".join(paths) or "none"

    def counters(self) -> tuple[int, int, int, int]:
        """CVODE's counts since the last (re)initialization: steps, right-hand sides,
        nonlinear iterations, nonlinear convergence failures."""
        names = (
            "CVodeGetNumSteps",
            "CVodeGetNumRhsEvals",
            "CVodeGetNumNonlinSolvIters",
            "CVodeGetNumNonlinSolvConvFails",
        )
        out = []
        for name in names:
            v = ctypes.c_long()
            self._check(self.lib[name](self.mem, ctypes.byref(v)), name)
            out.append(v.value)
        return tuple(out)

    def _fast_error_weights(self, rtol, atol) -> bool:
        """Let CVODE take its error weights from the one-pass ``callbacks.ewt_c``
        (CVodeWFtolerances), after writing ``rtol``, ``atol0`` and ``atol`` into the
        tolerance words of ``params``.

        CVodeSVtolerances has run before (it checks the tolerances, and CVODE reads its
        ``reltol`` and ``Vabstol`` only in cvEwtSetSV); CVodeWFtolerances then replaces
        cvEwtSetSV, which CVODE calls at its setup, in cvHin and before every step.
        False (SUNDIALS' weights kept) if ``params`` has no tolerance words, another
        solver's tolerances are in them, or an ``atol`` is not finite.
        """
        p = self.params
        n = self.n_grains
        at = callbacks.rhs_words(n)
        atol = np.broadcast_to(np.asarray(atol, dtype=np.float64), (self.n_state,))
        if not (
            isinstance(p, np.ndarray)
            and p.dtype == np.float64
            and p.ndim == 1
            and p.flags.c_contiguous
            and self.n_state == 2 * n + 1  # (ewt_c's layout: not with dissipated energies)
            and p.size in (at + 2 + self.n_state, at + 3 + self.n_state + n)
            and p[0] == n
            and np.isfinite(atol).all()
        ):
            return False
        words = np.concatenate([[float(rtol), float(atol.min() == 0.0)], atol])
        mine = p[at:]
        if not np.isnan(mine).all() and not np.array_equal(mine, words):
            return False  # claimed by another solver
        mine[:] = words
        return self.lib["CVodeWFtolerances"](self.mem, callbacks.ewt_c.address) == 0

    def set_max_steps(self, count: int) -> None:
        """At most ``count`` steps per CVode call (CVodeSetMaxNumSteps; 100,000 by default)."""
        self._check(self.lib["CVodeSetMaxNumSteps"](self.mem, int(count)), "CVodeSetMaxNumSteps")

    def locate_maxima_here(self, enabled: bool, t_limit: float = np.inf) -> None:
        """Locate force maxima inside the compiled loop (no state is kept for them)
        and drop those after ``t_limit``; :meth:`take_maxima` hands them over."""
        self._m_n[2] = int(enabled)
        self.t_limit = float(t_limit)

    def take_maxima(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The buffered maxima (times, contacts, forces; copies) and the number of
        interpolations made for them; empties the buffers."""
        k = int(self._m_n[0])
        out = (self._m_t[:k].copy(), self._m_j[:k].copy(), self._m_f[:k].copy(), int(self._m_n[1]))
        self._m_n[0] = self._m_n[1] = 0
        return out

    def nordsieck_heads(self) -> tuple[int, int]:
        """Addresses of the N_Vectors zn[0] and zn[1] (CVodeGetNonlinearSystemData)."""
        tcur, gamma, rl1 = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
        zn0, yn, fn, zn1, ud = (ctypes.c_void_p() for _ in range(5))
        self._check(
            self.lib["CVodeGetNonlinearSystemData"](
                self.mem, ctypes.byref(tcur), ctypes.byref(zn0), ctypes.byref(yn),
                ctypes.byref(fn), ctypes.byref(gamma), ctypes.byref(rl1), ctypes.byref(zn1),
                ctypes.byref(ud),
            ),
            "CVodeGetNonlinearSystemData",
        )  # fmt: skip
        return zn0.value, zn1.value

    def _template(self, n_state: int) -> int:
        """The template vector ``y``: a hertzode N_Vector with the serial vector's
        operations (:attr:`own_vector`), else a serial vector."""
        sun = self.lib
        serial = sun["N_VNew_Serial"](n_state, self.ctx)
        if not serial:
            raise RuntimeError("N_VNew_Serial failed")
        if not self.own_vector:
            return serial
        try:
            return self.registry.new(self.ctx.value, n_state, serial)
        finally:
            sun["N_VDestroy_Serial"](serial)

    def _nordsieck(self, count: int) -> list[int]:
        """CVODE's Nordsieck vectors zn[0..count-1]: CVODE clones them from the template
        one after the other (cvAllocVectors), so they are the ``count`` vectors of the
        registry from zn[0] on (CVodeGetNonlinearSystemData), the next one zn[1]; empty
        if that does not hold.  What is built on them is checked against CVodeGetDky
        on a probe (:func:`local_interp_ok`, :mod:`~hertzode.integrate.cvode.checks`)."""
        if not self.own_vector:
            return []
        made = self.registry.vectors()
        zn0, zn1 = self.nordsieck_heads()
        if zn0 not in made:
            return []
        at = made.index(zn0)
        zn = made[at : at + count]
        if len(zn) != count or zn[1] != zn1 or 0 in zn or len(set(zn)) != count:
            return []
        return zn

    def _fuse_prediction(self) -> bool:
        """Let CVODE's prediction run as one pass
        (:func:`hertzode.integrate.cvode.prediction.install`); False (and nothing
        changed) if the 13 vectors of Adams are not all known or the template's linear
        sum is not the fused one."""
        if not self._fused_sum:
            return False
        data = [self.registry.data_of(v) for v in self.zn]
        got = prediction.install(self.registry, self.zn, data, self.n_state)
        if got is None:
            return False
        self.zn_state, self._zn_pad = got
        return True

    def _view(self, nv) -> np.ndarray:
        p = self.lib["N_VGetArrayPointer"](nv)
        return np.ctypeslib.as_array(p, shape=(self.n_state,))

    def _check(self, flag: int, what: str) -> None:
        if flag < 0:
            raise RuntimeError(f"{what} failed with flag {flag}{self.last_error_text()}")

    def last_error_text(self) -> str:
        """``" (function: SUNDIALS' message)"`` of the last error, or ``""``."""
        return f" ({self.errors[-1]})" if self.errors else ""

    def reinit(self, t0: float, y0: np.ndarray) -> None:
        """Restart from (t0, y0): order 1, a new first step."""
        self._calls_before += self._calls_now()
        self.y_view[:] = y0
        self._check(self.lib["CVodeReInit"](self.mem, t0, self.y), "CVodeReInit")

    def shift_state(self, delta: np.ndarray) -> None:
        """Subtract ``delta`` (shape (n_state,)) from the solution without a restart.

        CVODE's history is a Nordsieck array: zn[0] is y(tn), zn[j] are scaled
        derivatives.  Changing variables by a constant (y -> y - delta, with the
        right-hand side unchanged as a function of the new variables) moves zn[0] only;
        the step size, order and history stay valid.  zn[0] is the ``ypred`` vector of
        CVodeGetNonlinearSystemData between steps.
        """
        self._view(self.nordsieck_heads()[0])[:] -= delta
        self.y_view[:] -= delta

    def advance(self, t_start, t_out, t_stop, max_steps, drift_limit, scan):
        """Steps in compiled code (see :func:`hertzode.integrate.cvode.stepping.advance`)
        with the scan buffers ``scan`` (:class:`hertzode.integrate.events.Scan`).

        Returns (steps, candidates, flag, t_start_of_last_step, t_new, y_start copy, y copy).
        """
        self._tbuf[1] = t_start
        advance(
            np.uint64(self.mem.value), np.uint64(self.y), self._tbuf, self.y_view,
            self._y_start, t_out, t_stop, max_steps, drift_limit, *scan, self._out,
            np.uint64(self.dky), self.dky_view, self._mass, self._stiffness, self.t_limit,
            self._m_t, self._m_j, self._m_f, self._m_n,
            self.zn_data if self.local_interp else self.zn_data[:0], self.hq,
        )  # fmt: skip
        steps, nc, flag, in_dky = (int(v) for v in self._out)
        self.failed_in = "CVodeGetDky" if in_dky else "CVode"
        return (
            steps,
            nc,
            flag,
            float(self._tbuf[0]),
            float(self._tbuf[1]),
            self._y_start.copy(),
            self.y_view.copy(),
        )

    def interp(self, t: float) -> np.ndarray:
        """The state at ``t`` inside the last step (CVODE's interpolant), a copy."""
        flag = self.lib["CVodeGetDky"](self.mem, t, 0, self.dky)
        if flag < 0:
            raise RuntimeError(
                f"CVodeGetDky failed with flag {flag} at t = {t!r}{self.last_error_text()}"
            )
        return self.dky_view.copy()

    def rhs_calls(self) -> int:
        """Right-hand-side calls since creation, those of the DQ Jacobian included.

        CVODE's counters restart at every CVodeReInit, so they are summed here.
        """
        return self._calls_before + self._calls_now()

    def _calls_now(self) -> int:
        a, b = ctypes.c_long(), ctypes.c_long()
        self.lib["CVodeGetNumRhsEvals"](self.mem, ctypes.byref(a))
        if self.LS is not None:
            self.lib["CVodeGetNumLinRhsEvals"](self.mem, ctypes.byref(b))
        return a.value + b.value

    def close(self) -> None:
        """Free CVODE and every SUNDIALS object made here (also after a failed
        ``__init__``); idempotent."""
        sun = self.lib
        mem = getattr(self, "mem", None)
        if mem is not None and mem.value:
            sun["CVodeFree"](ctypes.byref(mem))
        self.mem = None
        for name, free in (
            ("NLS", "SUNNonlinSolFree"),
            ("LS", "SUNLinSolFree_Band"),
            ("A", "SUNMatDestroy_Band"),
            ("y", "N_VDestroy"),
            ("dky", "N_VDestroy_Serial"),
            ("atol", "N_VDestroy_Serial"),
        ):
            obj = getattr(self, name, None)
            if obj:
                sun[free](obj)
            setattr(self, name, None)
        fp = getattr(self, "_fp", None)
        if fp is not None:
            fp.nls = None  # freed above (SUNNonlinSolFree: its free operation)
            fp.close()
        self._fp = None
        self.registry = None  # (after every vector recorded in it was destroyed)
        ctx = getattr(self, "ctx", None)
        if ctx is not None and ctx.value:
            sun["SUNContext_Free"](ctypes.byref(ctx))
        self.ctx = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


def probe_cvode(nonlinear_solver: str = "fixedpoint", atol=1e-16, **options) -> DirectCVODE:
    """CVODE (Adams, order up to 12) on three grains hitting a wall: the probe the fast
    paths are checked on (none taken unless ``options`` ask for it)."""
    n = 3
    params = callbacks.pack_params(
        np.full(n, 4.1e-3), np.full(n, 8.0e9), np.ones(n), np.full(n, -0.1), 0.0
    )
    options.setdefault("local_interp", False)
    return DirectCVODE(
        params, 2 * n + 1, method="Adams", rtol=1e-12, atol=np.broadcast_to(atol, 2 * n + 1),
        t0=0.0, y0=np.zeros(2 * n + 1), nonlinear_solver=nonlinear_solver, max_order=12,
        **options,
    )  # fmt: skip


def probe_steps(cv: DirectCVODE, count: int = 300):
    """Take ``count`` one-step CVode calls on a probe solver, yielding each new time."""
    tret = ctypes.c_double()
    for _ in range(count):
        if cv.lib["CVode"](cv.mem, 1.0, cv.y, ctypes.byref(tret), CV_ONE_STEP) < 0:
            raise RuntimeError("the probe failed")
        yield tret.value


@disk_cached
def local_interp_ok() -> bool:
    """True if :func:`~hertzode.integrate.cvode.interpolant.interp_rows` on the Nordsieck
    array reproduces CVodeGetDky bit for bit here.

    Checked once per process on a three-grain collision: 300 steps of CVODE (orders 1
    to 12), every component at five times inside each step.  If the Nordsieck array is
    not where it is expected, or the sums differ in a single bit, force maxima are
    located on CVodeGetDky instead (the numbers are the same; only slower), and the
    clusters backend is not offered.
    """
    if not (available() and nvector.layout_ok()):
        return False
    try:
        cv = probe_cvode()
    except (RuntimeError, OSError, AttributeError, ValueError):
        return False
    try:
        if cv.zn_data.size == 0:
            return False
        mine = np.zeros(cv.n_state)
        t_prev = 0.0
        for tn in probe_steps(cv):
            q = last_step(np.uint64(cv.mem.value), cv.hq)
            for frac in (0.0, 0.1, 0.5, 0.93, 1.0):
                t = t_prev + frac * (tn - t_prev)
                if cv.lib["CVodeGetDky"](cv.mem, t, 0, cv.dky) < 0:
                    return False
                interp_rows(cv.zn_data, t, tn, cv.hq[0], q, 0, cv.n_state, mine)
                if not np.array_equal(mine.view(np.uint64), cv.dky_view.view(np.uint64)):
                    return False
            t_prev = tn
        return True
    except RuntimeError:  # a probe step failed
        return False
    finally:
        cv.close()
