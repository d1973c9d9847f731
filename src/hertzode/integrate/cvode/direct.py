"""CVODE called directly through ctypes, with a compiled right-hand side.

The default backend of the reference integrator (``ReferenceOptions(backend="direct")``,
taken by ``"auto"`` when it loads).  It uses the very SUNDIALS libraries that the
scikit-sundae wheel ships (``scikit_sundae.libs``): with the same settings (Newton,
same order) its numbers are bit-identical to the scikit-sundae backend's; what changes
is the cost of each call.  With scikit-sundae every right-hand-side call crosses from C
into Python (about 5-10 us: two numpy arrays are made and a Python function runs), and
every step and every interpolation builds a Python result object.  Here the
right-hand side is a numba ``cfunc`` that CVODE calls as a C function pointer, the state
is a zero-copy numpy view of CVODE's own vector, the step loop and the location of force
maxima run in compiled code (:func:`_advance`), and only openings, closings, samples and
the end return to Python.  This backend also offers CVODE's fixed-point nonlinear solver
(the default here, see :class:`hertzode.model.params.ReferenceOptions`), which scikit-sundae
does not.

Seven more things make a step cheaper here.  All but the third are checked against
SUNDIALS itself once per process and used only if the check passes (else CVODE runs as
it ships); the third is used if its slot is found, and tested against SUNDIALS' norm in
the test suite.  A result records which were taken (``cvode_fast_paths``):

* CVODE's prediction, 36 passes over the state at order 8, runs as one pass with the same
  additions in the same order, up to order 8 (:mod:`hertzode.integrate.cvode.nordsieck`,
  :func:`fused_prediction_ok`): bit-identical;
* a force maximum is located on the five components of CVODE's interpolant it needs,
  read from the Nordsieck array, instead of the whole state (:func:`_interp_rows`,
  :func:`local_interp_ok`): bit-identical;
* with fixed-point iteration, the weighted RMS norm is summed in eight partial sums
  (:func:`_wrms_norm_c`): another summation order, so not bit-identical (round-off of a
  norm that steers the step size);
* the error weights ``1 / (rtol |y| + atol)``, three passes of cvEwtSetSV before every
  step, are one (:func:`_ewt_c`, a ``CVEwtFn`` given to CVodeWFtolerances; rtol and
  atol sit at the end of the parameter block, :func:`pack_params`;
  :func:`fast_error_weights_ok`): bit-identical;
* each step's correction of the Nordsieck array, ``N_VScaleAddMulti(q + 1, l, acor,
  zn, zn)``, which SUNDIALS does as q + 1 N_VLinearSum passes for a serial vector, is
  one pass by blocks (:func:`_scale_add_multi`, :func:`fused_scale_add_ok`):
  bit-identical;
* N_VScale (the fixed-point iteration's two copies per iteration and its scaling by
  rl1) is compiled here for this machine's vector instructions (:func:`_scale_c`,
  :func:`fast_scale_ok`), the same cases and operations as N_VScale_Serial:
  bit-identical.
* the fixed-point iteration, six passes over the state per iteration in SUNDIALS
  (SUNNonlinSolSolve_FixedPoint calling CVODE's cvNlsFPFunction: copy, sum, right-hand
  side, linear sum, scale, copy, difference), runs in two around the right-hand side,
  with CVODE's own convergence test (:func:`_fp_solve`; the solver's fields found
  through its public functions, :func:`_fp_layout`, CVODE's h and right-hand-side count
  through its own, :func:`_cvode_fp_offsets`; :func:`fused_fixed_point_ok`):
  bit-identical.

On 200 grains these took a run from 0.53 s to 0.40 s; on 2000 the first 5 ms of the
collision from 3.6 s to 2.0 s (README, "Performance").

The state layout, contact law and modes are those of :mod:`hertzode.model`; the
parameters (masses, stiffnesses, modes, initial velocities, gravity) live in one float64
array that CVODE hands to the right-hand side as ``user_data``, so a mode switch is a
write into that array.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import math
import os

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ...model.contact import hertz_force
from ...model.system import contact_rates, overlaps_and_speeds, rhs
from ..events import FORCE_MAXIMUM, MAX_NEWTON_ITERATIONS, hermite_root, newton_update, scan_step
from .nordsieck import Q_FUSED, predict

__all__ = ["DirectCVODE", "available", "pack_params"]

CV_ADAMS, CV_BDF = 1, 2
CV_NORMAL, CV_ONE_STEP = 1, 2

_real = ctypes.c_double
_index = ctypes.c_int  # scikit-sundae's SUNDIALS is built with 32-bit sunindextype ("int")
_ptr = ctypes.c_void_p
_realp = ctypes.POINTER(_real)
_ptrp = ctypes.POINTER(_ptr)


#: SUNErrHandlerFn (SUNDIALS 7): (line, func, file, msg, err_code, user_data, sunctx)
_ERR_HANDLER = ctypes.CFUNCTYPE(
    None,
    ctypes.c_int,
    ctypes.c_char_p,
    ctypes.c_char_p,
    ctypes.c_char_p,
    ctypes.c_int,
    ctypes.c_void_p,
    ctypes.c_void_p,
)


def _error_recorder(errors: list[str]):
    """A SUNDIALS error handler that appends ``"function: message"`` to ``errors``
    (the last ten kept) instead of printing ``[ERROR][rank 0][file:line]...`` on stderr:
    the caller names the message in the exception it raises."""

    def record(line, func, file, msg, code, data, ctx):
        name = (func or b"?").decode("utf-8", "replace")
        text = (msg or b"").decode("utf-8", "replace").strip()
        errors.append(f"{name}: {text}")
        del errors[:-10]

    return _ERR_HANDLER(record)


def _libs():
    import sksundae

    folder = os.path.join(os.path.dirname(os.path.dirname(sksundae.__file__)), "scikit_sundae.libs")

    def load(stem: str) -> ctypes.CDLL:
        found = sorted(glob.glob(os.path.join(folder, f"libsundials_{stem}-*.so*")))
        if not found:
            raise OSError(f"libsundials_{stem} not found in {folder}")
        return ctypes.CDLL(found[0], mode=ctypes.RTLD_GLOBAL)

    return {k: load(k) for k in ("core", "nvecserial", "sunmatrixband", "sunlinsolband", "cvode")}


_LIB = None


def _lib():
    global _LIB
    if _LIB is None:
        L = _libs()
        sig = {
            ("core", "SUNContext_Create"): (ctypes.c_int, [ctypes.c_int, ctypes.POINTER(_ptr)]),
            ("core", "SUNContext_Free"): (ctypes.c_int, [ctypes.POINTER(_ptr)]),
            ("core", "SUNContext_ClearErrHandlers"): (ctypes.c_int, [_ptr]),
            ("core", "SUNContext_PushErrHandler"): (ctypes.c_int, [_ptr, _ERR_HANDLER, _ptr]),
            ("nvecserial", "N_VNew_Serial"): (_ptr, [_index, _ptr]),
            ("nvecserial", "N_VDestroy_Serial"): (None, [_ptr]),
            ("nvecserial", "N_VGetArrayPointer_Serial"): (ctypes.POINTER(_real), [_ptr]),
            ("sunmatrixband", "SUNBandMatrix"): (_ptr, [_index, _index, _index, _ptr]),
            ("sunmatrixband", "SUNMatDestroy_Band"): (None, [_ptr]),
            ("sunlinsolband", "SUNLinSol_Band"): (_ptr, [_ptr, _ptr, _ptr]),
            ("sunlinsolband", "SUNLinSolFree_Band"): (ctypes.c_int, [_ptr]),
            ("cvode", "CVodeCreate"): (_ptr, [ctypes.c_int, _ptr]),
            ("cvode", "CVodeInit"): (ctypes.c_int, [_ptr, _ptr, _real, _ptr]),
            ("cvode", "CVodeReInit"): (ctypes.c_int, [_ptr, _real, _ptr]),
            ("cvode", "CVodeSVtolerances"): (ctypes.c_int, [_ptr, _real, _ptr]),
            ("cvode", "CVodeWFtolerances"): (ctypes.c_int, [_ptr, _ptr]),
            ("nvecserial", "N_VEnableScaleAddMulti_Serial"): (ctypes.c_int, [_ptr, ctypes.c_int]),
            ("cvode", "CVodeSetUserData"): (ctypes.c_int, [_ptr, _ptr]),
            ("cvode", "CVodeSetLinearSolver"): (ctypes.c_int, [_ptr, _ptr, _ptr]),
            ("cvode", "CVodeSetMaxNumSteps"): (ctypes.c_int, [_ptr, ctypes.c_long]),
            ("cvode", "CVodeSetMaxOrd"): (ctypes.c_int, [_ptr, ctypes.c_int]),
            ("cvode", "CVodeSetMaxNonlinIters"): (ctypes.c_int, [_ptr, ctypes.c_int]),
            ("cvode", "CVodeGetNumNonlinSolvConvFails"): (
                ctypes.c_int,
                [_ptr, ctypes.POINTER(ctypes.c_long)],
            ),
            ("core", "N_VClone"): (_ptr, [_ptr]),
            ("core", "N_VDestroy"): (None, [_ptr]),
            ("cvode", "SUNNonlinSol_FixedPoint"): (_ptr, [_ptr, ctypes.c_int, _ptr]),
            ("cvode", "SUNNonlinSolFree"): (ctypes.c_int, [_ptr]),
            ("cvode", "CVodeSetNonlinearSolver"): (ctypes.c_int, [_ptr, _ptr]),
            ("cvode", "CVode"): (
                ctypes.c_int,
                [_ptr, _real, _ptr, ctypes.POINTER(_real), ctypes.c_int],
            ),
            ("cvode", "CVodeGetDky"): (ctypes.c_int, [_ptr, _real, ctypes.c_int, _ptr]),
            # (mem, tcur, ypred = zn[0], yn, fn, gamma, rl1, zn1, user_data)
            ("cvode", "CVodeGetNonlinearSystemData"): (
                ctypes.c_int,
                [_ptr, _realp, _ptrp, _ptrp, _ptrp, _realp, _realp, _ptrp, _ptrp],
            ),
            ("cvode", "CVodeGetNumSteps"): (ctypes.c_int, [_ptr, ctypes.POINTER(ctypes.c_long)]),
            ("cvode", "CVodeGetNumNonlinSolvIters"): (
                ctypes.c_int,
                [_ptr, ctypes.POINTER(ctypes.c_long)],
            ),
            ("cvode", "CVodeGetLastStep"): (ctypes.c_int, [_ptr, _realp]),
            ("cvode", "CVodeGetLastOrder"): (ctypes.c_int, [_ptr, ctypes.POINTER(ctypes.c_int)]),
            ("cvode", "CVodeGetNumRhsEvals"): (
                ctypes.c_int,
                [_ptr, ctypes.POINTER(ctypes.c_long)],
            ),
            ("cvode", "CVodeGetNumLinRhsEvals"): (
                ctypes.c_int,
                [_ptr, ctypes.POINTER(ctypes.c_long)],
            ),
            ("cvode", "CVodeFree"): (None, [ctypes.POINTER(_ptr)]),
        }
        funcs = {}
        for (lib, name), (res, args) in sig.items():
            fn = getattr(L[lib], name)
            fn.restype = res
            fn.argtypes = args
            funcs[name] = fn
        funcs["_libs"] = L
        _LIB = funcs
    return _LIB


@intrinsic
def as_voidptr(typingctx, addr):
    """Reinterpret an integer address as a void pointer (inside numba code)."""
    sig = types.voidptr(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.voidptr))

    return sig, codegen


@numba.njit(cache=True, inline="always")
def _nvector_data(nv):
    """Data pointer of a serial N_Vector: nv->content->data (SUNDIALS 7 layout).

    ``struct _generic_N_Vector {void *content; ...}`` and
    ``struct _N_VectorContent_Serial {sunindextype length; sunbooleantype own_data;
    sunrealtype *data;}`` with 32-bit ``sunindextype`` and ``int`` booleans: ``data`` is
    at byte offset 8.  :func:`available` checks this layout against
    ``N_VGetArrayPointer_Serial`` before the backend is used.
    """
    content = numba.carray(nv, 1, dtype=np.uint64)[0]
    data = numba.carray(as_voidptr(content), 2, dtype=np.uint64)[1]
    return as_voidptr(data)


@numba.cfunc(types.double(types.voidptr, types.voidptr), cache=True)
def _wrms_norm_c(x_nv, w_nv):
    """sqrt(sum((x w)^2) / N) of two serial N_Vectors, as N_VWrmsNorm_Serial, but
    summed in eight interleaved partial sums instead of one running sum.

    The one running sum is a chain of dependent additions (latency-bound); eight
    chains run about four times faster.  The value differs from SUNDIALS' in the last
    bits only (another summation order); it steers CVODE's step size and its tests.
    """
    n = numba.carray(as_voidptr(numba.carray(x_nv, 1, dtype=np.uint64)[0]), 1, dtype=np.int32)[0]
    x = numba.carray(_nvector_data(x_nv), n, dtype=np.float64)
    w = numba.carray(_nvector_data(w_nv), n, dtype=np.float64)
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


#: parameter words the right-hand side reads, before the tolerances (:func:`pack_params`)
def _rhs_words(n: int) -> int:
    return 2 + 4 * n


@numba.cfunc(
    types.intc(types.voidptr, types.voidptr, types.voidptr), cache=True, error_model="numpy"
)
def _ewt_c(y_nv, w_nv, user):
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
    y = numba.carray(_nvector_data(y_nv), m, dtype=np.float64)
    w = numba.carray(_nvector_data(w_nv), m, dtype=np.float64)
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


def _library_path(stem: str) -> str:
    import sksundae

    folder = os.path.join(os.path.dirname(os.path.dirname(sksundae.__file__)), "scikit_sundae.libs")
    return sorted(glob.glob(os.path.join(folder, f"libsundials_{stem}-*.so*")))[0]


def _load_symbols() -> None:
    import llvmlite.binding as llvm

    _lib()  # dependencies first, RTLD_GLOBAL
    llvm.load_library_permanently(_library_path("nvecserial"))
    llvm.load_library_permanently(_library_path("cvode"))


try:
    _load_symbols()
    _HAVE_SYMBOLS = True
except (OSError, IndexError, RuntimeError):  # pragma: no cover - the backend is optional
    _HAVE_SYMBOLS = False


#: CVODE allocates zn[0..12] for Adams
_ZN_VECTORS = 13
#: where a Nordsieck vector's private operations table keeps the address of the state
#: of the fused prediction, bytes (beyond any SUNDIALS operations table)
_ZN_STATE_AT = 4096
#: the state: [length, calls left to skip, 13, zn N_Vectors (13), their data (13), then
#: the named words below]
_ZN_PAD = 3 + 2 * _ZN_VECTORS  #: data of a vector of -0.0
_ZN_PASS = _ZN_PAD + 1  #: 1 while CVODE's own passes run (orders above Q_FUSED)
_ZN_COUNT = _ZN_PAD + 2  #: predictions seen
_ZN_FUSED = _ZN_PAD + 3  #: predictions fused
_ZN_SLOTS = _ZN_PAD + 4  #: 3 slots of the operations table: nvlinearsum, nvclone, nvcloneempty
_ZN_ORIGINAL = _ZN_SLOTS + 3  #: SUNDIALS' functions for those 3 slots
_ZN_STATE_WORDS = _ZN_ORIGINAL + 3
if Q_FUSED != 8:  # pragma: no cover - _fused_predict below hands over 9 rows
    raise ImportError(f"_fused_predict expects Q_FUSED = 8, got {Q_FUSED}")


@intrinsic
def _address(typingctx, ptr):
    """The integer address of a void pointer (inside numba code)."""
    sig = types.uint64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], context.get_value_type(types.uint64))

    return sig, codegen


@numba.cfunc(types.void(types.double, types.voidptr, types.voidptr), cache=True)
def _scale_c(c, x_nv, z_nv):
    """N_VScale of two serial N_Vectors: ``z = c x``, as N_VScale_Serial, case by case
    (z is x: ``x *= c``; c = 1: a copy; c = -1: ``z = -x``; else ``z = c x``):
    bit-identical.

    CVODE's fixed-point iteration copies with it twice per iteration, and scales by
    rl1 and tq[2]; compiled here for this machine's vector instructions (the wheel's
    SUNDIALS is built for any x86-64).
    """
    n = numba.carray(as_voidptr(numba.carray(x_nv, 1, dtype=np.uint64)[0]), 1, dtype=np.int32)[0]
    x = numba.carray(_nvector_data(x_nv), n, dtype=np.float64)
    if _address(z_nv) == _address(x_nv):
        for i in range(n):
            x[i] *= c
        return
    z = numba.carray(_nvector_data(z_nv), n, dtype=np.float64)
    if c == 1.0:
        for i in range(n):
            z[i] = x[i]
    elif c == -1.0:
        for i in range(n):
            z[i] = -x[i]
    else:
        for i in range(n):
            z[i] = c * x[i]


_NVLinearSumSerial = types.ExternalFunction(
    "N_VLinearSum_Serial",
    types.void(types.double, types.voidptr, types.double, types.voidptr, types.voidptr),
)
_NVCloneSerial = types.ExternalFunction("N_VClone_Serial", types.voidptr(types.voidptr))
_NVCloneEmptySerial = types.ExternalFunction("N_VCloneEmpty_Serial", types.voidptr(types.voidptr))


@numba.njit(cache=True, inline="always")
def _zn_state(nv):
    """The state of the fused prediction, through Nordsieck vector ``nv``'s own table."""
    ops = numba.carray(nv, 2, dtype=np.uint64)[1]
    at = numba.carray(as_voidptr(ops + np.uint64(_ZN_STATE_AT)), 1, dtype=np.uint64)[0]
    return numba.carray(as_voidptr(at), _ZN_STATE_WORDS, dtype=np.uint64)


