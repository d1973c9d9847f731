"""CVODE's fixed-point iteration in two passes over the state per iteration, through a
private copy of the fixed-point solver's operations table.

The solver's fields (:func:`fp_layout`) and CVODE's h and right-hand-side count
(:func:`find_cvode_offsets`) are found through their public functions, not from a
header; :func:`install` points the solver's solve operation at :func:`fp_solve`.
Checked by :func:`hertzode.integrate.cvode.checks.fused_fixed_point_ok`.
"""

from __future__ import annotations

import ctypes
import functools

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ..sundials import (
    HAVE_SYMBOLS,
    CVodeGetNonlinearSystemData,
    address,
    as_voidptr,
    lib,
    libc,
    nvector_data,
    nvector_length,
    usable_size,
)
from .layout import OPS_SEARCH_WORDS, sentinel_hits, words_at

__all__ = [
    "FP_FALLBACK",
    "FP_FUSED",
    "FP_SOLVE_C",
    "FP_SOLVE_SIG",
    "FP_STATE_AT",
    "FP_WORDS",
    "call_solve",
    "find_cvode_offsets",
    "fp_layout",
    "fp_solve",
    "install",
]

#: where the private operations table of a fixed-point solver keeps the address of the
#: state of the fused iteration, bytes (beyond any SUNDIALS operations table)
FP_STATE_AT = 4096
#: the state of :func:`fp_solve` (uint64 words; doubles stored bitwise)
_FP_N = 0  #: length of the state vector
_FP_CURITER, _FP_MAXITERS, _FP_NITERS, _FP_NCONVFAILS = 1, 2, 3, 4  #: field addresses
_FP_CTEST, _FP_CTEST_DATA = 5, 6  #: addresses of the fields CTest and ctest_data
_FP_H, _FP_NFE = 7, 8  #: byte offsets of cv_h and cv_nfe in CVODE's memory block
_FP_RHS = 9  #: address of the right-hand side (CVODE's nls_f: the one given to CVodeInit)
_FP_GY, _FP_DELTA = 10, 11  #: the N_Vectors f(t, y) and the change of the correction
_FP_ORIGINAL = 12  #: SUNNonlinSolSolve_FixedPoint (taken if a guard fails)
FP_FUSED, FP_FALLBACK = 13, 14  #: solves done here, solves handed to SUNDIALS
_FP_SYS = 15  #: 8 words: CVodeGetNonlinearSystemData's outputs, tcur .. user_data
FP_WORDS = _FP_SYS + 8

#: SUN_NLS_CONTINUE, SUN_NLS_CONV_RECVR, and the code SUNNonlinSolSolve_FixedPoint of
#: this SUNDIALS returns at once as it returns success (903)
_NLS_CONTINUE, _NLS_CONV_RECVR, _NLS_RETURN_AS_IS = 901, 902, 903
#: cvNlsFPFunction's codes for a failed and a recoverable right-hand side
_CV_RHSFUNC_FAIL, _RHSFUNC_RECVR = -8, 10


def _call_codegen(restype, argtypes):
    """Code calling the C function whose address is the first argument."""

    def codegen(context, builder, signature, llargs):
        fnty = ir.FunctionType(
            context.get_value_type(restype), [context.get_value_type(a) for a in argtypes]
        )
        return builder.call(builder.inttoptr(llargs[0], fnty.as_pointer()), llargs[1:])

    return codegen


_vp = types.voidptr
_RHS_ARGS = (types.double, _vp, _vp, _vp)  # CVRhsFn (t, y, ydot, user_data)
_CTEST_ARGS = (_vp, _vp, _vp, types.double, _vp, _vp)  # (NLS, ycor, del, tol, ewt, data)
_SOLVE_ARGS = (_vp, _vp, _vp, _vp, types.double, types.intc, _vp)  # the solve operation


