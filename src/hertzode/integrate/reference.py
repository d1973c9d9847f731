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
(see :func:`integrate_reference`), so that CVODE's relative tolerance keeps weighing
velocities of the size of the physical ones; every state handed out is measured from
the system's own anchor.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable

import numpy as np

from ..model.backends import unsupported
from ..model.contact import hertz_force
from ..model.params import Case, ReferenceOptions
from ..model.system import (
    System,
    closing_speeds,
    contact_rates,
    initial_state,
    overlaps_and_speeds,
    time_cap,
)
from ..model.system import collision_over as model_collision_over
from . import events as ev
from .backends import make_stepper, resolve_backend, resolve_nonlinear_solver
from .cvode import direct
from .cvode.clusters import DONE, FAILED, MAYBE_OVER, PAUSE, SAMPLE, ClusterEngine
from .run import RawRun, ReferenceSolverError, RunInterrupted, run_with_samples

__all__ = [
    "CVODE_SAFETY",
    "ReferenceSolverError",
    "RunInterrupted",
    "cvode_abs_factor",
    "cvode_factor",
    "integrate_reference",
    "resolve_backend",
    "run_reference",
    "tolerances",
]


#: hertzode's tolerances are targets for the *global* error; CVODE's are local and are
#: measured in a weighted RMS norm.  CVODE is handed hertzode's tolerances times this
#: factor.  Measured against an independent integrator (DOP853 with its own events,
#: ``tests/oracle.py``) on the paper's chain, the final-velocity errors are then 0.07 to
#: 1.1 x rtol at 20 grains and 0.16 to 2.5 x rtol at 100, for rtol 1e-6 to 1e-12
#: (README, "Tolerances").  With 1e-3 they were 0.2 to 3.5 x and 0.5 to 4.3 x.
CVODE_SAFETY = 3e-4
#: The RMS norm averages over all 2 N + 1 state components while only the few contacts
#: carrying a wave have errors: the error allowed to those grows as sqrt(2 N + 1).
#: Measured at rtol 1e-12 without this: 1.8e-11 v0 (N = 20), 5.8e-11 (100), 1.9e-10 (400).
#: Beyond this many components CVODE's tolerances shrink as 1/sqrt(2 N + 1).
RMS_REFERENCE_SIZE = 41
#: CVODE's rtol is not taken below this.  CVODE stops with "too much accuracy requested"
#: when the unit round-off times the weighted norm of the state exceeds 1; that norm is
#: at most 1 / rtol, so any rtol above 2.2e-16 is safe.  At 1e-15 (the floor until
#: 2026-12) the default reached only 3.5e-12 v0 on 20 grains and 8.2e-12 on 100.
CVODE_RTOL_FLOOR = 2.5e-16
#: hertzode's default rtol (:class:`hertzode.model.params.ReferenceOptions`).
DEFAULT_RTOL = 1e-12

#: CVODE steps at most per call of the compiled step loop before Python looks in
#: (progress, interrupts); the results do not depend on it
STEPS_PER_CALL = 20_000


def cvode_factor(system: System, rtol: float) -> float:
    """The factor from hertzode's tolerances to CVODE's for this chain and ``rtol``."""
    f = CVODE_SAFETY * min(1.0, math.sqrt(RMS_REFERENCE_SIZE / system.n_state))
    return max(f, CVODE_RTOL_FLOOR / rtol)


def cvode_abs_factor(system: System, rtol: float) -> float:
    """The factor from hertzode's absolute tolerances to CVODE's: :func:`cvode_factor` at
    ``rtol``, but at the default rtol for any ``rtol`` below it (see :func:`tolerances`)."""
    return cvode_factor(system, max(rtol, DEFAULT_RTOL))


