"""CVODE's prediction in one pass, through the Nordsieck vectors' operations tables.

CVODE predicts with ``for k in 1..q: for j in q..k: N_VLinearSum(1, zn[j-1], 1, zn[j],
zn[j-1])``; each Nordsieck vector gets a private copy of its operations table whose
``nvlinearsum`` is :func:`zn_linear_sum_c`, which does the whole prediction at the first
of these calls (:func:`hertzode.integrate.cvode.nordsieck.predict`) and skips the rest
(:func:`install`).  Checked by :func:`hertzode.integrate.cvode.checks.fused_prediction_ok`.
"""

from __future__ import annotations

import ctypes

import numba
import numpy as np
from numba import types

from ..nordsieck import Q_FUSED, predict
from ..sundials import (
    HAVE_SYMBOLS,
    N_VClone_Serial,
    N_VCloneEmpty_Serial,
    N_VLinearSum_Serial,
    address,
    as_voidptr,
    lib,
    libc,
)
from .layout import op_slot, serial_op, words_at

__all__ = [
    "ZN_COUNT",
    "ZN_FUSED",
    "ZN_ORIGINAL",
    "ZN_PAD",
    "ZN_PASS",
    "ZN_SLOTS",
    "ZN_STATE_AT",
    "ZN_STATE_WORDS",
    "ZN_VECTORS",
    "install",
    "zn_linear_sum",
]

#: CVODE allocates zn[0..12] for Adams
ZN_VECTORS = 13
#: where a Nordsieck vector's private operations table keeps the address of the state
#: of the fused prediction, bytes (beyond any SUNDIALS operations table)
ZN_STATE_AT = 4096
#: the state: [length, calls left to skip, 13, zn N_Vectors (13), their data (13), then
#: the named words below]
ZN_PAD = 3 + 2 * ZN_VECTORS  #: data of a vector of -0.0
ZN_PASS = ZN_PAD + 1  #: 1 while CVODE's own passes run (orders above Q_FUSED)
ZN_COUNT = ZN_PAD + 2  #: predictions seen
ZN_FUSED = ZN_PAD + 3  #: predictions fused
ZN_SLOTS = ZN_PAD + 4  #: 3 slots of the operations table: nvlinearsum, nvclone, nvcloneempty
ZN_ORIGINAL = ZN_SLOTS + 3  #: SUNDIALS' functions for those 3 slots
ZN_STATE_WORDS = ZN_ORIGINAL + 3
#: SUNDIALS' operations replaced, in the order of the slots
_REPLACED = ("N_VLinearSum_Serial", "N_VClone_Serial", "N_VCloneEmpty_Serial")
if Q_FUSED != 8:  # pragma: no cover - _fused_predict below hands over 9 rows
    raise ImportError(f"_fused_predict expects Q_FUSED = 8, got {Q_FUSED}")


@numba.njit(cache=True, inline="always")
def _zn_state(nv):
    """The state of the fused prediction, through Nordsieck vector ``nv``'s own table."""
    ops = numba.carray(nv, 2, dtype=np.uint64)[1]
    at = numba.carray(as_voidptr(ops + np.uint64(ZN_STATE_AT)), 1, dtype=np.uint64)[0]
    return numba.carray(as_voidptr(at), ZN_STATE_WORDS, dtype=np.uint64)


@numba.njit(cache=True)
def _plain_clone(w, v):
    """Give the clone ``v`` of Nordsieck vector ``w`` SUNDIALS' own operations back: it
    copied w's patched slots but has no state behind them."""
    if address(v) == 0:
        return v
    st = _zn_state(w)
    ops = numba.carray(v, 2, dtype=np.uint64)[1]
    top = int(max(st[ZN_SLOTS], max(st[ZN_SLOTS + 1], st[ZN_SLOTS + 2]))) + 1
    slots = numba.carray(as_voidptr(ops), top, dtype=np.uint64)
    for k in range(3):
        slots[st[ZN_SLOTS + k]] = st[ZN_ORIGINAL + k]
    return v


def _zn_clone(w):
    """N_VClone for the Nordsieck vectors (no SUNDIALS 7 code path clones them)."""
    return _plain_clone(w, N_VClone_Serial(w))