@numba.njit(cache=True)
def _plain_clone(w, v):
    """Give the clone ``v`` of Nordsieck vector ``w`` SUNDIALS' own operations back: it
    copied w's patched slots but has no state behind them."""
    if _address(v) == 0:
        return v
    st = _zn_state(w)
    ops = numba.carray(v, 2, dtype=np.uint64)[1]
    top = int(max(st[_ZN_SLOTS], max(st[_ZN_SLOTS + 1], st[_ZN_SLOTS + 2]))) + 1
    slots = numba.carray(as_voidptr(ops), top, dtype=np.uint64)
    for k in range(3):
        slots[st[_ZN_SLOTS + k]] = st[_ZN_ORIGINAL + k]
    return v


def _zn_clone(w):
    """N_VClone for the Nordsieck vectors (no SUNDIALS 7 code path clones them)."""
    return _plain_clone(w, _NVCloneSerial(w))


def _zn_clone_empty(w):
    """N_VCloneEmpty for the Nordsieck vectors."""
    return _plain_clone(w, _NVCloneEmptySerial(w))


@numba.njit(cache=True)
def _fused_predict(st, q):
    """The fused prediction of order q (<= Q_FUSED) on the vectors of state ``st``."""
    n = int(st[0])
    d = st[3 + _ZN_VECTORS : 3 + 2 * _ZN_VECTORS]
    pad = st[_ZN_PAD]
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


