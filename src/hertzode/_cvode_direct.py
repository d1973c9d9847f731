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
(the default here, see :class:`hertzode.params.ReferenceOptions`), which scikit-sundae
does not.

The state layout, contact law and modes are those of :mod:`hertzode.model`; the
parameters (masses, stiffnesses, modes, initial velocities, gravity) live in one float64
array that CVODE hands to the right-hand side as ``user_data``, so a mode switch is a
write into that array.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from .contact import hertz_force
from .events import FORCE_MAXIMUM, MAX_NEWTON_ITERATIONS, hermite_root, newton_update, scan_step
from .model import closing_speeds, contact_rates, rhs

__all__ = ["DirectCVODE", "available"]

CV_ADAMS, CV_BDF = 1, 2
CV_NORMAL, CV_ONE_STEP = 1, 2

_real = ctypes.c_double
_index = ctypes.c_int  # scikit-sundae's SUNDIALS is built with 32-bit sunindextype ("int")
_ptr = ctypes.c_void_p
_realp = ctypes.POINTER(_real)
_ptrp = ctypes.POINTER(_ptr)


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
            ("cvode", "CVodeSetUserData"): (ctypes.c_int, [_ptr, _ptr]),
            ("cvode", "CVodeSetLinearSolver"): (ctypes.c_int, [_ptr, _ptr, _ptr]),
            ("cvode", "CVodeSetMaxNumSteps"): (ctypes.c_int, [_ptr, ctypes.c_long]),
            ("cvode", "CVodeSetMaxOrd"): (ctypes.c_int, [_ptr, ctypes.c_int]),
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
        _LIB = funcs
    return _LIB