def tolerances(system: System, options: ReferenceOptions) -> tuple[float, float, float, float]:
    """The tolerances handed to CVODE for ``options``.

    Returns
    -------
    rtol, atol_overlap, atol_velocity, atol_impulse : float
        CVODE's relative tolerance and absolute tolerances (m, m/s, N s): hertzode's
        values times :func:`cvode_factor` (:data:`CVODE_SAFETY`, times
        sqrt(41 / (2 N + 1)) for chains longer than 20 grains, and never below
        :data:`CVODE_RTOL_FLOOR` in rtol).  Below the default rtol (1e-12) the floor
        holds CVODE's rtol only: the absolute tolerances take the factor of the default
        rtol and so keep shrinking in proportion to ``rtol``.  hertzode's default
        absolute tolerances are ``rtol`` times the smaller of the grain and wall overlap
        scales, ``rtol`` times the largest initial speed, and ``rtol`` times m_ref v_ref.
    """
    rtol = options.rtol
    atol_z = options.atol_overlap
    if atol_z is None:
        atol_z = rtol * min(system.length_scale, system.wall_length_scale)
    atol_v = options.atol_velocity
    if atol_v is None:
        atol_v = rtol * system.v_ref
    atol_j = rtol * system.m_ref * system.v_ref
    s = cvode_factor(system, rtol)
    # CVODE's rtol stops at its floor; below the default rtol the absolute tolerances go
    # on shrinking with rtol, so that asking for less than the default still tightens
    # something (on chains longer than 20 grains the default already sits on the floor)
    s_abs = cvode_abs_factor(system, rtol)
    return s * rtol, s_abs * float(atol_z), s_abs * float(atol_v), s_abs * float(atol_j)


