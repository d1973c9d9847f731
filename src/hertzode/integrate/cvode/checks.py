"""The checks of the direct backend's fast paths against SUNDIALS itself.

Each runs once per process on the probe (:func:`~hertzode.integrate.cvode.solver.probe_cvode`:
three grains, 300 steps, orders 1 to 12) with the fast path and without, in each of
:data:`PROBE_SETTINGS`, and says True only if the steps are the same bit for bit and the
fast path was really taken; otherwise CVODE runs as it ships (the numbers are the same;
only slower).  The steppers ask these before they switch a fast path on.
"""

from __future__ import annotations

import ctypes

import numpy as np

from . import callbacks, nonlinear, nvector
from .nonlinear import FP_FUSED, FP_SOLVES
from .prediction import ZN_FUSED
from .solver import probe_cvode, probe_steps
from .sundials import CV_ONE_STEP, available, disk_cached, lib

__all__ = [
    "PROBE_SETTINGS",
    "eight_sum_norm",
    "fast_error_weights_ok",
    "fast_norm_ok",
    "fast_scale_ok",
    "fused_fixed_point_ok",
    "fused_prediction_ok",
    "fused_scale_add_ok",
]

#: the probe settings of the checks against SUNDIALS: fixed point (orders 1 to 12, with
#: error-test failures and order changes), fixed point limited to one iteration
#: (convergence failures: CVODE's restore, rescale and predict-again path), Newton
PROBE_SETTINGS = (
    {"nonlinear_solver": "fixedpoint"},
    {"nonlinear_solver": "fixedpoint", "max_iterations": 1},
    {"nonlinear_solver": "newton"},
)
#: what a failed check may raise (a probe step failing, a library without a function)
_PROBE_ERRORS = (RuntimeError, OSError, AttributeError, ValueError)


def _own_vector() -> bool:
    """The direct backend loads and hertzode's N_Vector can be made here: the fast
    paths through the vector's operations may be tried."""
    return available() and nvector.layout_ok()


def _probe_run(fused: bool, *, nonlinear_solver: str, max_iterations: int | None = None):
    """300 steps of the probe: (states with times, fused predictions, convergence
    failures, whether the 13 Nordsieck vectors were known)."""
    cv = probe_cvode(fused_prediction=fused, nonlinear_solver=nonlinear_solver)
    try:
        lib = cv.lib
        if max_iterations is not None:
            lib["CVodeSetMaxNonlinIters"](cv.mem, max_iterations)
        states = [np.concatenate([[tn], cv.y_view]) for tn in probe_steps(cv)]
        failures = ctypes.c_long()
        lib["CVodeGetNumNonlinSolvConvFails"](cv.mem, ctypes.byref(failures))
        known, fused_count = len(cv.zn) == 13, 0
        if fused:
            fused_count = int(cv.zn_state[ZN_FUSED])
        return np.array(states), fused_count, failures.value, known
    finally:
        cv.close()


@disk_cached
def fused_prediction_ok() -> bool:
    """True if CVODE with the fused prediction takes bit for bit the steps it takes
    without it, here.

    Checked once per process on a three-grain collision, 300 steps in each of
    :data:`PROBE_SETTINGS`: fixed point (orders 1 to 12, so CVODE's own passes above
    :data:`~hertzode.integrate.cvode.nordsieck.Q_FUSED` too, with error-test failures and
    order changes), fixed point limited to one iteration (convergence failures: CVODE's
    restore, rescale and predict-again path) and Newton.  Every state is compared, the
    fusion must have run, the convergence failures must have happened, and the 13
    Nordsieck vectors must have been known.  Otherwise CVODE predicts as it always does
    (the numbers are the same; only slower).
    """
    if not _own_vector():
        return False
    try:
        for setting in PROBE_SETTINGS:
            runs = [_probe_run(fused, **setting) for fused in (False, True)]
            if not np.array_equal(runs[0][0].view(np.uint64), runs[1][0].view(np.uint64)):
                return False
            fused_count, failures, clone_ok = runs[1][1:]
            if fused_count == 0 or not clone_ok:
                return False
            if setting.get("max_iterations") == 1 and failures == 0:
                return False
    except _PROBE_ERRORS:
        return False
    return True


