"""SUNDIALS as scikit-sundae ships it, through its public API: which SUNDIALS it is
(:func:`build`, checked at start-up), the libraries loaded with ctypes, the C functions'
signatures (``sunindextype`` as the build has it), an error handler that records instead
of printing, whether the direct backend can run here and why not (:func:`available`,
:func:`unavailable_reason`), and what numba code needs to call CVODE (its symbols
resolved for LLVM, pointer intrinsics, the serial vector's data pointer).

Everything here uses functions SUNDIALS exports; the one layout read directly, that of a
serial N_Vector's content (:func:`nvector_data`, ``struct _N_VectorContent_Serial`` of
nvector_serial.h), is checked against ``N_VGetArrayPointer_Serial`` by :func:`available`
before any of this is used.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import importlib
import importlib.machinery
import importlib.util
import os
import warnings

import llvmlite.binding as llvm
import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from . import probe_cache
from .library import (
    INDEX_CTYPES,
    SundialsBuild,
    SundialsVersionError,
    find_library,
    index_type_name,
    precision_name,
    read_version,
    search_roots,
)

__all__ = [
    "CV_ADAMS",
    "CV_BDF",
    "CV_NORMAL",
    "CV_ONE_STEP",
    "DATA_WORD",
    "HAVE_SYMBOLS",
    "DirectBackendWarning",
    "address",
    "as_voidptr",
    "available",
    "build",
    "build_attributes",
    "disk_cached",
    "error_recorder",
    "last_step",
    "lib",
    "library_files",
    "nvector_data",
    "nvector_length",
    "sksundae_types",
    "tested_build",
    "unavailable_reason",
]

CV_ADAMS, CV_BDF = 1, 2
CV_NORMAL, CV_ONE_STEP = 1, 2

_real = ctypes.c_double
_ptr = ctypes.c_void_p
_realp = ctypes.POINTER(_real)
_ptrp = ctypes.POINTER(_ptr)
_longp = ctypes.POINTER(ctypes.c_long)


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


def error_recorder(errors: list[str]):
    """A SUNDIALS error handler that appends ``"function: message"`` to ``errors``
    (the last ten kept) instead of printing ``[ERROR][rank 0][file:line]...`` on stderr:
    the caller names the message in the exception it raises."""

    def record(line, func, file, msg, code, data, ctx):
        name = (func or b"?").decode("utf-8", "replace")
        text = (msg or b"").decode("utf-8", "replace").strip()
        errors.append(f"{name}: {text}")
        del errors[:-10]

    return _ERR_HANDLER(record)


def _sksundae_folder() -> str:
    """The folder of the ``sksundae`` package, found without importing it (importing it
    imports scipy.optimize: about 0.5 s)."""
    spec = importlib.util.find_spec("sksundae")
    if spec is None or not spec.submodule_search_locations:
        raise OSError("scikit-sundae is not installed")
    return next(iter(spec.submodule_search_locations))


def _library_path(stem: str) -> str:
    """The path of ``libsundials_<stem>`` beside scikit-sundae (its wheel's libraries) or
    in a conda prefix (:func:`~hertzode.integrate.cvode.library.find_library`)."""
    return find_library(stem, search_roots(os.path.join(_sksundae_folder(), "__init__.py")))


#: the SUNDIALS libraries the direct backend loads, dependencies first
STEMS = ("core", "nvecserial", "sunmatrixband", "sunlinsolband", "cvode")


@functools.cache
def library_files() -> tuple[str, ...]:
    """The files whose content the probes' verdicts depend on (the key of
    :mod:`~hertzode.integrate.cvode.probe_cache`): the SUNDIALS libraries loaded and
    scikit-sundae's compiled module that states their build's types.

    Raises
    ------
    OSError
        If scikit-sundae or a library is not found.
    """
    folder = _sksundae_folder()
    common = sorted(
        path
        for suffix in importlib.machinery.EXTENSION_SUFFIXES
        for path in glob.glob(os.path.join(glob.escape(folder), f"_cy_common{suffix}"))
    )
    return (*(_library_path(stem) for stem in STEMS), *common[:1])


#: a verdict (a function returning True or False) answered from the disk when it can
#: (:func:`hertzode.integrate.cvode.probe_cache.remember` keyed on :func:`library_files`)
disk_cached = functools.partial(probe_cache.remember, library_files)


def sksundae_types() -> tuple[str, str, str]:
    """What scikit-sundae says of its SUNDIALS: (``SUNDIALS_VERSION``,
    ``SUNDIALS_INT_TYPE``, ``SUNDIALS_FLOAT_TYPE``), from the disk cache when it has
    them, else from ``sksundae._cy_common`` (then kept)."""
    try:
        files = library_files()
    except OSError:
        files = None
    hit = probe_cache.lookup(files, "sksundae_types") if files else None
    if isinstance(hit, list) and len(hit) == 3 and all(isinstance(v, str) for v in hit):
        return hit[0], hit[1], hit[2]
    common = importlib.import_module("sksundae._cy_common")
    found = tuple(
        str(getattr(common, name, "unknown"))
        for name in ("SUNDIALS_VERSION", "SUNDIALS_INT_TYPE", "SUNDIALS_FLOAT_TYPE")
    )
    if files:
        probe_cache.store(files, "sksundae_types", list(found))
    return found


@functools.cache
def build() -> SundialsBuild:
    """The SUNDIALS that scikit-sundae's libraries are: its version read from
    libsundials_core (``SUNDIALSGetVersionNumber``), its index type and precision from
    scikit-sundae (``SUNDIALS_INT_TYPE``, ``SUNDIALS_FLOAT_TYPE``), which must have been
    built with that same version.

    Raises
    ------
    SundialsVersionError
        If this code cannot drive it (:meth:`SundialsBuild.check`); a SUNDIALS not in
        :data:`~hertzode.integrate.cvode.library.TESTED_BUILDS` warns (once) instead.
    OSError
        If the library is not found or does not load.
    """
    core = ctypes.CDLL(_library_path("core"), mode=ctypes.RTLD_GLOBAL)
    version, label = read_version(core)
    theirs, index_type, precision = sksundae_types()
    found = SundialsBuild(version, label, index_type_name(index_type), precision_name(precision))
    if theirs.split("-")[0] != ".".join(str(v) for v in version):
        raise SundialsVersionError(
            f"the SUNDIALS library found is {found.version_text}, scikit-sundae was built "
            f"with SUNDIALS {theirs}: its index type and precision are not known"
        )
    found.check()
    return found


def tested_build() -> bool:
    """True if the fast paths that rely on more than SUNDIALS publishes may be tried
    here: the direct backend loads and its SUNDIALS is one they were tested on
    (:attr:`SundialsBuild.tested`)."""
    return available() and build().tested


def build_attributes() -> dict:
    """The SUNDIALS of the direct backend as attributes of a result
    (``sundials_version``, ``sundials_index_type``, ``sundials_precision``,
    ``sundials_tested``: 1 if among the builds the backend was tested on), with
    ``sundials_direct_unavailable`` (why it did not load) if it did not; what
    scikit-sundae says of its SUNDIALS where the library cannot be read."""
    try:
        found = build()
        attrs = {**found.attributes(), "sundials_tested": int(found.tested)}
    except (OSError, SundialsVersionError, AttributeError):
        try:
            version, index_type, precision = sksundae_types()
        except ImportError:
            version = index_type = precision = "unknown"
        attrs = {
            "sundials_version": version,
            "sundials_index_type": index_type_name(index_type),
            "sundials_precision": precision_name(precision),
        }
    reason = unavailable_reason()
    if reason is not None:
        attrs["sundials_direct_unavailable"] = reason
    return attrs


def _signatures(index) -> dict:
    """(library, function): (result type, argument types), with ``index`` the ctypes type
    of ``sunindextype``."""
    return {
        ("core", "SUNContext_Create"): (ctypes.c_int, [ctypes.c_int, ctypes.POINTER(_ptr)]),
        ("core", "SUNContext_Free"): (ctypes.c_int, [ctypes.POINTER(_ptr)]),
        ("core", "SUNContext_ClearErrHandlers"): (ctypes.c_int, [_ptr]),
        ("core", "SUNContext_PushErrHandler"): (ctypes.c_int, [_ptr, _ERR_HANDLER, _ptr]),
        ("core", "SUNContext_GetLogger"): (ctypes.c_int, [_ptr, ctypes.POINTER(_ptr)]),
        ("core", "SUNLogger_SetWarningFilename"): (ctypes.c_int, [_ptr, ctypes.c_char_p]),
        ("nvecserial", "N_VNew_Serial"): (_ptr, [index, _ptr]),
        ("nvecserial", "N_VDestroy_Serial"): (None, [_ptr]),
        ("nvecserial", "N_VGetArrayPointer_Serial"): (ctypes.POINTER(_real), [_ptr]),
        ("sunmatrixband", "SUNBandMatrix"): (_ptr, [index, index, index, _ptr]),
        ("sunmatrixband", "SUNMatDestroy_Band"): (None, [_ptr]),
        ("sunlinsolband", "SUNLinSol_Band"): (_ptr, [_ptr, _ptr, _ptr]),
        ("sunlinsolband", "SUNLinSolFree_Band"): (ctypes.c_int, [_ptr]),
        ("cvode", "CVodeCreate"): (_ptr, [ctypes.c_int, _ptr]),
        ("cvode", "CVodeInit"): (ctypes.c_int, [_ptr, _ptr, _real, _ptr]),
        ("cvode", "CVodeReInit"): (ctypes.c_int, [_ptr, _real, _ptr]),
        ("cvode", "CVodeSVtolerances"): (ctypes.c_int, [_ptr, _real, _ptr]),
        ("cvode", "CVodeWFtolerances"): (ctypes.c_int, [_ptr, _ptr]),
        ("nvecserial", "N_VEnableScaleAddMulti_Serial"): (ctypes.c_int, [_ptr, ctypes.c_int]),
        ("nvecserial", "N_VEnableLinearCombination_Serial"): (
            ctypes.c_int,
            [_ptr, ctypes.c_int],
        ),
        ("cvode", "CVodeSetUserData"): (ctypes.c_int, [_ptr, _ptr]),
        ("cvode", "CVodeSetLinearSolver"): (ctypes.c_int, [_ptr, _ptr, _ptr]),
        ("cvode", "CVodeSetMaxNumSteps"): (ctypes.c_int, [_ptr, ctypes.c_long]),
        ("cvode", "CVodeSetMaxOrd"): (ctypes.c_int, [_ptr, ctypes.c_int]),
        ("cvode", "CVodeSetInitStep"): (ctypes.c_int, [_ptr, _real]),
        ("cvode", "CVodeGetActualInitStep"): (ctypes.c_int, [_ptr, _realp]),
        ("cvode", "CVodeSetEtaFixedStepBounds"): (ctypes.c_int, [_ptr, _real, _real]),
        ("cvode", "CVodeSetMaxNonlinIters"): (ctypes.c_int, [_ptr, ctypes.c_int]),
        ("cvode", "CVodeGetNumNonlinSolvConvFails"): (ctypes.c_int, [_ptr, _longp]),
        ("core", "N_VClone"): (_ptr, [_ptr]),
        ("core", "N_VGetArrayPointer"): (ctypes.POINTER(_real), [_ptr]),
        ("core", "N_VGetLength"): (index, [_ptr]),
        ("core", "N_VDestroy"): (None, [_ptr]),
        ("cvode", "SUNNonlinSol_FixedPoint"): (_ptr, [_ptr, ctypes.c_int, _ptr]),
        ("cvode", "SUNNonlinSolFree"): (ctypes.c_int, [_ptr]),
        ("cvode", "SUNNonlinSolNewEmpty"): (_ptr, [_ptr]),
        ("cvode", "SUNNonlinSolFreeEmpty"): (None, [_ptr]),
        ("cvode", "CVodeSetNonlinearSolver"): (ctypes.c_int, [_ptr, _ptr]),
        ("cvode", "CVode"): (ctypes.c_int, [_ptr, _real, _ptr, _realp, ctypes.c_int]),
        ("cvode", "CVodeGetDky"): (ctypes.c_int, [_ptr, _real, ctypes.c_int, _ptr]),
        # (mem, tcur, ypred = zn[0], yn, fn, gamma, rl1, zn1, user_data)
        ("cvode", "CVodeGetNonlinearSystemData"): (
            ctypes.c_int,
            [_ptr, _realp, _ptrp, _ptrp, _ptrp, _realp, _realp, _ptrp, _ptrp],
        ),
        ("cvode", "CVodeGetNumSteps"): (ctypes.c_int, [_ptr, _longp]),
        ("cvode", "CVodeGetNumNonlinSolvIters"): (ctypes.c_int, [_ptr, _longp]),
        ("cvode", "CVodeGetLastStep"): (ctypes.c_int, [_ptr, _realp]),
        ("cvode", "CVodeGetCurrentStep"): (ctypes.c_int, [_ptr, _realp]),
        ("cvode", "CVodeSetStopTime"): (ctypes.c_int, [_ptr, _real]),
        ("cvode", "CVodeGetLastOrder"): (ctypes.c_int, [_ptr, ctypes.POINTER(ctypes.c_int)]),
        ("cvode", "CVodeGetNumRhsEvals"): (ctypes.c_int, [_ptr, _longp]),
        ("cvode", "CVodeGetNumLinRhsEvals"): (ctypes.c_int, [_ptr, _longp]),
        ("cvode", "CVodeFree"): (None, [ctypes.POINTER(_ptr)]),
    }


@functools.cache
def lib() -> dict:
    """The SUNDIALS functions used here by name, with their signatures set, and the
    libraries themselves under ``"libs"`` (by stem: core, nvecserial, ..., cvode)."""
    index = INDEX_CTYPES[build().index_type]
    libs = {k: ctypes.CDLL(_library_path(k), mode=ctypes.RTLD_GLOBAL) for k in STEMS}
    funcs = {}
    for (stem, name), (res, args) in _signatures(index).items():
        fn = getattr(libs[stem], name)
        fn.restype = res
        fn.argtypes = args
        funcs[name] = fn
    funcs["libs"] = libs
    return funcs


def _load_symbols() -> None:
    lib()  # dependencies first, RTLD_GLOBAL
    llvm.load_library_permanently(_library_path("core"))
    llvm.load_library_permanently(_library_path("nvecserial"))
    llvm.load_library_permanently(_library_path("cvode"))


#: the 8-byte word of a serial N_Vector's content holding its data pointer: 1 after a
#: 32-bit ``sunindextype length`` and ``int own_data``, 2 after a 64-bit one (padded)
DATA_WORD = 1
try:
    _load_symbols()
    DATA_WORD = 1 if build().index_type == "int32" else 2
    #: SUNDIALS' symbols resolve for compiled code (else compiling a call to one would
    #: abort the process: the cfuncs that call SUNDIALS are compiled only if this holds)
    HAVE_SYMBOLS = True
except (OSError, IndexError, RuntimeError, AttributeError):  # pragma: no cover - optional
    HAVE_SYMBOLS = False


def _cast(method: str, to):
    """Code converting an intrinsic's one argument to numba type ``to`` with the LLVM IR
    builder's ``method`` (``inttoptr``, ``ptrtoint``)."""

    def codegen(context, builder, signature, args):
        return getattr(builder, method)(args[0], context.get_value_type(to))

    return codegen


