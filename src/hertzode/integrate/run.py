"""What every integrator returns: the raw run, and the sampling policy they share.

An integrator (:func:`hertzode.integrate.reference.integrate_reference`,
:func:`hertzode.integrate.verlet.integrate_verlet`, the LAMMPS import) hands back a
:class:`RawRun`: states at the sample times, the event table, the end state, counters
and its solver's settings.  It never builds a Dataset or writes a file; that is done
above (:func:`hertzode.io.dataset.build_dataset`, :mod:`hertzode.api`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..model.params import Case
from ..model.system import System, closing_speeds, energy, from_state, initial_state, momentum
from .event_files import EventTable

__all__ = [
    "FreeFlight",
    "RawRun",
    "ReferenceSolverError",
    "RunInterrupted",
    "SampleStream",
    "initial_energy",
    "run_with_samples",
    "sample_variables",
]


@dataclass
class RawRun:
    """What an integrator hands to :func:`hertzode.io.dataset.build_dataset`.

    Attributes
    ----------
    t : ndarray, shape (n_samples,)
        Sample times, s.
    y : ndarray, shape (n_samples, 2 N + 1) or (n_samples, 3 N + 1)
        States at the sample times; for a damped chain whose integrator integrates
        them, followed by the energy each contact has dissipated, J.
    event_time, event_contact, event_kind, event_force : ndarray, shape (n_events,)
        The event table (s, index, :mod:`hertzode.integrate.events` kind, N).
    event_y : ndarray, shape (n_events, 2 N + 1) or None
        States at the events, if asked for.
    t_end : float
        End of the run, s.
    y_end : ndarray, shape (2 N + 1,)
        State at ``t_end``.
    collision_ended : bool
        True if the run ended because the collision was over.
    counters : dict
        Integer counters of the run.
    solve_seconds : float
        Wall-clock time of the integration alone.
    fast_paths : str
        The direct backend's fast paths the reference integrator took ("none" for the
        others).
    solver_attrs : dict
        The solver's settings, recorded as global attributes of the result (tolerances,
        step size, passes, ...).
    dissipated_end : ndarray, shape (N,), or None
        The energy each contact has dissipated by ``t_end``, J (damped chains whose
        integrator integrates it).
    event_files : EventTable or None
        The event table's files when it is kept in files
        (:class:`~hertzode.integrate.event_files.EventTable`, a long chain on the
        "clusters" backend given an event folder); the ``event_*`` arrays are then
        read-only memory maps of them, and :func:`hertzode.io.dataset.build_dataset`
        reads them in slices.  :meth:`close_event_files` removes them.
    """

    t: np.ndarray
    y: np.ndarray
    event_time: np.ndarray
    event_contact: np.ndarray
    event_kind: np.ndarray
    event_force: np.ndarray
    event_y: np.ndarray | None
    t_end: float
    y_end: np.ndarray
    collision_ended: bool
    counters: dict = field(default_factory=dict)
    solve_seconds: float = 0.0
    fast_paths: str = "none"
    solver_attrs: dict = field(default_factory=dict)
    dissipated_end: np.ndarray | None = None
    event_files: EventTable | None = None

    def close_event_files(self) -> None:
        """Remove the event table's files, if it is kept in files (the ``event_*``
        arrays, memory maps of them, stay readable until they are let go)."""
        if self.event_files is not None:
            self.event_files.close()


class ReferenceSolverError(RuntimeError):
    """CVODE failed; the message names the time, the contact states and the counters."""


class RunInterrupted(Exception):
    """A run stopped by KeyboardInterrupt; ``result`` holds it up to that point.

    ``result`` is a :class:`RawRun` when raised by an integrator and an
    :class:`xarray.Dataset` (attribute ``complete = 0``) when raised by
    :func:`hertzode.api.solve_reference`.  ``path`` is the file the partial result was
    written to (:func:`hertzode.api.run_to_archive`), or None if it was written nowhere.
    """

    def __init__(self, result) -> None:
        super().__init__("the run was interrupted")
        self.result = result
        self.path: Path | None = None


def sample_variables(system: System, t, y) -> dict[str, np.ndarray]:
    """The per-sample variables of states ``y`` (n, 2 N + 1) at times ``t`` (n,).

    Returns arrays shaped as :data:`hertzode.io.dataset.SAMPLE_DIMS` (time first),
    plus ``time``; for a damped chain also ``energy_dissipated`` (n, N), J, from the
    rows' columns after the state (NaN if they have none).
    """
    q = from_state(system, t, y)
    out = {
        "time": np.asarray(t, dtype=np.float64).reshape(-1),
        "position": q["position"],
        "velocity": q["velocity"],
        "overlap": q["overlap"],
        "force": q["force"],
        "wall_force": q["force"][:, 0].copy(),
        "wall_impulse": q["wall_impulse"],
        "energy": energy(system, q["velocity"], q["overlap"], q["position"]),
        "momentum": momentum(system, q["velocity"]),
    }
    if system.damped:
        rows = np.asarray(y, dtype=np.float64)
        rows = rows.reshape(out["time"].size, rows.size // max(out["time"].size, 1))
        out["energy_dissipated"] = (
            rows[:, system.n_state :].copy()
            if rows.shape[1] == system.n_sample
            else np.full((rows.shape[0], system.n), np.nan)
        )
    return out


def initial_energy(system: System) -> float:
    """Total energy at t = 0, J."""
    y0 = initial_state(system)[None, :]
    q = from_state(system, np.zeros(1), y0)
    return float(energy(system, q["velocity"], q["overlap"], q["position"])[0])


class SampleStream:
    """Takes raw samples from an integrator and hands their variables to a writer.

    Parameters
    ----------
    system : System
    write : callable
        Called with the dict of :func:`sample_variables` for every chunk of samples
        (for example :meth:`hertzode.io.archive.ArchiveWriter.append`).

    Attributes
    ----------
    max_energy_deviation : float
        Largest |E - E(0)| over the samples seen, J.
    count : int
        Samples seen.
    """

    def __init__(self, system: System, write) -> None:
        self.system = system
        self.write = write
        self.e0 = initial_energy(system)
        self.max_energy_deviation = 0.0
        self.count = 0

    def __call__(self, t: np.ndarray, y: np.ndarray) -> None:
        if len(t) == 0:
            return
        v = sample_variables(self.system, t, y)
        total = v["energy"] + (v["energy_dissipated"].sum(axis=1) if self.system.damped else 0.0)
        deviation = float(np.max(np.abs(total - self.e0)))  # (NaN if not integrated)
        self.max_energy_deviation = (
            deviation if math.isnan(deviation) else max(self.max_energy_deviation, deviation)
        )
        self.count += len(t)
        self.write(v)


class FreeFlight:
    """The states after a collision that is over at ``t_end`` in state ``y_end``: every
    grain keeps its velocity, so the overlaps change at the closing speeds there (exact).

    Parameters
    ----------
    system : System
    t_end : float
        The end of the collision, s.
    y_end : ndarray, shape (2 N + 1,)
        The state there.
    """

    def __init__(self, system: System, t_end: float, y_end: np.ndarray) -> None:
        self.t_end = t_end
        self.y_end = np.array(y_end, dtype=np.float64)
        self.speeds = np.empty(system.n)
        closing_speeds(t_end, self.y_end, system.velocity0, system.gravity, self.speeds)

    def __call__(self, t: float) -> np.ndarray:
        """The state at ``t`` >= ``t_end``, shape (2 N + 1,)."""
        y = self.y_end.copy()
        y[1::2] += self.speeds * (t - self.t_end)
        return y

    def states(self, t: np.ndarray) -> np.ndarray:
        """The states at the times ``t`` (n,), shape (n, 2 N + 1)."""
        y = np.repeat(self.y_end[None, :], t.size, axis=0)
        y[:, 1::2] += self.speeds[None, :] * (t - self.t_end)[:, None]
        return y


def run_with_samples(case: Case, integrate: Callable[..., RawRun]) -> RawRun:
    """Run an integrator with the sampling of ``case.output``.

    ``times`` and ``interval`` need one pass.  ``samples = n`` spreads ``n`` samples over
    the whole run; without an end time the end of the collision is not known in
    advance, so the run is made twice: once to find the end, once to sample (the two are
    identical step for step, because samples are interpolated and never change the
    steps).

    Parameters
    ----------
    case : Case
    integrate : callable
        ``integrate(final, end_time=, sample_times=, sample_interval=, expected_end=)``
        returning a :class:`RawRun`; ``final`` is False for the pass that only finds
        the end (no samples, no event states, nothing streamed).

    Returns
    -------
    RawRun
        The run that sampled, its ``solve_seconds`` the sum of both passes and its
        ``solver_attrs["passes"]`` the number of passes.

    Raises
    ------
    RunInterrupted
        From either pass, with the same bookkeeping on its ``result``.
    """
    out, end = case.output, case.end_time
    times, end_found, passes, first_seconds = None, end, 1, 0.0
    try:
        if out.times is not None:
            times = np.asarray(out.times, dtype=np.float64)
        elif out.samples is not None:
            if end is None:
                first = integrate(
                    False, end_time=None, sample_times=None, sample_interval=None,
                    expected_end=None,
                )  # fmt: skip
                end_found, first_seconds, passes = first.t_end, first.solve_seconds, 2
            times = np.linspace(0.0, end_found, out.samples)
        raw = integrate(
            True,
            end_time=end,
            sample_times=times,
            sample_interval=out.interval,
            expected_end=None if passes == 1 else end_found,
        )
    except RunInterrupted as stop:
        stop.result.solve_seconds += first_seconds
        stop.result.solver_attrs["passes"] = passes
        raise
    raw.solve_seconds += first_seconds
    raw.solver_attrs["passes"] = passes
    return raw