@intrinsic
def _as_voidptr(typingctx, addr):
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
    data = numba.carray(_as_voidptr(content), 2, dtype=np.uint64)[1]
    return _as_voidptr(data)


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
        Packed parameters ``[n, mass(n), stiffness(n), closed(n), velocity0(n),
        gravity]``; kept by reference, so writing ``closed`` into it switches modes.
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
    ) -> None:
        lib = self.lib = _lib()
        self.params = params
        self.n_state = n_state
        self.mem = None
        self.A = self.LS = self.NLS = self.y = self.dky = self.atol = None
        self.ctx = _ptr()
        if lib["SUNContext_Create"](0, ctypes.byref(self.ctx)) != 0:
            raise RuntimeError("SUNContext_Create failed")
        self.y = lib["N_VNew_Serial"](n_state, self.ctx)
        self.dky = lib["N_VNew_Serial"](n_state, self.ctx)
        self.atol = lib["N_VNew_Serial"](n_state, self.ctx)
        self.y_view = self._view(self.y)
        self.dky_view = self._view(self.dky)
        self._view(self.atol)[:] = atol
        self.y_view[:] = y0
        self.mem = _ptr(lib["CVodeCreate"](CV_ADAMS if method == "Adams" else CV_BDF, self.ctx))
        self._check(lib["CVodeInit"](self.mem, _rhs_c.address, t0, self.y), "CVodeInit")
        self._check(lib["CVodeSVtolerances"](self.mem, rtol, self.atol), "CVodeSVtolerances")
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

    def _view(self, nv) -> np.ndarray:
        p = self.lib["N_VGetArrayPointer_Serial"](nv)
        return np.ctypeslib.as_array(p, shape=(self.n_state,))

    @staticmethod
    def _check(flag: int, what: str) -> None:
        if flag < 0:
            raise RuntimeError(f"{what} failed with flag {flag}")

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
        self._view(zn0.value)[:] -= delta
        self.y_view[:] -= delta

    def advance(self, t_start, t_out, t_stop, max_steps, drift_limit, scan):
        """Steps in compiled code (see :func:`_advance`) with the scan buffers ``scan``
        (:class:`hertzode.events.Scan`).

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
            raise RuntimeError(f"CVodeGetDky failed with flag {flag} at t = {t!r}")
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
def _cvode_library_path() -> str:
    import sksundae

    folder = os.path.join(os.path.dirname(os.path.dirname(sksundae.__file__)), "scikit_sundae.libs")
    return sorted(glob.glob(os.path.join(folder, "libsundials_cvode-*.so*")))[0]


def _load_symbols() -> None:
    import llvmlite.binding as llvm

    _lib()  # dependencies first, RTLD_GLOBAL
    llvm.load_library_permanently(_cvode_library_path())


try:
    _load_symbols()
    _HAVE_SYMBOLS = True
except (OSError, IndexError, RuntimeError):  # pragma: no cover - the backend is optional
    _HAVE_SYMBOLS = False

_CVode = types.ExternalFunction(
    "CVode", types.intc(types.voidptr, types.double, types.voidptr, types.voidptr, types.intc)
)
_CVodeGetDky = types.ExternalFunction(
    "CVodeGetDky", types.intc(types.voidptr, types.double, types.intc, types.voidptr)
)


@numba.njit(cache=True)
def _locate_maxima(
    mem_p, dky_p, dky, t0, y0, t1, y1, nc, cand_contact, mass, stiffness, closed, armed, v0, g,
    t_limit, m_t, m_j, m_f, m_n,
):  # fmt: skip
    """Locate the force maxima of one step on CVODE's interpolant, in time order.

    The same iteration as the Python driver (:func:`hertzode.events.hermite_root`, then
    :func:`hertzode.events.newton_update` on ``CVodeGetDky``), so the times and forces
    are bit-identical to the scikit-sundae backend's.  Appends the maxima at or before
    ``t_limit`` to the buffers ``m_t`` (s), ``m_j`` (contact) and ``m_f`` (N), counted
    in ``m_n[0]`` (``m_n[1]`` counts the interpolations); returns the CVodeGetDky flag
    (< 0 on failure).  A maximum logged disarms its contact (``armed``).
    """
    first = m_n[0]
    for c in range(nc):
        j = cand_contact[c]
        _, fa, da = contact_rates(t0, y0, j, mass, stiffness, closed, v0, g)
        _, fb, db = contact_rates(t1, y1, j, mass, stiffness, closed, v0, g)
        a, b = t0, t1
        t = hermite_root(a, fa, da, b, fb, db)
        for _ in range(MAX_NEWTON_ITERATIONS):
            flag = _CVodeGetDky(mem_p, t, 0, dky_p)
            m_n[1] += 1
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
):
    """CVODE steps without leaving compiled code, until something needs Python.

    Takes one-step CVode calls until a contact candidate appears in a step
    (:func:`hertzode.events.scan_step`), the step ends at or past ``t_stop``, a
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
    mem_p = _as_voidptr(mem)
    y_p = _as_voidptr(y_nv)
    dky_p = _as_voidptr(dky_nv)
    t_p = _as_voidptr(np.uint64(tbuf.ctypes.data) + np.uint64(8))
    n = velocity0.size
    compiled_maxima = m_n[2] > 0
    room = m_t.size - n
    steps = 0
    out[1] = 0
    out[2] = 0
    out[3] = 0
    while steps < max_steps:
        y_start[:] = y
        tbuf[0] = tbuf[1]
        flag = _CVode(mem_p, t_out, y_p, t_p, CV_ONE_STEP)
        if flag < 0:
            out[2] = flag
            break
        steps += 1
        t = tbuf[1]
        for j in range(n):
            zbuf[1, j] = y[1 + 2 * j]
        closing_speeds(t, y, velocity0, gravity, sbuf[1])
        nc = scan_step(
            zbuf[0],
            sbuf[0],
            zbuf[1],
            sbuf[1],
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
                mem_p, dky_p, dky, tbuf[0], y_start, t, y, nc, cand_contact,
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
        zbuf[0, :] = zbuf[1]
        sbuf[0, :] = sbuf[1]
    out[0] = steps
