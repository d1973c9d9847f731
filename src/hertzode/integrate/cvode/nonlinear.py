"""hertzode's SUNNonlinearSolver: CVODE's fixed-point iteration (SUNDIALS'
SUNNonlinSol_FixedPoint without acceleration, m = 0) through SUNDIALS' generic
nonlinear-solver API, in fewer passes over the state.

SUNDIALS documents how to implement a nonlinear solver of one's own:
``SUNNonlinSolNewEmpty`` makes the object with an empty operations table, and the
implementation sets its ``content`` and operations (``struct
_generic_SUNNonlinearSolver_Ops`` of sundials_nonlinearsolver.h); CVODE takes it with
``CVodeSetNonlinearSolver`` and hands it its system function (for a fixed-point solver,
CVODE's cvNlsFPFunction), its convergence test and the iteration limit through the
solver's set operations.  Everything CVODE does is then done as before; only the
solver's own work changes.

SUNNonlinSolSolve_FixedPoint iterates ``yprev = ycor`` (N_VScale by 1: a copy), ``gy =
G(ycor)`` (the system function), ``ycor = gy`` (a copy), ``delta = ycor - yprev``
(N_VLinearSum) and CVODE's test; :func:`fp_solve` calls the same system function and
test, and does the three passes around them in one, ``delta = gy - ycor; ycor = gy``:
the same numbers (copies are exact; the difference is the same subtraction), the same
counters and return codes.  CVODE's system function (cvNlsFPFunction) ends with
``N_VLinearSum(h, gy, -1, zn[1], gy)`` and ``N_VScale(rl1, gy, gy)``, operations of
hertzode's vector: with deferring on, they only record h, zn[1] and rl1
(:func:`hertzode.integrate.cvode.prediction.zn_linear_sum`, :func:`fp_scale`), and the
solver's pass computes ``r = rl1 (h gy - zn[1])`` (SUNDIALS' operations, in its order)
before its difference and copy: two passes over the state an iteration, around the
right-hand side, instead of six.

The table's slots and the place of ``ops`` in the object (a ``python`` field comes
before it in SUNDIALS 7.9) differ between SUNDIALS versions: :func:`layout` takes the
one candidate of :data:`NLS_LAYOUTS` under which SUNDIALS' own fixed-point solver
(``SUNNonlinSol_FixedPoint``) holds, in each slot, its function of that name.
"""

from __future__ import annotations

import ctypes
import functools

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .nvector import CONTENT_WORDS, FP_STATE, REG_WORD, REGISTRY_HEAD
from .sundials import (
    HAVE_SYMBOLS,
    N_VLinearSum_Serial,
    N_VScale_Serial,
    address,
    as_voidptr,
    lib,
    nvector_data,
    nvector_length,
)

__all__ = [
    "ARMED",
    "DEFER",
    "FP_FUSED",
    "FP_SOLVES",
    "FP_WORDS",
    "GY",
    "NLS_LAYOUTS",
    "PENDING",
    "RL1",
    "SCALE_C",
    "SOLVE_C",
    "SOLVE_SIG",
    "ZN1",
    "FixedPointSolver",
    "H",
    "call_solve",
    "fp_scale",
    "fp_solve",
    "fp_state_of",
    "layout",
]

#: the slots of SUNDIALS 7.0 to 7.4 (``setoptions`` comes before ``setmaxiters`` in 7.5)
_SLOTS_7_0 = {
    "GetType": 0,
    "Initialize": 1,
    "Solve": 3,
    "Free": 4,
    "SetSysFn": 5,
    "SetConvTestFn": 8,
    "SetMaxIters": 9,
    "GetNumIters": 10,
    "GetCurIter": 11,
    "GetNumConvFails": 12,
}
_SLOTS_7_5 = {k: v + (v >= 9) for k, v in _SLOTS_7_0.items()}
#: the slots of SUNDIALS 7.9 (found on scikit-sundae's build: one more slot before the
#: convergence test, a norm function, an update-norm getter and one more before
#: ``setoptions``)
_SLOTS_7_9 = {k: v + (v >= 8) + 4 * (v >= 9) for k, v in _SLOTS_7_0.items()}
#: candidate layouts: (the word of ``ops`` in the object, the slots of the table)
NLS_LAYOUTS = {
    "7.0-7.4": (1, _SLOTS_7_0),
    "7.5": (1, _SLOTS_7_5),
    "7.9": (2, _SLOTS_7_9),
}

