"""The CVODE reference integrator with located contact events.

How it works
------------
CVODE (Adams of order up to 8 by default; each step solved by fixed-point iteration on
the direct backend, or by Newton with a tridiagonal difference-quotient Jacobian, the
only choice through scikit-sundae) takes one internal step at a time.  After each step
:func:`hertzode.integrate.events.scan_step` compares every contact's overlap and closing speed
with their values at the start of the step.  A candidate is located on CVODE's own
interpolant (``CV_NORMAL`` output inside the last step) to a few ulps in time:

* a contact *opening* or *closing* ends the segment: the state at the located time
  becomes the initial state of a fresh CVODE problem (``CVodeReInit``) with that
  contact's mode switched, so no step ever straddles the z^(3/2) singularity of the
  force law and the method keeps its order;
* a *force maximum* (the closing speed changes sign from + to -; for contact 0 this is
  grain 1's velocity changing sign) is recorded without a restart.

Samples are interpolated the same way, so the sample times never change the step
sequence: a run gives the same numbers whatever is sampled.

The run ends at the user's end time, or by itself when the collision is over
(:func:`hertzode.model.collision_over`): no closed contact loaded, grain 1 not moving
toward the wall and velocities not decreasing away from it, within the velocity
tolerance (then no pair can meet again, or only slower than that, and the motion is
free flight).

Under gravity the velocity state is measured from an anchor that moves with the motion
(see :class:`~hertzode.integrate.driver.SteppedRun`), so that CVODE's relative tolerance
keeps weighing velocities of the size of the physical ones; every state handed out is
measured from the system's own anchor.

The modules
-----------
This module checks what is asked (an unsupported case is refused here, once) and runs
one of two drivers: :class:`~hertzode.integrate.driver.SteppedRun` for the backends that
step one CVODE integration of the whole chain (:mod:`hertzode.integrate.stepper`), and
:class:`~hertzode.integrate.clusters_run.ClusterRun` for the "clusters" backend.  Both
keep their events, samples, end test and progress in :mod:`hertzode.integrate.records`;
CVODE's tolerances come from :mod:`hertzode.integrate.tolerances`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..model.backends import unsupported
from ..model.params import Case, ReferenceOptions
from ..model.system import System
from .backends import BackendChoice, choose_backend, resolve_backend, resolve_nonlinear_solver
from .cvode import direct
from .driver import SteppedRun
from .run import RawRun, ReferenceSolverError, RunInterrupted, run_with_samples
from .tolerances import (
    CVODE_RTOL_FLOOR,
    CVODE_SAFETY,
    DEFAULT_RTOL,
    RMS_REFERENCE_SIZE,
    cvode_abs_factor,
    cvode_factor,
    tolerances,
)

__all__ = [
    "CVODE_RTOL_FLOOR",
    "CVODE_SAFETY",
    "DEFAULT_RTOL",
    "RMS_REFERENCE_SIZE",
    "ReferenceSolverError",
    "RunInterrupted",
    "cvode_abs_factor",
    "cvode_factor",
    "integrate_reference",
    "resolve_backend",
    "run_reference",
    "tolerances",
]


def integrate_reference(
    system: System,
    options: ReferenceOptions,
    *,
    end_time: float | None,
    sample_times: np.ndarray | None = None,
    sample_interval: float | None = None,
    event_states: bool = False,
    progress: Callable[[float, int, float | None], None] | None = None,
    sink: Callable[[np.ndarray, np.ndarray], None] | None = None,
    expected_end: float | None = None,
    event_folder: str | Path | None = None,
) -> RawRun:
    """Integrate a chain collision with CVODE and located contact events.

    Parameters
    ----------
    system : System
        The resolved chain (:func:`hertzode.model.build_system`).
    options : ReferenceOptions
        Tolerances and method.
    end_time : float or None
        End of the run, s; None: the end of the collision.
    sample_times : ndarray, optional
        Increasing sample times, s (>= 0).
    sample_interval : float, optional
        Or: sample every ``sample_interval`` s from t = 0 until the end.
    event_states : bool
        Keep the full state at every event.
    progress : callable, optional
        Called as ``progress(t, n_events, end_time)`` now and then.
    expected_end : float, optional
        Where the run is known to end (e.g. from a first pass), for the progress report
        only.
    sink : callable, optional
        ``sink(t, y)`` takes the samples in chunks (times (n,), states (n, 2 N + 1)); they
        are then not kept, so memory does not grow with the number of samples.
    event_folder : str or Path, optional
        On the "clusters" backend: keep the event table in files in a temporary folder
        made there, so memory does not grow with the number of events; the run's
        ``event_files`` then holds them (:class:`~hertzode.integrate.run.RawRun`), and
        its :meth:`~hertzode.integrate.run.RawRun.close_event_files` removes them.  The
        other backends keep their events in memory.

    Returns
    -------
    RawRun

    Raises
    ------
    ReferenceSolverError
        If CVODE fails, with the time, contact modes and counters in the message.
    RunInterrupted
        On KeyboardInterrupt (SIGINT, or SIGTERM turned into one by the CLI); it holds
        the run up to the interruption.
    """
    if system.gravity > 0 and end_time is None:
        raise ValueError("a run under gravity needs an end time")
    _refuse_unsupported(system, options, event_states)
    if options.backend == "auto":
        options = replace(options, backend=choose_backend(system, options, event_states).name)
    when = {
        "end_time": end_time, "sample_times": sample_times, "sample_interval": sample_interval,
        "progress": progress, "sink": sink, "expected_end": expected_end,
    }  # fmt: skip
    if options.backend == "clusters":
        # imported here: its compiled kernels take 0.13 s to load, for long chains only
        from .clusters_run import ClusterRun

        return ClusterRun(
            system, options, event_states=event_states, event_folder=event_folder, **when
        ).run()
    return SteppedRun(system, options, event_states=event_states, **when).run()


def _refuse_unsupported(system: System, options: ReferenceOptions, event_states: bool) -> None:
    """What the chosen backend does not do (:func:`hertzode.model.backends.unsupported`),
    a "clusters" backend this machine cannot run, and fixed-point iteration where "auto"
    stands for scikit-sundae: every refusal of the driver, before any work."""
    problems = unsupported(
        options.backend, gravity=system.gravity, event_states=event_states,
        method=options.method, nonlinear_solver=options.nonlinear_solver,
        damped=system.damped, wall=system.wall,
    )  # fmt: skip
    if options.backend == "clusters" and not (direct.available() and direct.local_interp_ok()):
        problems.append(
            "backend 'clusters' needs the direct backend's SUNDIALS libraries and CVODE's "
            "Nordsieck array where hertzode expects it, which this machine does not have; "
            "use backend = 'direct' or 'sksundae'"
        )
    if (
        options.backend == "auto"
        and resolve_backend("auto") == "sksundae"
        and options.nonlinear_solver == "fixedpoint"
    ):
        problems.append(
            "`nonlinear_solver` 'fixedpoint' needs the direct backend, which is not "
            "available here; use nonlinear_solver = 'newton'"
        )
    if problems:
        raise ReferenceSolverError("; ".join(problems))


_NONLINEAR_SOLVER_TEXT = {
    "newton": "Newton, band linear solver (lband = uband = 1), difference-quotient Jacobian",
    "fixedpoint": (
        "fixed-point iteration, no acceleration (SUNNonlinSol_FixedPoint, or hertzode's"
        " SUNNonlinearSolver of the same iteration where cvode_fast_paths names it)"
    ),
}


def run_reference(
    case: Case,
    system: System,
    *,
    progress: Callable[[float, int, float | None], None] | None = None,
    sink: Callable[[np.ndarray, np.ndarray], None] | None = None,
    event_folder: str | Path | None = None,
) -> RawRun:
    """Integrate a case with the sampling of its ``[output]`` options.

    :func:`integrate_reference` once or twice
    (:func:`hertzode.integrate.run.run_with_samples`); the returned run's
    ``solver_attrs`` hold the tolerances CVODE was given, the backend, the nonlinear
    solver, the event thresholds and the number of passes.

    Parameters
    ----------
    case : Case
        The validated problem.
    system : System
        ``build_system(case)``.
    progress : callable, optional
        ``progress(t, n_events, end_time)``, called about twice a second.
    sink : callable, optional
        Takes the samples of the sampling pass (:func:`integrate_reference`).
    event_folder : str or Path, optional
        Where the event tables of both passes go in files (:func:`integrate_reference`);
        the first pass's are removed once it is over.

    Raises
    ------
    RunInterrupted
        On KeyboardInterrupt, holding the raw run up to the interruption, its
        ``solver_attrs`` filled.
    """
    choice = choose_backend(system, case.reference, case.output.event_states)
    _refuse_unsupported(system, case.reference, case.output.event_states)
    options = replace(case.reference, backend=choice.name)

    def integrate(final: bool, **when) -> RawRun:
        raw = integrate_reference(
            system, options, event_states=final and case.output.event_states,
            progress=progress, sink=sink if final else None, event_folder=event_folder,
            **when,
        )  # fmt: skip
        if not final:  # only its end is needed
            raw.close_event_files()
        return raw

    try:
        raw = run_with_samples(case, integrate)
    except RunInterrupted as stop:
        part = stop.result
        part.solver_attrs = {**_solver_attrs(system, options, part, choice), **part.solver_attrs}
        raise
    raw.solver_attrs = {**_solver_attrs(system, options, raw, choice), **raw.solver_attrs}
    return raw


def _solver_attrs(
    system: System, options: ReferenceOptions, raw: RawRun, choice: BackendChoice
) -> dict:
    """The settings of a reference run, as global attributes of its result."""
    cvode_rtol, atol_z, atol_v, atol_j = tolerances(system, options)
    solver = resolve_nonlinear_solver(options)
    return {
        "rtol": options.rtol,
        "cvode_method": options.method,
        "cvode_backend": choice.name,
        "cvode_backend_reason": choice.reason,
        "cvode_rtol": cvode_rtol,
        "cvode_atol_overlap": atol_z,
        "cvode_atol_velocity": atol_v,
        "cvode_atol_impulse": atol_j,
        "cvode_max_order": options.order,
        "cvode_nonlinear_solver": solver,
        "cvode_nonlinear_solver_description": _NONLINEAR_SOLVER_TEXT[solver],
        "cvode_fast_paths": raw.fast_paths,
        "event_open_threshold": atol_z,
        "event_force_maximum_threshold": 100.0 * atol_z,
        "event_force_maximum_speed_threshold": atol_v,
        **direct.build_attributes(),
    }
