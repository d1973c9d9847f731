"""hertzode's N_Vector: a vector of SUNDIALS' generic N_Vector API whose operations are
hertzode's to choose and whose clones are recorded in hertzode's memory.

SUNDIALS documents how to implement a vector of one's own: ``N_VNewEmpty`` makes the
object with an empty operations table, ``N_VCopyOps`` fills it from another vector, and
the implementation sets its ``content`` and the operations it provides
(``struct _generic_N_Vector_Ops`` of sundials_nvector.h).  Here:

* the content is a block hertzode allocates, laid out as the serial vector's
  (``struct _N_VectorContent_Serial`` of nvector_serial.h: length, own flag, data) and
  followed by two words of hertzode's own (the SUNContext, the address of the registry);
  the operations hertzode does not replace are therefore SUNDIALS' serial ones, copied
  with ``N_VCopyOps`` from a serial vector: the same functions, bit for bit, and the
  vector's ID is the serial one (so SUNLinSol_Band, which asks for it, accepts it);
* clone, clone-empty and destroy are :func:`clone_c`, :func:`clone_empty_c` and
  :func:`destroy_c`: a clone gets its template's operations (``N_VCopyOps``), a content
  and data allocated here, and its address recorded in the registry, in the order of
  allocation: the vectors CVODE makes (its Nordsieck array among them) are known
  without reading CVODE's memory;
* the fast paths are operations set in the template's table before CVODE clones it
  (:func:`set_op`): the norm, N_VScale, N_VScaleAddMulti, and the linear sum that does
  CVODE's prediction in one pass.

The table's slots are those of the header of SUNDIALS 7.0 to 7.5 (unchanged across
them) or of 7.9 (one more slot before ``nvgetlength``; 7.9's header was not at hand, its
layout was read off its serial vector): :func:`op_slots` takes the candidate under which
every slot of a table filled from a serial vector holds the serial function of its name,
and none if no candidate fits (then CVODE gets a serial vector and no vector fast path).
"""

from __future__ import annotations

import ctypes
import functools

import numba
import numpy as np
from numba import types

from .sundials import DATA_WORD, HAVE_SYMBOLS, address, as_voidptr, build, lib, nvector_length

__all__ = [
    "CONTENT_WORDS",
    "FP_STATE",
    "OP_LAYOUTS",
    "REGISTRY_HEAD",
    "REG_WORD",
    "STATE",
    "Registry",
    "clone_c",
    "clone_empty_c",
    "destroy_c",
    "layout_ok",
    "make",
    "op_address",
    "op_slots",
    "serial_function",
    "set_op",
]

#: the slots of ``struct _generic_N_Vector_Ops`` (sundials_nvector.h) of SUNDIALS 7.0 to
#: 7.5 (the same in each), by operation
_SLOTS_7_0 = {
    "GetVectorID": 0,
    "Clone": 1,
    "CloneEmpty": 2,
    "Destroy": 3,
    "Space": 4,
    "GetArrayPointer": 5,
    "SetArrayPointer": 7,
    "GetLength": 9,
    "LinearSum": 11,
    "Const": 12,
    "Prod": 13,
    "Div": 14,
    "Scale": 15,
    "Abs": 16,
    "Inv": 17,
    "AddConst": 18,
    "DotProd": 19,
    "MaxNorm": 20,
    "WrmsNorm": 21,
    "WrmsNormMask": 22,
    "Min": 23,
    "WL2Norm": 24,
    "L1Norm": 25,
    "Compare": 26,
    "InvTest": 27,
    "ConstrMask": 28,
    "MinQuotient": 29,
    "LinearCombination": 30,
    "ScaleAddMulti": 31,
}
#: the candidate tables, by the SUNDIALS versions they are of: 7.9 has one more slot
#: before ``nvgetlength`` (the operations from there on one slot further)
OP_LAYOUTS = {
    "7.0-7.5": _SLOTS_7_0,
    "7.9": {k: v + (v >= 9) for k, v in _SLOTS_7_0.items()},
}
#: the words of a content: the serial vector's (up to its data pointer), the SUNContext,
#: the registry's address
_CTX = DATA_WORD + 1
REG_WORD = DATA_WORD + 2
CONTENT_WORDS = DATA_WORD + 3
#: the own-data flag, as an int32 index into the content (after a 32- or 64-bit length)
_OWN = 1 if DATA_WORD == 1 else 2
#: the registry: [vectors recorded, capacity, address of the fused prediction's state
#: (0: none), address of hertzode's fixed-point solver's state (0: none), then the
#: vectors' addresses in the order they were made (0: destroyed)]
REGISTRY_HEAD = 4
STATE = 2
FP_STATE = 3