def _probe_same_steps(option: str, taken, counters: bool = False, also=None) -> bool:
    """True if the probe (300 steps) with ``option=True`` takes bit for bit the steps
    (times and states) it takes with ``option=False``, in each of
    :data:`PROBE_SETTINGS`, and ``taken(cv)`` holds for the solver with it; with
    ``counters``, CVODE's counts of steps, right-hand sides, nonlinear iterations and
    convergence failures must be the same too; ``also`` are options of both runs.  False
    if a probe raises."""
    try:
        for setting in PROBE_SETTINGS:
            runs = []
            for on in (False, True):
                cv = probe_cvode(
                    nonlinear_solver=setting["nonlinear_solver"], **(also or {}), **{option: on}
                )
                try:
                    if "max_iterations" in setting:
                        cv.lib["CVodeSetMaxNonlinIters"](cv.mem, setting["max_iterations"])
                    run = [np.concatenate([[t], cv.y_view]) for t in probe_steps(cv)]
                    if counters:
                        counts = np.array(cv.counters(), dtype=np.float64)
                        run.append(np.resize(counts, len(run[0])))
                    runs.append(np.array(run))
                    if on and not taken(cv):
                        return False
                finally:
                    cv.close()
            if not np.array_equal(runs[0].view(np.uint64), runs[1].view(np.uint64)):
                return False
    except _PROBE_ERRORS:
        return False
    return True


@disk_cached
def fast_error_weights_ok() -> bool:
    """True if CVODE with its error weights from
    :func:`~hertzode.integrate.cvode.callbacks.ewt_c` takes bit for bit the steps it
    takes with cvEwtSetSV's, here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (three
    grains, 300 steps with fixed point, fixed point limited to one iteration, and
    Newton), every state compared; and with an absolute tolerance of 0 on a component
    that starts at 0 both must refuse the first step with the same flag (cvEwtSetSV's
    test of a weight that cannot be inverted).  Otherwise CVODE computes its weights
    as it ships (the numbers are the same; only slower).
    """
    if not available() or not _probe_same_steps("fast_error_weights", lambda cv: cv.fast_ewt):
        return False
    try:
        flags = []
        for on in (False, True):
            atol = np.full(7, 1e-16)
            atol[1] = 0.0
            cv = probe_cvode(fast_error_weights=on, atol=atol)
            try:
                tret = ctypes.c_double()
                flags.append(cv.lib["CVode"](cv.mem, 1.0, cv.y, ctypes.byref(tret), CV_ONE_STEP))
                if on and not cv.fast_ewt:
                    return False
            finally:
                cv.close()
        return flags[0] == flags[1] < 0
    except _PROBE_ERRORS:
        return False


def _inherited_op_ok(option: str, name: str, address: int) -> bool:
    """:func:`_probe_same_steps` for the vector operation ``name`` that ``option`` sets
    to ``address``: the solver must have taken it and CVODE's Nordsieck vectors, clones
    of its template, inherited it."""

    def inherited(cv):
        zn0 = cv.nordsieck_heads()[0]
        return getattr(cv, option) and nvector.op_address(zn0, name) == address

    return _own_vector() and _probe_same_steps(option, inherited)


@disk_cached
def fast_scale_ok() -> bool:
    """True if CVODE with :func:`~hertzode.integrate.cvode.callbacks.scale_c` as N_VScale
    takes bit for bit the steps it takes with N_VScale_Serial, here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (fixed point,
    fixed point limited to one iteration, Newton), every state compared; CVODE's
    Nordsieck vectors must have inherited the operation.  Otherwise CVODE scales with
    SUNDIALS' own (the numbers are the same; only slower).
    """
    return _inherited_op_ok("fast_scale", "Scale", callbacks.scale_c.address)


@disk_cached
def fused_scale_add_ok() -> bool:
    """True if CVODE with :func:`~hertzode.integrate.cvode.callbacks.scale_add_multi` as
    N_VScaleAddMulti takes bit for bit the steps it takes with SUNDIALS' fallback (q + 1
    N_VLinearSum), here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (orders 1 to
    12; fixed point, fixed point limited to one iteration, Newton), every state
    compared; CVODE's Nordsieck vectors must have inherited the operation.  Otherwise
    CVODE corrects as it ships (the numbers are the same; only slower).
    """
    if callbacks.scale_add_multi_c is None:  # pragma: no cover
        return False
    return _inherited_op_ok("fused_scale_add", "ScaleAddMulti", callbacks.scale_add_multi_c.address)