@intrinsic
def _call_rhs(typingctx, fn, t, y, ydot, user):
    """Call the CVRhsFn at address ``fn``."""
    return types.intc(types.uint64, *_RHS_ARGS), _call_codegen(types.intc, _RHS_ARGS)


@intrinsic
def _call_ctest(typingctx, fn, nls, ycor, delta, tol, ewt, data):
    """Call the SUNNonlinSolConvTestFn at address ``fn``."""
    return types.intc(types.uint64, *_CTEST_ARGS), _call_codegen(types.intc, _CTEST_ARGS)


@intrinsic
def call_solve(typingctx, fn, nls, y0, ycor, w, tol, call_setup, mem):
    """Call the SUNNonlinearSolver solve operation at address ``fn``."""
    return types.intc(types.uint64, *_SOLVE_ARGS), _call_codegen(types.intc, _SOLVE_ARGS)


@numba.njit(cache=True, inline="always")
def _word_ptr(at):
    return as_voidptr(np.uint64(at))


@numba.njit(cache=True)
def fp_solve(at, nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
    """SUNNonlinSolSolve_FixedPoint without acceleration (m = 0) with CVODE's
    cvNlsFPFunction as its system function, in two passes over the state per iteration
    instead of six.

    SUNDIALS iterates ``yprev = ycor`` (N_VScale), then cvNlsFPFunction: ``y = zn[0] +
    ycor`` (N_VLinearSum), ``res = f(tn, y)``, ``nfe += 1``, ``res = h res - zn[1]``
    (N_VLinearSum: ``res - zn[1]`` if h = 1), ``res = rl1 res`` (N_VScale); then ``ycor
    = res`` (N_VScale), ``niters += 1``, ``delta = ycor - yprev`` (N_VLinearSum) and
    CVODE's convergence test ``CTest(NLS, ycor, delta, tol, w, ctest_data)`` with
    ``curiter`` the iteration.  Here: one pass ``y = zn[0] + ycor``, the right-hand
    side, one pass ``r = rl1 (h f - zn[1]); delta = r - ycor; ycor = r``: the same
    operations per component in the same order, CVODE's own test (its crate, delp and
    acnrm bookkeeping), the solver's counters (niters, nconvfails, curiter) and return
    codes as SUNDIALS keeps them.  yprev and the solver's own gy are not written (no one
    reads them); f and delta live in two vectors of this solver, clones of the
    template, so the test's N_VWrmsNorm is the same operation.  tn, zn[0], y, zn[1],
    rl1, gamma and user_data come from CVodeGetNonlinearSystemData, h from its place in
    CVODE's memory: if ``h rl1 != gamma`` (CVODE sets ``gamma = h rl1``) or ycor is not
    of the expected length, SUNDIALS' solve runs instead.  State: :data:`FP_WORDS` at
    address ``at``.
    """
    st = numba.carray(_word_ptr(at), FP_WORDS, dtype=np.uint64)
    sf = numba.carray(_word_ptr(at), FP_WORDS, dtype=np.float64)
    out = at + np.uint64(8 * _FP_SYS)
    CVodeGetNonlinearSystemData(
        mem,
        _word_ptr(out),
        _word_ptr(out + np.uint64(8)),
        _word_ptr(out + np.uint64(16)),
        _word_ptr(out + np.uint64(24)),
        _word_ptr(out + np.uint64(32)),
        _word_ptr(out + np.uint64(40)),
        _word_ptr(out + np.uint64(48)),
        _word_ptr(out + np.uint64(56)),
    )
    tn = sf[_FP_SYS]
    gamma = sf[_FP_SYS + 4]
    rl1 = sf[_FP_SYS + 5]
    cv = address(mem)
    h = numba.carray(_word_ptr(cv + st[_FP_H]), 1, dtype=np.float64)[0]
    n = int(st[_FP_N])
    if h * rl1 != gamma or nvector_length(ycor_nv) != n:
        st[FP_FALLBACK] += np.uint64(1)
        return call_solve(st[_FP_ORIGINAL], nls, y0, ycor_nv, w_nv, tol, call_setup, mem)
    st[FP_FUSED] += np.uint64(1)
    y_nv = _word_ptr(st[_FP_SYS + 2])
    gy_nv = _word_ptr(st[_FP_GY])
    delta_nv = _word_ptr(st[_FP_DELTA])
    ycor = numba.carray(nvector_data(ycor_nv), n, dtype=np.float64)
    zn0 = numba.carray(nvector_data(_word_ptr(st[_FP_SYS + 1])), n, dtype=np.float64)
    y = numba.carray(nvector_data(y_nv), n, dtype=np.float64)
    zn1 = numba.carray(nvector_data(_word_ptr(st[_FP_SYS + 6])), n, dtype=np.float64)
    f = numba.carray(nvector_data(gy_nv), n, dtype=np.float64)
    delta = numba.carray(nvector_data(delta_nv), n, dtype=np.float64)
    user = _word_ptr(st[_FP_SYS + 7])
    curiter = numba.carray(_word_ptr(st[_FP_CURITER]), 1, dtype=np.int32)
    maxiters = numba.carray(_word_ptr(st[_FP_MAXITERS]), 1, dtype=np.int32)
    niters = numba.carray(_word_ptr(st[_FP_NITERS]), 1, dtype=np.int64)
    nconvfails = numba.carray(_word_ptr(st[_FP_NCONVFAILS]), 1, dtype=np.int64)
    nfe = numba.carray(_word_ptr(cv + st[_FP_NFE]), 1, dtype=np.int64)
    niters[0] = 0
    nconvfails[0] = 0
    curiter[0] = 0
    while curiter[0] < maxiters[0]:
        for i in range(n):
            y[i] = zn0[i] + ycor[i]
        flag = _call_rhs(st[_FP_RHS], tn, y_nv, gy_nv, user)
        nfe[0] += 1
        if flag < 0:
            return _CV_RHSFUNC_FAIL
        if flag > 0:
            return _RHSFUNC_RECVR
        if h == 1.0:  # N_VLinearSum's ``res -= zn[1]``
            for i in range(n):
                r = (f[i] - zn1[i]) * rl1
                delta[i] = r - ycor[i]
                ycor[i] = r
        else:
            for i in range(n):
                r = (h * f[i] - zn1[i]) * rl1
                delta[i] = r - ycor[i]
                ycor[i] = r
        niters[0] += 1
        ctest = numba.carray(_word_ptr(st[_FP_CTEST]), 1, dtype=np.uint64)[0]
        data = numba.carray(_word_ptr(st[_FP_CTEST_DATA]), 1, dtype=np.uint64)[0]
        flag = _call_ctest(ctest, nls, ycor_nv, delta_nv, tol, w_nv, _word_ptr(data))
        if flag == 0 or flag == _NLS_RETURN_AS_IS:
            return flag
        if flag != _NLS_CONTINUE:
            nconvfails[0] += 1
            return flag
        curiter[0] += 1
    nconvfails[0] += 1
    return _NLS_CONV_RECVR


@numba.njit(cache=True, inline="always")
def _solve_through(ops_word, nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
    """:func:`fp_solve` with its state found through the solver's ``ops`` field, the
    word ``ops_word`` of the solver's struct."""
    ops = numba.carray(nls, ops_word + 1, dtype=np.uint64)[ops_word]
    at = numba.carray(_word_ptr(ops + np.uint64(FP_STATE_AT)), 1, dtype=np.uint64)[0]
    return fp_solve(at, nls, y0, ycor_nv, w_nv, tol, call_setup, mem)


def _fp_solve_ops1(nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
    """:func:`fp_solve` for a ``struct _generic_SUNNonlinearSolver {void *content;
    SUNNonlinearSolver_Ops ops; ...}``."""
    return _solve_through(1, nls, y0, ycor_nv, w_nv, tol, call_setup, mem)


def _fp_solve_ops2(nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
    """:func:`fp_solve` for ``{void *content; void *python; SUNNonlinearSolver_Ops ops;
    ...}`` (the layout of the SUNDIALS scikit-sundae ships)."""
    return _solve_through(2, nls, y0, ycor_nv, w_nv, tol, call_setup, mem)


#: the signature of a SUNNonlinearSolver's solve operation
FP_SOLVE_SIG = types.intc(_vp, _vp, _vp, _vp, types.double, types.intc, _vp)
if HAVE_SYMBOLS:
    #: the solve operation by the index of ``ops`` in the solver's struct
    FP_SOLVE_C = {
        1: numba.cfunc(FP_SOLVE_SIG, cache=True)(_fp_solve_ops1),
        2: numba.cfunc(FP_SOLVE_SIG, cache=True)(_fp_solve_ops2),
    }
else:  # pragma: no cover
    FP_SOLVE_C = {}


def _fp_functions():
    """The fixed-point solver's own set and get functions (exported by the CVODE
    library), or None if one is missing."""
    cv = lib()["libs"]["cvode"]
    sig = {
        "SUNNonlinSolSetMaxIters_FixedPoint": [ctypes.c_void_p, ctypes.c_int],
        "SUNNonlinSolSetConvTestFn_FixedPoint": [ctypes.c_void_p] * 3,
        "SUNNonlinSolGetCurIter_FixedPoint": [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int)],
        "SUNNonlinSolGetNumIters_FixedPoint": [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)],
        "SUNNonlinSolGetNumConvFails_FixedPoint": [
            ctypes.c_void_p,
            ctypes.POINTER(ctypes.c_long),
        ],
    }
    try:
        funcs = {name: getattr(cv, name) for name in sig}
        funcs["solve"] = ctypes.cast(cv.SUNNonlinSolSolve_FixedPoint, ctypes.c_void_p).value
    except AttributeError:
        return None
    for name, args in sig.items():
        funcs[name].restype, funcs[name].argtypes = ctypes.c_int, args
    return funcs


@functools.cache
def fp_layout() -> dict | None:
    """Byte offsets of the fields of SUNDIALS' fixed-point solver content that
    :func:`fp_solve` uses, and the slot of its solve operation; None if one is not found
    exactly once.

    Found on a solver of their own through the public functions, not from a header: the
    offset that SUNNonlinSolSetMaxIters_FixedPoint writes (two values), the ones that
    SUNNonlinSolSetConvTestFn_FixedPoint writes the test and its data to, and the ones
    that GetCurIter, GetNumIters and GetNumConvFails read (a sentinel written at each
    place in turn must come back); the solve slot holds SUNNonlinSolSolve_FixedPoint.
    """
    funcs = _fp_functions()
    if funcs is None:
        return None
    sun = lib()
    ctx = ctypes.c_void_p()
    if sun["SUNContext_Create"](0, ctypes.byref(ctx)) != 0:
        return None
    nv = nls = None
    try:
        nv = sun["N_VNew_Serial"](5, ctx)
        nls = sun["SUNNonlinSol_FixedPoint"](nv, 0, ctx)
        if not nv or not nls:
            return None
        head = words_at(nls)
        content = int(head[0])
        size = usable_size(content)
        ints = (ctypes.c_int32 * (size // 4)).from_address(content)
        found = {}
        marks = []
        for value in (7777, 5555):
            funcs["SUNNonlinSolSetMaxIters_FixedPoint"](nls, value)
            marks.append({4 * k for k in range(size // 4) if ints[k] == value})
        funcs["SUNNonlinSolSetMaxIters_FixedPoint"](nls, 3)
        found["maxiters"] = sorted(marks[0] & marks[1])
        test, data = 0x7E57C0DE0, 0xDA7A0DA7A0
        funcs["SUNNonlinSolSetConvTestFn_FixedPoint"](nls, test, data)
        words = (ctypes.c_uint64 * (size // 8)).from_address(content)
        found["ctest"] = [8 * k for k in range(size // 8) if words[k] == test]
        found["ctest_data"] = [8 * k for k in range(size // 8) if words[k] == data]
        out_i, out_l = ctypes.c_int(), ctypes.c_long()

        def getter(name, out):
            def read():
                funcs[name](nls, ctypes.byref(out))
                return out.value

            return read

        cur = getter("SUNNonlinSolGetCurIter_FixedPoint", out_i)
        found["curiter"] = sentinel_hits(content, size // 4, ctypes.c_int32, cur)
        its = getter("SUNNonlinSolGetNumIters_FixedPoint", out_l)
        found["niters"] = sentinel_hits(content, size // 8, ctypes.c_int64, its)
        fails = getter("SUNNonlinSolGetNumConvFails_FixedPoint", out_l)
        found["nconvfails"] = sentinel_hits(content, size // 8, ctypes.c_int64, fails)
        found["ops_word"], found["solve_slot"] = [], []
        for word in (1, 2, 3):  # after content: ops (and, in SUNDIALS 7.9, a python field)
            ops = int(head[word])
            if ops in (0, ctx.value):
                continue
            table = words_at(ops)
            slots = min(OPS_SEARCH_WORDS, usable_size(ops) // 8)
            hits = [k for k in range(slots) if table[k] == funcs["solve"]]
            if hits:
                found["ops_word"].append(word)
                found["solve_slot"] += hits
        if any(len(v) != 1 for v in found.values()) or found["ops_word"][0] not in FP_SOLVE_C:
            return None
        layout = {key: v[0] for key, v in found.items()}
        layout["solve"] = funcs["solve"]
        return layout
    finally:
        if nls:
            sun["SUNNonlinSolFree"](nls)
        if nv:
            sun["N_VDestroy_Serial"](nv)
        sun["SUNContext_Free"](ctypes.byref(ctx))


def find_cvode_offsets(mem, dky, dky_view, steps) -> tuple[int, int] | None:
    """Byte offsets of ``cv_h`` and ``cv_nfe`` in CVODE's memory block (which
    cvNlsFPFunction reads and counts), or None if either is not found exactly once.

    Found on a CVODE that ``steps`` steps (an iterator of one-step CVode calls yielding
    each new time, 60 of them), ``mem`` its memory (a ctypes pointer), ``dky`` an
    N_Vector of its length and ``dky_view`` the array of its data: ``cv_nfe`` is the
    place CVodeGetNumRhsEvals reads (a sentinel written at each place in turn must come
    back); ``cv_h`` is, after each of the steps, a place holding the step just taken
    (after a step CVODE's h is the step used, ``hu``, CVodeGetLastStep), that is not
    ``hu`` itself (a sentinel there does not come back from CVodeGetLastStep) and that
    CVodeGetDky reads (doubling it changes the interpolant inside the step).
    """
    sun = lib()
    words = usable_size(mem.value) // 8
    out_l, out_d = ctypes.c_long(), ctypes.c_double()

    def nfe():
        sun["CVodeGetNumRhsEvals"](mem, ctypes.byref(out_l))
        return out_l.value

    nfe_at = sentinel_hits(mem.value, words, ctypes.c_int64, nfe)
    values = (ctypes.c_double * words).from_address(mem.value)
    candidates = None
    tn = 0.0
    for t in steps:
        tn = t
        sun["CVodeGetLastStep"](mem, ctypes.byref(out_d))
        here = {k for k in range(words) if values[k] == out_d.value}
        candidates = here if candidates is None else candidates & here
    hu = out_d.value
    h_at = []
    for k in sorted(candidates or ()):
        old = values[k]
        values[k] = 0.75
        sun["CVodeGetLastStep"](mem, ctypes.byref(out_d))
        values[k] = old
        if out_d.value == 0.75:
            continue  # hu
        t = tn - 0.5 * hu
        sun["CVodeGetDky"](mem, t, 0, dky)
        base = dky_view.copy()
        values[k] = 2.0 * old
        try:
            sun["CVodeGetDky"](mem, t, 0, dky)
        finally:
            values[k] = old
        if not np.array_equal(base, dky_view):
            h_at.append(8 * k)
    if len(nfe_at) != 1 or len(h_at) != 1:
        return None
    return h_at[0], nfe_at[0]


def install(mem, nls, y, n_state: int, rhs: int, layout: dict, offsets) -> tuple | None:
    """Let the fixed-point solver ``nls`` of CVODE ``mem`` (a ctypes pointer) solve with
    :func:`fp_solve`; (its state, its two vectors) to keep alive (and to free: N_VDestroy),
    or None with nothing changed.

    The solver gets a private copy of its operations table (allocated with the C
    library's malloc; SUNDIALS frees it with the solver) whose solve slot is
    :func:`fp_solve` (:data:`FP_SOLVE_C`), with the address of the state stored
    :data:`FP_STATE_AT` bytes in.  The content fields are those of ``layout``
    (:func:`fp_layout`), CVODE's h and nfe those of ``offsets``
    (:func:`find_cvode_offsets`); ``rhs`` is the address of the right-hand side given to
    CVodeInit, ``y`` the template vector (the two vectors are its clones).  None if a
    place is not found, the solve slot does not hold SUNNonlinSolSolve_FixedPoint,
    CVODE's test data is not its memory, or the counter found is not CVODE's count of
    right-hand sides.
    """
    if layout is None or offsets is None:
        return None
    sun, c = lib(), libc()
    head = words_at(nls)
    word = layout["ops_word"]
    content, ops = int(head[0]), int(head[word])
    size = usable_size(ops)
    table = words_at(ops)
    slot = layout["solve_slot"]
    if size > FP_STATE_AT or 8 * slot >= size or table[slot] != layout["solve"]:
        return None
    data = words_at(content + layout["ctest_data"])[0]
    nfe = ctypes.c_long()
    sun["CVodeGetNumRhsEvals"](mem, ctypes.byref(nfe))
    at_nfe = ctypes.cast(mem.value + offsets[1], ctypes.POINTER(ctypes.c_int64))[0]
    if data != mem.value or at_nfe != nfe.value:
        return None
    vectors = []
    for _ in range(2):
        v = sun["N_VClone"](y)
        if not v:
            for w in vectors:
                sun["N_VDestroy"](w)
            raise MemoryError("N_VClone failed")
        vectors.append(v)
    st = np.zeros(FP_WORDS, dtype=np.uint64)
    st[_FP_N] = n_state
    st[_FP_CURITER] = content + layout["curiter"]
    st[_FP_MAXITERS] = content + layout["maxiters"]
    st[_FP_NITERS] = content + layout["niters"]
    st[_FP_NCONVFAILS] = content + layout["nconvfails"]
    st[_FP_CTEST] = content + layout["ctest"]
    st[_FP_CTEST_DATA] = content + layout["ctest_data"]
    st[_FP_H], st[_FP_NFE] = offsets
    st[_FP_RHS] = rhs
    st[_FP_GY], st[_FP_DELTA] = vectors
    st[_FP_ORIGINAL] = layout["solve"]
    new = c.malloc(FP_STATE_AT + 8)
    if not new:
        for w in vectors:
            sun["N_VDestroy"](w)
        raise MemoryError("malloc failed")
    ctypes.memmove(new, ops, size)
    words = words_at(new)
    words[slot] = FP_SOLVE_C[word].address
    words[FP_STATE_AT // 8] = st.ctypes.data
    head[word] = new
    c.free(ops)
    return st, vectors