_vp = types.voidptr
_malloc = types.ExternalFunction("malloc", _vp(types.uintp))
_free = types.ExternalFunction("free", types.void(_vp))
_N_VNewEmpty = types.ExternalFunction("N_VNewEmpty", _vp(_vp))
_N_VCopyOps = types.ExternalFunction("N_VCopyOps", types.intc(_vp, _vp))
_N_VFreeEmpty = types.ExternalFunction("N_VFreeEmpty", types.void(_vp))


@numba.njit(cache=True, inline="always")
def _content(v):
    """The content words of hertzode vector ``v``."""
    return numba.carray(as_voidptr(numba.carray(v, 1, dtype=np.uint64)[0]), CONTENT_WORDS,
                        dtype=np.uint64)  # fmt: skip


@numba.njit(cache=True)
def make(ctx, n, with_data, ops_from, reg):
    """A new hertzode vector of length ``n`` on SUNContext ``ctx`` (addresses), its
    operations copied from vector ``ops_from``, recorded in registry ``reg`` (an address,
    0 for none); its data allocated here if ``with_data``.  0 if an allocation fails."""
    v = _N_VNewEmpty(as_voidptr(ctx))
    if address(v) == 0:
        return np.uint64(0)
    if _N_VCopyOps(as_voidptr(ops_from), v) != 0:
        _N_VFreeEmpty(v)
        return np.uint64(0)
    c = _malloc(8 * CONTENT_WORDS)
    if address(c) == 0:
        _N_VFreeEmpty(v)
        return np.uint64(0)
    words = numba.carray(c, CONTENT_WORDS, dtype=np.uint64)
    for k in range(CONTENT_WORDS):
        words[k] = 0
    if DATA_WORD == 1:
        numba.carray(c, 1, dtype=np.int32)[0] = np.int32(n)
    else:
        words[0] = np.uint64(n)
    if with_data and n > 0:
        data = _malloc(8 * n)
        if address(data) == 0:
            _free(c)
            _N_VFreeEmpty(v)
            return np.uint64(0)
        words[DATA_WORD] = address(data)
        numba.carray(c, _OWN + 1, dtype=np.int32)[_OWN] = 1
    words[_CTX] = ctx
    words[REG_WORD] = reg
    numba.carray(v, 1, dtype=np.uint64)[0] = address(c)
    if reg != 0:
        head = numba.carray(as_voidptr(reg), REGISTRY_HEAD, dtype=np.uint64)
        count, cap = head[0], head[1]
        if count < cap:
            table = numba.carray(as_voidptr(reg), REGISTRY_HEAD + cap, dtype=np.uint64)
            table[REGISTRY_HEAD + count] = address(v)
            head[0] = count + np.uint64(1)
    return address(v)


def _clone(w):
    """N_VClone: a vector like ``w``, with its operations and its own data, recorded."""
    c = _content(w)
    return as_voidptr(make(c[_CTX], nvector_length(w), True, address(w), c[REG_WORD]))


def _clone_empty(w):
    """N_VCloneEmpty: a vector like ``w`` without data, recorded."""
    c = _content(w)
    return as_voidptr(make(c[_CTX], nvector_length(w), False, address(w), c[REG_WORD]))


def _destroy(v):
    """N_VDestroy: free the data (if owned) and the content, strike the vector off its
    registry, and free the object (N_VFreeEmpty)."""
    if address(v) == 0:
        return
    cp = numba.carray(v, 1, dtype=np.uint64)[0]
    if cp != 0:
        c = _content(v)
        if numba.carray(as_voidptr(cp), _OWN + 1, dtype=np.int32)[_OWN] != 0 and c[DATA_WORD]:
            _free(as_voidptr(c[DATA_WORD]))
        reg = c[REG_WORD]
        if reg != 0:
            head = numba.carray(as_voidptr(reg), REGISTRY_HEAD, dtype=np.uint64)
            table = numba.carray(as_voidptr(reg), REGISTRY_HEAD + head[1], dtype=np.uint64)
            for k in range(int(head[0])):
                if table[REGISTRY_HEAD + k] == address(v):
                    table[REGISTRY_HEAD + k] = 0
        _free(as_voidptr(cp))
        numba.carray(v, 1, dtype=np.uint64)[0] = 0
    _N_VFreeEmpty(v)


# compiled only where SUNDIALS' symbols resolve (else LLVM aborts the process)
if HAVE_SYMBOLS:
    clone_c = numba.cfunc(_vp(_vp), cache=True)(_clone)
    clone_empty_c = numba.cfunc(_vp(_vp), cache=True)(_clone_empty)
    destroy_c = numba.cfunc(types.void(_vp), cache=True)(_destroy)
else:  # pragma: no cover
    clone_c = clone_empty_c = destroy_c = None


def _table(v: int):
    """The operations table of vector ``v`` (``v->ops``, the second word of
    ``struct _generic_N_Vector``), as a ctypes pointer to uint64."""
    ops = ctypes.cast(v, ctypes.POINTER(ctypes.c_uint64))[1]
    return ctypes.cast(ops, ctypes.POINTER(ctypes.c_uint64))


