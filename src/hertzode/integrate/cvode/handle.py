"""A :class:`~hertzode.integrate.cvode.solver.DirectCVODE` as compiled code sees it: its
handle (:attr:`DirectCVODE.handle <hertzode.integrate.cvode.solver.DirectCVODE.handle>`,
one row of addresses) and the compiled functions that are its methods there.

Compiled callers (the clusters engine keeps a table of handles, one per CVODE memory of
its pool) use these functions and nothing else of the solver: one CVODE step, the
step's size and order, the interpolant on a few rows and the integral of one row over
the last step, the state, parameter and tolerance vectors, a restart and the right-hand
side count.  Every SUNDIALS call below is public (``CVode``, ``CVodeGetLastStep``,
``CVodeGetLastOrder``, ``CVodeReInit``, ``CVodeSetInitStep``, ``CVodeSVtolerances``,
``CVodeGetNumRhsEvals``);
the interpolant reads the Nordsieck vectors' data, which hertzode's own N_Vector
allocated (:mod:`~hertzode.integrate.cvode.nvector`), bit for bit as CVodeGetDky sums
it (:mod:`~hertzode.integrate.cvode.interpolant`).

The handle's columns (uint64):

=============  ===================================================================
``H_MEM``      CVODE's memory (the pointer CVodeCreate returned)
``H_Y``        the state N_Vector CVode writes its solution into
``H_YDATA``    its data: float64, shape (2 nc + 1,)
``H_PAR``      the packed parameters (``callbacks.pack_params``), with the error
               weight words after them when the solver computes its weights
``H_ATOL``     the absolute tolerance N_Vector handed to CVodeSVtolerances
``H_ATOLDATA`` its data: float64, shape (2 nc + 1,)
``H_CAP``      nc, the grains the memory was made for
``H_ZN + j``   the data of the Nordsieck vector zn[j], j = 0 .. max order
=============  ===================================================================
"""

from __future__ import annotations

import numba
import numpy as np

from .interpolant import interp_rows
from .sundials import (
    CV_ONE_STEP,
    CVode,
    CVodeGetNumRhsEvals,
    CVodeReInit,
    CVodeSetInitStep,
    CVodeSVtolerances,
    as_voidptr,
    last_step,
)

__all__ = [
    "H_ATOL",
    "H_ATOLDATA",
    "H_CAP",
    "H_MEM",
    "H_PAR",
    "H_Y",
    "H_YDATA",
    "H_ZN",
    "NH",
    "atol_data",
    "capacity_of",
    "interp",
    "nordsieck",
    "params",
    "reinit",
    "rhs_evals",
    "row_integral",
    "set_init_step",
    "set_tolerances",
    "state",
    "step",
]

H_MEM, H_Y, H_YDATA, H_PAR, H_ATOL, H_ATOLDATA, H_CAP, H_ZN = range(8)
#: columns of a handle: room for the 13 Nordsieck vectors of Adams at order 12
NH = H_ZN + 13


@numba.njit(cache=True, inline="always")
def capacity_of(hd):
    """nc: the grains of the memory."""
    return int(hd[H_CAP])


@numba.njit(cache=True, inline="always")
def state(hd, n):
    """The first ``n`` words of the state vector (a view, float64): CVode's solution
    after a step, the initial state before :func:`reinit`."""
    return numba.carray(as_voidptr(hd[H_YDATA]), n, dtype=np.float64)


@numba.njit(cache=True, inline="always")
def params(hd, n):
    """The first ``n`` words of the packed parameters (a view, float64): 2 + 4 nc of
    them are the right-hand side's, the error weight words follow."""
    return numba.carray(as_voidptr(hd[H_PAR]), n, dtype=np.float64)


@numba.njit(cache=True, inline="always")
def atol_data(hd, n):
    """The first ``n`` words of the absolute tolerance vector (a view, float64)."""
    return numba.carray(as_voidptr(hd[H_ATOLDATA]), n, dtype=np.float64)


@numba.njit(cache=True, inline="always")
def nordsieck(hd, j, n):
    """The first ``n`` words of the Nordsieck vector zn[j] (a view, float64)."""
    return numba.carray(as_voidptr(hd[H_ZN + j]), n, dtype=np.float64)


@numba.njit(cache=True)
def step(hd, t_out, tbuf, hq):
    """One CVode step (CV_ONE_STEP) towards ``t_out``: (flag, order of the step); the
    time reached into ``tbuf[0]`` and the step's size into ``hq[0]`` (order and size
    are those the interpolant of the step uses; both 0 after a failure)."""
    mem = hd[H_MEM]
    flag = CVode(as_voidptr(mem), t_out, as_voidptr(hd[H_Y]),
                 as_voidptr(np.uint64(tbuf.ctypes.data)), CV_ONE_STEP)  # fmt: skip
    if flag < 0:
        return flag, 0
    return flag, last_step(mem, hq)


@numba.njit(cache=True, inline="always")
def interp(hd, t, tn, h, q, lo, hi, out):
    """Rows ``lo..hi-1`` of the interpolant of the last step (ending at ``tn``, of size
    ``h`` and order ``q``) at ``t`` into ``out``: CVodeGetDky's values bit for bit
    (:func:`~hertzode.integrate.cvode.interpolant.interp_rows`)."""
    interp_rows(hd[H_ZN:], t, tn, h, q, lo, hi, out)


@numba.njit(cache=True)
def row_integral(hd, row, t, tn, h, q):
    """The integral of row ``row`` of the last step's interpolant from the step's start
    (tn - h) to ``t``: h sum_j zn_j[row] (s^(j+1) - (-1)^(j+1)) / (j + 1) with
    s = (t - tn) / h; O(q)."""
    sv = (t - tn) / h
    acc = 0.0
    power = sv
    minus_one = -1.0
    for j in range(q + 1):
        x = numba.carray(as_voidptr(hd[H_ZN + j]), row + 1, dtype=np.float64)
        acc += x[row] * (power - minus_one) / (j + 1)
        power *= sv
        minus_one = -minus_one
    return h * acc


@numba.njit(cache=True)
def reinit(hd, t):
    """Restart CVODE at ``t`` from the state vector (:func:`state`): CVodeReInit's flag."""
    return CVodeReInit(as_voidptr(hd[H_MEM]), t, as_voidptr(hd[H_Y]))


@numba.njit(cache=True)
def set_init_step(hd, h):
    """The first step CVODE takes after its next restart, s (CVodeSetInitStep; 0: its
    own estimate, :mod:`~hertzode.integrate.cvode.first_step`): its flag."""
    return CVodeSetInitStep(as_voidptr(hd[H_MEM]), h)


@numba.njit(cache=True)
def set_tolerances(hd, rtol):
    """``rtol`` and the absolute tolerance vector (:func:`atol_data`) handed to CVODE
    (CVodeSVtolerances): its flag."""
    return CVodeSVtolerances(as_voidptr(hd[H_MEM]), rtol, as_voidptr(hd[H_ATOL]))


@numba.njit(cache=True)
def rhs_evals(hd):
    """Right-hand side calls since the last restart (CVodeGetNumRhsEvals)."""
    nev = np.zeros(1, dtype=np.int64)
    CVodeGetNumRhsEvals(as_voidptr(hd[H_MEM]), as_voidptr(np.uint64(nev.ctypes.data)))
    return nev[0]
