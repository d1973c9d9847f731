"""Places in SUNDIALS' private memory, found from outside: the slots of a serial
N_Vector's operations table, CVODE's array of Nordsieck vectors, and the fields that a
public getter reads (by sentinel).  None of these is taken from a header: each is found
on the running library and, where one is not found exactly, the fast path built on it
stays off.
"""

from __future__ import annotations

import ctypes

from ..sundials import lib, libc

__all__ = [
    "OPS_SEARCH_WORDS",
    "ZN_SEARCH_WORDS",
    "enable_scale_add",
    "find_zn_offset",
    "op_slot",
    "override_op",
    "sentinel_hits",
    "serial_op",
    "words_at",
]

#: the operations table of an N_Vector is searched this far for an operation
OPS_SEARCH_WORDS = 48
#: how many 8-byte words of CVODE's memory block :func:`find_zn_offset` searches for the
#: Nordsieck array (it is within the first 20 in SUNDIALS 7)
ZN_SEARCH_WORDS = 128


def words_at(address: int):
    """The 8-byte words at ``address``, as a ctypes pointer to uint64."""
    return ctypes.cast(address, ctypes.POINTER(ctypes.c_uint64))


def sentinel_hits(block: int, words: int, ctype, read) -> list[int]:
    """Byte offsets k of the memory block at ``block`` (``words`` items of ``ctype``)
    that ``read()`` returns: a sentinel written at each in turn (the item restored at
    once) must come back."""
    items = (ctype * words).from_address(block)
    sentinel = 0x5EED1234
    hits = []
    for k in range(words):
        old = items[k]
        items[k] = sentinel
        try:
            got = read()
        finally:
            items[k] = old
        if got == sentinel:
            hits.append(k * ctypes.sizeof(ctype))
    return hits


def serial_op(name: str) -> int:
    """The address of SUNDIALS' serial vector operation ``name``."""
    return ctypes.cast(getattr(lib()["libs"]["nvecserial"], name), ctypes.c_void_p).value


def op_slot(nv: int, address: int) -> int | None:
    """The index of the slot of N_Vector ``nv``'s operations table holding ``address``
    (``struct _generic_N_Vector {void *content; N_Vector_Ops ops; ...}``); the search
    stays inside the table's allocation.  None if it is not there."""
    ops = words_at(nv)[1]
    slots = words_at(ops)
    words = min(OPS_SEARCH_WORDS, libc().malloc_usable_size(ops) // 8)
    return next((k for k in range(words) if slots[k] == address), None)


def override_op(nv: int, serial_name: str, address: int) -> bool:
    """Point the operation of N_Vector ``nv`` that is now SUNDIALS' ``serial_name`` at
    ``address``; vectors cloned from ``nv`` afterwards inherit it.  The slot is found
    by the address it holds, not by its position.  False if it is not there."""
    slot = op_slot(nv, serial_op(serial_name))
    if slot is None:
        return False
    words_at(words_at(nv)[1])[slot] = address
    return True


def enable_scale_add(y: int, address: int) -> bool:
    """Point serial vector ``y``'s ``nvscaleaddmulti`` slot (NULL in a serial vector) at
    ``address``.  The slot is found by switching SUNDIALS' own fused operation on
    (N_VEnableScaleAddMulti_Serial) and looking for its address; False (and the slot
    NULL again) if that fails."""
    enable = lib()["N_VEnableScaleAddMulti_Serial"]
    if enable(y, 1) != 0:
        return False
    if override_op(y, "N_VScaleAddMulti_Serial", address):
        return True
    enable(y, 0)  # pragma: no cover - the slot was not found
    return False


def find_zn_offset(mem: int, zn0: int, zn1: int) -> int:
    """Where CVODE keeps its array of Nordsieck vectors ``N_Vector cv_zn[L_MAX]``.

    The array sits near the start of ``struct CVodeMemRec`` (after the problem
    specification, about 100 bytes in); it is found as the first place in the first
    kilobyte of the memory block at ``mem`` holding the addresses ``zn0`` and ``zn1`` of
    zn[0] and zn[1] (CVodeGetNonlinearSystemData) side by side.  -1 if absent.  What is
    built on it is checked against CVODE itself before it is used
    (:mod:`hertzode.integrate.cvode.checks`).
    """
    words = words_at(mem)
    for k in range(ZN_SEARCH_WORDS - 1):
        if words[k] == zn0 and words[k + 1] == zn1:
            return 8 * k
    return -1