def set_op(v: int, name: str, fn: int) -> None:
    """Set operation ``name`` (a key of :data:`OP_LAYOUTS`' tables) of hertzode vector
    ``v`` to the C function at address ``fn``; its clones made afterwards inherit it."""
    _table(v)[op_slots()[name]] = fn


def op_address(v: int, name: str) -> int:
    """The address of operation ``name`` of vector ``v``."""
    return int(_table(v)[op_slots()[name]])


def serial_function(name: str) -> int:
    """The address of SUNDIALS' ``N_V<name>_Serial``."""
    return ctypes.cast(getattr(lib()["libs"]["nvecserial"], f"N_V{name}_Serial"),
                       ctypes.c_void_p).value  # fmt: skip


def _matches(table, slots: dict) -> bool:
    """True if each slot of ``slots`` in ``table`` (filled from a serial vector with its
    fused operations on) holds the serial function of its name."""
    return all(table[slot] == serial_function(name) for name, slot in slots.items())


@functools.cache
def op_slots() -> dict | None:
    """The slots of the operations table of the SUNDIALS loaded: the one table of
    :data:`OP_LAYOUTS` whose every slot, in a table filled (``N_VCopyOps``) from a serial
    vector with its linear combination and scale-add fused operations switched on
    (``N_VEnableLinearCombination_Serial``, ``N_VEnableScaleAddMulti_Serial``), holds the
    serial function of its name; None if not exactly one
    does, or if the object is not ``{content, ops, sunctx}`` (its third word the
    SUNContext), or if a vector made here does not have the length and data SUNDIALS'
    own N_VGetLength and N_VGetArrayPointer read."""
    if not HAVE_SYMBOLS or build().precision != "double":
        return None
    sun = lib()
    ctx = ctypes.c_void_p()
    if sun["SUNContext_Create"](0, ctypes.byref(ctx)) != 0:
        return None
    serial = v = 0
    try:
        serial = sun["N_VNew_Serial"](3, ctx)
        if not serial:
            return None
        for fused in ("LinearCombination", "ScaleAddMulti"):
            if sun[f"N_VEnable{fused}_Serial"](serial, 1) != 0:
                return None
        v = int(make(ctx.value, 3, True, serial, 0))
        if not v:
            return None
        table = _table(v)
        found = [slots for slots in OP_LAYOUTS.values() if _matches(table, slots)]
        if len(found) != 1 or ctypes.cast(v, ctypes.POINTER(ctypes.c_uint64))[2] != ctx.value:
            return None
        data = ctypes.cast(sun["N_VGetArrayPointer"](v), ctypes.c_void_p).value
        if sun["N_VGetLength"](v) != 3 or data != int(_content_words(v)[DATA_WORD]):
            return None
        return found[0]
    finally:
        if v:
            destroy_c.ctypes(v)
        if serial:
            sun["N_VDestroy_Serial"](serial)
        sun["SUNContext_Free"](ctypes.byref(ctx))


def layout_ok() -> bool:
    """True if hertzode's vector can be made here (:func:`op_slots` found)."""
    return op_slots() is not None


def _content_words(v: int):
    return ctypes.cast(ctypes.cast(v, ctypes.POINTER(ctypes.c_uint64))[0],
                       ctypes.POINTER(ctypes.c_uint64))  # fmt: skip


class Registry:
    """The vectors made from one template, in the order they were made (hertzode's
    memory: a uint64 array of :data:`REGISTRY_HEAD` words and ``capacity`` addresses).

    Parameters
    ----------
    capacity : int
        How many vectors it records (those beyond are not recorded).
    """

    def __init__(self, capacity: int = 64) -> None:
        self.words = np.zeros(REGISTRY_HEAD + capacity, dtype=np.uint64)
        self.words[1] = capacity

    @property
    def address(self) -> int:
        return int(self.words.ctypes.data)

    def vectors(self) -> list[int]:
        """The addresses recorded, in the order made (0 for one destroyed since)."""
        return [int(a) for a in self.words[REGISTRY_HEAD : REGISTRY_HEAD + int(self.words[0])]]

    def new(self, ctx: int, n: int, ops_from: int) -> int:
        """A new vector of length ``n`` (data allocated here) with the operations of
        vector ``ops_from`` but clone, clone-empty and destroy, which are hertzode's
        (:func:`clone_c`, ...), recorded here."""
        v = int(make(ctx, n, True, ops_from, self.address))
        if not v:
            raise MemoryError("a hertzode N_Vector could not be allocated")
        set_op(v, "Clone", clone_c.address)
        set_op(v, "CloneEmpty", clone_empty_c.address)
        set_op(v, "Destroy", destroy_c.address)
        return v

    def data_of(self, v: int) -> int:
        """The data address of vector ``v`` (from its content: hertzode's memory)."""
        return int(_content_words(v)[DATA_WORD])