class _EventLog:
    """The events of a run in growable numpy arrays (25 bytes an event).

    The Python driver adds events one by one; maxima located in compiled code arrive as
    arrays.  Capacity doubles when full.
    """

    CAPACITY = 256  #: initial capacity, events

    def __init__(self, keep_states: bool) -> None:
        cap = self.CAPACITY
        self._cols = (np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int8), np.empty(cap))
        self._n = 0
        self.states: list[np.ndarray] | None = [] if keep_states else None

    def _room(self, k: int) -> None:
        cap = self._cols[0].size
        if self._n + k > cap:
            cap = max(2 * cap, self._n + k)
            self._cols = tuple(np.resize(col, cap) for col in self._cols)

    def add(self, t: float, contact: int, kind: int, force: float, y: np.ndarray) -> None:
        self._room(1)
        for col, v in zip(self._cols, (t, contact, kind, force), strict=True):
            col[self._n] = v
        self._n += 1
        if self.states is not None:
            self.states.append(y.copy())

    def extend_maxima(self, t: np.ndarray, contact: np.ndarray, force: np.ndarray) -> None:
        """Force maxima located in compiled code (no states are kept for them)."""
        k = t.size
        self._room(k)
        for col, v in zip(self._cols, (t, contact, ev.FORCE_MAXIMUM, force), strict=True):
            col[self._n : self._n + k] = v
        self._n += k

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Times (s), contacts, kinds (int8) and forces (N) of all events, in order."""
        return tuple(col[: self._n].copy() for col in self._cols)

    def trim(self, t_max: float) -> None:
        """Drop the events after ``t_max`` (a run cut short ends there)."""
        keep = self._cols[0][: self._n] <= t_max
        kept = int(keep.sum())
        for col in self._cols:
            col[:kept] = col[: self._n][keep]
        if self.states is not None:
            self.states = [y for y, k in zip(self.states, keep, strict=True) if k]
        self._n = kept

    def __len__(self) -> int:
        return self._n


class _Samples:
    """Sample times (a fixed array, or an endless grid k * interval) and their states.

    With a ``sink`` the states are handed on in chunks and not kept.
    """

    CHUNK = 1024  # = the archive's time chunk: each file chunk is compressed once

    def __init__(self, times: np.ndarray | None, interval: float | None, sink=None) -> None:
        self._times = times
        self._interval = interval
        self._k = 0
        self._sink = sink
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.last: tuple[float, np.ndarray] | None = None

    def flush(self) -> None:
        if self._sink is not None and self.t:
            # detach first: a flush cut short by an interrupt is never handed on twice
            t, y = np.array(self.t), np.array(self.y)
            self.t, self.y = [], []
            self._sink(t, y)

    def next_time(self) -> float:
        if self._times is not None:
            return float(self._times[self._k]) if self._k < self._times.size else math.inf
        if self._interval is not None:
            return self._k * self._interval
        return math.inf

    def take(self, t: float, y: np.ndarray) -> None:
        yy = np.array(y, dtype=np.float64)
        self.t.append(t)
        self.y.append(yy)
        self.last = (t, yy)
        self._k += 1
        if self._sink is not None and len(self.t) >= self.CHUNK:
            self.flush()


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
    if options.backend == "clusters":
        return _integrate_clusters(
            system, options, end_time=end_time, sample_times=sample_times,
            sample_interval=sample_interval, progress=progress, sink=sink,
            expected_end=expected_end,
        )  # fmt: skip
    n = system.n
    cvode_rtol, atol_z, atol_v, atol_j = tolerances(system, options)
    atol = np.empty(system.n_state)
    atol[0] = atol_j
    atol[1::2] = atol_z
    atol[2::2] = atol_v
    eps_open = atol_z
    eps_track = 100.0 * atol_z
    eps_speed = atol_v

    mass, stiffness, g = system.mass, system.stiffness, system.gravity
    counters = {"steps": 0, "rhs_calls": 0, "restarts": 0, "interpolations": 0}
    if g > 0.0:
        counters["reanchors"] = 0
    stepper = make_stepper(system, options, cvode_rtol, atol)
    closed = stepper.closed  # writing a mode here switches it in the right-hand side
    # The velocity state is measured from the anchor v0 - g t (grains that no contact has
    # touched keep it exactly).  Under gravity the wall's impulses make that difference
    # grow as g t while the velocities stay small, and CVODE's relative tolerance, which
    # weighs |y|, would let the velocity errors grow with it.  So under gravity the
    # anchor moves to the current velocities at every restart (``reanchor``); states
    # leave this function measured from the system's own anchor (``to_user``).
    v0 = stepper.velocity0  # writing here changes the anchor the right-hand side uses
    # Under gravity the steppers also stop at the first step after which a velocity has
    # drifted more than `drift_limit` from the anchor (then |y| would loosen CVODE's
    # relative tolerance on it, and y itself is only good to round-off times |y|), and
    # the driver moves the anchor there: in place on the direct backend, by a restart
    # through scikit-sundae.
    drift_limit = system.v_ref if g > 0.0 else math.inf

    # A run without a natural end must stop somewhere: far beyond any collision.  The
    # same far target is handed to every CVODE step (it sets CVODE's first step after
    # each restart), so that a given end time changes nothing but where the run stops.
    t_cap = time_cap(system)
    if end_time is not None:
        t_cap = max(t_cap, 2.0 * end_time)

    samples = _Samples(sample_times, sample_interval, sink)
    log = _EventLog(event_states)

    def status_text(t: float) -> str:
        modes = "".join("C" if c else "o" for c in closed)
        if len(modes) > 60:
            modes = f"{modes[:60]}... ({int(closed.sum())} of {n} closed)"
        return (
            f"t = {t!r} s; contact modes (C closed, o open, from the wall): {modes}; "
            f"counters: {counters}, events: {len(log)}"
        )

    def failed(err: Exception) -> ReferenceSolverError:
        return ReferenceSolverError(
            f"CVODE failed: {err}; {status_text(t_now)}. What to change: check that the "
            "case's velocities, stiffnesses and times are the ones meant, then try a looser "
            '`rtol`, `method = "BDF"` or `nonlinear_solver = "newton"` in [reference]'
        )

    def interp(t: float) -> np.ndarray:
        counters["interpolations"] += 1
        try:
            return stepper.interp(t)
        except RuntimeError as err:
            raise failed(err) from err

    def to_user(yy: np.ndarray) -> np.ndarray:
        """A state measured from the system's own velocity anchor."""
        if g == 0.0:
            return yy
        out = np.array(yy, dtype=np.float64)
        out[2::2] += v0 - system.velocity0
        return out

    def reanchor(yy: np.ndarray) -> np.ndarray:
        """Move the anchor onto the velocities of ``yy`` (under gravity only)."""
        if g == 0.0:
            return yy
        v0[:] += yy[2::2]
        out = np.array(yy, dtype=np.float64)
        out[2::2] = 0.0
        return out

    def interp_user(t: float) -> np.ndarray:
        return to_user(interp(t))

    wall_clock = _time.perf_counter()
    y = initial_state(system)
    t_now = 0.0
    stepper.init(0.0, y)
    scan = ev.Scan(
        z=np.empty((2, n)),
        s=np.empty((2, n)),
        closed=closed,
        armed=np.zeros(n, dtype=np.int8),
        velocity0=v0,
        gravity=g,
        eps_open=eps_open,
        eps_track=eps_track,
        eps_speed=eps_speed,
        contact=np.empty(2 * n, dtype=np.int64),
        kind=np.empty(2 * n, dtype=np.int64),
        root=np.empty(2 * n, dtype=np.int64),
    )
    zbuf, sbuf = scan.z, scan.s
    # force maxima need no restart: the direct backend locates them without leaving
    # compiled code unless their states are kept
    compiled_maxima = stepper.locate_maxima_here(
        not event_states, math.inf if end_time is None else end_time
    )
    overlaps_and_speeds(0.0, y, v0, g, zbuf[0], sbuf[0])
    scan.armed[:] = sbuf[0] > eps_speed

    def value_and_slope(t: float, yy: np.ndarray, j: int, which: int) -> tuple[float, float]:
        """A root function of contact j and its time derivative at state yy."""
        z, s, ds = contact_rates(t, yy, j, mass, stiffness, closed, v0, g)
        if which == ev.ROOT_SPEED:
            return s, ds
        return (z + eps_open if which == ev.ROOT_OVERLAP_SHIFTED else z), s

    def emit_samples_until(t_stop: float, state_at: Callable[[float], np.ndarray]) -> None:
        ts = samples.next_time()
        while ts <= t_stop:
            samples.take(ts, state_at(ts))
            ts = samples.next_time()

    # the end test allows hertzode's own velocity tolerance (model.collision_over)
    end_speed_tol = atol_v / cvode_abs_factor(system, options.rtol)

    def collision_over(yy: np.ndarray) -> bool:
        if g > 0:
            return False
        return model_collision_over(v0 + yy[2::2], yy[1::2], end_speed_tol, closed)

    y_end = y
    try:
        if samples.next_time() == 0.0:
            samples.take(0.0, y)
        # grains that start apart and never meet (all moving away, or at rest)
        ended = collision_over(y)
        last_progress = wall_clock
        y_last_good, t_last_good = y, 0.0
        t_step_start = 0.0
        while not ended:
            # no tstop: CVODE's first step depends on it; the end is interpolated instead.
            # Steps until a contact candidate, a sample or the end needs Python.
            t_stop = min(samples.next_time(), t_cap if end_time is None else end_time)
            try:
                steps, nc, flag, t_start, t_now, y_start, y_new = stepper.advance(
                    t_step_start, t_cap, t_stop, STEPS_PER_CALL, drift_limit, scan
                )
            except RuntimeError as err:
                raise failed(err) from err
            if compiled_maxima:
                m_t, m_j, m_f, m_interp = stepper.take_maxima()
                log.extend_maxima(m_t, m_j, m_f)
                counters["interpolations"] += m_interp
            if flag < 0:
                raise failed(
                    RuntimeError(
                        f"{stepper.failed_in} returned flag {flag}{stepper.last_error_text()}"
                    )
                )
            counters["steps"] += steps
            # (y_last_good is kept measured from the system's anchor, for an interrupt)
            t_step_start, y_last_good, t_last_good = t_start, to_user(y_start), t_start
            if nc:
                roots = []
                for c in range(nc):
                    j, kind, which = int(scan.contact[c]), int(scan.kind[c]), int(scan.root[c])
                    fa, da = value_and_slope(t_step_start, y_start, j, which)
                    fb, db = value_and_slope(t_now, y_new, j, which)

                    def f(t, j=j, which=which):
                        yy = interp(t)
                        return (*value_and_slope(t, yy, j, which), yy)

                    tr, ye = ev.locate_root_newton(f, t_step_start, fa, da, t_now, fb, db)
                    roots.append((tr, kind, j, ye))
                roots.sort(key=lambda rt: rt[0])
                if end_time is not None:
                    # the run stops at the end time: what lies beyond it did not happen
                    roots = [rt for rt in roots if rt[0] <= end_time]
                terminal = [rt for rt in roots if rt[1] != ev.FORCE_MAXIMUM]
                t_switch = terminal[0][0] if terminal else math.inf
                tol = 8.0 * np.spacing(max(t_switch, 1e-300)) if terminal else 0.0
                for tr, kind, j, ye in roots:
                    if kind == ev.FORCE_MAXIMUM and tr <= t_switch:
                        log.add(tr, j, kind, hertz_force(stiffness[j], ye[1 + 2 * j]), to_user(ye))
                        scan.armed[j] = 0
                if terminal:
                    emit_samples_until(t_switch, interp_user)
                    y_sw = interp(t_switch)
                    y_sw_user = to_user(y_sw)
                    for tr, kind, j, _ in terminal:
                        if tr <= t_switch + tol:
                            closed[j] = 1 if kind == ev.CLOSE else 0
                            log.add(tr, j, kind, 0.0, y_sw_user)
                    t_now = t_switch
                    if collision_over(y_sw):
                        ended = True
                        y_end = y_sw_user
                        break
                    y_sw = reanchor(y_sw)
                    stepper.init(t_switch, y_sw)
                    counters["restarts"] += 1
                    overlaps_and_speeds(t_switch, y_sw, v0, g, zbuf[0], sbuf[0])
                    t_step_start = t_switch
                    y_last_good, t_last_good = y_sw_user, t_switch
                    if len(log) > options.max_events:
                        raise ReferenceSolverError(
                            f"more than max_events = {options.max_events} events; "
                            + status_text(t_now)
                        )
                    continue
            emit_samples_until(t_now if end_time is None else min(t_now, end_time), interp_user)
            if end_time is not None and t_now >= end_time:
                y_end = to_user(interp(end_time) if t_now > end_time else y_new)
                t_now = end_time
                break
            if t_now >= t_cap:
                raise ReferenceSolverError(
                    f"the collision did not end by t = {float(t_cap):.9g} s (no end time was "
                    "given); give `[time] end`. " + status_text(t_now)
                )
            zbuf[0], sbuf[0] = zbuf[1], sbuf[1]
            t_step_start = t_now
            y_last_good, t_last_good = to_user(y_new), t_now
            if drift_limit < math.inf and np.abs(y_new[2::2]).max() > drift_limit:
                # under gravity the velocities drift from the anchor between events too:
                # the direct backend shifts CVODE's solution in place (the right-hand
                # side, in the new variables, is the same), scikit-sundae restarts
                counters["reanchors"] += 1
                y_moved = reanchor(y_new)
                if stepper.shifts_in_place:
                    stepper.shift(y_new - y_moved)
                else:
                    stepper.init(t_now, y_moved)
            if progress is not None:
                now = _time.perf_counter()
                if now - last_progress > 0.5:
                    progress(t_now, len(log), end_time or expected_end)
                    last_progress = now
    except KeyboardInterrupt:
        if samples.last is not None and samples.last[0] > t_last_good:
            # samples were taken past the last completed step: end there instead
            t_last_good, y_last_good = samples.last
        # events may have been logged beyond that point (the rest of their step): the
        # partial run ends at t_last_good, so they did not happen in it
        log.trim(t_last_good)
        samples.flush()
        counters["events"] = len(log)
        counters["rhs_calls"] = stepper.rhs_calls()
        seconds = _time.perf_counter() - wall_clock
        raw = _raw(
            samples, log, system, t_last_good, y_last_good, False, counters, seconds,
            stepper.fast_paths(),
        )  # fmt: skip
        raise RunInterrupted(raw) from None

    t_end, y_end = _free_flight_after(
        system, ended, t_now, y_end, end_time, sample_times, emit_samples_until
    )
    solve_seconds = _time.perf_counter() - wall_clock
    if progress is not None:
        progress(t_end, len(log), end_time or expected_end)

    samples.flush()
    counters["events"] = len(log)
    counters["rhs_calls"] = stepper.rhs_calls()
    return _raw(
        samples, log, system, t_end, y_end, ended, counters, solve_seconds, stepper.fast_paths()
    )