@intrinsic
def as_voidptr(typingctx, addr):
    """Reinterpret an integer address as a void pointer (inside numba code)."""
    return types.voidptr(types.uint64), _cast("inttoptr", types.voidptr)


@intrinsic
def address(typingctx, ptr):
    """The integer address of a void pointer (inside numba code)."""
    return types.uint64(types.voidptr), _cast("ptrtoint", types.uint64)


@numba.njit(cache=True, inline="always")
def nvector_data(nv):
    """Data pointer of a serial N_Vector: nv->content->data (SUNDIALS 7 layout).

    ``struct _generic_N_Vector {void *content; ...}`` and
    ``struct _N_VectorContent_Serial {sunindextype length; sunbooleantype own_data;
    sunrealtype *data;}`` (nvector_serial.h) with ``int`` booleans: ``data`` is at byte
    offset 8 with a 32-bit ``sunindextype``, 16 with a 64-bit one (:data:`DATA_WORD`).
    :func:`available` checks this against ``N_VGetArrayPointer_Serial`` before the
    backend is used.
    """
    content = numba.carray(nv, 1, dtype=np.uint64)[0]
    data = numba.carray(as_voidptr(content), DATA_WORD + 1, dtype=np.uint64)[DATA_WORD]
    return as_voidptr(data)


