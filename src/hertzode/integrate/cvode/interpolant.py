"""CVODE's interpolant read straight from its Nordsieck array, on a few rows.

Between steps CVODE keeps its history as the Nordsieck array ``zn[0..q]`` (zn[j] the
j-th derivative scaled by h^j / j!); CVodeGetDky (k = 0) evaluates it on the whole state.
:func:`interp_rows` does the same sum on rows ``lo..hi-1`` only, with the same operations
in the same order, so its values are bit-identical to CVodeGetDky's
(:func:`hertzode.integrate.cvode.solver.local_interp_ok` checks this once per process).
Both the direct stepper (force maxima) and the clusters engine (openings, closings,
maxima, states) interpolate with it.
"""

from __future__ import annotations

import numba
import numpy as np

from .sundials import as_voidptr

__all__ = ["interp_rows"]


@numba.njit(cache=True)
def interp_rows(zn, t, tn, h, q, lo, hi, out):
    """Components ``lo..hi-1`` of CVODE's interpolant at ``t`` into ``out[lo:hi]``.

    Parameters
    ----------
    zn : ndarray of uint64, shape (>= q + 1,)
        The data addresses of the Nordsieck vectors zn[0], ..., zn[q] (each of float64,
        at least ``hi`` long).
    t : float
        Where to interpolate, s (inside the last step).
    tn, h : float
        The end of CVODE's last step and its size, s.
    q : int
        The order of the last step.
    lo, hi : int
        The rows.
    out : ndarray, shape (>= hi,)
        Receives the rows; the others are not touched.

    The sum of CVodeGetDky (k = 0): c_j = s^j with s = (t - tn) / h, and
    y = (((c_q zn[q] + c_(q-1) zn[q-1]) + ...) + zn[0]); O(q (hi - lo)).
    """
    s = (t - tn) / h
    for j in range(q, -1, -1):
        cj = 1.0  # s^j as CVODE forms it (no array: no allocation per call)
        for _ in range(j):
            cj *= s
        x = numba.carray(as_voidptr(zn[j]), hi, dtype=np.float64)
        if j == q:
            for i in range(lo, hi):
                out[i] = cj * x[i]
        else:
            for i in range(lo, hi):
                out[i] += cj * x[i]