@disk_cached
def fused_fixed_point_ok() -> bool:
    """True if CVODE with hertzode's fixed-point solver
    (:class:`~hertzode.integrate.cvode.nonlinear.FixedPointSolver`) takes bit for bit the
    steps it takes with SUNDIALS' SUNNonlinSol_FixedPoint, here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (fixed point,
    fixed point limited to one iteration: convergence failures; Newton, where there is
    nothing to replace), every state compared and CVODE's counters of steps,
    right-hand sides, nonlinear iterations and convergence failures too; every solve
    must have run in hertzode's solver.  Checked twice: alone (four passes an
    iteration) and with the fused prediction and the compiled N_VScale, where the end
    of CVODE's system function is deferred to the solver's pass (two passes), every
    iteration of the probe's solves then so.  Otherwise CVODE iterates with SUNDIALS'
    (the numbers are the same; only slower).
    """
    if not available() or nonlinear.layout() is None or nonlinear.SOLVE_C is None:
        return False

    def taken(cv):
        if cv.NLS is None:
            return not cv.fused_fp
        return cv.fused_fp and cv.fp_state[FP_SOLVES] > 0

    def deferred(cv):
        st = cv.fp_state
        if cv.NLS is None:
            return not cv.fused_fp
        return taken(cv) and st[nonlinear.DEFER] == 1 and st[FP_FUSED] > 0

    both = {"fused_prediction": True, "fast_scale": True}
    return _probe_same_steps("fused_fixed_point", taken, counters=True) and _probe_same_steps(
        "fused_fixed_point", deferred, counters=True, also=both
    )


def eight_sum_norm(x: np.ndarray, w: np.ndarray) -> float:
    """The weighted RMS norm ``sqrt(sum((x w)^2) / n)`` in the eight interleaved partial
    sums of :func:`~hertzode.integrate.cvode.callbacks.wrms_norm_c`, in numpy: the same
    operations in the same order (the model its compiled code is checked against)."""
    n = x.size
    m = n - n % 8
    p = x[:m] * w[:m]
    acc = np.zeros(8)
    for i in range(0, m, 8):
        acc += p[i : i + 8] * p[i : i + 8]
    for i in range(m, n):
        q = x[i] * w[i]
        acc[0] += q * q
    total = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    return float(np.sqrt(total / n))


#: the lengths the norm is checked on: below, at and above a block of eight, and long
_NORM_LENGTHS = (1, 5, 8, 13, 401, 4001)


@disk_cached
def fast_norm_ok() -> bool:
    """True if :func:`~hertzode.integrate.cvode.callbacks.wrms_norm_c` is, bit for bit,
    the eight-sum norm of :func:`eight_sum_norm`, and within the round-off of a sum of n
    positive terms (n u, u = 2^-53, plus one u) of SUNDIALS' N_VWrmsNorm_Serial, here.

    Checked once per process on vectors of the lengths of :data:`_NORM_LENGTHS`, values
    of widely different sizes; then a probe solver must take it.  The norm is another
    summation order than SUNDIALS', so its results are not SUNDIALS' bit for bit: what
    is checked is that the compiled code sums as documented.  Otherwise CVODE takes
    SUNDIALS' norm (the numbers are SUNDIALS' own; only slower).
    """
    if not _own_vector():
        return False
    sun = lib()
    serial = sun["libs"]["nvecserial"]
    theirs = serial.N_VWrmsNorm_Serial
    theirs.restype, theirs.argtypes = ctypes.c_double, [ctypes.c_void_p, ctypes.c_void_p]
    mine = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p)(
        callbacks.wrms_norm_c.address
    )
    ctx = ctypes.c_void_p()
    if sun["SUNContext_Create"](0, ctypes.byref(ctx)) != 0:
        return False
    rng = np.random.default_rng(8)
    try:
        for n in _NORM_LENGTHS:
            vecs = [sun["N_VNew_Serial"](n, ctx) for _ in range(2)]
            try:
                views = [
                    np.ctypeslib.as_array(sun["N_VGetArrayPointer_Serial"](v), shape=(n,))
                    for v in vecs
                ]
                for a in views:
                    a[:] = rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8, n)
                got, want = mine(*vecs), theirs(*vecs)
                model = eight_sum_norm(*views)
                if np.float64(got).view(np.uint64) != np.float64(model).view(np.uint64):
                    return False
                if abs(got - want) > (n + 1) * 2.0**-53 * want:
                    return False
            finally:
                for v in vecs:
                    sun["N_VDestroy_Serial"](v)
    finally:
        sun["SUNContext_Free"](ctypes.byref(ctx))
    try:
        cv = probe_cvode(fast_norm=True)
    except _PROBE_ERRORS:
        return False
    try:
        zn0 = cv.nordsieck_heads()[0]
        return cv.fast_norm and nvector.op_address(zn0, "WrmsNorm") == callbacks.wrms_norm_c.address
    finally:
        cv.close()