@numba.njit(cache=True, inline="always")
def nvector_length(nv):
    """Length of a serial N_Vector: nv->content->length (the layout of :func:`nvector_data`;
    the low half of a 64-bit length: little-endian, and lengths below 2**31)."""
    return numba.carray(as_voidptr(numba.carray(nv, 1, dtype=np.uint64)[0]), 1, dtype=np.int32)[0]


_vp = types.voidptr
#: SUNDIALS functions called from compiled code
CVode = types.ExternalFunction("CVode", types.intc(_vp, types.double, _vp, _vp, types.intc))
CVodeReInit = types.ExternalFunction("CVodeReInit", types.intc(_vp, types.double, _vp))
CVodeSVtolerances = types.ExternalFunction("CVodeSVtolerances", types.intc(_vp, types.double, _vp))
CVodeGetDky = types.ExternalFunction("CVodeGetDky", types.intc(_vp, types.double, types.intc, _vp))
CVodeGetLastStep = types.ExternalFunction("CVodeGetLastStep", types.intc(_vp, _vp))
CVodeGetLastOrder = types.ExternalFunction("CVodeGetLastOrder", types.intc(_vp, _vp))
CVodeGetNumRhsEvals = types.ExternalFunction("CVodeGetNumRhsEvals", types.intc(_vp, _vp))
CVodeSetInitStep = types.ExternalFunction("CVodeSetInitStep", types.intc(_vp, types.double))
N_VScale_Serial = types.ExternalFunction("N_VScale_Serial", types.void(types.double, _vp, _vp))
N_VLinearSum_Serial = types.ExternalFunction(
    "N_VLinearSum_Serial", types.void(types.double, _vp, types.double, _vp, _vp)
)