#: the solver's state (uint64 words, hertzode's memory; the solver's ``content``)
_SYS, _CTEST, _CTEST_DATA = 0, 1, 2  #: the system function, the test and its data
_MAXITERS, _NITERS, _CURITER, _NCONVFAILS = 3, 4, 5, 6  #: the counters
GY, _DELTA = 7, 8  #: the N_Vectors G(ycor) and the change of the correction
FP_SOLVES = 9  #: solves done
#: the deferred end of CVODE's system function (see :func:`fp_scale`): 1 if deferring
#: is on (the template's linear sum and N_VScale are the deferring ones), 1 while the
#: system function runs, 0/1/2 operations deferred, h (float64 bits), the N_Vector
#: zn[1], rl1 (float64 bits), the N_VScale to call otherwise (a C function's address)
DEFER, ARMED, PENDING, H, ZN1, RL1, _SCALE = 10, 11, 12, 13, 14, 15, 16
FP_FUSED = 17  #: iterations that ran in two passes
FP_WORDS = 18

#: SUNNONLINEARSOLVER_FIXEDPOINT (sundials_nonlinearsolver.h)
_FIXEDPOINT = 1
#: SUN_NLS_CONTINUE, SUN_NLS_CONV_RECVR (sundials_nonlinearsolver.h)
_NLS_CONTINUE, _NLS_CONV_RECVR = 901, 902
#: SUN_NLS_CONV_SLOW of SUNDIALS' development headers: a test's "converging slowly",
#: which the fused solve of the tested build returned as it came (no failure counted)
_NLS_CONV_SLOW = 903


def _call_codegen(restype, argtypes):
    """Code calling the C function whose address is the first argument."""

    def codegen(context, builder, signature, llargs):
        ret = ir.VoidType() if restype == types.void else context.get_value_type(restype)
        fnty = ir.FunctionType(ret, [context.get_value_type(a) for a in argtypes])
        out = builder.call(builder.inttoptr(llargs[0], fnty.as_pointer()), llargs[1:])
        return context.get_dummy_value() if restype == types.void else out

    return codegen


_vp = types.voidptr
_SUNNonlinSolFreeEmpty = types.ExternalFunction("SUNNonlinSolFreeEmpty", types.void(_vp))
_SYS_ARGS = (_vp, _vp, _vp)  # SUNNonlinSolSysFn (ycor, F, mem)
_CTEST_ARGS = (_vp, _vp, _vp, types.double, _vp, _vp)  # (NLS, ycor, del, tol, ewt, data)
_SOLVE_ARGS = (_vp, _vp, _vp, _vp, types.double, types.intc, _vp)  # the solve operation


@intrinsic
def _call_sys(typingctx, fn, ycor, f, mem):
    """Call the SUNNonlinSolSysFn at address ``fn``."""
    return types.intc(types.uint64, *_SYS_ARGS), _call_codegen(types.intc, _SYS_ARGS)


@intrinsic
def _call_ctest(typingctx, fn, nls, ycor, delta, tol, ewt, data):
    """Call the SUNNonlinSolConvTestFn at address ``fn``."""
    return types.intc(types.uint64, *_CTEST_ARGS), _call_codegen(types.intc, _CTEST_ARGS)


_SCALE_ARGS = (types.double, _vp, _vp)  # N_VScale (c, x, z)


@intrinsic
def _call_scale(typingctx, fn, c, x, z):
    """Call the N_VScale operation at address ``fn``."""
    return types.void(types.uint64, *_SCALE_ARGS), _call_codegen(types.void, _SCALE_ARGS)


@intrinsic
def call_solve(typingctx, fn, nls, y0, ycor, w, tol, call_setup, mem):
    """Call the SUNNonlinearSolver solve operation at address ``fn``."""
    return types.intc(types.uint64, *_SOLVE_ARGS), _call_codegen(types.intc, _SOLVE_ARGS)


