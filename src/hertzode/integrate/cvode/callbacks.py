"""The compiled C functions CVODE calls: the right-hand side, the error weights, and the
vector operations compiled here (weighted RMS norm, N_VScale, N_VScaleAddMulti), with the
parameter block they read (:func:`pack_params`).

Each is a numba ``cfunc`` whose address SUNDIALS is given: the right-hand side through
CVodeInit, the error weights through CVodeWFtolerances; the vector operations replace
operations of hertzode's N_Vector (:mod:`hertzode.integrate.cvode.nvector`).
The state layout, contact law and modes are those of :mod:`hertzode.model`.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types

from ...model.system import dissipation_rates, rhs
from .sundials import (
    HAVE_SYMBOLS,
    N_VLinearSum_Serial,
    address,
    as_voidptr,
    nvector_data,
    nvector_length,
)

__all__ = [
    "SAM_BLOCK",
    "damping_words",
    "ewt_c",
    "pack_params",
    "rhs_c",
    "rhs_damped_c",
    "rhs_words",
    "scale_add_multi",
    "scale_add_multi_c",
    "scale_c",
    "wrms_norm_c",
]


def rhs_words(n: int) -> int:
    """Parameter words the right-hand side reads, before the tolerances (:func:`pack_params`)."""
    return 2 + 4 * n


def pack_params(
    mass, stiffness, closed, velocity0, gravity: float, damping=None, law: int = 0
) -> np.ndarray:
    """The parameter block CVODE hands to the compiled right-hand side as ``user_data``.

    Returns
    -------
    ndarray
        ``[n, mass (n), stiffness (n), closed (n), velocity0 (n), gravity, rtol,
        atol0, atol (2 n + 1)]``, float64, then for a damped chain (``law`` not 0)
        ``[law, damping (n)]``.  The right-hand side reads the first ``4 n + 2``
        words (and the damping words, :func:`rhs_damped_c`); the next ``2 n + 3``
        (NaN here) are CVODE's tolerances (``atol0`` is 1 if some ``atol`` is 0),
        written by the :class:`~hertzode.integrate.cvode.solver.DirectCVODE` that
        computes its error weights in one pass (:func:`ewt_c`).
    """
    closed = np.asarray(closed, dtype=np.float64)
    n = len(mass)
    tolerances = np.full(2 * n + 3, np.nan)
    parts = [[n], mass, stiffness, closed, velocity0, [gravity], tolerances]
    if law != 0:
        parts += [[law], np.broadcast_to(np.asarray(damping, dtype=np.float64), (n,))]
    return np.concatenate(parts)


def damping_words(params: np.ndarray) -> tuple[np.ndarray, int]:
    """The damping prefactors (a view, shape (N,)) and law of a parameter block
    (:func:`pack_params`); zeros and 0 for an undamped one (or one without the
    tolerance words)."""
    n = int(params[0])
    at = rhs_words(n) + 2 * n + 3
    if params.size != at + 1 + n:
        return np.zeros(n), 0
    return params[at + 1 : at + 1 + n], int(params[at])


@numba.cfunc(types.intc(types.double, types.voidptr, types.voidptr, types.voidptr), cache=True)
def rhs_c(t, y_nv, yp_nv, user):
    """The right-hand side (a ``CVRhsFn``) on the parameter block ``user`` (:func:`pack_params`)."""
    n = int(numba.carray(user, 1, dtype=np.float64)[0])
    p = numba.carray(user, 2 + 4 * n, dtype=np.float64)
    y = numba.carray(nvector_data(y_nv), 2 * n + 1, dtype=np.float64)
    yp = numba.carray(nvector_data(yp_nv), 2 * n + 1, dtype=np.float64)
    rhs(
        t,
        y,
        yp,
        p[1 : 1 + n],
        p[1 + n : 1 + 2 * n],
        p[1 + 2 * n : 1 + 3 * n],
        p[1 + 3 * n : 1 + 4 * n],
        p[1 + 4 * n],
        p[1 : 1 + n],  # (not read: undamped)
        0,
    )
    return 0


@numba.cfunc(types.intc(types.double, types.voidptr, types.voidptr, types.voidptr), cache=True)
def rhs_damped_c(t, y_nv, yp_nv, user):
    """The right-hand side of a damped chain (a ``CVRhsFn``) on the state and, after
    it, the energy each contact has dissipated (3 N + 1 components): :func:`rhs_c`
    with the damping words after the tolerances of the parameter block
    (:func:`pack_params`), then :func:`hertzode.model.system.dissipation_rates`."""
    n = int(numba.carray(user, 1, dtype=np.float64)[0])
    at = 2 + 4 * n + 2 * n + 3
    p = numba.carray(user, at + 1 + n, dtype=np.float64)
    y = numba.carray(nvector_data(y_nv), 3 * n + 1, dtype=np.float64)
    yp = numba.carray(nvector_data(yp_nv), 3 * n + 1, dtype=np.float64)
    m, k, closed, v0, g = (
        p[1 : 1 + n], p[1 + n : 1 + 2 * n], p[1 + 2 * n : 1 + 3 * n], p[1 + 3 * n : 1 + 4 * n],
        p[1 + 4 * n],
    )  # fmt: skip
    damping, law = p[at + 1 : at + 1 + n], int(p[at])
    state, rate = yp[: 2 * n + 1], yp[2 * n + 1 :]
    rhs(t, y[: 2 * n + 1], state, m, k, closed, v0, g, damping, law)
    dissipation_rates(t, y, rate, k, closed, v0, g, damping, law)
    return 0


@numba.cfunc(types.double(types.voidptr, types.voidptr), cache=True)
def wrms_norm_c(x_nv, w_nv):
    """sqrt(sum((x w)^2) / N) of two serial N_Vectors, as N_VWrmsNorm_Serial, but
    summed in eight interleaved partial sums instead of one running sum.

    The one running sum is a chain of dependent additions (latency-bound); eight
    chains run about four times faster.  The value differs from SUNDIALS' in the last
    bits only (another summation order); it steers CVODE's step size and its tests.
    """
    n = nvector_length(x_nv)
    x = numba.carray(nvector_data(x_nv), n, dtype=np.float64)
    w = numba.carray(nvector_data(w_nv), n, dtype=np.float64)
    acc = np.zeros(8)  # (an array: LLVM vectorizes the eight sums; scalars it does not)
    m = n - n % 8
    for i in range(0, m, 8):
        for k in range(8):
            p = x[i + k] * w[i + k]
            acc[k] += p * p
    for i in range(m, n):
        p = x[i] * w[i]
        acc[0] += p * p
    total = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
    return math.sqrt(total / n)


@numba.cfunc(
    types.intc(types.voidptr, types.voidptr, types.voidptr), cache=True, error_model="numpy"
)
def ewt_c(y_nv, w_nv, user):
    """CVODE's error weights ``ewt_i = 1 / (rtol |y_i| + atol_i)`` in one pass: a
    ``CVEwtFn`` for ``CVodeWFtolerances`` (the parameter block as ``user_data``).

    SUNDIALS' cvEwtSetSV takes three passes, N_VAbs, N_VLinearSum(rtol, |y|, 1, atol)
    (its ``VLin1_Serial``: ``(rtol * |y_i|) + atol_i``) and N_VInv (``1 / t_i``); here
    the same three operations per component in the same order: bit-identical.  Like
    cvEwtSetSV, if some ``atol_i`` is 0 (the flag after ``rtol`` in the parameter
    block, see :func:`pack_params`) the minimum of ``t`` is taken as N_VMin takes it
    (``min = t_0``, then ``t_i < min``) and -1 returned, ``ewt`` untouched, if it is
    <= 0.  rtol and atol are read from the parameter block, after the words the
    right-hand side reads.  (``error_model="numpy"``: a division by zero gives inf as
    in C, without the test numba's Python model puts in the loop, which kept it from
    being vectorized.)
    """
    n = int(numba.carray(user, 1, dtype=np.float64)[0])
    m = 2 * n + 1
    at = 2 + 4 * n
    p = numba.carray(user, at + 2 + m, dtype=np.float64)
    rtol = p[at]
    atol = p[at + 2 : at + 2 + m]
    y = numba.carray(nvector_data(y_nv), m, dtype=np.float64)
    w = numba.carray(nvector_data(w_nv), m, dtype=np.float64)
    if p[at + 1] != 0.0:  # min(atol) == 0: cvEwtSetSV's N_VMin test first
        low = rtol * abs(y[0]) + atol[0]
        for i in range(1, m):
            t = rtol * abs(y[i]) + atol[i]
            if t < low:
                low = t
        if low <= 0.0:
            return -1
    for i in range(m):
        w[i] = 1.0 / (rtol * abs(y[i]) + atol[i])
    return 0


@numba.cfunc(types.void(types.double, types.voidptr, types.voidptr), cache=True)
def scale_c(c, x_nv, z_nv):
    """N_VScale of two serial N_Vectors: ``z = c x``, as N_VScale_Serial, case by case
    (z is x: ``x *= c``; c = 1: a copy; c = -1: ``z = -x``; else ``z = c x``):
    bit-identical.

    CVODE's fixed-point iteration copies with it twice per iteration, and scales by
    rl1 and tq[2]; compiled here for this machine's vector instructions (the wheel's
    SUNDIALS is built for any x86-64).
    """
    n = nvector_length(x_nv)
    x = numba.carray(nvector_data(x_nv), n, dtype=np.float64)
    if address(z_nv) == address(x_nv):
        for i in range(n):
            x[i] *= c
        return
    z = numba.carray(nvector_data(z_nv), n, dtype=np.float64)
    if c == 1.0:
        for i in range(n):
            z[i] = x[i]
    elif c == -1.0:
        for i in range(n):
            z[i] = -x[i]
    else:
        for i in range(n):
            z[i] = c * x[i]


#: components per block of :func:`scale_add_multi` (the block of x and of the q + 1
#: vectors stay in the L1 cache: 10 x 2 KiB at order 8)
SAM_BLOCK = 256


def scale_add_multi(nvec, a_p, x_nv, y_p, z_p):
    """N_VScaleAddMulti: ``Z[i] = a[i] x + Y[i]`` for i < nvec, by blocks of
    :data:`SAM_BLOCK` components, each block of x read once for all the vectors.

    CVODE applies each step's correction to the Nordsieck array with
    ``N_VScaleAddMulti(q + 1, l, acor, zn, zn)``; a serial vector has no such operation
    (its slot is NULL), so SUNDIALS falls back on q + 1 calls of N_VLinearSum, that is
    ``Vaxpy_Serial``: ``y += x`` (a = 1), ``y -= x`` (a = -1), ``y += a x``, each a
    pass that reads x again.  Here every component gets the very same operations in the
    very same order (vector 0 first; ``y + 1 x`` is ``y + x`` and ``y + (-1) x`` is
    ``y - x`` in IEEE arithmetic, signed zeros included): bit-identical.  Any other
    call (Z not Y, or x among the Y) goes to N_VLinearSum_Serial vector by vector, as
    SUNDIALS does.  Returns 0 (SUN_SUCCESS).
    """
    if nvec < 1:
        return 0
    ys = numba.carray(y_p, nvec, dtype=np.uint64)
    zs = numba.carray(z_p, nvec, dtype=np.uint64)
    a = numba.carray(a_p, nvec, dtype=np.float64)
    xa = address(x_nv)
    fused = True
    for i in range(nvec):
        if ys[i] != zs[i] or ys[i] == xa:
            fused = False
    if not fused:
        for i in range(nvec):
            N_VLinearSum_Serial(a[i], x_nv, 1.0, as_voidptr(ys[i]), as_voidptr(zs[i]))
        return 0
    n = nvector_length(x_nv)
    x0 = address(nvector_data(x_nv))
    for lo in range(0, n, SAM_BLOCK):
        size = min(n - lo, SAM_BLOCK)
        at = np.uint64(8 * lo)
        # (views from 0: indices numba knows are >= 0, so the loop is vectorized)
        x = numba.carray(as_voidptr(x0 + at), size, dtype=np.float64)
        for i in range(nvec):
            y = numba.carray(
                as_voidptr(address(nvector_data(as_voidptr(ys[i]))) + at),
                size,
                dtype=np.float64,
            )
            ai = a[i]
            for j in range(size):
                y[j] += ai * x[j]
    return 0


# compiled only where SUNDIALS' symbols resolve (else LLVM aborts the process)
if HAVE_SYMBOLS:
    scale_add_multi_c = numba.cfunc(
        types.intc(types.intc, types.voidptr, types.voidptr, types.voidptr, types.voidptr),
        cache=True,
    )(scale_add_multi)
else:  # pragma: no cover
    scale_add_multi_c = None
