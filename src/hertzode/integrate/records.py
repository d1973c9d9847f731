"""What a reference run keeps while it runs, whatever its backend: the event log, the
samples, the end test, the progress calls, the free flight after the collision and the
:class:`~hertzode.integrate.run.RawRun` made of them; and the frame of a run
(:class:`ReferenceRun`) that puts them together.

The stepping driver (:mod:`hertzode.integrate.driver`) and the clusters driver
(:mod:`hertzode.integrate.clusters_run`) are both a :class:`ReferenceRun`, so that both
sample, end and report in the same way.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from ..model.params import ReferenceOptions
from ..model.system import System, collision_over, time_cap
from . import events as ev
from .event_files import EventTable
from .run import FreeFlight, RawRun, RunInterrupted
from .tolerances import end_speed_tolerance

__all__ = [
    "EndTest",
    "EventLog",
    "ProgressCalls",
    "ReferenceRun",
    "Samples",
    "far_target",
    "free_flight_after",
    "raw_run",
]


class EventLog:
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
        """One event: time (s), contact, kind, force (N) and the state ``y`` there."""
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

    def state_array(self, n_state: int) -> np.ndarray | None:
        """The states at the events, shape (n_events, ``n_state``), if they are kept."""
        if self.states is None:
            return None
        return np.array(self.states).reshape(self._n, n_state)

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


class Samples:
    """Sample times (a fixed array, or an endless grid k * interval) and their states.

    With a ``sink`` the states are handed on in chunks and not kept.

    Parameters
    ----------
    times : ndarray, shape (n_samples,), optional
        Increasing sample times, s.
    interval : float, optional
        Or: a sample every ``interval`` s from t = 0.
    sink : callable, optional
        ``sink(t, y)`` takes the samples in chunks of :data:`CHUNK`.

    Attributes
    ----------
    extra : callable or None
        ``extra(t)``, shape (N,): more columns of each sample row after the state (a
        damped chain's dissipated energies, J); set by the driver that has them.
    """

    CHUNK = 1024  # = the archive's time chunk: each file chunk is compressed once

    def __init__(
        self,
        times: np.ndarray | None,
        interval: float | None,
        sink: Callable[[np.ndarray, np.ndarray], None] | None = None,
    ) -> None:
        self.times = times
        self._interval = interval
        self._k = 0
        self._sink = sink
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.last: tuple[float, np.ndarray] | None = None
        self.extra: Callable[[float], np.ndarray] | None = None

    def flush(self) -> None:
        """Hand the samples taken so far to the sink (if any)."""
        if self._sink is not None and self.t:
            # detach first: a flush cut short by an interrupt is never handed on twice
            t, y = np.array(self.t), np.array(self.y)
            self.t, self.y = [], []
            self._sink(t, y)

    def next_time(self) -> float:
        """The next sample time, s (inf when there is none)."""
        if self.times is not None:
            return float(self.times[self._k]) if self._k < self.times.size else math.inf
        if self._interval is not None:
            return self._k * self._interval
        return math.inf

    def take(self, t: float, y: np.ndarray) -> None:
        """The sample at ``t`` (the next sample time), state ``y`` (then :attr:`extra`)."""
        yy = np.array(y, dtype=np.float64)
        if self.extra is not None:
            yy = np.concatenate([yy, self.extra(t)])
        self.t.append(t)
        self.y.append(yy)
        self.last = (t, yy)
        self._k += 1
        if self._sink is not None and len(self.t) >= self.CHUNK:
            self.flush()

    def take_until(self, t_stop: float, state_at: Callable[[float], np.ndarray]) -> None:
        """Every sample up to ``t_stop`` included, its state ``state_at(t)``."""
        ts = self.next_time()
        while ts <= t_stop:
            self.take(ts, state_at(ts))
            ts = self.next_time()

    def arrays(self, n_state: int) -> tuple[np.ndarray, np.ndarray]:
        """The samples kept: times (n,), s, and rows (n, ``n_state`` + the columns of
        :attr:`extra`, which holds N for the rows it made)."""
        if self.extra is not None and self.y:
            n_state = self.y[0].size
        t = np.array(self.t, dtype=np.float64)
        return t, np.array(self.y, dtype=np.float64).reshape(t.size, n_state)


class EndTest:
    """Whether the collision is over (:func:`hertzode.model.collision_over`), with
    hertzode's own velocity tolerance (:func:`~hertzode.integrate.tolerances.end_speed_tolerance`);
    never under gravity (a run under gravity has an end time)."""

    def __init__(self, system: System, options: ReferenceOptions) -> None:
        self.speed_tolerance = end_speed_tolerance(system, options)
        self.gravity = system.gravity
        self.wall = system.wall

    def __call__(self, y: np.ndarray, velocity0: np.ndarray, closed: np.ndarray) -> bool:
        """For state ``y`` measured from the velocity anchor ``velocity0`` (N,), with the
        contact modes ``closed`` (N,)."""
        if self.gravity > 0:
            return False
        return collision_over(
            velocity0 + y[2::2], y[1::2], self.speed_tolerance, closed, wall=self.wall
        )


class ProgressCalls:
    """``progress(t, n_events, end)`` about twice a second (none if ``progress`` is None),
    ``end`` the end time or else the expected end."""

    INTERVAL = 0.5  #: s of wall-clock time between calls, at least

    def __init__(
        self,
        progress: Callable[[float, int, float | None], None] | None,
        end_time: float | None,
        expected_end: float | None,
        start: float,
    ) -> None:
        self.progress = progress
        self.end = end_time or expected_end
        self.last = start

    def maybe(self, t: float, n_events: int) -> None:
        """A call if the last was more than :data:`INTERVAL` ago."""
        if self.progress is not None:
            now = time.perf_counter()
            if now - self.last > self.INTERVAL:
                self.progress(t, n_events, self.end)
                self.last = now

    def final(self, t: float, n_events: int) -> None:
        """The call at the end of the run."""
        if self.progress is not None:
            self.progress(t, n_events, self.end)


def far_target(system: System, end_time: float | None) -> float:
    """Where a run without a natural end must stop, s: far beyond any collision
    (:func:`hertzode.model.time_cap`), and beyond twice the end time.  The same far
    target is handed to every CVODE step (it sets CVODE's first step after each
    restart), so that a given end time changes nothing but where the run stops."""
    t_cap = time_cap(system)
    if end_time is not None:
        t_cap = max(t_cap, 2.0 * end_time)
    return t_cap


def free_flight_after(
    system: System,
    samples: Samples,
    ended: bool,
    t_end: float,
    y_end: np.ndarray,
    end_time: float | None,
) -> tuple[float, np.ndarray]:
    """After a collision that ended by itself at ``t_end`` (state ``y_end``): the samples
    up to the end time (or the last sample time) in free flight, which is exact.

    Returns
    -------
    t_end : float
        The run's end, s: ``end_time`` if given.
    y_end : ndarray, shape (2 N + 1,)
        The state there.
    """
    t_after = end_time
    sample_times = samples.times
    if ended and end_time is None and sample_times is not None and sample_times.size:
        t_after = float(sample_times[-1])
    if not (ended and t_after is not None and t_after > t_end):
        return t_end, y_end
    flight = FreeFlight(system, t_end, y_end)
    samples.take_until(t_after, flight)
    if end_time is not None:
        return end_time, flight(end_time)
    return t_end, y_end


def raw_run(
    system: System,
    samples: Samples,
    events: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    event_y: np.ndarray | None,
    t_end: float,
    y_end: np.ndarray,
    ended: bool,
    counters: dict,
    seconds: float,
    fast_paths: str,
    dissipated_end: np.ndarray | None = None,
    event_files: EventTable | None = None,
) -> RawRun:
    """The :class:`~hertzode.integrate.run.RawRun` of a reference run: its samples (flushed
    first), its event table ``events`` (times, contacts, kinds, forces) and states
    ``event_y``, its end, its counters and a damped chain's dissipated energies at the
    end (J, shape (N,), if integrated); ``event_files``: the table's files, if it is
    kept in files (``events`` then maps them)."""
    samples.flush()
    t, y = samples.arrays(system.n_state)
    event_time, event_contact, event_kind, event_force = events
    return RawRun(
        t=t,
        y=y,
        event_time=event_time,
        event_contact=event_contact,
        event_kind=event_kind,
        event_force=event_force,
        event_y=event_y,
        t_end=float(t_end),
        y_end=np.array(y_end, dtype=np.float64),
        collision_ended=ended,
        counters=dict(counters),
        solve_seconds=seconds,
        fast_paths=fast_paths,
        dissipated_end=None if dissipated_end is None else np.array(dissipated_end, float),
        event_files=event_files,
    )


class ReferenceRun:
    """The frame of one reference run: :meth:`run` takes the backend's :meth:`steps`,
    then the free flight after a collision that ended by itself, and makes the result.

    A backend's driver gives :meth:`steps`, :meth:`interrupted`, :meth:`result` and
    maybe :meth:`close`; the parameters are those of
    :func:`hertzode.integrate.reference.integrate_reference`.

    Attributes
    ----------
    t_now : float
        Where the run is, s; at the end of :meth:`steps`, where it stopped.
    t_cap : float
        The far target (:func:`far_target`).
    """

    def __init__(
        self,
        system: System,
        options: ReferenceOptions,
        *,
        end_time: float | None,
        sample_times: np.ndarray | None,
        sample_interval: float | None,
        progress: Callable[[float, int, float | None], None] | None,
        sink: Callable[[np.ndarray, np.ndarray], None] | None,
        expected_end: float | None,
    ) -> None:
        self.system = system
        self.options = options
        self.end_time = end_time
        self.t_cap = far_target(system, end_time)
        self.t_now = 0.0
        self.is_over = EndTest(system, options)
        self.samples = Samples(sample_times, sample_interval, sink)
        self.wall_clock = time.perf_counter()
        self.progress = ProgressCalls(progress, end_time, expected_end, self.wall_clock)

    def run(self) -> RawRun:
        """Integrate to the end time, or to the end of the collision.

        Raises
        ------
        ReferenceSolverError
            If CVODE fails, or the run passes ``max_events`` or its time cap.
        RunInterrupted
            On KeyboardInterrupt, holding the run up to the interruption.
        """
        try:
            try:
                ended, y_end = self.steps()
            except KeyboardInterrupt:
                raise RunInterrupted(self.interrupted()) from None
            t_end = self.t_now
            t_out, y_out = free_flight_after(
                self.system, self.samples, ended, t_end, y_end, self.end_time
            )
            raw = self.result(t_end, t_out, y_out, ended)
            raw.solve_seconds = time.perf_counter() - self.wall_clock
            self.progress.final(raw.t_end, int(raw.event_time.size))
            return raw
        finally:
            self.close()

    def steps(self) -> tuple[bool, np.ndarray]:
        """Integrate until the end time or the end of the collision: whether the
        collision ended by itself, and the state at :attr:`t_now` (measured from the
        system's anchor)."""
        raise NotImplementedError

    def interrupted(self) -> RawRun:
        """The run up to the last time it completed, after a KeyboardInterrupt."""
        raise NotImplementedError

    def result(self, t_over: float, t_end: float, y_end: np.ndarray, ended: bool) -> RawRun:
        """The run, ended at ``t_end`` in state ``y_end``, its events up to ``t_over``
        (where :meth:`steps` stopped); ``solve_seconds`` is set by :meth:`run`."""
        raise NotImplementedError

    def close(self) -> None:
        """Free what the backend holds (nothing by default)."""