@numba.njit(cache=True)
def last_step(mem, hq):
    """Step size h (into ``hq[0]``) and order q (returned) of CVODE's last step; between
    steps these are the h and q that CVodeGetDky interpolates with.  ``mem`` is the
    address of CVODE's memory block."""
    mem_p = as_voidptr(np.uint64(mem))
    CVodeGetLastStep(mem_p, as_voidptr(np.uint64(hq.ctypes.data)))
    CVodeGetLastOrder(mem_p, as_voidptr(np.uint64(hq.ctypes.data) + np.uint64(8)))
    return int(hq[1:].view(np.int32)[0])


def warnings_to_stderr(funcs: dict, ctx) -> bool:
    """Send SUNDIALS' warnings in context ``ctx`` to stderr, not stdout (its default):
    a CLI's standard output is its data.  ``funcs``: :func:`lib`.

    CVODE warns, for example, when a step is below the resolution of the time
    (``t + h = t``).  Through SUNDIALS' public logger (``SUNContext_GetLogger``,
    ``SUNLogger_SetWarningFilename``); True once the warnings go to stderr.
    """
    logger = _ptr()
    if funcs["SUNContext_GetLogger"](ctx, ctypes.byref(logger)) != 0 or not logger.value:
        return False  # pragma: no cover - a context always has a logger
    return funcs["SUNLogger_SetWarningFilename"](logger, b"stderr") == 0


