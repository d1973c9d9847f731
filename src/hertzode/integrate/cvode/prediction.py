"""CVODE's prediction in one pass, as the linear sum of hertzode's N_Vector.

CVODE predicts with ``for k in 1..q: for j in q..k: N_VLinearSum(1, zn[j-1], 1, zn[j],
zn[j-1])``; the template vector's ``nvlinearsum`` is :func:`zn_linear_sum_c`
(:func:`hertzode.integrate.cvode.nvector.set_op`, inherited by every vector CVODE clones
from it), which does the whole prediction at the first of these calls
(:func:`hertzode.integrate.cvode.nordsieck.predict`) and skips the rest, once
:func:`install` has recorded which of the registry's vectors are zn[0..12].  Checked by
:func:`hertzode.integrate.cvode.checks.fused_prediction_ok`.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

from .nonlinear import ARMED, GY, PENDING, ZN1, H, fp_state_of
from .nordsieck import Q_FUSED, predict
from .nvector import CONTENT_WORDS, REG_WORD, REGISTRY_HEAD, STATE
from .sundials import HAVE_SYMBOLS, N_VLinearSum_Serial, address, as_voidptr

__all__ = [
    "ZN_COUNT",
    "ZN_FUSED",
    "ZN_PAD",
    "ZN_PASS",
    "ZN_STATE_WORDS",
    "ZN_VECTORS",
    "install",
    "zn_linear_sum",
    "zn_linear_sum_c",
]

#: CVODE allocates zn[0..12] for Adams
ZN_VECTORS = 13
#: the state: [length, calls left to skip, 13, zn N_Vectors (13), their data (13), then
#: the named words below]
ZN_PAD = 3 + 2 * ZN_VECTORS  #: data of a vector of -0.0
ZN_PASS = ZN_PAD + 1  #: 1 while CVODE's own passes run (orders above Q_FUSED)
ZN_COUNT = ZN_PAD + 2  #: predictions seen
ZN_FUSED = ZN_PAD + 3  #: predictions fused
ZN_STATE_WORDS = ZN_PAD + 4
if Q_FUSED != 8:  # pragma: no cover - _fused_predict below hands over 9 rows
    raise ImportError(f"_fused_predict expects Q_FUSED = 8, got {Q_FUSED}")


@numba.njit(cache=True, inline="always")
def _zn_state_at(nv):
    """The address of the fused prediction's state, through hertzode vector ``nv``'s
    content and registry (0 if none is installed)."""
    content = numba.carray(nv, 1, dtype=np.uint64)[0]
    reg = numba.carray(as_voidptr(content), CONTENT_WORDS, dtype=np.uint64)[REG_WORD]
    if reg == 0:
        return np.uint64(0)
    return numba.carray(as_voidptr(reg), REGISTRY_HEAD, dtype=np.uint64)[STATE]


@numba.njit(cache=True)
def _fused_predict(st, q):
    """The fused prediction of order q (<= Q_FUSED) on the vectors of state ``st``."""
    n = int(st[0])
    d = st[3 + ZN_VECTORS : 3 + 2 * ZN_VECTORS]
    pad = st[ZN_PAD]
    z = (
        numba.carray(as_voidptr(d[0] if 0 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[1] if 1 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[2] if 2 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[3] if 3 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[4] if 4 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[5] if 5 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[6] if 6 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[7] if 7 <= q else pad), n, dtype=np.float64),
        numba.carray(as_voidptr(d[8] if 8 <= q else pad), n, dtype=np.float64),
    )
    predict(z, q, n)


def zn_linear_sum(a, x, b, y, z):
    """N_VLinearSum for the Nordsieck vectors: z = a x + b y, with CVODE's prediction
    done in one pass.

    CVODE predicts with ``for k in 1..q: for j in q..k: N_VLinearSum(1, zn[j-1], 1,
    zn[j], zn[j-1])``.  For q <= Q_FUSED (8) the first of these calls (j = q) does all
    of them at once (:func:`hertzode.integrate.cvode.nordsieck.predict`: the same
    additions per component, in the same order) and the q (q + 1) / 2 - 1 calls that
    follow are skipped; above it they all go to SUNDIALS, as does every other call.  The
    state (see :data:`ZN_STATE_WORDS`) is found through z's registry (:func:`install`).

    Under hertzode's fixed-point solver with deferring on, CVODE's system function's
    ``N_VLinearSum(h, gy, -1, zn[1], gy)`` only records h and zn[1]: the solver does it
    in its one pass (:func:`hertzode.integrate.cvode.nonlinear.fp_scale`).
    """
    if a == 1.0 and b == 1.0:
        xa = address(x)
        at = _zn_state_at(z) if xa == address(z) else np.uint64(0)
        if at != 0:
            st = numba.carray(as_voidptr(at), ZN_STATE_WORDS, dtype=np.uint64)
            ya = address(y)
            for j in range(1, int(st[2])):
                if st[3 + j] == ya:
                    if st[2 + j] == xa:  # (x, y) = (zn[j-1], zn[j])
                        if st[1] > 0:  # inside a prediction
                            st[1] -= np.uint64(1)
                            if st[ZN_PASS] == 0:
                                return  # done by the fused prediction
                        else:  # the first call of a prediction: j = q
                            st[1] = np.uint64(j * (j + 1) // 2 - 1)
                            st[ZN_COUNT] += np.uint64(1)
                            if j <= Q_FUSED:
                                st[ZN_PASS] = 0
                                st[ZN_FUSED] += np.uint64(1)
                                _fused_predict(st, j)
                                return
                            st[ZN_PASS] = 1  # CVODE's own passes above Q_FUSED
                    break
    elif b == -1.0 and address(x) == address(z):
        fp, fpf, found = fp_state_of(z)
        if found and fp[ARMED] == 1 and fp[PENDING] == 0 and fp[GY] == address(z):
            fpf[H] = a  # CVODE's system function: gy = h gy - zn[1], done in fp_solve
            fp[ZN1] = address(y)
            fp[PENDING] = 1
            return
    N_VLinearSum_Serial(a, x, b, y, z)


# compiled only where SUNDIALS' symbols resolve (else LLVM aborts the process)
if HAVE_SYMBOLS:
    zn_linear_sum_c = numba.cfunc(
        types.void(types.double, types.voidptr, types.double, types.voidptr, types.voidptr),
        cache=True,
    )(zn_linear_sum)
else:  # pragma: no cover
    zn_linear_sum_c = None


def install(registry, zn: list[int], data: list[int], n_state: int):
    """Let CVODE's prediction run as one pass; (state, vector of -0.0) to keep alive, or
    None (and nothing changed) if the 13 vectors of Adams are not all known.

    ``zn`` are the Nordsieck vectors zn[0..12] (addresses, from ``registry``: a
    :class:`~hertzode.integrate.cvode.nvector.Registry`) and ``data`` their data; the
    template's linear sum must be :data:`zn_linear_sum_c` (set before CVodeInit), which
    finds the state through the registry.  Adams only: CVodeInit allocates zn[0..12]
    for it (the order is limited afterwards); for BDF there are six.
    """
    if len(zn) != ZN_VECTORS or 0 in zn or len(set(zn)) != ZN_VECTORS:
        return None
    st = np.zeros(ZN_STATE_WORDS, dtype=np.uint64)
    st[0] = n_state
    st[2] = ZN_VECTORS
    pad = np.full(n_state, -0.0)
    st[ZN_PAD] = pad.ctypes.data
    st[3 : 3 + ZN_VECTORS] = zn
    st[3 + ZN_VECTORS : 3 + 2 * ZN_VECTORS] = data
    registry.words[STATE] = st.ctypes.data
    return st, pad
