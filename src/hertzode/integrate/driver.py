"""The reference driver of the stepping backends (:class:`~hertzode.integrate.stepper.Stepper`).

:class:`SteppedRun` takes CVODE's internal steps through a stepper, has each step
scanned for contact events, locates them on CVODE's interpolant, restarts at every
opening and closing, samples, and decides the end; how and why is told in
:mod:`hertzode.integrate.reference`, which runs it.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..model.contact import hertz_force, net_force_and_slope
from ..model.params import ReferenceOptions
from ..model.system import (
    System,
    closing_rates,
    contact_rates,
    initial_state,
    overlaps_and_speeds,
)
from . import events as ev
from .backends import make_stepper
from .records import EventLog, ReferenceRun, raw_run
from .run import RawRun, ReferenceSolverError
from .tolerances import tolerances

__all__ = ["STEPS_PER_CALL", "SteppedRun"]

#: CVODE steps at most per call of the compiled step loop before Python looks in
#: (progress, interrupts); the results do not depend on it
STEPS_PER_CALL = 20_000


class SteppedRun(ReferenceRun):
    """One reference run on a stepping backend; :meth:`run` integrates it.

    The parameters are those of :func:`hertzode.integrate.reference.integrate_reference`.
    """

    def __init__(
        self,
        system: System,
        options: ReferenceOptions,
        *,
        event_states: bool,
        **when,
    ) -> None:
        n = system.n
        cvode_rtol, atol_z, atol_v, atol_j = tolerances(system, options)
        atol = np.empty(system.n_state)
        atol[0] = atol_j
        atol[1::2] = atol_z
        atol[2::2] = atol_v
        self.eps_open = atol_z

        self.mass, self.stiffness, self.g = system.mass, system.stiffness, system.gravity
        self.counters = {"steps": 0, "rhs_calls": 0, "restarts": 0, "interpolations": 0}
        if self.g > 0.0:
            self.counters["reanchors"] = 0
        self.stepper = make_stepper(system, options, cvode_rtol, atol)
        #: contact modes: writing a mode here switches it in the right-hand side
        self.closed = self.stepper.closed
        # The velocity state is measured from the anchor v0 - g t (grains that no contact
        # has touched keep it exactly).  Under gravity the wall's impulses make that
        # difference grow as g t while the velocities stay small, and CVODE's relative
        # tolerance, which weighs |y|, would let the velocity errors grow with it.  So
        # under gravity the anchor moves to the current velocities at every restart
        # (:meth:`reanchor`); states leave the driver measured from the system's own
        # anchor (:meth:`to_user`).
        #: the anchor: writing here changes the one the right-hand side uses
        self.v0 = self.stepper.velocity0
        # Under gravity the steppers also stop at the first step after which a velocity
        # has drifted more than `drift_limit` from the anchor (then |y| would loosen
        # CVODE's relative tolerance on it, and y itself is only good to round-off times
        # |y|), and the driver moves the anchor there: in place on the direct backend, by
        # a restart through scikit-sundae.
        self.drift_limit = system.v_ref if self.g > 0.0 else math.inf
        self.log = EventLog(event_states)
        super().__init__(system, options, **when)
        self.y0 = initial_state(system)
        self.stepper.init(0.0, self.y0)
        self.scan = ev.Scan(
            z=np.empty((2, n)),
            s=np.empty((2, n)),
            r=np.empty((2, n)),
            closed=self.closed,
            armed=np.zeros(n, dtype=np.int8),
            velocity0=self.v0,
            gravity=self.g,
            eps_open=atol_z,
            eps_track=100.0 * atol_z,
            eps_speed=atol_v,
            contact=np.empty(3 * n, dtype=np.int64),
            kind=np.empty(3 * n, dtype=np.int64),
            root=np.empty(3 * n, dtype=np.int64),
            stiffness=system.stiffness,
            damping=system.damping,
            law=system.damping_law,
        )
        # force maxima need no restart: the direct backend locates them without leaving
        # compiled code unless their states are kept
        self.compiled_maxima = self.stepper.locate_maxima_here(
            not event_states, math.inf if self.end_time is None else self.end_time
        )
        self.set_scan_start(0.0, self.y0)
        self.scan.armed[:] = self.scan.s[0] > atol_v
        #: a damped chain's samples carry the dissipated energies (if the stepper
        #: integrates them)
        self.t_reached = 0.0
        if system.damped and self.stepper.dissipated(0.0) is not None:
            self.samples.extra = self.dissipated_at
        # the last state completed, measured from the system's anchor (for an interrupt)
        self.t_last_good, self.y_last_good = 0.0, self.y0

    # ------------------------------------------------------------------ states
    def status_text(self, t: float) -> str:
        """The time, contact modes and counters, for an error message."""
        closed = self.closed
        modes = "".join("C" if c else "o" for c in closed)
        if len(modes) > 60:
            modes = f"{modes[:60]}... ({int(closed.sum())} of {self.system.n} closed)"
        return (
            f"t = {t!r} s; contact modes (C closed, o open, from the wall): {modes}; "
            f"counters: {self.counters}, events: {len(self.log)}"
        )

    def failed(self, err: Exception) -> ReferenceSolverError:
        """The error of a CVODE failure ``err``, with the state of the run and advice."""
        return ReferenceSolverError(
            f"CVODE failed: {err}; {self.status_text(self.t_now)}. What to change: check "
            "that the case's velocities, stiffnesses and times are the ones meant, then try "
            'a looser `rtol`, `method = "BDF"` or `nonlinear_solver = "newton"` in [reference]'
        )

    def dissipated_at(self, t: float) -> np.ndarray:
        """The energy each contact has dissipated by ``t``, J, shape (N,).  Past the
        last step taken the chain is in free flight after its collision (every contact
        open): no energy is dissipated there."""
        return self.stepper.dissipated(min(t, self.t_reached))

    def interp(self, t: float) -> np.ndarray:
        """CVODE's interpolant of the last step at ``t`` (measured from the anchor)."""
        self.counters["interpolations"] += 1
        try:
            return self.stepper.interp(t)
        except RuntimeError as err:
            raise self.failed(err) from err

    def to_user(self, yy: np.ndarray) -> np.ndarray:
        """A state measured from the system's own velocity anchor."""
        if self.g == 0.0:
            return yy
        out = np.array(yy, dtype=np.float64)
        out[2::2] += self.v0 - self.system.velocity0
        return out

    def interp_user(self, t: float) -> np.ndarray:
        """:meth:`interp` measured from the system's own anchor."""
        return self.to_user(self.interp(t))

    def reanchor(self, yy: np.ndarray) -> np.ndarray:
        """Move the anchor onto the velocities of ``yy`` (under gravity only); ``yy``
        measured from the new anchor."""
        if self.g == 0.0:
            return yy
        self.v0[:] += yy[2::2]
        out = np.array(yy, dtype=np.float64)
        out[2::2] = 0.0
        return out

    def set_scan_start(self, t: float, yy: np.ndarray) -> None:
        """The overlaps, closing speeds and their rates at the start of the next step."""
        overlaps_and_speeds(t, yy, self.v0, self.g, self.scan.z[0], self.scan.s[0])
        closing_rates(
            t, yy, self.mass, self.stiffness, self.closed, self.v0, self.g,
            self.system.damping, self.system.damping_law, self.scan.r[0],
        )  # fmt: skip

    def collision_over(self, yy: np.ndarray) -> bool:
        """Whether the collision is over at state ``yy`` (measured from the anchor)."""
        return self.is_over(yy, self.v0, self.closed)

    # ------------------------------------------------------------------ events
    def value_and_slope(self, t: float, yy: np.ndarray, j: int, which: int) -> tuple[float, float]:
        """A root function of contact j and its time derivative at state yy."""
        z, s, ds = contact_rates(
            t, yy, j, self.mass, self.stiffness, self.closed, self.v0, self.g,
            self.system.damping, self.system.damping_law,
        )  # fmt: skip
        if which == ev.ROOT_SPEED:
            return s, ds
        if which == ev.ROOT_FORCE:
            return net_force_and_slope(
                self.stiffness[j], self.system.damping[j], self.system.damping_law, z, s, ds
            )
        return (z + self.eps_open if which == ev.ROOT_OVERLAP_SHIFTED else z), s

    def locate(self, nc: int, t_start: float, y_start: np.ndarray, t_end: float, y_end: np.ndarray):
        """The ``nc`` candidates of the scan located in the step [t_start, t_end]: a list
        of (time, kind, contact, state, root function) in time order, none after the end
        time (a turn of a closing speed that makes no force maximum gives none)."""
        scan = self.scan
        roots = []
        for c in range(nc):
            j, kind, which = int(scan.contact[c]), int(scan.kind[c]), int(scan.root[c])
            inside = which in (ev.ROOT_SPEED_AFTER_TOP, ev.ROOT_SPEED_BEFORE_BOTTOM)
            f_which = ev.ROOT_SPEED if inside else which

            def f(t, j=j, which=f_which):
                yy = self.interp(t)
                return (*self.value_and_slope(t, yy, j, which), yy)

            a, b = t_start, t_end
            fa, da = self.value_and_slope(t_start, y_start, j, f_which)
            fb, db = self.value_and_slope(t_end, y_end, j, f_which)
            if inside:
                top = which == ev.ROOT_SPEED_AFTER_TOP
                turn = ev.locate_turn(f, a, b, top, bool(scan.armed[j]), self.scan.eps_speed)
                if turn is None:
                    continue
                if top:  # the root after the top
                    a, fa, da = turn[:3]
                else:  # the root before the bottom
                    b, fb, db = turn[:3]
            tr, ye = ev.locate_root_newton(f, a, fa, da, b, fb, db)
            roots.append((tr, kind, j, ye, which))
        roots.sort(key=lambda rt: rt[0])
        if self.end_time is not None:
            # the run stops at the end time: what lies beyond it did not happen
            roots = [rt for rt in roots if rt[0] <= self.end_time]
        return roots

    def too_many_events(self) -> None:
        """Raise if the log holds more than ``max_events``."""
        if len(self.log) > self.options.max_events:
            raise ReferenceSolverError(
                f"more than max_events = {self.options.max_events} events; "
                + self.status_text(self.t_now)
            )

    def advance(self, t_step_start: float, t_stop: float):
        """CVODE's steps from ``t_step_start`` until a candidate, ``t_stop`` or
        :data:`STEPS_PER_CALL` steps (:meth:`~hertzode.integrate.stepper.Stepper.advance`,
        whose tuple it returns); maxima located in compiled code go to the log."""
        stepper = self.stepper
        try:
            out = stepper.advance(
                t_step_start, self.t_cap, t_stop, STEPS_PER_CALL, self.drift_limit, self.scan
            )
        except RuntimeError as err:
            raise self.failed(err) from err
        self.t_now = out[4]
        if self.compiled_maxima:
            m_t, m_j, m_f, m_interp = stepper.take_maxima()
            self.log.extend_maxima(m_t, m_j, m_f)
            self.counters["interpolations"] += m_interp
        flag = out[2]
        if flag < 0:
            raise self.failed(
                RuntimeError(f"{stepper.failed_in} returned flag {flag}{stepper.last_error_text()}")
            )
        self.counters["steps"] += out[0]
        return out

    # ------------------------------------------------------------------ the run
    def steps(self) -> tuple[bool, np.ndarray]:
        """The stepping loop (:meth:`ReferenceRun.steps`)."""
        end_time, samples, log, scan, closed = (
            self.end_time, self.samples, self.log, self.scan, self.closed,
        )  # fmt: skip
        stepper = self.stepper
        y = self.y0
        y_end = y
        if samples.next_time() == 0.0:
            samples.take(0.0, y)
        # grains that start apart and never meet (all moving away, or at rest)
        ended = self.collision_over(y)
        t_step_start = 0.0
        while not ended:
            # no tstop: CVODE's first step depends on it; the end is interpolated instead.
            # Steps until a contact candidate, a sample or the end needs Python.
            t_stop = min(samples.next_time(), self.t_cap if end_time is None else end_time)
            _steps, nc, _flag, t_start, t_now, y_start, y_new = self.advance(t_step_start, t_stop)
            self.t_reached = t_now
            t_step_start = t_start
            self.t_last_good, self.y_last_good = t_start, self.to_user(y_start)
            if nc:
                roots = self.locate(nc, t_start, y_start, t_now, y_new)
                terminal = [rt for rt in roots if rt[1] != ev.FORCE_MAXIMUM]
                t_switch = terminal[0][0] if terminal else math.inf
                tol = 8.0 * np.spacing(max(t_switch, 1e-300)) if terminal else 0.0
                for tr, kind, j, ye, which in roots:
                    if kind == ev.FORCE_MAXIMUM and tr <= t_switch:
                        force = hertz_force(self.stiffness[j], ye[1 + 2 * j])
                        log.add(tr, j, kind, force, self.to_user(ye))
                        scan.armed[j] = ev.rearm(which, scan.s[1][j], scan.eps_speed)
                if terminal:
                    samples.take_until(t_switch, self.interp_user)
                    y_sw = self.interp(t_switch)
                    y_sw_user = self.to_user(y_sw)
                    for tr, kind, j, _, _ in terminal:
                        if tr <= t_switch + tol:
                            closed[j] = ev.MODE_AFTER[kind]
                            log.add(tr, j, kind, 0.0, y_sw_user)
                    self.t_now = t_switch
                    if self.collision_over(y_sw):
                        return True, y_sw_user
                    y_sw = self.reanchor(y_sw)
                    stepper.init(t_switch, y_sw)
                    self.t_reached = t_switch
                    self.counters["restarts"] += 1
                    self.set_scan_start(t_switch, y_sw)
                    t_step_start = t_switch
                    self.t_last_good, self.y_last_good = t_switch, y_sw_user
                    self.too_many_events()
                    continue
            t_sampled = t_now if end_time is None else min(t_now, end_time)
            samples.take_until(t_sampled, self.interp_user)
            if end_time is not None and t_now >= end_time:
                y_end = self.to_user(self.interp(end_time) if t_now > end_time else y_new)
                self.t_now = end_time
                return False, y_end
            if t_now >= self.t_cap:
                raise ReferenceSolverError(
                    f"the collision did not end by t = {float(self.t_cap):.9g} s (no end time "
                    "was given); give `[time] end`. " + self.status_text(t_now)
                )
            scan.z[0], scan.s[0], scan.r[0] = scan.z[1], scan.s[1], scan.r[1]
            t_step_start = t_now
            self.t_last_good, self.y_last_good = t_now, self.to_user(y_new)
            if self.drift_limit < math.inf and np.abs(y_new[2::2]).max() > self.drift_limit:
                # under gravity the velocities drift from the anchor between events too:
                # the direct backend shifts CVODE's solution in place (the right-hand
                # side, in the new variables, is the same), scikit-sundae restarts
                self.counters["reanchors"] += 1
                y_moved = self.reanchor(y_new)
                if stepper.shifts_in_place:
                    stepper.shift(y_new - y_moved)
                else:
                    stepper.init(t_now, y_moved)
            self.progress.maybe(t_now, len(log))
        return ended, y_end

    def interrupted(self) -> RawRun:
        """The run up to its last completed step (or the last sample taken after it)."""
        t_good, y_good = self.t_last_good, self.y_last_good
        last = self.samples.last
        if last is not None and last[0] > t_good:
            # samples were taken past the last completed step: end there instead
            t_good, y_good = last[0], last[1][: self.system.n_state]
        # events may have been logged beyond that point (the rest of their step): the
        # partial run ends at t_good, so they did not happen in it
        self.log.trim(t_good)
        raw = self.result(t_good, t_good, y_good, False)
        raw.solve_seconds = time.perf_counter() - self.wall_clock
        return raw

    def result(self, t_over: float, t_end: float, y_end: np.ndarray, ended: bool) -> RawRun:
        """The run as a :class:`~hertzode.integrate.run.RawRun` (every event logged)."""
        self.counters["events"] = len(self.log)
        self.counters["rhs_calls"] = self.stepper.rhs_calls()
        dissipated = self.dissipated_at(t_end) if self.samples.extra is not None else None
        return raw_run(
            self.system, self.samples, self.log.arrays(), self.log.state_array(self.system.n_state),
            t_end, y_end, ended, self.counters, 0.0, self.stepper.fast_paths(), dissipated,
        )  # fmt: skip
