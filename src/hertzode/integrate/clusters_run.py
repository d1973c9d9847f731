"""The reference driver of the "clusters" backend (:mod:`hertzode.integrate.cvode.clusters`).

The backend runs one CVODE memory per cluster of grains in contact under its own
compiled scheduler, which locates the events; :class:`ClusterRun` takes what it stops
for (a sample time, a possible end of the collision, a pause for progress and
interrupts, the end time) and samples, ends and reports with the same
:mod:`hertzode.integrate.records` as the stepping driver (:mod:`hertzode.integrate.driver`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..model.params import ReferenceOptions
from ..model.system import System, initial_state
from .backends import resolve_nonlinear_solver
from .cvode.clusters import DONE, FAILED, MAYBE_OVER, PAUSE, SAMPLE, ClusterEngine
from .records import ReferenceRun, raw_run
from .run import RawRun, ReferenceSolverError
from .tolerances import tolerances

__all__ = ["ClusterRun"]


class ClusterRun(ReferenceRun):
    """One reference run on the "clusters" backend; :meth:`run` integrates it.

    The parameters are those of :func:`hertzode.integrate.reference.integrate_reference`.
    """

    def __init__(
        self,
        system: System,
        options: ReferenceOptions,
        *,
        event_states: bool = False,
        event_folder: str | Path | None = None,
        **when,
    ) -> None:
        cvode_rtol, atol_z, atol_v, atol_j = tolerances(system, options)
        super().__init__(system, options, **when)
        self.t_stop = self.t_cap if self.end_time is None else self.end_time
        self.engine = ClusterEngine(
            system, rtol=cvode_rtol, atol_j=atol_j, atol_z=atol_z, atol_v=atol_v,
            max_order=options.order, t_end=self.t_stop, t_out=self.t_cap,
            max_events=options.max_events, keep_states=event_states, method=options.method,
            nonlinear_solver=resolve_nonlinear_solver(options), event_folder=event_folder,
        )  # fmt: skip
        self.event_states = event_states
        self.fast_paths = self.engine.fast_paths()

    def collision_over(self, yy: np.ndarray) -> bool:
        """Whether the collision is over at state ``yy``: the wall contact closed by its
        mode, the others if inside a cluster (never under gravity:
        :class:`~hertzode.integrate.records.EndTest`)."""
        engine = self.engine
        closed = np.zeros(self.system.n, dtype=np.int8)
        closed[0] = engine.wall_closed()
        closed[1:] = engine.owner[:-1] == engine.owner[1:]
        return self.is_over(yy, self.system.velocity0, closed)

    def next_sample(self) -> float:
        """The next sample time before the run's stop, else inf."""
        ts = self.samples.next_time()
        return ts if ts <= self.t_stop else math.inf

    def too_many_events(self, t: float) -> None:
        """Raise if more than ``max_events`` events were logged by ``t``."""
        if self.engine.event_count() > self.options.max_events:
            raise ReferenceSolverError(
                f"more than max_events = {self.options.max_events} events by t = {t!r} s"
            )

    def steps(self) -> tuple[bool, np.ndarray]:
        """The scheduler's stretches (:meth:`ReferenceRun.steps`)."""
        engine, samples, end_time = self.engine, self.samples, self.end_time
        y0 = initial_state(self.system)
        if samples.next_time() == 0.0:
            samples.take(0.0, y0)
        if self.collision_over(y0):
            self.t_now = 0.0
            return True, y0
        while True:
            status, self.t_now = engine.advance(self.next_sample())
            t_now = self.t_now
            if status == SAMPLE:
                samples.take(t_now, engine.state(t_now))
            elif status == MAYBE_OVER:
                yy = engine.state(t_now)
                if self.collision_over(yy):
                    return True, yy
            elif status == FAILED:
                raise ReferenceSolverError(
                    f"CVODE failed: {engine.failure_text()} at t = {t_now!r} s. What to change: "
                    "check the case's velocities, stiffnesses and times, then try a looser "
                    "`rtol` or backend = 'direct'"
                )
            elif status == DONE:
                if end_time is None:
                    raise ReferenceSolverError(
                        f"the collision did not end by t = {float(self.t_cap):.9g} s (no end "
                        "time was given); give `[time] end`."
                    )
                self.too_many_events(end_time)
                self.t_now = end_time
                samples.take_until(end_time, engine.state)  # (every cluster is at the end)
                return False, engine.state(end_time)
            if status in (PAUSE, MAYBE_OVER, SAMPLE):
                self.too_many_events(t_now)
                self.progress.maybe(t_now, engine.event_count())

    def interrupted(self) -> RawRun:
        """The run up to where every cluster has arrived (the interrupt may come between
        two compiled stretches, after the last status returned)."""
        engine, samples = self.engine, self.samples
        # a sample the scheduler stopped for, not yet taken: every cluster is there
        ts = engine.pending_sample(samples.next_time())
        if ts is not None:
            samples.take(ts, engine.state(ts))
        t_good = engine.frontier()
        raw = self.result(t_good, t_good, engine.state(t_good), False)
        raw.solve_seconds = time.perf_counter() - self.wall_clock
        return raw

    def result(self, t_over: float, t_end: float, y_end: np.ndarray, ended: bool) -> RawRun:
        """The run as a :class:`~hertzode.integrate.run.RawRun`: events after ``t_over``
        did not happen (a cluster may have run ahead)."""
        et, ec, ek, ef = self.engine.event_table(t_over)
        files = self.engine.event_files  # a long table sorted into files: maps of them
        if files is None:
            ek = ek.astype(np.int64)
        counters = self.engine.counters()
        counters["events"] = int(et.size)
        ey = self.engine.event_states(et, ec, ek) if self.event_states else None
        return raw_run(
            self.system, self.samples, (et, ec, ek, ef), ey,
            t_end, y_end, ended, counters, 0.0, self.fast_paths, event_files=files,
        )  # fmt: skip

    def close(self) -> None:
        """Free the CVODE memories."""
        self.engine.close()
