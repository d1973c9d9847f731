"""Places in SUNDIALS' private memory, found from outside: the fields that a public
getter reads (by sentinel), for the fused fixed-point iteration
(:mod:`~hertzode.integrate.cvode.internals.fixed_point`).  None of these is taken from a
header: each is found on the running library and, where one is not found exactly, the
fast path built on it stays off.
"""

from __future__ import annotations

import ctypes

__all__ = [
    "OPS_SEARCH_WORDS",
    "sentinel_hits",
    "words_at",
]

#: the operations table of an N_Vector is searched this far for an operation
OPS_SEARCH_WORDS = 48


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