def _free_flight_after(system, ended, t_end, y_end, end_time, sample_times, emit):
    """After a collision that ended by itself at ``t_end``: the samples up to the end time
    (or the last sample time) in free flight, which is exact, handed to
    ``emit(t_stop, state_at)``; returns the run's (end time, final state)."""
    t_after = end_time
    if ended and end_time is None and sample_times is not None and sample_times.size:
        t_after = float(sample_times[-1])
    if not (ended and t_after is not None and t_after > t_end):
        return t_end, y_end
    s_end = np.empty(system.n)
    closing_speeds(t_end, y_end, system.velocity0, system.gravity, s_end)
    y_last = np.array(y_end, dtype=np.float64)

    def flight(t: float) -> np.ndarray:
        yy = y_last.copy()
        yy[1::2] += s_end * (t - t_end)
        return yy

    emit(t_after, flight)
    if end_time is not None:
        return end_time, flight(end_time)
    return t_end, y_end


def _refuse_unsupported(system: System, options: ReferenceOptions, event_states: bool) -> None:
    """What the chosen backend does not do (:func:`hertzode.model.backends.unsupported`),
    and a "clusters" backend this machine cannot run."""
    problems = unsupported(
        options.backend, gravity=system.gravity, event_states=event_states,
        method=options.method, nonlinear_solver=options.nonlinear_solver,
    )  # fmt: skip
    if options.backend == "clusters" and not (direct.available() and direct.local_interp_ok()):
        problems.append(
            "backend 'clusters' needs the direct backend's SUNDIALS libraries and CVODE's "
            "Nordsieck array where hertzode expects it, which this machine does not have; "
            "use backend = 'direct' or 'sksundae'"
        )
    if problems:
        raise ReferenceSolverError("; ".join(problems))