def _zn_linear_sum(a, x, b, y, z):
    """N_VLinearSum for the Nordsieck vectors: z = a x + b y, with CVODE's prediction
    done in one pass.

    CVODE predicts with ``for k in 1..q: for j in q..k: N_VLinearSum(1, zn[j-1], 1,
    zn[j], zn[j-1])``.  For q <= Q_FUSED (8) the first of these calls (j = q) does all
    of them at once (:func:`hertzode.integrate.cvode.nordsieck.predict`: the same additions per
    component, in the same order) and the q (q + 1) / 2 - 1 calls that follow are
    skipped; above it they all go to SUNDIALS, as does every other call.  The state
    (see :data:`_ZN_STATE_WORDS`) is found through z's operations table
    (:meth:`DirectCVODE._fuse_prediction`).
    """
    if a == 1.0 and b == 1.0:
        xa = _address(x)
        if xa == _address(z):
            st = _zn_state(z)
            ya = _address(y)
            for j in range(1, int(st[2])):
                if st[3 + j] == ya:
                    if st[2 + j] == xa:  # (x, y) = (zn[j-1], zn[j])
                        if st[1] > 0:  # inside a prediction
                            st[1] -= np.uint64(1)
                            if st[_ZN_PASS] == 0:
                                return  # done by the fused prediction
                        else:  # the first call of a prediction: j = q
                            st[1] = np.uint64(j * (j + 1) // 2 - 1)
                            st[_ZN_COUNT] += np.uint64(1)
                            if j <= Q_FUSED:
                                st[_ZN_PASS] = 0
                                st[_ZN_FUSED] += np.uint64(1)
                                _fused_predict(st, j)
                                return
                            st[_ZN_PASS] = 1  # CVODE's own passes above Q_FUSED
                    break
    _NVLinearSumSerial(a, x, b, y, z)


# compiled only where SUNDIALS' symbols resolve (else LLVM aborts the process)
if _HAVE_SYMBOLS:
    _zn_linear_sum_c = numba.cfunc(
        types.void(types.double, types.voidptr, types.double, types.voidptr, types.voidptr),
        cache=True,
    )(_zn_linear_sum)
    _zn_clone_c = numba.cfunc(types.voidptr(types.voidptr), cache=True)(_zn_clone)
    _zn_clone_empty_c = numba.cfunc(types.voidptr(types.voidptr), cache=True)(_zn_clone_empty)
else:  # pragma: no cover
    _zn_linear_sum_c = _zn_clone_c = _zn_clone_empty_c = None


#: components per block of :func:`_scale_add_multi` (the block of x and of the q + 1
#: vectors stay in the L1 cache: 10 x 2 KiB at order 8)
_SAM_BLOCK = 256


def _scale_add_multi(nvec, a_p, x_nv, y_p, z_p):
    """N_VScaleAddMulti: ``Z[i] = a[i] x + Y[i]`` for i < nvec, by blocks of
    :data:`_SAM_BLOCK` components, each block of x read once for all the vectors.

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
    xa = _address(x_nv)
    fused = True
    for i in range(nvec):
        if ys[i] != zs[i] or ys[i] == xa:
            fused = False
    if not fused:
        for i in range(nvec):
            _NVLinearSumSerial(a[i], x_nv, 1.0, as_voidptr(ys[i]), as_voidptr(zs[i]))
        return 0
    n = numba.carray(as_voidptr(numba.carray(x_nv, 1, dtype=np.uint64)[0]), 1, dtype=np.int32)[0]
    x0 = _address(_nvector_data(x_nv))
    for lo in range(0, n, _SAM_BLOCK):
        size = min(n - lo, _SAM_BLOCK)
        at = np.uint64(8 * lo)
        # (views from 0: indices numba knows are >= 0, so the loop is vectorized)
        x = numba.carray(as_voidptr(x0 + at), size, dtype=np.float64)
        for i in range(nvec):
            y = numba.carray(
                as_voidptr(_address(_nvector_data(as_voidptr(ys[i]))) + at),
                size,
                dtype=np.float64,
            )
            ai = a[i]
            for j in range(size):
                y[j] += ai * x[j]
    return 0


if _HAVE_SYMBOLS:
    _scale_add_multi_c = numba.cfunc(
        types.intc(types.intc, types.voidptr, types.voidptr, types.voidptr, types.voidptr),
        cache=True,
    )(_scale_add_multi)
else:  # pragma: no cover
    _scale_add_multi_c = None


#: where the private operations table of a fixed-point solver keeps the address of the
#: state of the fused iteration, bytes (beyond any SUNDIALS operations table)
_FP_STATE_AT = 4096
#: the state of :func:`_fp_solve` (uint64 words; doubles stored bitwise)
_FP_N = 0  #: length of the state vector
_FP_CURITER, _FP_MAXITERS, _FP_NITERS, _FP_NCONVFAILS = 1, 2, 3, 4  #: field addresses
_FP_CTEST, _FP_CTEST_DATA = 5, 6  #: addresses of the fields CTest and ctest_data
_FP_H, _FP_NFE = 7, 8  #: byte offsets of cv_h and cv_nfe in CVODE's memory block
_FP_RHS = 9  #: address of the right-hand side (CVODE's nls_f: the one given to CVodeInit)
_FP_GY, _FP_DELTA = 10, 11  #: the N_Vectors f(t, y) and the change of the correction
_FP_ORIGINAL = 12  #: SUNNonlinSolSolve_FixedPoint (taken if a guard fails)
_FP_FUSED, _FP_FALLBACK = 13, 14  #: solves done here, solves handed to SUNDIALS
_FP_SYS = 15  #: 8 words: CVodeGetNonlinearSystemData's outputs, tcur .. user_data
_FP_WORDS = _FP_SYS + 8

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
def _call_solve(typingctx, fn, nls, y0, ycor, w, tol, call_setup, mem):
    """Call the SUNNonlinearSolver solve operation at address ``fn``."""
    return types.intc(types.uint64, *_SOLVE_ARGS), _call_codegen(types.intc, _SOLVE_ARGS)


_CVodeGetNonlinearSystemData = types.ExternalFunction(
    "CVodeGetNonlinearSystemData", types.intc(_vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp)
)


@numba.njit(cache=True, inline="always")
def _word_ptr(address):
    return as_voidptr(np.uint64(address))


@numba.njit(cache=True)
def _fp_solve(at, nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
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
    of the expected length, SUNDIALS' solve runs instead.  State: :data:`_FP_WORDS` at
    address ``at``.
    """
    st = numba.carray(_word_ptr(at), _FP_WORDS, dtype=np.uint64)
    sf = numba.carray(_word_ptr(at), _FP_WORDS, dtype=np.float64)
    out = at + np.uint64(8 * _FP_SYS)
    _CVodeGetNonlinearSystemData(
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
    cv = _address(mem)
    h = numba.carray(_word_ptr(cv + st[_FP_H]), 1, dtype=np.float64)[0]
    n = int(st[_FP_N])
    length = numba.carray(_word_ptr(numba.carray(ycor_nv, 1, dtype=np.uint64)[0]), 1, np.int32)[0]
    if h * rl1 != gamma or length != n:
        st[_FP_FALLBACK] += np.uint64(1)
        return _call_solve(st[_FP_ORIGINAL], nls, y0, ycor_nv, w_nv, tol, call_setup, mem)
    st[_FP_FUSED] += np.uint64(1)
    y_nv = _word_ptr(st[_FP_SYS + 2])
    gy_nv = _word_ptr(st[_FP_GY])
    delta_nv = _word_ptr(st[_FP_DELTA])
    ycor = numba.carray(_nvector_data(ycor_nv), n, dtype=np.float64)
    zn0 = numba.carray(_nvector_data(_word_ptr(st[_FP_SYS + 1])), n, dtype=np.float64)
    y = numba.carray(_nvector_data(y_nv), n, dtype=np.float64)
    zn1 = numba.carray(_nvector_data(_word_ptr(st[_FP_SYS + 6])), n, dtype=np.float64)
    f = numba.carray(_nvector_data(gy_nv), n, dtype=np.float64)
    delta = numba.carray(_nvector_data(delta_nv), n, dtype=np.float64)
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


def _fp_solve_ops1(nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
    """:func:`_fp_solve` for a ``struct _generic_SUNNonlinearSolver {void *content;
    SUNNonlinearSolver_Ops ops; ...}`` (the state found through ops)."""
    ops = numba.carray(nls, 2, dtype=np.uint64)[1]
    at = numba.carray(_word_ptr(ops + np.uint64(_FP_STATE_AT)), 1, dtype=np.uint64)[0]
    return _fp_solve(at, nls, y0, ycor_nv, w_nv, tol, call_setup, mem)


def _fp_solve_ops2(nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
    """:func:`_fp_solve` for ``{void *content; void *python; SUNNonlinearSolver_Ops ops;
    ...}`` (the layout of the SUNDIALS scikit-sundae ships)."""
    ops = numba.carray(nls, 3, dtype=np.uint64)[2]
    at = numba.carray(_word_ptr(ops + np.uint64(_FP_STATE_AT)), 1, dtype=np.uint64)[0]
    return _fp_solve(at, nls, y0, ycor_nv, w_nv, tol, call_setup, mem)


_FP_SOLVE_SIG = types.intc(_vp, _vp, _vp, _vp, types.double, types.intc, _vp)
if _HAVE_SYMBOLS:
    #: the solve operation by the index of ``ops`` in the solver's struct
    _FP_SOLVE_C = {
        1: numba.cfunc(_FP_SOLVE_SIG, cache=True)(_fp_solve_ops1),
        2: numba.cfunc(_FP_SOLVE_SIG, cache=True)(_fp_solve_ops2),
    }
else:  # pragma: no cover
    _FP_SOLVE_C = {}


@numba.cfunc(types.intc(types.double, types.voidptr, types.voidptr, types.voidptr), cache=True)
def _rhs_c(t, y_nv, yp_nv, user):
    n = int(numba.carray(user, 1, dtype=np.float64)[0])
    p = numba.carray(user, 2 + 4 * n, dtype=np.float64)
    y = numba.carray(_nvector_data(y_nv), 2 * n + 1, dtype=np.float64)
    yp = numba.carray(_nvector_data(yp_nv), 2 * n + 1, dtype=np.float64)
    rhs(
        t,
        y,
        yp,
        p[1 : 1 + n],
        p[1 + n : 1 + 2 * n],
        p[1 + 2 * n : 1 + 3 * n],
        p[1 + 3 * n : 1 + 4 * n],
        p[1 + 4 * n],
    )
    return 0


def _layout_ok() -> bool:
    lib = _lib()
    ctx = _ptr()
    if lib["SUNContext_Create"](0, ctypes.byref(ctx)) != 0:
        return False
    try:
        nv = lib["N_VNew_Serial"](7, ctx)
        try:
            want = ctypes.cast(lib["N_VGetArrayPointer_Serial"](nv), ctypes.c_void_p).value
            content = ctypes.cast(nv, ctypes.POINTER(ctypes.c_uint64))[0]
            got = ctypes.cast(content, ctypes.POINTER(ctypes.c_uint64))[1]
            length = ctypes.cast(content, ctypes.POINTER(ctypes.c_int))[0]
            return want == got and length == 7
        finally:
            lib["N_VDestroy_Serial"](nv)
    finally:
        lib["SUNContext_Free"](ctypes.byref(ctx))


@functools.cache
def _libc() -> ctypes.CDLL:
    libc = ctypes.CDLL(None)
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.restype, libc.free.argtypes = None, [ctypes.c_void_p]
    libc.malloc_usable_size.restype = ctypes.c_size_t
    libc.malloc_usable_size.argtypes = [ctypes.c_void_p]
    return libc


@functools.cache
def fused_prediction_ok() -> bool:
    """True if CVODE with the fused prediction takes bit for bit the steps it takes
    without it, here.

    Checked once per process on a three-grain collision, 300 steps in each of three
    settings: fixed point (orders 1 to 12, so CVODE's own passes above
    :data:`~hertzode.integrate.cvode.nordsieck.Q_FUSED` too, with error-test failures and order
    changes), fixed point limited to one iteration (convergence failures: CVODE's
    restore, rescale and predict-again path) and Newton.  Every state is compared, the
    fusion must have run, the convergence failures must have happened, and a clone of a
    Nordsieck vector must get SUNDIALS' own operations back.  Otherwise CVODE predicts
    as it always does (the numbers are the same; only slower).
    """
    if not available():
        return False
    settings = (
        {"nonlinear_solver": "fixedpoint"},
        {"nonlinear_solver": "fixedpoint", "max_iterations": 1},
        {"nonlinear_solver": "newton"},
    )
    try:
        for setting in settings:
            runs = [_probe_run(fused, **setting) for fused in (False, True)]
            if not np.array_equal(runs[0][0].view(np.uint64), runs[1][0].view(np.uint64)):
                return False
            fused_count, failures, clone_ok = runs[1][1:]
            if fused_count == 0 or not clone_ok:
                return False
            if setting.get("max_iterations") == 1 and failures == 0:
                return False
    except (RuntimeError, OSError, AttributeError, ValueError):
        return False
    return True


#: the probe settings of the checks against SUNDIALS: fixed point (orders 1 to 12, with
#: error-test failures and order changes), fixed point limited to one iteration
#: (convergence failures: CVODE's restore, rescale and predict-again path), Newton
_PROBE_SETTINGS = (
    {"nonlinear_solver": "fixedpoint"},
    {"nonlinear_solver": "fixedpoint", "max_iterations": 1},
    {"nonlinear_solver": "newton"},
)


def _probe_same_steps(option: str, taken, counters: bool = False) -> bool:
    """True if the probe (:func:`_probe_cvode`, 300 steps) with ``option=True`` takes
    bit for bit the steps (times and states) it takes with ``option=False``, in each
    of :data:`_PROBE_SETTINGS`, and ``taken(cv)`` holds for the solver with it; with
    ``counters``, CVODE's counts of steps, right-hand sides, nonlinear iterations and
    convergence failures must be the same too."""
    for setting in _PROBE_SETTINGS:
        runs = []
        for on in (False, True):
            cv = _probe_cvode(nonlinear_solver=setting["nonlinear_solver"], **{option: on})
            try:
                if "max_iterations" in setting:
                    cv.lib["CVodeSetMaxNonlinIters"](cv.mem, setting["max_iterations"])
                run = [np.concatenate([[t], cv.y_view]) for t in _probe_steps(cv)]
                if counters:
                    run.append(np.resize(np.array(cv.counters(), dtype=np.float64), len(run[0])))
                runs.append(np.array(run))
                if on and not taken(cv):
                    return False
            finally:
                cv.close()
        if not np.array_equal(runs[0].view(np.uint64), runs[1].view(np.uint64)):
            return False
    return True


@functools.cache
def fast_error_weights_ok() -> bool:
    """True if CVODE with its error weights from :func:`_ewt_c` takes bit for bit the
    steps it takes with cvEwtSetSV's, here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (three
    grains, 300 steps with fixed point, fixed point limited to one iteration, and
    Newton), every state compared; and with an absolute tolerance of 0 on a component
    that starts at 0 both must refuse the first step with the same flag (cvEwtSetSV's
    test of a weight that cannot be inverted).  Otherwise CVODE computes its weights
    as it ships (the numbers are the same; only slower).
    """
    if not available():
        return False
    try:
        if not _probe_same_steps("fast_error_weights", lambda cv: cv.fast_ewt):
            return False
        flags = []
        for on in (False, True):
            atol = np.full(7, 1e-16)
            atol[1] = 0.0
            cv = _probe_cvode(fast_error_weights=on, atol=atol)
            try:
                tret = _real()
                flags.append(cv.lib["CVode"](cv.mem, 1.0, cv.y, ctypes.byref(tret), CV_ONE_STEP))
                if on and not cv.fast_ewt:
                    return False
            finally:
                cv.close()
        return flags[0] == flags[1] < 0
    except (RuntimeError, OSError, AttributeError, ValueError):
        return False


@functools.cache
def fast_scale_ok() -> bool:
    """True if CVODE with :func:`_scale_c` as N_VScale takes bit for bit the steps it
    takes with N_VScale_Serial, here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (fixed point,
    fixed point limited to one iteration, Newton), every state compared; CVODE's
    Nordsieck vectors must have inherited the operation.  Otherwise CVODE scales with
    SUNDIALS' own (the numbers are the same; only slower).
    """
    if not available():
        return False

    def inherited(cv):
        zn0 = cv._nordsieck_heads()[0]
        return cv.fast_scale and _op_slot(zn0, _scale_c.address) is not None

    try:
        return _probe_same_steps("fast_scale", inherited)
    except (RuntimeError, OSError, AttributeError, ValueError):
        return False


@functools.cache
def fused_scale_add_ok() -> bool:
    """True if CVODE with :func:`_scale_add_multi` as N_VScaleAddMulti takes bit for bit
    the steps it takes with SUNDIALS' fallback (q + 1 N_VLinearSum), here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (orders 1 to
    12; fixed point, fixed point limited to one iteration, Newton), every state
    compared; CVODE's Nordsieck vectors must have inherited the operation.  Otherwise
    CVODE corrects as it ships (the numbers are the same; only slower).
    """
    if not available() or _scale_add_multi_c is None:
        return False

    def inherited(cv):
        zn0 = cv._nordsieck_heads()[0]
        return cv.fused_scale_add and _op_slot(zn0, _scale_add_multi_c.address) is not None

    try:
        return _probe_same_steps("fused_scale_add", inherited)
    except (RuntimeError, OSError, AttributeError, ValueError):
        return False


def _fp_functions():
    """The fixed-point solver's own set and get functions (exported by the CVODE
    library), or None if one is missing."""
    cv = _lib()["_libs"]["cvode"]
    sig = {
        "SUNNonlinSolSetMaxIters_FixedPoint": [_ptr, ctypes.c_int],
        "SUNNonlinSolSetConvTestFn_FixedPoint": [_ptr, _ptr, _ptr],
        "SUNNonlinSolGetCurIter_FixedPoint": [_ptr, ctypes.POINTER(ctypes.c_int)],
        "SUNNonlinSolGetNumIters_FixedPoint": [_ptr, ctypes.POINTER(ctypes.c_long)],
        "SUNNonlinSolGetNumConvFails_FixedPoint": [_ptr, ctypes.POINTER(ctypes.c_long)],
    }
    try:
        funcs = {name: getattr(cv, name) for name in sig}
        funcs["solve"] = ctypes.cast(cv.SUNNonlinSolSolve_FixedPoint, ctypes.c_void_p).value
    except AttributeError:
        return None
    for name, args in sig.items():
        funcs[name].restype, funcs[name].argtypes = ctypes.c_int, args
    return funcs


def _sentinel_hits(block: int, words: int, ctype, read) -> list[int]:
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


@functools.cache
def _fp_layout() -> dict | None:
    """Byte offsets of the fields of SUNDIALS' fixed-point solver content that
    :func:`_fp_solve` uses, and the slot of its solve operation; None if one is not found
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
    lib = _lib()
    ctx = _ptr()
    if lib["SUNContext_Create"](0, ctypes.byref(ctx)) != 0:
        return None
    nv = nls = None
    try:
        nv = lib["N_VNew_Serial"](5, ctx)
        nls = lib["SUNNonlinSol_FixedPoint"](nv, 0, ctx)
        if not nv or not nls:
            return None
        head = ctypes.cast(nls, ctypes.POINTER(ctypes.c_uint64))
        content = int(head[0])
        size = _libc().malloc_usable_size(content)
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
        found["curiter"] = _sentinel_hits(content, size // 4, ctypes.c_int32, cur)
        its = getter("SUNNonlinSolGetNumIters_FixedPoint", out_l)
        found["niters"] = _sentinel_hits(content, size // 8, ctypes.c_int64, its)
        fails = getter("SUNNonlinSolGetNumConvFails_FixedPoint", out_l)
        found["nconvfails"] = _sentinel_hits(content, size // 8, ctypes.c_int64, fails)
        found["ops_word"], found["solve_slot"] = [], []
        for word in (1, 2, 3):  # after content: ops (and, in SUNDIALS 7.9, a python field)
            ops = int(head[word])
            if ops in (0, ctx.value):
                continue
            table = ctypes.cast(ops, ctypes.POINTER(ctypes.c_uint64))
            slots = min(_OPS_SEARCH_WORDS, _libc().malloc_usable_size(ops) // 8)
            hits = [k for k in range(slots) if table[k] == funcs["solve"]]
            if hits:
                found["ops_word"].append(word)
                found["solve_slot"] += hits
        if any(len(v) != 1 for v in found.values()) or found["ops_word"][0] not in _FP_SOLVE_C:
            return None
        layout = {key: v[0] for key, v in found.items()}
        layout["solve"] = funcs["solve"]
        return layout
    finally:
        if nls:
            lib["SUNNonlinSolFree"](nls)
        if nv:
            lib["N_VDestroy_Serial"](nv)
        lib["SUNContext_Free"](ctypes.byref(ctx))


@functools.cache
def _cvode_fp_offsets() -> tuple[int, int] | None:
    """Byte offsets of ``cv_h`` and ``cv_nfe`` in CVODE's memory block (which
    cvNlsFPFunction reads and counts), or None if either is not found exactly once.

    Found on the probe (:func:`_probe_cvode`): ``cv_nfe`` is the place
    CVodeGetNumRhsEvals reads (a sentinel written at each place in turn must come
    back); ``cv_h`` is, after each of 60 steps, a place holding the step just taken
    (after a step CVODE's h is the step used, ``hu``, CVodeGetLastStep), that is not
    ``hu`` itself (a sentinel there does not come back from CVodeGetLastStep) and that
    CVodeGetDky reads (doubling it changes the interpolant inside the step).
    """
    cv = _probe_cvode()
    try:
        lib = cv.lib
        mem = cv.mem.value
        words = _libc().malloc_usable_size(mem) // 8
        out_l, out_d = ctypes.c_long(), _real()

        def nfe():
            lib["CVodeGetNumRhsEvals"](cv.mem, ctypes.byref(out_l))
            return out_l.value

        nfe_at = _sentinel_hits(mem, words, ctypes.c_int64, nfe)
        values = (ctypes.c_double * words).from_address(mem)
        candidates = None
        tn = 0.0
        for t in _probe_steps(cv, 60):
            tn = t
            lib["CVodeGetLastStep"](cv.mem, ctypes.byref(out_d))
            here = {k for k in range(words) if values[k] == out_d.value}
            candidates = here if candidates is None else candidates & here
        hu = out_d.value
        h_at = []
        for k in sorted(candidates or ()):
            old = values[k]
            values[k] = 0.75
            lib["CVodeGetLastStep"](cv.mem, ctypes.byref(out_d))
            values[k] = old
            if out_d.value == 0.75:
                continue  # hu
            t = tn - 0.5 * hu
            lib["CVodeGetDky"](cv.mem, t, 0, cv.dky)
            base = cv.dky_view.copy()
            values[k] = 2.0 * old
            try:
                lib["CVodeGetDky"](cv.mem, t, 0, cv.dky)
            finally:
                values[k] = old
            if not np.array_equal(base, cv.dky_view):
                h_at.append(8 * k)
        if len(nfe_at) != 1 or len(h_at) != 1:
            return None
        return h_at[0], nfe_at[0]
    finally:
        cv.close()


@functools.cache
def fused_fixed_point_ok() -> bool:
    """True if CVODE with :func:`_fp_solve` as its fixed-point solve takes bit for bit
    the steps it takes with SUNNonlinSolSolve_FixedPoint, here.

    Checked once per process on the probe of :func:`fused_prediction_ok` (fixed point,
    fixed point limited to one iteration: convergence failures; Newton, where there is
    nothing to replace), every state compared and CVODE's counters of steps,
    right-hand sides, nonlinear iterations and convergence failures too; every solve
    must have run here (none handed back to SUNDIALS by a guard).  Otherwise CVODE
    iterates as it ships (the numbers are the same; only slower).
    """
    if not available() or not _FP_SOLVE_C:
        return False

    def taken(cv):
        if cv.NLS is None:
            return not cv.fused_fp
        st = cv.fp_state
        return cv.fused_fp and st[_FP_FUSED] > 0 and st[_FP_FALLBACK] == 0

    try:
        return _probe_same_steps("fused_fixed_point", taken, counters=True)
    except (RuntimeError, OSError, AttributeError, ValueError):
        return False


def _probe_steps(cv: DirectCVODE, count: int = 300):
    """Take ``count`` one-step CVode calls on a probe solver, yielding each new time."""
    tret = _real()
    for _ in range(count):
        if cv.lib["CVode"](cv.mem, 1.0, cv.y, ctypes.byref(tret), CV_ONE_STEP) < 0:
            raise RuntimeError("the probe failed")
        yield tret.value


def _probe_run(fused: bool, *, nonlinear_solver: str, max_iterations: int | None = None):
    """300 steps of :func:`_probe_cvode`: (states with times, fused predictions,
    convergence failures, whether a clone of zn[3] has SUNDIALS' linear sum)."""
    cv = _probe_cvode(fused_prediction=fused, nonlinear_solver=nonlinear_solver)
    try:
        lib = cv.lib
        if max_iterations is not None:
            lib["CVodeSetMaxNonlinIters"](cv.mem, max_iterations)
        states = [np.concatenate([[tn], cv.y_view]) for tn in _probe_steps(cv)]
        failures = ctypes.c_long()
        lib["CVodeGetNumNonlinSolvConvFails"](cv.mem, ctypes.byref(failures))
        clone_ok, fused_count = True, 0
        if fused:
            fused_count = int(cv.zn_state[_ZN_FUSED])
            zn3 = ctypes.cast(cv.mem.value + cv.zn_offset, ctypes.POINTER(ctypes.c_uint64))[3]
            clone = lib["N_VClone"](zn3)
            try:
                clone_ok = _op_slot(clone, _serial_op("N_VLinearSum_Serial")) == int(
                    cv.zn_state[_ZN_SLOTS]
                )
            finally:
                lib["N_VDestroy"](clone)
        return np.array(states), fused_count, failures.value, clone_ok
    finally:
        cv.close()


def pack_params(mass, stiffness, closed, velocity0, gravity: float) -> np.ndarray:
    """The parameter block CVODE hands to the compiled right-hand side as ``user_data``.

    Returns
    -------
    ndarray
        ``[n, mass (n), stiffness (n), closed (n), velocity0 (n), gravity, rtol,
        atol0, atol (2 n + 1)]``, float64.  The right-hand side reads the first
        ``4 n + 2`` words; the last ``2 n + 3`` (NaN here) are CVODE's tolerances
        (``atol0`` is 1 if some ``atol`` is 0), written by the :class:`DirectCVODE`
        that computes its error weights in one pass (:func:`_ewt_c`).
    """
    closed = np.asarray(closed, dtype=np.float64)
    n = len(mass)
    tolerances = np.full(2 * n + 3, np.nan)
    return np.concatenate([[n], mass, stiffness, closed, velocity0, [gravity], tolerances])


def _probe_cvode(nonlinear_solver: str = "fixedpoint", atol=1e-16, **options) -> DirectCVODE:
    """CVODE (Adams, order up to 12) on three grains hitting a wall."""
    n = 3
    params = pack_params(np.full(n, 4.1e-3), np.full(n, 8.0e9), np.ones(n), np.full(n, -0.1), 0.0)
    return DirectCVODE(
        params, 2 * n + 1, method="Adams", rtol=1e-12, atol=np.broadcast_to(atol, 2 * n + 1),
        t0=0.0, y0=np.zeros(2 * n + 1), nonlinear_solver=nonlinear_solver, max_order=12,
        **options,
    )  # fmt: skip


#: how many 8-byte words of CVODE's memory block :meth:`DirectCVODE._find_zn_offset`
#: searches for the Nordsieck array (it is within the first 20 in SUNDIALS 7)
_ZN_SEARCH_WORDS = 128


#: the operations table of an N_Vector is searched this far for an operation
_OPS_SEARCH_WORDS = 48


def _serial_op(name: str) -> int:
    """The address of SUNDIALS' serial vector operation ``name``."""
    return ctypes.cast(getattr(_lib()["_libs"]["nvecserial"], name), ctypes.c_void_p).value


def _op_slot(nv: int, address: int) -> int | None:
    """The index of the slot of N_Vector ``nv``'s operations table holding ``address``
    (``struct _generic_N_Vector {void *content; N_Vector_Ops ops; ...}``); the search
    stays inside the table's allocation.  None if it is not there."""
    ops = ctypes.cast(nv, ctypes.POINTER(ctypes.c_uint64))[1]
    slots = ctypes.cast(ops, ctypes.POINTER(ctypes.c_uint64))
    words = min(_OPS_SEARCH_WORDS, _libc().malloc_usable_size(ops) // 8)
    return next((k for k in range(words) if slots[k] == address), None)


def _override_op(nv: int, serial_name: str, address: int) -> bool:
    """Point the operation of N_Vector ``nv`` that is now SUNDIALS' ``serial_name`` at
    ``address``; vectors cloned from ``nv`` afterwards inherit it.  The slot is found
    by the address it holds, not by its position.  False if it is not there."""
    slot = _op_slot(nv, _serial_op(serial_name))
    if slot is None:
        return False
    ops = ctypes.cast(nv, ctypes.POINTER(ctypes.c_uint64))[1]
    ctypes.cast(ops, ctypes.POINTER(ctypes.c_uint64))[slot] = address
    return True


@functools.cache
def local_interp_ok() -> bool:
    """True if :func:`_interp_rows` reproduces CVodeGetDky bit for bit here.

    Checked once per process on a three-grain collision: 300 steps of CVODE (orders 1
    to 12), every component at five times inside each step.  If the Nordsieck array is
    not where it is expected, or the sums differ in a single bit, force maxima are
    located on CVodeGetDky instead (the numbers are the same; only slower).
    """
    if not available():
        return False
    try:
        cv = _probe_cvode()
    except (RuntimeError, OSError, AttributeError, ValueError):
        return False
    try:
        if cv.zn_offset < 0:
            return False
        mine = np.zeros(cv.n_state)
        t_prev = 0.0
        for tn in _probe_steps(cv):
            q = last_step(np.uint64(cv.mem.value), cv._hq)
            for frac in (0.0, 0.1, 0.5, 0.93, 1.0):
                t = t_prev + frac * (tn - t_prev)
                if cv.lib["CVodeGetDky"](cv.mem, t, 0, cv.dky) < 0:
                    return False
                _interp_rows(cv.mem.value, cv.zn_offset, t, tn, cv._hq[0], q, 0, cv.n_state, mine)
                if not np.array_equal(mine.view(np.uint64), cv.dky_view.view(np.uint64)):
                    return False
            t_prev = tn
        return True
    except RuntimeError:  # a probe step failed
        return False
    finally:
        cv.close()


@functools.cache
def available() -> bool:
    """True if scikit-sundae's SUNDIALS libraries load, with the expected vector layout,
    and CVode resolves for compiled code."""
    try:
        return _HAVE_SYMBOLS and _layout_ok()
    except (OSError, AttributeError):
        return False


class DirectCVODE:
    """CVODE (Adams or BDF; fixed-point iteration, or Newton with a banded
    difference-quotient Jacobian).

    Parameters
    ----------
    params : ndarray
        Packed parameters (:func:`pack_params`); kept by reference, so writing
        ``closed`` into it switches modes.
    n_state : int
        2 N + 1.
    method : {"Adams", "BDF"}
    rtol : float
    atol : ndarray, shape (n_state,)
    nonlinear_solver : {"newton", "fixedpoint"}
        Newton with the tridiagonal band solver, or functional iteration (SUNDIALS'
        ``SUNNonlinSol_FixedPoint`` without acceleration).
    max_order : int
        Largest order of the method.
    fused_prediction : bool
        Predict in one pass (Adams only; see :func:`fused_prediction_ok`).
    fast_norm : bool
        Sum the weighted RMS norm in eight partial sums (:func:`_wrms_norm_c`).
    fast_error_weights : bool
        Compute the error weights in one pass (:func:`_ewt_c`, see
        :func:`fast_error_weights_ok`); needs the tolerance words of
        :func:`pack_params`, which this solver then claims (another solver with other
        tolerances cannot share ``params``: it falls back on SUNDIALS' weights).
    fused_scale_add : bool
        Apply each step's correction to the Nordsieck array in one pass
        (:func:`_scale_add_multi`, see :func:`fused_scale_add_ok`).
    fast_scale : bool
        N_VScale compiled here (:func:`_scale_c`, see :func:`fast_scale_ok`).
    fused_fixed_point : bool
        The fixed-point iteration in two passes over the state per iteration
        (:func:`_fp_solve`, see :func:`fused_fixed_point_ok`); fixed point only.
    """

    #: Smallest capacity of the buffers of force maxima located in compiled code.
    MAXIMA_BUFFER = 4096

    def __init__(
        self,
        params,
        n_state,
        *,
        method,
        rtol,
        atol,
        t0,
        y0,
        nonlinear_solver="newton",
        max_order=12,
        fused_prediction=False,
        fast_norm=False,
        fast_error_weights=False,
        fused_scale_add=False,
        fast_scale=False,
        fused_fixed_point=False,
    ) -> None:
        lib = self.lib = _lib()
        self.params = params
        self.n_state = n_state
        self.mem = None
        #: the fixed-point solve is :func:`_fp_solve` (see :meth:`_fuse_fixed_point`)
        self.fused_fp = False
        #: its state (:data:`_FP_WORDS`), or None
        self.fp_state = None
        self._fp_vectors: list[int] = []  # its f and delta
        self.A = self.LS = self.NLS = self.y = self.dky = self.atol = None
        self.ctx = _ptr()
        if lib["SUNContext_Create"](0, ctypes.byref(self.ctx)) != 0:
            raise RuntimeError("SUNContext_Create failed")
        #: SUNDIALS' error messages, most recent last (:func:`_error_recorder`)
        self.errors: list[str] = []
        self._error_handler = _error_recorder(self.errors)  # kept alive with the context
        lib["SUNContext_ClearErrHandlers"](self.ctx)
        lib["SUNContext_PushErrHandler"](self.ctx, self._error_handler, None)
        self.y = lib["N_VNew_Serial"](n_state, self.ctx)
        #: the weighted RMS norm in eight partial sums is in use (see :func:`fast_norm_ok`)
        self.fast_norm = bool(
            fast_norm and _override_op(self.y, "N_VWrmsNorm_Serial", _wrms_norm_c.address)
        )
        #: N_VScaleAddMulti is :func:`_scale_add_multi` (set before CVodeInit, so that
        #: CVODE's vectors, clones of y, inherit it)
        self.fused_scale_add = bool(fused_scale_add and self._fuse_scale_add())
        #: N_VScale is :func:`_scale_c` (inherited by clones, as above)
        self.fast_scale = bool(
            fast_scale and _override_op(self.y, "N_VScale_Serial", _scale_c.address)
        )
        self.dky = lib["N_VNew_Serial"](n_state, self.ctx)
        self.atol = lib["N_VNew_Serial"](n_state, self.ctx)
        self.y_view = self._view(self.y)
        self.dky_view = self._view(self.dky)
        self._view(self.atol)[:] = atol
        self.y_view[:] = y0
        self.mem = _ptr(lib["CVodeCreate"](CV_ADAMS if method == "Adams" else CV_BDF, self.ctx))
        self._check(lib["CVodeInit"](self.mem, _rhs_c.address, t0, self.y), "CVodeInit")
        self._check(lib["CVodeSVtolerances"](self.mem, rtol, self.atol), "CVodeSVtolerances")
        #: the error weights are :func:`_ewt_c`'s (CVodeWFtolerances)
        self.fast_ewt = bool(fast_error_weights and self._fast_error_weights(rtol, atol))
        self._check(
            lib["CVodeSetUserData"](self.mem, params.ctypes.data_as(ctypes.c_void_p)),
            "CVodeSetUserData",
        )
        if nonlinear_solver == "fixedpoint":
            self.NLS = lib["SUNNonlinSol_FixedPoint"](self.y, 0, self.ctx)
            if not self.NLS:
                raise RuntimeError("SUNNonlinSol_FixedPoint failed")
            self._check(
                lib["CVodeSetNonlinearSolver"](self.mem, self.NLS), "CVodeSetNonlinearSolver"
            )
            self.fused_fp = bool(fused_fixed_point and self._fuse_fixed_point())
        else:
            self.A = lib["SUNBandMatrix"](n_state, 1, 1, self.ctx)
            self.LS = lib["SUNLinSol_Band"](self.y, self.A, self.ctx) if self.A else None
            if not self.A or not self.LS:
                raise RuntimeError("SUNBandMatrix or SUNLinSol_Band failed")
            self._check(
                lib["CVodeSetLinearSolver"](self.mem, self.LS, self.A), "CVodeSetLinearSolver"
            )
        self._check(lib["CVodeSetMaxNumSteps"](self.mem, 100_000), "CVodeSetMaxNumSteps")
        self._check(lib["CVodeSetMaxOrd"](self.mem, int(max_order)), "CVodeSetMaxOrd")
        self._tret = _real()
        self.failed_in = "CVode"  #: the SUNDIALS call behind a negative flag of advance()
        self._calls_before = 0
        self._tbuf = np.zeros(2)
        self._out = np.zeros(4, dtype=np.int64)
        self._y_start = np.empty(n_state)
        n = (n_state - 1) // 2
        cap = max(self.MAXIMA_BUFFER, 4 * n)
        self._m_t = np.empty(cap)
        self._m_j = np.empty(cap, dtype=np.int64)
        self._m_f = np.empty(cap)
        self._m_n = np.zeros(3, dtype=np.int64)
        self._mass = np.ascontiguousarray(params[1 : 1 + n])
        self._stiffness = np.ascontiguousarray(params[1 + n : 1 + 2 * n])
        self.t_limit = np.inf
        #: byte offset of CVODE's Nordsieck array in its memory block, or -1: force
        #: maxima are then located on CVodeGetDky of the whole state
        self.zn_offset = self._find_zn_offset()
        self._hq = np.zeros(2)
        #: the state of the fused prediction (see :meth:`_fuse_prediction`), or None
        self.zn_state = None
        if fused_prediction:
            if method != "Adams" or not self._fuse_prediction():
                raise RuntimeError("the fused prediction needs Adams and the Nordsieck array")

    def fast_paths(self) -> str:
        """Which fast paths this solver takes (a result's ``cvode_fast_paths``)."""
        paths = []
        if self.zn_state is not None:
            paths.append(f"fused Nordsieck prediction up to order {Q_FUSED}")
        if self.zn_offset >= 0 and local_interp_ok():
            paths.append("force maxima on five rows of the interpolant")
        if self.fast_norm:
            paths.append("weighted RMS norm in eight partial sums")
        if self.fast_ewt:
            paths.append("error weights in one pass")
        if self.fused_scale_add:
            paths.append("Nordsieck correction in one pass")
        if self.fast_scale:
            paths.append("N_VScale compiled here")
        if self.fused_fp:
            paths.append("fixed-point iteration in two passes")
        return "; ".join(paths) or "none"

    def counters(self) -> tuple[int, int, int, int]:
        """CVODE's counts since the last (re)initialization: steps, right-hand sides,
        nonlinear iterations, nonlinear convergence failures."""
        names = (
            "CVodeGetNumSteps",
            "CVodeGetNumRhsEvals",
            "CVodeGetNumNonlinSolvIters",
            "CVodeGetNumNonlinSolvConvFails",
        )
        out = []
        for name in names:
            v = ctypes.c_long()
            self._check(self.lib[name](self.mem, ctypes.byref(v)), name)
            out.append(v.value)
        return tuple(out)

    def _fuse_fixed_point(self) -> bool:
        """Let the fixed-point solver's solve operation be :func:`_fp_solve`.

        The solver gets a private copy of its operations table (allocated with the C
        library's malloc; SUNDIALS frees it with the solver) whose solve slot is
        :func:`_fp_solve` (:data:`_FP_SOLVE_C`), with the address of :attr:`fp_state` stored
        :data:`_FP_STATE_AT` bytes in.  The content fields are those of
        :func:`_fp_layout`, CVODE's h and nfe those of :func:`_cvode_fp_offsets`.
        False (nothing changed) if a place is not found, the solve slot does not hold
        SUNNonlinSolSolve_FixedPoint, CVODE's test data is not its memory, or the
        counter found is not CVODE's count of right-hand sides.
        """
        layout, offsets = _fp_layout(), _cvode_fp_offsets()
        if layout is None or offsets is None:
            return False
        lib, libc = self.lib, _libc()
        head = ctypes.cast(self.NLS, ctypes.POINTER(ctypes.c_uint64))
        word = layout["ops_word"]
        content, ops = int(head[0]), int(head[word])
        size = libc.malloc_usable_size(ops)
        table = ctypes.cast(ops, ctypes.POINTER(ctypes.c_uint64))
        slot = layout["solve_slot"]
        if size > _FP_STATE_AT or 8 * slot >= size or table[slot] != layout["solve"]:
            return False
        data = ctypes.cast(content + layout["ctest_data"], ctypes.POINTER(ctypes.c_uint64))[0]
        nfe = ctypes.c_long()
        lib["CVodeGetNumRhsEvals"](self.mem, ctypes.byref(nfe))
        at_nfe = ctypes.cast(self.mem.value + offsets[1], ctypes.POINTER(ctypes.c_int64))[0]
        if data != self.mem.value or at_nfe != nfe.value:
            return False
        for _ in range(2):
            v = lib["N_VClone"](self.y)
            if not v:
                raise MemoryError("N_VClone failed")
            self._fp_vectors.append(v)
        st = np.zeros(_FP_WORDS, dtype=np.uint64)
        st[_FP_N] = self.n_state
        st[_FP_CURITER] = content + layout["curiter"]
        st[_FP_MAXITERS] = content + layout["maxiters"]
        st[_FP_NITERS] = content + layout["niters"]
        st[_FP_NCONVFAILS] = content + layout["nconvfails"]
        st[_FP_CTEST] = content + layout["ctest"]
        st[_FP_CTEST_DATA] = content + layout["ctest_data"]
        st[_FP_H], st[_FP_NFE] = offsets
        st[_FP_RHS] = _rhs_c.address
        st[_FP_GY], st[_FP_DELTA] = self._fp_vectors
        st[_FP_ORIGINAL] = layout["solve"]
        self.fp_state = st
        new = libc.malloc(_FP_STATE_AT + 8)
        if not new:
            raise MemoryError("malloc failed")
        ctypes.memmove(new, ops, size)
        words = ctypes.cast(new, ctypes.POINTER(ctypes.c_uint64))
        words[slot] = _FP_SOLVE_C[word].address
        words[_FP_STATE_AT // 8] = st.ctypes.data
        head[word] = new
        libc.free(ops)
        return True

    def _fuse_scale_add(self) -> bool:
        """Point y's ``nvscaleaddmulti`` slot (NULL in a serial vector) at
        :func:`_scale_add_multi_c`.  The slot is found by switching SUNDIALS' own
        fused operation on (N_VEnableScaleAddMulti_Serial) and looking for its address;
        False (and the slot NULL again) if that fails."""
        if _scale_add_multi_c is None:  # pragma: no cover
            return False
        enable = self.lib["N_VEnableScaleAddMulti_Serial"]
        if enable(self.y, 1) != 0:
            return False
        if _override_op(self.y, "N_VScaleAddMulti_Serial", _scale_add_multi_c.address):
            return True
        enable(self.y, 0)  # pragma: no cover - the slot was not found
        return False

    def _fast_error_weights(self, rtol, atol) -> bool:
        """Let CVODE take its error weights from :func:`_ewt_c` (CVodeWFtolerances),
        after writing ``rtol``, ``atol0`` and ``atol`` into the tolerance words of
        ``params``.

        CVodeSVtolerances has run before (it checks the tolerances, and CVODE reads its
        ``reltol`` and ``Vabstol`` only in cvEwtSetSV); CVodeWFtolerances then replaces
        cvEwtSetSV, which CVODE calls at its setup, in cvHin and before every step.
        False (SUNDIALS' weights kept) if ``params`` has no tolerance words, another
        solver's tolerances are in them, or an ``atol`` is not finite.
        """
        p = self.params
        n = (self.n_state - 1) // 2
        at = _rhs_words(n)
        atol = np.broadcast_to(np.asarray(atol, dtype=np.float64), (self.n_state,))
        if not (
            isinstance(p, np.ndarray)
            and p.dtype == np.float64
            and p.ndim == 1
            and p.flags.c_contiguous
            and p.size == at + 2 + self.n_state
            and p[0] == n
            and np.isfinite(atol).all()
        ):
            return False
        words = np.concatenate([[float(rtol), float(atol.min() == 0.0)], atol])
        mine = p[at:]
        if not np.isnan(mine).all() and not np.array_equal(mine, words):
            return False  # claimed by another solver
        mine[:] = words
        return self.lib["CVodeWFtolerances"](self.mem, _ewt_c.address) == 0

    def locate_maxima_here(self, enabled: bool, t_limit: float = np.inf) -> None:
        """Locate force maxima inside the compiled loop (no state is kept for them)
        and drop those after ``t_limit``; :meth:`take_maxima` hands them over."""
        self._m_n[2] = int(enabled)
        self.t_limit = float(t_limit)

    def take_maxima(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The buffered maxima (times, contacts, forces; copies) and the number of
        interpolations made for them; empties the buffers."""
        k = int(self._m_n[0])
        out = (self._m_t[:k].copy(), self._m_j[:k].copy(), self._m_f[:k].copy(), int(self._m_n[1]))
        self._m_n[0] = self._m_n[1] = 0
        return out

    def _nordsieck_heads(self) -> tuple[int, int]:
        """Addresses of the N_Vectors zn[0] and zn[1] (CVodeGetNonlinearSystemData)."""
        tcur, gamma, rl1 = _real(), _real(), _real()
        zn0, yn, fn, zn1, ud = _ptr(), _ptr(), _ptr(), _ptr(), _ptr()
        self._check(
            self.lib["CVodeGetNonlinearSystemData"](
                self.mem, ctypes.byref(tcur), ctypes.byref(zn0), ctypes.byref(yn),
                ctypes.byref(fn), ctypes.byref(gamma), ctypes.byref(rl1), ctypes.byref(zn1),
                ctypes.byref(ud),
            ),
            "CVodeGetNonlinearSystemData",
        )  # fmt: skip
        return zn0.value, zn1.value

    def _find_zn_offset(self) -> int:
        """Where CVODE keeps its array of Nordsieck vectors ``N_Vector cv_zn[L_MAX]``.

        The array sits near the start of ``struct CVodeMemRec`` (after the problem
        specification, about 100 bytes in); it is found as the first place in the
        first kilobyte holding the addresses of zn[0] and zn[1] side by side.  -1 if
        absent.  :func:`local_interp_ok` and :func:`fused_prediction_ok` check what is
        built on it against CVODE itself before it is used.
        """
        zn0, zn1 = self._nordsieck_heads()
        words = ctypes.cast(self.mem.value, ctypes.POINTER(ctypes.c_uint64))
        for k in range(_ZN_SEARCH_WORDS - 1):
            if words[k] == zn0 and words[k + 1] == zn1:
                return 8 * k
        return -1

    def _fuse_prediction(self) -> bool:
        """Let CVODE's prediction run as one pass (:mod:`hertzode.integrate.cvode.nordsieck`).

        Each Nordsieck vector zn[j] gets a private copy of its operations table, whose
        ``nvlinearsum`` is :func:`_zn_linear_sum_c`, with the address of
        :attr:`zn_state` stored :data:`_ZN_STATE_AT` bytes in.  The table is allocated
        with the C library's malloc (SUNDIALS frees it with the vector).  False (and
        nothing changed) if the 13 vectors of Adams are not all there.  Adams only:
        CVodeInit allocates zn[0..12] for it (the order is limited afterwards); for
        BDF the array holds six.
        """
        if self.zn_offset < 0:
            return False
        libc = _libc()
        names = ("N_VLinearSum_Serial", "N_VClone_Serial", "N_VCloneEmpty_Serial")
        originals = [_serial_op(name) for name in names]
        heads = ctypes.cast(self.mem.value + self.zn_offset, ctypes.POINTER(ctypes.c_uint64))
        vecs = [int(heads[j]) for j in range(_ZN_VECTORS)]
        if 0 in vecs or len(set(vecs)) != _ZN_VECTORS:
            return False
        # clones of one template: the same layout
        slot_list = [_op_slot(vecs[0], address) for address in originals]
        if None in slot_list:
            return False
        plan = []
        for v in vecs:
            ops = ctypes.cast(v, ctypes.POINTER(ctypes.c_uint64))[1]
            size = libc.malloc_usable_size(ops)
            table = ctypes.cast(ops, ctypes.POINTER(ctypes.c_uint64))
            if any(table[k] != a for k, a in zip(slot_list, originals, strict=True)):
                return False
            if size > _ZN_STATE_AT or 8 * max(slot_list) >= size:
                return False
            plan.append((v, ops, size))
        st = np.zeros(_ZN_STATE_WORDS, dtype=np.uint64)
        st[0] = self.n_state
        st[2] = _ZN_VECTORS
        self._zn_pad = np.full(self.n_state, -0.0)
        st[_ZN_PAD] = self._zn_pad.ctypes.data
        st[_ZN_SLOTS : _ZN_SLOTS + 3] = slot_list
        st[_ZN_ORIGINAL : _ZN_ORIGINAL + 3] = originals
        for j, v in enumerate(vecs):
            st[3 + j] = v
            st[3 + _ZN_VECTORS + j] = ctypes.cast(
                self.lib["N_VGetArrayPointer_Serial"](v), ctypes.c_void_p
            ).value
        self.zn_state = st
        for v, ops, size in plan:
            new = libc.malloc(_ZN_STATE_AT + 8)
            if not new:
                raise MemoryError("malloc failed")
            ctypes.memmove(new, ops, size)
            words = ctypes.cast(new, ctypes.POINTER(ctypes.c_uint64))
            mine = (_zn_linear_sum_c.address, _zn_clone_c.address, _zn_clone_empty_c.address)
            for k, address in zip(slot_list, mine, strict=True):
                words[k] = address
            words[_ZN_STATE_AT // 8] = st.ctypes.data
            ctypes.cast(v, ctypes.POINTER(ctypes.c_uint64))[1] = new
            libc.free(ops)
        return True

    def _view(self, nv) -> np.ndarray:
        p = self.lib["N_VGetArrayPointer_Serial"](nv)
        return np.ctypeslib.as_array(p, shape=(self.n_state,))

    def _check(self, flag: int, what: str) -> None:
        if flag < 0:
            raise RuntimeError(f"{what} failed with flag {flag}{self.last_error_text()}")

    def last_error_text(self) -> str:
        """``" (function: SUNDIALS' message)"`` of the last error, or ``""``."""
        return f" ({self.errors[-1]})" if self.errors else ""

    def reinit(self, t0: float, y0: np.ndarray) -> None:
        """Restart from (t0, y0): order 1, a new first step."""
        self._calls_before += self._calls_now()
        self.y_view[:] = y0
        self._check(self.lib["CVodeReInit"](self.mem, t0, self.y), "CVodeReInit")

    def shift_state(self, delta: np.ndarray) -> None:
        """Subtract ``delta`` (shape (n_state,)) from the solution without a restart.

        CVODE's history is a Nordsieck array: zn[0] is y(tn), zn[j] are scaled
        derivatives.  Changing variables by a constant (y -> y - delta, with the
        right-hand side unchanged as a function of the new variables) moves zn[0] only;
        the step size, order and history stay valid.  zn[0] is the ``ypred`` vector of
        CVodeGetNonlinearSystemData between steps.
        """
        self._view(self._nordsieck_heads()[0])[:] -= delta
        self.y_view[:] -= delta

    def advance(self, t_start, t_out, t_stop, max_steps, drift_limit, scan):
        """Steps in compiled code (see :func:`_advance`) with the scan buffers ``scan``
        (:class:`hertzode.integrate.events.Scan`).

        Returns (steps, candidates, flag, t_start_of_last_step, t_new, y_start copy, y copy).
        """
        self._tbuf[1] = t_start
        _advance(
            np.uint64(self.mem.value),
            np.uint64(self.y),
            self._tbuf,
            self.y_view,
            self._y_start,
            t_out,
            t_stop,
            max_steps,
            drift_limit,
            *scan,
            self._out,
            np.uint64(self.dky),
            self.dky_view,
            self._mass,
            self._stiffness,
            self.t_limit,
            self._m_t,
            self._m_j,
            self._m_f,
            self._m_n,
            self.zn_offset if local_interp_ok() else -1,
            self._hq,
        )
        steps, nc, flag, in_dky = (int(v) for v in self._out)
        self.failed_in = "CVodeGetDky" if in_dky else "CVode"
        return (
            steps,
            nc,
            flag,
            float(self._tbuf[0]),
            float(self._tbuf[1]),
            self._y_start.copy(),
            self.y_view.copy(),
        )

    def interp(self, t: float) -> np.ndarray:
        """The state at ``t`` inside the last step (CVODE's interpolant), a copy."""
        flag = self.lib["CVodeGetDky"](self.mem, t, 0, self.dky)
        if flag < 0:
            raise RuntimeError(
                f"CVodeGetDky failed with flag {flag} at t = {t!r}{self.last_error_text()}"
            )
        return self.dky_view.copy()

    def rhs_calls(self) -> int:
        """Right-hand-side calls since creation, those of the DQ Jacobian included.

        CVODE's counters restart at every CVodeReInit, so they are summed here.
        """
        return self._calls_before + self._calls_now()

    def _calls_now(self) -> int:
        a, b = ctypes.c_long(), ctypes.c_long()
        self.lib["CVodeGetNumRhsEvals"](self.mem, ctypes.byref(a))
        if self.LS is not None:
            self.lib["CVodeGetNumLinRhsEvals"](self.mem, ctypes.byref(b))
        return a.value + b.value

    def close(self) -> None:
        """Free CVODE and every SUNDIALS object made here (also after a failed
        ``__init__``); idempotent."""
        lib = self.lib
        mem = getattr(self, "mem", None)
        if mem is not None and mem.value:
            lib["CVodeFree"](ctypes.byref(mem))
        self.mem = None
        for name, free in (
            ("NLS", "SUNNonlinSolFree"),
            ("LS", "SUNLinSolFree_Band"),
            ("A", "SUNMatDestroy_Band"),
            ("y", "N_VDestroy_Serial"),
            ("dky", "N_VDestroy_Serial"),
            ("atol", "N_VDestroy_Serial"),
        ):
            obj = getattr(self, name, None)
            if obj:
                lib[free](obj)
            setattr(self, name, None)
        for v in getattr(self, "_fp_vectors", ()):
            lib["N_VDestroy"](v)
        self._fp_vectors = []
        ctx = getattr(self, "ctx", None)
        if ctx is not None and ctx.value:
            lib["SUNContext_Free"](ctypes.byref(ctx))
        self.ctx = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


# --------------------------------------------------------------- the compiled step loop
_CVode = types.ExternalFunction(
    "CVode", types.intc(types.voidptr, types.double, types.voidptr, types.voidptr, types.intc)
)
_CVodeGetDky = types.ExternalFunction(
    "CVodeGetDky", types.intc(types.voidptr, types.double, types.intc, types.voidptr)
)
_CVodeGetLastStep = types.ExternalFunction(
    "CVodeGetLastStep", types.intc(types.voidptr, types.voidptr)
)
_CVodeGetLastOrder = types.ExternalFunction(
    "CVodeGetLastOrder", types.intc(types.voidptr, types.voidptr)
)


@numba.njit(cache=True)
def last_step(mem, hq):
    """Step size h (into ``hq[0]``) and order q (returned) of CVODE's last step; between
    steps these are the h and q that CVodeGetDky interpolates with.  ``mem`` is the
    address of CVODE's memory block."""
    mem_p = as_voidptr(np.uint64(mem))
    _CVodeGetLastStep(mem_p, as_voidptr(np.uint64(hq.ctypes.data)))
    _CVodeGetLastOrder(mem_p, as_voidptr(np.uint64(hq.ctypes.data) + np.uint64(8)))
    return int(hq[1:].view(np.int32)[0])


@numba.njit(cache=True)
def _interp_rows(mem, zn_offset, t, tn, h, q, lo, hi, out):
    """Components ``lo..hi-1`` of CVODE's interpolant at ``t`` into ``out[lo:hi]``.

    The sum of CVodeGetDky (k = 0) restricted to a few rows, with the same operations
    in the same order, so the values are bit-identical to its (:func:`local_interp_ok`
    checks this): c_j = s^j with s = (t - tn) / h, and
    y = (((c_q zn[q] + c_(q-1) zn[q-1]) + ...) + zn[0]).  The Nordsieck vectors
    zn[j] are read from the array of N_Vector pointers at byte ``zn_offset`` of
    CVODE's memory block.  O(q (hi - lo)) instead of O(q N).
    """
    zn = numba.carray(as_voidptr(np.uint64(mem) + np.uint64(zn_offset)), q + 1, dtype=np.uint64)
    s = (t - tn) / h
    n = out.size
    for j in range(q, -1, -1):
        cj = 1.0  # s^j as CVODE forms it (no array: no allocation per call)
        for _ in range(j):
            cj *= s
        x = numba.carray(_nvector_data(as_voidptr(zn[j])), n, dtype=np.float64)
        if j == q:
            for i in range(lo, hi):
                out[i] = cj * x[i]
        else:
            for i in range(lo, hi):
                out[i] += cj * x[i]


@numba.njit(cache=True)
def _locate_maxima(
    mem, zn_offset, hq, dky_p, dky, t0, y0, t1, y1, nc, cand_contact, mass, stiffness, closed,
    armed, v0, g, t_limit, m_t, m_j, m_f, m_n,
):  # fmt: skip
    """Locate the force maxima of one step on CVODE's interpolant, in time order.

    The same iteration as the Python driver (:func:`hertzode.integrate.events.hermite_root`, then
    :func:`hertzode.integrate.events.newton_update` on ``CVodeGetDky``), so the times and forces
    are bit-identical to the scikit-sundae backend's.  Appends the maxima at or before
    ``t_limit`` to the buffers ``m_t`` (s), ``m_j`` (contact) and ``m_f`` (N), counted
    in ``m_n[0]`` (``m_n[1]`` counts the interpolations); returns the CVodeGetDky flag
    (< 0 on failure).  A maximum logged disarms its contact (``armed``).

    With ``zn_offset >= 0`` only the five state components that contact j's rates read
    are interpolated (:func:`_interp_rows`, bit-identical to CVodeGetDky): the cost of
    a maximum no longer grows with N.
    """
    mem_p = as_voidptr(np.uint64(mem))
    first = m_n[0]
    n_state = dky.size
    local = zn_offset >= 0
    q = last_step(mem, hq) if local else 0
    for c in range(nc):
        j = cand_contact[c]
        lo, hi = max(0, 2 * j - 1), min(n_state, 2 * j + 4)
        _, fa, da = contact_rates(t0, y0, j, mass, stiffness, closed, v0, g)
        _, fb, db = contact_rates(t1, y1, j, mass, stiffness, closed, v0, g)
        a, b = t0, t1
        t = hermite_root(a, fa, da, b, fb, db)
        for _ in range(MAX_NEWTON_ITERATIONS):
            m_n[1] += 1
            if local:
                _interp_rows(mem, zn_offset, t, t1, hq[0], q, lo, hi, dky)
            else:
                flag = _CVodeGetDky(mem_p, t, 0, dky_p)
                if flag < 0:
                    return flag
            _, ft, dt = contact_rates(t, dky, j, mass, stiffness, closed, v0, g)
            t, a, fa, b, fb, done = newton_update(t, ft, dt, a, fa, b, fb)
            if done:
                break
        if t > t_limit:
            continue
        # insert in time order (stable: equal times keep the candidates' order)
        k = m_n[0]
        while k > first and m_t[k - 1] > t:
            m_t[k], m_j[k], m_f[k] = m_t[k - 1], m_j[k - 1], m_f[k - 1]
            k -= 1
        m_t[k], m_j[k], m_f[k] = t, j, hertz_force(stiffness[j], dky[1 + 2 * j])
        m_n[0] += 1
        armed[j] = 0  # logged: the next maximum needs the speed to rise again
    return 0


@numba.njit(cache=True)
def _swap_rows(a):
    """Exchange the two rows of a (2, N) array in place."""
    for j in range(a.shape[1]):
        a[0, j], a[1, j] = a[1, j], a[0, j]


@numba.njit(cache=True)
def _advance(
    mem,
    y_nv,
    tbuf,
    y,
    y_start,
    t_out,
    t_stop,
    max_steps,
    drift_limit,
    zbuf,
    sbuf,
    closed,
    armed,
    velocity0,
    gravity,
    eps_open,
    eps_track,
    eps_speed,
    cand_contact,
    cand_kind,
    cand_root,
    out,
    dky_nv,
    dky,
    mass,
    stiffness,
    t_limit,
    m_t,
    m_j,
    m_f,
    m_n,
    zn_offset,
    hq,
):
    """CVODE steps without leaving compiled code, until something needs Python.

    Takes one-step CVode calls until a contact candidate appears in a step
    (:func:`hertzode.integrate.events.scan_step`), the step ends at or past ``t_stop``, a
    velocity component of the state exceeds ``drift_limit`` in size (m/s; ``inf``
    turns the test off), or ``max_steps`` were taken.  With ``m_n[2] = 1``, steps
    whose only candidates are force maxima do not return: the maxima are located here
    (:func:`_locate_maxima`, those after ``t_limit`` dropped) into the buffers ``m_t``,
    ``m_j``, ``m_f`` (count ``m_n[0]``), and the loop returns when another step could
    overflow them.

    On return ``y`` (CVODE's own vector) is the state at ``tbuf[1]``, ``y_start``
    the state at ``tbuf[0]`` (the start of the last step), and ``zbuf``/``sbuf`` hold
    the overlaps and closing speeds at both ends, as the Python driver keeps them.
    ``out`` = (steps taken, candidates, flag, 1 if the flag is CVodeGetDky's else 0).
    """
    mem_p = as_voidptr(mem)
    y_p = as_voidptr(y_nv)
    dky_p = as_voidptr(dky_nv)
    t_p = as_voidptr(np.uint64(tbuf.ctypes.data) + np.uint64(8))
    n = velocity0.size
    compiled_maxima = m_n[2] > 0
    room = m_t.size - n
    steps = 0
    out[1] = 0
    out[2] = 0
    out[3] = 0
    # the rows of zbuf/sbuf take turns holding the start and the end of a step (no
    # copy per step); on return row 0 is the start and row 1 the end, as before
    end = 1
    moved_on = False
    while steps < max_steps:
        moved_on = False
        y_start[:] = y
        tbuf[0] = tbuf[1]
        flag = _CVode(mem_p, t_out, y_p, t_p, CV_ONE_STEP)
        if flag < 0:
            out[2] = flag
            moved_on = True  # no step: both rows hold the last end
            break
        steps += 1
        t = tbuf[1]
        start = 1 - end
        overlaps_and_speeds(t, y, velocity0, gravity, zbuf[end], sbuf[end])
        nc = scan_step(
            zbuf[start],
            sbuf[start],
            zbuf[end],
            sbuf[end],
            closed,
            armed,
            eps_open,
            eps_track,
            eps_speed,
            cand_contact,
            cand_kind,
            cand_root,
        )
        if nc > 0:
            only_maxima = compiled_maxima
            for c in range(nc):
                if cand_kind[c] != FORCE_MAXIMUM:
                    only_maxima = False
            if not only_maxima:
                out[1] = nc
                break
            flag = _locate_maxima(
                mem, zn_offset, hq, dky_p, dky, tbuf[0], y_start, t, y, nc, cand_contact,
                mass, stiffness, closed, armed, velocity0, gravity, t_limit, m_t, m_j, m_f, m_n,
            )  # fmt: skip
            if flag < 0:
                out[2] = flag
                out[3] = 1  # the failure was CVodeGetDky's
                break
            if m_n[0] > room:
                break  # the driver empties the buffers (and moves the step on)
        if t >= t_stop:
            break
        if drift_limit < np.inf:
            drift = 0.0
            for j in range(n):
                drift = max(drift, abs(y[2 + 2 * j]))
            if drift > drift_limit:
                break
        end = start  # this step's end is the next one's start
        moved_on = True
    if moved_on:
        # the last step ran through (max_steps taken) or CVode failed: both rows hold
        # the last end, as the driver expects of a step moved on
        zbuf[end, :] = zbuf[1 - end]
        sbuf[end, :] = sbuf[1 - end]
    elif end == 0:
        _swap_rows(zbuf)
        _swap_rows(sbuf)
    out[0] = steps