@numba.njit(cache=True)
def _compiled_layout(nv):
    """(data address, length) of serial N_Vector ``nv`` (an address) as the compiled
    :func:`nvector_data` and :func:`nvector_length` read them."""
    p = as_voidptr(np.uint64(nv))
    return address(nvector_data(p)), nvector_length(p)


def _layout_ok() -> bool:
    """True if :func:`nvector_data` and :func:`nvector_length` (as compiled, the cache
    included) read what SUNDIALS' own functions return, on a vector of length 7."""
    funcs = lib()
    ctx = _ptr()
    if funcs["SUNContext_Create"](0, ctypes.byref(ctx)) != 0:
        return False
    try:
        nv = funcs["N_VNew_Serial"](7, ctx)
        try:
            want = ctypes.cast(funcs["N_VGetArrayPointer_Serial"](nv), ctypes.c_void_p).value
            got, length = _compiled_layout(nv)
            return want == got and length == 7
        finally:
            funcs["N_VDestroy_Serial"](nv)
    finally:
        funcs["SUNContext_Free"](ctypes.byref(ctx))


class DirectBackendWarning(UserWarning):
    """The direct backend does not load here: ``"auto"`` stands for scikit-sundae."""


@functools.cache
def _status() -> str | None:
    """Why the direct backend cannot run here, or None if it can."""
    try:
        build()
    except (OSError, SundialsVersionError, AttributeError) as exc:
        return f"{type(exc).__name__}: {exc}"
    if not HAVE_SYMBOLS:
        return "SUNDIALS' symbols do not resolve for compiled code"
    try:
        if not _layout_ok():
            return "the serial N_Vector's content is not laid out as nvector_serial.h says"
    except (OSError, AttributeError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def unavailable_reason() -> str | None:
    """Why the direct backend cannot run here (the text of its warning), or None."""
    return _status()


@functools.cache
def available() -> bool:
    """True if scikit-sundae's SUNDIALS libraries load, are a SUNDIALS this code drives
    (:func:`build`), have the expected vector layout, and CVode resolves for compiled
    code.  If not, a :class:`DirectBackendWarning` says why (once)."""
    reason = _status()
    if reason is not None:
        warnings.warn(
            f"the direct CVODE backend is not available ({reason}); 'auto' uses scikit-sundae",
            DirectBackendWarning,
            stacklevel=2,
        )
    return reason is None