def _integrate_clusters(
    system: System,
    options: ReferenceOptions,
    *,
    end_time: float | None,
    sample_times: np.ndarray | None,
    sample_interval: float | None,
    progress: Callable[[float, int, float | None], None] | None,
    sink: Callable[[np.ndarray, np.ndarray], None] | None,
    expected_end: float | None,
) -> RawRun:
    """:func:`integrate_reference` on the "clusters" backend
    (:mod:`hertzode.integrate.cvode.clusters`)."""

    n = system.n
    cvode_rtol, atol_z, atol_v, atol_j = tolerances(system, options)
    t_cap = time_cap(system)
    if end_time is not None:
        t_cap = max(t_cap, 2.0 * end_time)
    t_stop = t_cap if end_time is None else end_time
    end_speed_tol = atol_v / cvode_abs_factor(system, options.rtol)
    samples = _Samples(sample_times, sample_interval, sink)
    wall_clock = _time.perf_counter()
    engine = ClusterEngine(
        system, rtol=cvode_rtol, atol_j=atol_j, atol_z=atol_z, atol_v=atol_v,
        max_order=options.order, t_end=t_stop, t_out=t_cap, max_events=options.max_events,
    )  # fmt: skip
    fast_paths = engine.fast_paths()

    def over(t: float, yy: np.ndarray) -> bool:
        # closed: the wall contact by its mode, the others if inside a cluster
        closed = np.zeros(n, dtype=np.int8)
        closed[0] = engine.wall_closed()
        closed[1:] = engine.owner[:-1] == engine.owner[1:]
        return model_collision_over(system.velocity0 + yy[2::2], yy[1::2], end_speed_tol, closed)

    def next_sample() -> float:
        ts = samples.next_time()
        return ts if ts <= t_stop else math.inf

    def finish(t_events, t_end, y_end, ended, seconds):
        et, ec, ek, ef = engine.event_table(t_events)
        counters = engine.counters()
        counters["events"] = int(et.size)
        samples.flush()
        nsamp = len(samples.t)
        return RawRun(
            t=np.array(samples.t, dtype=np.float64),
            y=np.array(samples.y, dtype=np.float64).reshape(nsamp, system.n_state),
            event_time=et,
            event_contact=ec,
            event_kind=ek.astype(np.int64),
            event_force=ef,
            event_y=None,
            t_end=float(t_end),
            y_end=np.array(y_end, dtype=np.float64),
            collision_ended=ended,
            counters=counters,
            solve_seconds=seconds,
            fast_paths=fast_paths,
        )

    t_now = 0.0
    y0 = initial_state(system)
    ended = False
    last_progress = wall_clock
    try:
        if samples.next_time() == 0.0:
            samples.take(0.0, y0)
        if over(0.0, y0):
            ended, y_end, t_now = True, y0, 0.0
        while not ended:
            status, t_now = engine.advance(next_sample())
            if status == SAMPLE:
                samples.take(t_now, engine.state(t_now))
            elif status == MAYBE_OVER:
                yy = engine.state(t_now)
                if over(t_now, yy):
                    ended, y_end = True, yy
            elif status == FAILED:
                raise ReferenceSolverError(
                    f"CVODE failed: {engine.failure_text()} at t = {t_now!r} s. What to change: "
                    "check the case's velocities, stiffnesses and times, then try a looser "
                    "`rtol` or backend = 'direct'"
                )
            elif status == DONE:
                if end_time is None:
                    raise ReferenceSolverError(
                        f"the collision did not end by t = {float(t_cap):.9g} s (no end time "
                        "was given); give `[time] end`."
                    )
                if engine.event_count() > options.max_events:
                    raise ReferenceSolverError(
                        f"more than max_events = {options.max_events} events by t = {end_time!r} s"
                    )
                t_now = end_time
                while samples.next_time() <= end_time:  # (every cluster is at the end)
                    ts = samples.next_time()
                    samples.take(ts, engine.state(ts))
                y_end = engine.state(end_time)
                break
            if status in (PAUSE, MAYBE_OVER, SAMPLE):
                if engine.event_count() > options.max_events:
                    raise ReferenceSolverError(
                        f"more than max_events = {options.max_events} events by t = {t_now!r} s"
                    )
                if progress is not None:
                    now = _time.perf_counter()
                    if now - last_progress > 0.5:
                        progress(t_now, engine.event_count(), end_time or expected_end)
                        last_progress = now
    except KeyboardInterrupt:
        # the partial run ends where every cluster has arrived (the interrupt may come
        # between two compiled stretches, after the last status returned)
        # a sample the scheduler stopped for, not yet taken: every cluster is there
        ts = None if ended else engine.pending_sample(samples.next_time())
        if ts is not None:
            samples.take(ts, engine.state(ts))
        t_good = t_now if ended else engine.frontier()
        y_good = y_end if ended else engine.state(t_good)
        raw = finish(t_good, t_good, y_good, False, _time.perf_counter() - wall_clock)
        engine.close()
        raise RunInterrupted(raw) from None
    t_end = t_now

    def emit(t_stop: float, state_at: Callable[[float], np.ndarray]) -> None:
        while samples.next_time() <= t_stop:
            ts = samples.next_time()
            samples.take(ts, state_at(ts))

    t_end_out, y_end = _free_flight_after(system, ended, t_end, y_end, end_time, sample_times, emit)
    # events after the collision's end did not happen (a cluster may have run ahead)
    raw = finish(t_end, t_end_out, y_end, ended, 0.0)
    raw.solve_seconds = _time.perf_counter() - wall_clock
    if progress is not None:
        progress(t_end_out, int(raw.event_time.size), end_time or expected_end)
    engine.close()
    return raw