@numba.njit(cache=True, inline="always")
def _state(nls):
    """The solver's state: its content (the first word of the object)."""
    at = numba.carray(nls, 1, dtype=np.uint64)[0]
    return numba.carray(as_voidptr(at), FP_WORDS, dtype=np.uint64)


@numba.njit(cache=True, inline="always")
def _state_f(nls):
    """The solver's state as float64 (its h and rl1 words)."""
    at = numba.carray(nls, 1, dtype=np.uint64)[0]
    return numba.carray(as_voidptr(at), FP_WORDS, dtype=np.float64)


@numba.njit(cache=True, inline="always")
def fp_state_of(v):
    """The state of the hertzode fixed-point solver recorded in hertzode vector ``v``'s
    registry, as (uint64 words, float64 words, 1) or, without one, (.., .., 0)."""
    content = numba.carray(v, 1, dtype=np.uint64)[0]
    reg = numba.carray(as_voidptr(content), CONTENT_WORDS, dtype=np.uint64)[REG_WORD]
    at = np.uint64(0)
    if reg != 0:
        at = numba.carray(as_voidptr(reg), REGISTRY_HEAD, dtype=np.uint64)[FP_STATE]
    if at == 0:
        at = reg  # (any readable words: not used)
    st = numba.carray(as_voidptr(at), FP_WORDS, dtype=np.uint64)
    sf = numba.carray(as_voidptr(at), FP_WORDS, dtype=np.float64)
    return st, sf, at != reg


