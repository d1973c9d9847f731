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
maxima run in compiled code (:func:`hertzode.integrate.cvode.stepping.advance`), and only
openings, closings, samples and the end return to Python.  This backend also offers
CVODE's fixed-point nonlinear solver (the default here, see
:class:`hertzode.model.params.ReferenceOptions`), which scikit-sundae does not.

Seven more things make a step cheaper here.  All but the third are checked against
SUNDIALS itself once per process and used only if the check passes (else CVODE runs as
it ships); the third is checked against a numpy model of its summation order bit for
bit and against SUNDIALS' norm to round-off (:func:`fast_norm_ok`).  The vector
operations among them (prediction, norm, correction, N_VScale) are operations of
hertzode's own N_Vector (:mod:`~hertzode.integrate.cvode.nvector`, SUNDIALS' generic
vector API), whose clones also say where CVODE's Nordsieck vectors are (for the second);
the error weights go through CVodeWFtolerances, the fixed-point iteration through a
nonlinear solver of hertzode's (SUNDIALS' generic nonlinear-solver API).  Nothing reads
or writes CVODE's memory or that of a SUNDIALS solver.  A result records which were
taken (``cvode_fast_paths``), and :func:`build_attributes` which SUNDIALS ran them
(a SUNDIALS not among :data:`~hertzode.integrate.cvode.library.TESTED_BUILDS` warns,
:class:`SundialsVersionWarning`):

* CVODE's prediction, 36 passes over the state at order 8, runs as one pass with the same
  additions in the same order, up to order 8 (:mod:`hertzode.integrate.cvode.nordsieck`,
  :func:`fused_prediction_ok`): bit-identical;
* a force maximum is located on the five components of CVODE's interpolant it needs,
  read from the Nordsieck array, instead of the whole state
  (:func:`hertzode.integrate.cvode.interpolant.interp_rows`, :func:`local_interp_ok`):
  bit-identical;
* with fixed-point iteration, the weighted RMS norm is summed in eight partial sums
  (:func:`~hertzode.integrate.cvode.callbacks.wrms_norm_c`, :func:`fast_norm_ok`):
  another summation order, so not bit-identical (round-off of a norm that steers the
  step size);
* the error weights ``1 / (rtol |y| + atol)``, three passes of cvEwtSetSV before every
  step, are one (:func:`~hertzode.integrate.cvode.callbacks.ewt_c`, a ``CVEwtFn`` given
  to CVodeWFtolerances; rtol and atol sit at the end of the parameter block,
  :func:`pack_params`; :func:`fast_error_weights_ok`): bit-identical;
* each step's correction of the Nordsieck array, ``N_VScaleAddMulti(q + 1, l, acor,
  zn, zn)``, which SUNDIALS does as q + 1 N_VLinearSum passes for a serial vector, is
  one pass by blocks (:func:`~hertzode.integrate.cvode.callbacks.scale_add_multi`,
  :func:`fused_scale_add_ok`): bit-identical;
* N_VScale (the fixed-point iteration's two copies per iteration and its scaling by
  rl1) is compiled here for this machine's vector instructions
  (:func:`~hertzode.integrate.cvode.callbacks.scale_c`, :func:`fast_scale_ok`), the same
  cases and operations as N_VScale_Serial: bit-identical.
* the fixed-point iteration, six passes over the state per iteration in SUNDIALS
  (SUNNonlinSolSolve_FixedPoint calling CVODE's cvNlsFPFunction: copy, sum, right-hand
  side, linear sum, scale, copy, difference), runs in two: hertzode's own
  SUNNonlinearSolver (:class:`~hertzode.integrate.cvode.nonlinear.FixedPointSolver`)
  calls CVODE's system function and test as SUNDIALS' does; the system function's
  closing linear sum and scaling, operations of hertzode's vector, only record h, zn[1]
  and rl1, and the solver does them with its copies and difference in one pass (four
  passes without the fused prediction and compiled N_VScale; :func:`fused_fixed_point_ok`
  checks both): bit-identical, CVODE's counters included.

On 200 grains these took a run from 0.53 s to 0.40 s; on 2000 the first 5 ms of the
collision from 3.6 s to 2.0 s (docs, "Performance").

The state layout, contact law and modes are those of :mod:`hertzode.model`; the
parameters (masses, stiffnesses, modes, initial velocities, gravity) live in one float64
array that CVODE hands to the right-hand side as ``user_data``, so a mode switch is a
write into that array.

The code lives in the modules beside this one, from the bottom up:
:mod:`~hertzode.integrate.cvode.library` (where the libraries are, which SUNDIALS they
are), :mod:`~hertzode.integrate.cvode.sundials` (the libraries, their functions, pointer
intrinsics), :mod:`~hertzode.integrate.cvode.callbacks` (the compiled C functions CVODE
calls), :mod:`~hertzode.integrate.cvode.interpolant` and
:mod:`~hertzode.integrate.cvode.nordsieck` (the Nordsieck kernels),
:mod:`~hertzode.integrate.cvode.nvector` (hertzode's N_Vector),
:mod:`~hertzode.integrate.cvode.prediction` (its fused linear sum),
:mod:`~hertzode.integrate.cvode.nonlinear` (hertzode's fixed-point solver),
:mod:`~hertzode.integrate.cvode.stepping` (the compiled step
loop), :mod:`~hertzode.integrate.cvode.solver` (:class:`DirectCVODE`) and
:mod:`~hertzode.integrate.cvode.checks` (the checks against SUNDIALS).  This module names
what the steppers and the driver use of them; a check switched off here (a test's
``monkeypatch.setattr(direct, "fused_prediction_ok", ...)``) is off for the steppers
made afterwards.
"""

from __future__ import annotations

from .callbacks import pack_params
from .checks import (
    fast_error_weights_ok,
    fast_norm_ok,
    fast_scale_ok,
    fused_fixed_point_ok,
    fused_prediction_ok,
    fused_scale_add_ok,
)
from .library import SundialsVersionError, SundialsVersionWarning
from .solver import DirectCVODE, local_interp_ok
from .sundials import (
    CV_ADAMS,
    CV_BDF,
    CV_NORMAL,
    CV_ONE_STEP,
    DirectBackendWarning,
    as_voidptr,
    available,
    build,
    build_attributes,
    last_step,
    unavailable_reason,
)

__all__ = [
    "CV_ADAMS",
    "CV_BDF",
    "CV_NORMAL",
    "CV_ONE_STEP",
    "DirectBackendWarning",
    "DirectCVODE",
    "SundialsVersionError",
    "SundialsVersionWarning",
    "as_voidptr",
    "available",
    "build",
    "build_attributes",
    "fast_error_weights_ok",
    "fast_norm_ok",
    "fast_scale_ok",
    "fused_fixed_point_ok",
    "fused_prediction_ok",
    "fused_scale_add_ok",
    "last_step",
    "local_interp_ok",
    "pack_params",
    "unavailable_reason",
]