def _raw(samples, log, system, t_end, y_end, ended, counters, seconds, fast_paths) -> RawRun:
    nsamp = len(samples.t)
    event_time, event_contact, event_kind, event_force = log.arrays()
    return RawRun(
        t=np.array(samples.t, dtype=np.float64),
        y=np.array(samples.y, dtype=np.float64).reshape(nsamp, system.n_state),
        event_time=event_time,
        event_contact=event_contact,
        event_kind=event_kind,
        event_force=event_force,
        event_y=None
        if log.states is None
        else np.array(log.states).reshape(len(log), system.n_state),
        t_end=float(t_end),
        y_end=np.array(y_end, dtype=np.float64),
        collision_ended=ended,
        counters=dict(counters),
        solve_seconds=seconds,
        fast_paths=fast_paths,
    )


_NONLINEAR_SOLVER_TEXT = {
    "newton": "Newton, band linear solver (lband = uband = 1), difference-quotient Jacobian",
    "fixedpoint": "fixed-point iteration (SUNNonlinSol_FixedPoint, no acceleration)",
}


def run_reference(
    case: Case,
    system: System,
    *,
    progress: Callable[[float, int, float | None], None] | None = None,
    sink: Callable[[np.ndarray, np.ndarray], None] | None = None,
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

    Raises
    ------
    RunInterrupted
        On KeyboardInterrupt, holding the raw run up to the interruption, its
        ``solver_attrs`` filled.
    """
    options = case.reference

    def integrate(final: bool, **when) -> RawRun:
        return integrate_reference(
            system, options, event_states=final and case.output.event_states,
            progress=progress, sink=sink if final else None, **when,
        )  # fmt: skip

    try:
        raw = run_with_samples(case, integrate)
    except RunInterrupted as stop:
        part = stop.result
        part.solver_attrs = {**_solver_attrs(system, options, part), **part.solver_attrs}
        raise
    raw.solver_attrs = {**_solver_attrs(system, options, raw), **raw.solver_attrs}
    return raw


def _solver_attrs(system: System, options: ReferenceOptions, raw: RawRun) -> dict:
    """The settings of a reference run, as global attributes of its result."""
    cvode_rtol, atol_z, atol_v, atol_j = tolerances(system, options)
    solver = resolve_nonlinear_solver(options)
    return {
        "rtol": options.rtol,
        "cvode_method": options.method,
        "cvode_backend": resolve_backend(options.backend),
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
    }