def _zn_clone_empty(w):
    """N_VCloneEmpty for the Nordsieck vectors."""
    return _plain_clone(w, N_VCloneEmpty_Serial(w))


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
    state (see :data:`ZN_STATE_WORDS`) is found through z's operations table
    (:func:`install`).
    """
    if a == 1.0 and b == 1.0:
        xa = address(x)
        if xa == address(z):
            st = _zn_state(z)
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
    N_VLinearSum_Serial(a, x, b, y, z)


# compiled only where SUNDIALS' symbols resolve (else LLVM aborts the process)
if HAVE_SYMBOLS:
    zn_linear_sum_c = numba.cfunc(
        types.void(types.double, types.voidptr, types.double, types.voidptr, types.voidptr),
        cache=True,
    )(zn_linear_sum)
    _zn_clone_c = numba.cfunc(types.voidptr(types.voidptr), cache=True)(_zn_clone)
    _zn_clone_empty_c = numba.cfunc(types.voidptr(types.voidptr), cache=True)(_zn_clone_empty)
else:  # pragma: no cover
    zn_linear_sum_c = _zn_clone_c = _zn_clone_empty_c = None


def install(mem: int, zn_offset: int, n_state: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Let CVODE's prediction run as one pass; (state, vector of -0.0) to keep alive, or
    None (and nothing changed) if the 13 vectors of Adams are not all there.

    Each Nordsieck vector zn[j] (N_Vector addresses at byte ``zn_offset`` of CVODE's
    memory block ``mem``) gets a private copy of its operations table, whose
    ``nvlinearsum`` is :func:`zn_linear_sum_c` (its clones get SUNDIALS' operations
    back), with the address of the state (:data:`ZN_STATE_WORDS`) stored
    :data:`ZN_STATE_AT` bytes in.  The table is allocated with the C library's malloc
    (SUNDIALS frees it with the vector).  Adams only: CVodeInit allocates zn[0..12] for
    it (the order is limited afterwards); for BDF the array holds six.
    """
    if zn_offset < 0:
        return None
    c = libc()
    originals = [serial_op(name) for name in _REPLACED]
    heads = words_at(mem + zn_offset)
    vecs = [int(heads[j]) for j in range(ZN_VECTORS)]
    if 0 in vecs or len(set(vecs)) != ZN_VECTORS:
        return None
    # clones of one template: the same layout
    slot_list = [op_slot(vecs[0], a) for a in originals]
    if None in slot_list:
        return None
    plan = []
    for v in vecs:
        ops = words_at(v)[1]
        size = c.malloc_usable_size(ops)
        table = words_at(ops)
        if any(table[k] != a for k, a in zip(slot_list, originals, strict=True)):
            return None
        if size > ZN_STATE_AT or 8 * max(slot_list) >= size:
            return None
        plan.append((v, ops, size))
    st = np.zeros(ZN_STATE_WORDS, dtype=np.uint64)
    st[0] = n_state
    st[2] = ZN_VECTORS
    pad = np.full(n_state, -0.0)
    st[ZN_PAD] = pad.ctypes.data
    st[ZN_SLOTS : ZN_SLOTS + 3] = slot_list
    st[ZN_ORIGINAL : ZN_ORIGINAL + 3] = originals
    get_data = lib()["N_VGetArrayPointer_Serial"]
    for j, v in enumerate(vecs):
        st[3 + j] = v
        st[3 + ZN_VECTORS + j] = ctypes.cast(get_data(v), ctypes.c_void_p).value
    mine = (zn_linear_sum_c.address, _zn_clone_c.address, _zn_clone_empty_c.address)
    for v, ops, size in plan:
        new = c.malloc(ZN_STATE_AT + 8)
        if not new:
            raise MemoryError("malloc failed")
        ctypes.memmove(new, ops, size)
        words = words_at(new)
        for k, a in zip(slot_list, mine, strict=True):
            words[k] = a
        words[ZN_STATE_AT // 8] = st.ctypes.data
        words_at(v)[1] = new
        c.free(ops)
    return st, pad