def fp_solve(nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
    """SUNNonlinSolSolve_FixedPoint (m = 0) with the copies and the difference around
    the system function in one pass: see the module's docstring."""
    st = _state(nls)
    st[FP_SOLVES] += np.uint64(1)
    n = nvector_length(ycor_nv)
    gy_nv = as_voidptr(st[GY])
    delta_nv = as_voidptr(st[_DELTA])
    ycor = numba.carray(nvector_data(ycor_nv), n, dtype=np.float64)
    gy = numba.carray(nvector_data(gy_nv), n, dtype=np.float64)
    delta = numba.carray(nvector_data(delta_nv), n, dtype=np.float64)
    st[_NITERS] = 0
    st[_NCONVFAILS] = 0
    st[_CURITER] = 0
    sf = _state_f(nls)
    while st[_CURITER] < st[_MAXITERS]:
        st[PENDING] = 0
        st[ARMED] = st[DEFER]
        flag = _call_sys(st[_SYS], ycor_nv, gy_nv, mem)
        st[ARMED] = 0
        pending = st[PENDING]
        st[PENDING] = 0
        if flag != 0:
            return flag
        if pending == 2:  # gy = f: r = rl1 (h f - zn[1]) here, as N_VLinearSum, N_VScale
            h, rl1 = sf[H], sf[RL1]
            zn1 = numba.carray(nvector_data(as_voidptr(st[ZN1])), n, dtype=np.float64)
            st[FP_FUSED] += np.uint64(1)
            if h == 1.0:  # N_VLinearSum's ``x -= zn[1]``
                for i in range(n):
                    r = (gy[i] - zn1[i]) * rl1
                    delta[i] = r - ycor[i]
                    ycor[i] = r
            else:
                for i in range(n):
                    r = (h * gy[i] - zn1[i]) * rl1
                    delta[i] = r - ycor[i]
                    ycor[i] = r
        else:
            if pending == 1:  # N_VScale was not reached: the linear sum as SUNDIALS does it
                N_VLinearSum_Serial(sf[H], gy_nv, -1.0, as_voidptr(st[ZN1]), gy_nv)
            for i in range(n):
                delta[i] = gy[i] - ycor[i]
                ycor[i] = gy[i]
        st[_NITERS] += np.uint64(1)
        flag = _call_ctest(
            st[_CTEST], nls, ycor_nv, delta_nv, tol, w_nv, as_voidptr(st[_CTEST_DATA])
        )
        if flag == 0 or flag == _NLS_CONV_SLOW:
            return flag
        if flag != _NLS_CONTINUE:
            st[_NCONVFAILS] += np.uint64(1)
            return flag
        st[_CURITER] += np.uint64(1)
    st[_NCONVFAILS] += np.uint64(1)
    return _NLS_CONV_RECVR


def fp_scale(c, x_nv, z_nv):
    """N_VScale of hertzode's vector under a fused fixed-point solve: CVODE's system
    function ends with ``N_VLinearSum(h, gy, -1, zn[1], gy)`` then ``N_VScale(rl1, gy,
    gy)``; the linear sum (:func:`hertzode.integrate.cvode.prediction.zn_linear_sum`)
    and this scaling only record h, zn[1] and rl1, and :func:`fp_solve` does both in
    its one pass.  Every other call goes to the N_VScale in the solver's state."""
    st, sf, found = fp_state_of(z_nv)  # (z: the vector the operation is of)
    if not found:
        N_VScale_Serial(c, x_nv, z_nv)
        return
    if st[PENDING] == 1 and address(x_nv) == address(z_nv) and address(x_nv) == st[GY]:
        sf[RL1] = c
        st[PENDING] = 2
        return
    _call_scale(st[_SCALE], c, x_nv, z_nv)


def _get_type(nls):
    return _FIXEDPOINT


def _initialize(nls):
    return 0


def _free(nls):
    """The free operation: the object and its table (the content is hertzode's)."""
    numba.carray(nls, 1, dtype=np.uint64)[0] = 0
    _SUNNonlinSolFreeEmpty(nls)
    return 0


def _set_sys(nls, fn):
    _state(nls)[_SYS] = address(fn)
    return 0


def _set_ctest(nls, fn, data):
    st = _state(nls)
    st[_CTEST] = address(fn)
    st[_CTEST_DATA] = address(data)
    return 0


def _set_max_iters(nls, maxiters):
    if maxiters < 1:
        return -1
    _state(nls)[_MAXITERS] = maxiters
    return 0


def _get_num_iters(nls, out):
    numba.carray(out, 1, dtype=np.int64)[0] = np.int64(_state(nls)[_NITERS])
    return 0


def _get_cur_iter(nls, out):
    numba.carray(out, 1, dtype=np.int32)[0] = np.int32(_state(nls)[_CURITER])
    return 0


def _get_num_conv_fails(nls, out):
    numba.carray(out, 1, dtype=np.int64)[0] = np.int64(_state(nls)[_NCONVFAILS])
    return 0


#: the signature of a SUNNonlinearSolver's solve operation
SOLVE_SIG = types.intc(*_SOLVE_ARGS)
_i = types.intc
if HAVE_SYMBOLS:
    SOLVE_C = numba.cfunc(SOLVE_SIG, cache=True)(fp_solve)
    #: :func:`fp_scale`
    SCALE_C = numba.cfunc(types.void(*_SCALE_ARGS), cache=True)(fp_scale)
    #: the operations, by the names of :data:`NLS_LAYOUTS`
    _OPS = {
        "GetType": numba.cfunc(_i(_vp), cache=True)(_get_type),
        "Initialize": numba.cfunc(_i(_vp), cache=True)(_initialize),
        "Free": numba.cfunc(_i(_vp), cache=True)(_free),
        "SetSysFn": numba.cfunc(_i(_vp, _vp), cache=True)(_set_sys),
        "SetConvTestFn": numba.cfunc(_i(_vp, _vp, _vp), cache=True)(_set_ctest),
        "SetMaxIters": numba.cfunc(_i(_vp, _i), cache=True)(_set_max_iters),
        "GetNumIters": numba.cfunc(_i(_vp, _vp), cache=True)(_get_num_iters),
        "GetCurIter": numba.cfunc(_i(_vp, _vp), cache=True)(_get_cur_iter),
        "GetNumConvFails": numba.cfunc(_i(_vp, _vp), cache=True)(_get_num_conv_fails),
    }
else:  # pragma: no cover
    SOLVE_C = SCALE_C = None
    _OPS = {}


def _words(address: int):
    return ctypes.cast(address, ctypes.POINTER(ctypes.c_uint64))


@functools.cache
def layout() -> tuple[int, dict] | None:
    """(word of ``ops``, slots) of the SUNDIALS loaded: the one candidate of
    :data:`NLS_LAYOUTS` under which a fresh SUNNonlinSol_FixedPoint has the SUNContext
    right after ``ops`` and holds, in each slot, ``SUNNonlinSol<name>_FixedPoint``; None
    if not exactly one does."""
    if not HAVE_SYMBOLS:
        return None
    sun = lib()
    cv = sun["libs"]["cvode"]
    try:
        theirs = {
            name: ctypes.cast(getattr(cv, f"SUNNonlinSol{name}_FixedPoint"), ctypes.c_void_p).value
            for name in _SLOTS_7_0
        }
    except AttributeError:
        return None
    ctx = ctypes.c_void_p()
    if sun["SUNContext_Create"](0, ctypes.byref(ctx)) != 0:
        return None
    nv = nls = None
    try:
        nv = sun["N_VNew_Serial"](3, ctx)
        nls = sun["SUNNonlinSol_FixedPoint"](nv, 0, ctx) if nv else None
        if not nls:
            return None
        head = _words(nls)
        # the SUNContext follows ops: {content, ops, sunctx} or {content, python, ops, sunctx}
        word = 1 if head[2] == ctx.value else 2 if head[1] == 0 and head[3] == ctx.value else 0
        found = []
        for at, slots in NLS_LAYOUTS.values():
            table = _words(head[word]) if word else None
            if at == word and all(table[slot] == theirs[name] for name, slot in slots.items()):
                found.append((word, slots))
        return found[0] if len(found) == 1 else None
    finally:
        if nls:
            sun["SUNNonlinSolFree"](nls)
        if nv:
            sun["N_VDestroy_Serial"](nv)
        sun["SUNContext_Free"](ctypes.byref(ctx))


class FixedPointSolver:
    """A hertzode SUNNonlinearSolver for CVODE's fixed-point iteration.

    Parameters
    ----------
    ctx : int
        The SUNContext.
    template : int
        A vector of the state's length (its two work vectors are clones of it).
    registry : Registry, optional
        The registry of the template (a hertzode vector,
        :class:`~hertzode.integrate.cvode.nvector.Registry`): the solver's state is
        recorded in it, for :func:`fp_scale` and the deferring linear sum.
    scale : int, optional
        With ``registry``: the address of the N_VScale that :func:`fp_scale` calls when
        it does not defer; deferring is then on (the template's N_VScale must be
        :data:`SCALE_C` and its linear sum the deferring one).
    """

    def __init__(self, ctx: int, template: int, registry=None, scale: int = 0) -> None:
        sun = self.lib = lib()
        found = layout()
        if found is None:
            raise RuntimeError("the nonlinear solver's operations table is not known here")
        word, slots = found
        #: the state (:data:`FP_WORDS`): the solver's content
        self.state = np.zeros(FP_WORDS, dtype=np.uint64)
        self.state[_MAXITERS] = 3
        if registry is not None:
            self.state[_SCALE] = scale
            self.state[DEFER] = int(scale != 0)
            registry.words[FP_STATE] = self.state.ctypes.data
        self.vectors = []
        self.nls = None
        for _ in range(2):
            v = sun["N_VClone"](template)
            if not v:
                self.close()
                raise MemoryError("N_VClone failed")
            self.vectors.append(v)
        self.state[GY], self.state[_DELTA] = self.vectors
        self.nls = sun["SUNNonlinSolNewEmpty"](ctx)
        if not self.nls:
            self.close()
            raise MemoryError("SUNNonlinSolNewEmpty failed")
        head = _words(self.nls)
        head[0] = self.state.ctypes.data
        table = _words(head[word])
        for name, fn in _OPS.items():
            table[slots[name]] = fn.address
        table[slots["Solve"]] = SOLVE_C.address

    def close(self) -> None:
        """Free the solver and its vectors (after CVODE, which does not free a solver
        it was given); idempotent."""
        if self.nls:
            self.lib["SUNNonlinSolFreeEmpty"](self.nls)
        self.nls = None
        for v in self.vectors:
            self.lib["N_VDestroy"](v)
        self.vectors = []
