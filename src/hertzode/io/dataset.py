"""The one result type: a labelled :class:`xarray.Dataset`.

Every integrator returns a :class:`hertzode.integrate.run.RawRun`; :func:`build_dataset`
turns it into the standard layout, which analysis, comparison and archives take:

========================  =====================  ======================================
variable                  dims                   meaning
========================  =====================  ======================================
``position``              (time, grain)          centre of each grain from the wall, m
``velocity``              (time, grain)          m/s, positive away from the wall
``overlap``               (time, contact)        m (contact 0 = wall and grain 1; NaN
                                                 without a wall)
``force``                 (time, contact)        N
``wall_force``            (time,)                N
``wall_impulse``          (time,)                integral of the wall force, N s
``energy``                (time,)                kinetic + elastic + gravitational, J
``momentum``              (time,)                sum m v, N s
``energy_dissipated``     (time, contact)        J dissipated by each contact (damped)
``final_velocity``        (grain,)               velocity at the end of the run, m/s
``final_position``        (grain,)               m
``mass``                  (grain,)               kg
``radius``                (grain,)               m
``stiffness``             (contact,)             N/m^1.5
``initial_velocity``      (grain,)               velocity at t = 0, m/s
``initial_overlap``       (contact,)             overlap at t = 0, m (negative = gap)
``event_time``            (event,)               s
``event_contact``         (event,)               contact index
``event_kind``            (event,)               flags: 1 close, 2 open, 3 force_maximum
``event_force``           (event,)               that contact's force at the event, N
========================  =====================  ======================================

A damped chain (:mod:`hertzode.model.damping`) also has ``final_energy_dissipated``
(contact,), J, and ``damping_prefactor`` (contact,), the attributes ``damping_law``
and ``energy_dissipated`` (J, the total), and its ``energy_error`` is that of kinetic +
elastic + gravitational + dissipated energy (NaN where the integrator does not
integrate the dissipation).

A chain without a wall (``[wall] none = true``) has the attribute ``wall = "none"``:
contact 0 stays in the tables, always open, with zero force and stiffness and a NaN
overlap; positions are measured from where grain 1's surface was at t = 0.

With ``event_states`` also ``event_position``, ``event_velocity`` (event, grain) and
``event_overlap`` (event, contact).

A run whose event table is kept in files (``RawRun.event_files``: a long chain on the
"clusters" backend, :func:`hertzode.api.run_to_archive`) gives a Dataset whose event
variables and ``event`` coordinate are read from those files lazily, in slices, and
``event`` has no index: ``ds.event_time[a:b]`` reads those events only, ``.values`` the
whole column.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

from .. import __version__
from ..integrate.event_files import EventTable
from ..integrate.events import KIND_MEANINGS, RELOAD, UNLOAD
from ..integrate.run import RawRun, SampleStream, initial_energy, sample_variables
from ..model.damping import LAW_LIMIT
from ..model.system import System, energy, from_state
from . import lazy_dask

lazy_dask.install()  # a Dataset built without importing dask (0.5 s)

__all__ = [
    "DAMPED_SAMPLE_DIMS",
    "EVENT_SLICE",
    "SAMPLE_DIMS",
    "build_dataset",
    "check_layout",
    "event_coordinate",
    "event_kind_counts",
    "event_slices",
    "variable_attrs",
]

#: Events read at a time where a Dataset's event table is gone through in slices.
EVENT_SLICE = 1 << 20

#: The event variables of an :class:`~hertzode.integrate.event_files.EventTable`'s
#: columns.
_EVENT_COLUMNS = {
    "event_time": "time",
    "event_contact": "contact",
    "event_kind": "kind",
    "event_force": "force",
}


_VAR_ATTRS = {
    "time": ("s", "time since the start of the run"),
    "grain": ("1", "grain index, 1 = next to the wall"),
    "contact": ("1", "contact index, 0 = wall and grain 1, i = grains i and i+1"),
    "event": ("1", "event index, in time order"),
    "position": ("m", "grain centre position measured from the wall"),
    "velocity": ("m s-1", "grain velocity, positive away from the wall"),
    "overlap": ("m", "contact overlap, positive when compressed"),
    "force": ("N", "contact force: Hertz, plus the damping term of a damped chain"),
    "wall_force": ("N", "force of grain 1 on the wall"),
    "wall_impulse": ("N s", "time integral of the wall force"),
    "energy": ("J", "total energy: kinetic + Hertz elastic + gravitational"),
    "energy_dissipated": ("J", "energy the contact has dissipated since t = 0"),
    "final_energy_dissipated": ("J", "energy the contact has dissipated by the end"),
    "momentum": ("N s", "total momentum, positive away from the wall"),
    "final_velocity": ("m s-1", "grain velocity at the end of the run"),
    "final_position": ("m", "grain position at the end of the run"),
    "mass": ("kg", "grain mass"),
    "radius": ("m", "grain radius"),
    "stiffness": ("N m-1.5", "Hertz stiffness k of each contact, F = k z^(3/2)"),
    "initial_velocity": ("m s-1", "grain velocity at t = 0"),
    "initial_overlap": ("m", "contact overlap at t = 0, negative for a gap"),
    "event_time": ("s", "time of the event"),
    "event_contact": ("1", "contact of the event"),
    "event_kind": ("1", "kind of event"),
    "event_force": ("N", "force of the event's contact at the event"),
    "event_position": ("m", "grain positions at the event"),
    "event_velocity": ("m s-1", "grain velocities at the event"),
    "event_overlap": ("m", "contact overlaps at the event"),
}

REQUIRED = ("velocity", "wall_force", "final_velocity", "event_time", "event_kind")


#: Dimensions of the per-sample variables (time first, so rows can be appended).
SAMPLE_DIMS = {
    "position": ("time", "grain"),
    "velocity": ("time", "grain"),
    "overlap": ("time", "contact"),
    "force": ("time", "contact"),
    "wall_force": ("time",),
    "wall_impulse": ("time",),
    "energy": ("time",),
    "momentum": ("time",),
}

#: The per-sample variables of a damped chain, besides :data:`SAMPLE_DIMS`.
DAMPED_SAMPLE_DIMS = {"energy_dissipated": ("time", "contact")}


def sample_dims(system: System) -> dict[str, tuple[str, ...]]:
    """The per-sample variables of ``system``'s results and their dimensions."""
    return SAMPLE_DIMS | (DAMPED_SAMPLE_DIMS if system.damped else {})


def variable_attrs(name: str) -> dict:
    """``units`` and ``long_name`` of a standard variable."""
    units, long_name = _VAR_ATTRS[name]
    return {"units": units, "long_name": long_name}


def build_dataset(
    system: System,
    raw: RawRun,
    *,
    method: str,
    title: str = "hertzode run",
    solver_attrs: dict | None = None,
    stream: SampleStream | None = None,
) -> xr.Dataset:
    """Assemble the standard result Dataset.

    Parameters
    ----------
    system : System
        The resolved chain the run integrated.
    raw : RawRun
        Samples, events, end state and counters from an integrator.
    method : str
        ``"reference"``, ``"verlet"``, ... (recorded as the ``method`` attribute).
    title : str
        Recorded as the ``title`` attribute.
    solver_attrs : dict, optional
        Extra global attributes (tolerances, step size, ...).
    stream : SampleStream, optional
        If the samples were streamed (``raw`` then holds none), the stream that took
        them: its energy statistics enter ``energy_error``.

    Returns
    -------
    xarray.Dataset
    """
    n = system.n
    samples = sample_variables(system, raw.t, raw.y)
    end = from_state(system, np.array([raw.t_end]), raw.y_end[None, :])
    e_end = energy(system, end["velocity"], end["overlap"], end["position"])[0]
    e0 = initial_energy(system)
    total = samples["energy"]
    if system.damped:  # kinetic + elastic + gravitational + dissipated is conserved
        d_end = np.full(n, np.nan) if raw.dissipated_end is None else raw.dissipated_end
        e_end += float(d_end.sum())
        total = total + samples["energy_dissipated"].sum(axis=1)
    if stream is not None:
        e_dev = max(stream.max_energy_deviation, abs(e_end - e0))
    else:
        e_dev = float(np.max(np.abs(np.append(total, e_end) - e0)))
    grain = np.arange(1, n + 1)
    contact = np.arange(n)
    if raw.event_files is not None:
        table = raw.event_files
        event_vars = {name: _lazy(_EventColumn(table, col)) for name, col in _EVENT_COLUMNS.items()}
        event_coord = event_coordinate(table.size)
    else:
        event_vars = {
            "event_time": (("event",), raw.event_time),
            "event_contact": (("event",), raw.event_contact.astype(np.int32)),
            "event_kind": (("event",), raw.event_kind.astype(np.int8)),
            "event_force": (("event",), raw.event_force),
        }
        event_coord = {"event": ("event", np.arange(raw.event_time.size, dtype=np.int32))}
    ds = xr.Dataset(
        {
            **{name: (dims, samples[name]) for name, dims in sample_dims(system).items()},
            "final_velocity": (("grain",), end["velocity"][0]),
            "final_position": (("grain",), end["position"][0]),
            "mass": (("grain",), system.mass.copy()),
            "radius": (("grain",), system.radius.copy()),
            "stiffness": (("contact",), system.stiffness.copy()),
            "initial_velocity": (("grain",), system.velocity0.copy()),
            "initial_overlap": (("contact",), system.overlap0.copy()),
            **event_vars,
        },
        coords={
            "time": ("time", np.asarray(raw.t, dtype=np.float64)),
            "grain": ("grain", grain.astype(np.int32)),
            "contact": ("contact", contact.astype(np.int32)),
        },
    )
    ds = ds.assign_coords(event_coord)
    if raw.event_y is not None:
        qe = from_state(system, raw.event_time, raw.event_y)
        ds["event_position"] = (("event", "grain"), qe["position"])
        ds["event_velocity"] = (("event", "grain"), qe["velocity"])
        ds["event_overlap"] = (("event", "contact"), qe["overlap"])
    if not system.wall:  # contact 0 is no contact: its overlap is not a number
        for name in ("overlap", "initial_overlap", "event_overlap"):
            if name in ds:
                ds[name] = ds[name].where(ds["contact"] != 0)
        ds.attrs["wall"] = "none"
    for name in ds.variables:
        ds[name].attrs.update(variable_attrs(str(name)))
    # (unload and reload are kinds of damped contacts with a limit only)
    limited = bool(system.damping_law & LAW_LIMIT)
    flags = [k for k in sorted(KIND_MEANINGS) if limited or k not in (UNLOAD, RELOAD)]
    ds["event_kind"].attrs.update(
        flag_values=np.array(flags, dtype=np.int8),
        flag_meanings=" ".join(KIND_MEANINGS[f] for f in flags),
    )
    ds["time"].attrs["axis"] = "T"
    if system.damped:
        ds["damping_prefactor"] = (("contact",), system.damping.copy())
        ds["damping_prefactor"].attrs.update(
            units="N s m-1 (times z^-p)",
            long_name="prefactor a of the damping coefficient eta = a z^p",
        )
        ds.attrs["damping_law"] = int(system.damping_law)
        ds["final_energy_dissipated"] = (("contact",), d_end.copy())
        ds["final_energy_dissipated"].attrs.update(variable_attrs("final_energy_dissipated"))
        ds.attrs["energy_dissipated"] = float(d_end.sum())
    scale = abs(e0) if e0 != 0 else 1.0
    wall_max = _largest_wall_maximum(ds)
    ds.attrs.update(
        {
            "title": title,
            "method": method,
            "hertzode_version": __version__,
            "n_grains": n,
            "k0": float(system.stiffness[0]),
            "k_grain": float(system.k_grain),
            "k0_over_kg": float(system.stiffness[0] / system.k_grain),
            "gravity": float(system.gravity),
            "end_time": float(raw.t_end),
            "collision_ended": int(raw.collision_ended),
            "initial_energy": float(e0),
            "energy_error": float(e_dev / scale),  # (NaN: dissipation not integrated)
            "largest_wall_force": wall_max[0],
            "largest_wall_force_time": wall_max[1],
            "length_scale": float(system.length_scale),
            "time_scale": float(system.time_scale),
            "force_scale": float(system.force_scale),
            "solve_seconds": float(raw.solve_seconds),
        }
    )
    for key, value in raw.counters.items():
        ds.attrs[f"count_{key}"] = int(value)
    if solver_attrs:
        ds.attrs.update(solver_attrs)
    return ds


class _Basic(BackendArray):
    """A 1-D lazily read array indexed by integers and slices (``_read``)."""

    def __getitem__(self, key):
        return indexing.explicit_indexing_adapter(
            key, self.shape, indexing.IndexingSupport.BASIC, self._read
        )


class _EventColumn(_Basic):
    """One column of an :class:`~hertzode.integrate.event_files.EventTable`, read in
    the slices asked for."""

    def __init__(self, table: EventTable, column: str) -> None:
        self.table, self.column = table, column
        first = table.read(column, 0, 0)
        self.shape, self.dtype = (table.size,), first.dtype

    def _read(self, key: tuple) -> np.ndarray:
        (k,) = key
        if isinstance(k, slice):
            lo, hi, step = k.indices(self.table.size)
            if step > 0:
                return self.table.read(self.column, lo, hi)[::step]
            return self.table.read(self.column)[k]
        i = int(k) + (self.table.size if int(k) < 0 else 0)
        return self.table.read(self.column, i, i + 1)[0]


class _EventIndex(_Basic):
    """The ``event`` coordinate (0, 1, ..., int32) made in the slices asked for."""

    def __init__(self, size: int) -> None:
        self.shape, self.dtype = (int(size),), np.dtype(np.int32)

    def _read(self, key: tuple) -> np.ndarray:
        (k,) = key
        if isinstance(k, slice):
            return np.arange(*k.indices(self.shape[0]), dtype=np.int32)
        return np.int32(int(k) + (self.shape[0] if int(k) < 0 else 0))


def _lazy(array: BackendArray) -> xr.Variable:
    return xr.Variable(("event",), indexing.LazilyIndexedArray(array))


def event_coordinate(size: int) -> xr.Coordinates:
    """The ``event`` coordinate 0, 1, ..., ``size`` - 1 (int32), made in the slices
    read and without an index: a long event table's coordinate is never held whole."""
    return xr.Coordinates({"event": _lazy(_EventIndex(size))}, indexes={})


def event_slices(ds: xr.Dataset, size: int = EVENT_SLICE):
    """``(lo, hi)`` of consecutive slices of at most ``size`` events covering ``ds``'s
    event table (read each as ``ds["event_time"][lo:hi].values``: a table kept in files
    is never read whole)."""
    n = int(ds.sizes.get("event", 0))
    for lo in range(0, n, size):
        yield lo, min(lo + size, n)


def event_kind_counts(ds: xr.Dataset) -> dict[int, int]:
    """How many events of each kind ``ds`` holds: kind -> count, read in slices."""
    counts: dict[int, int] = {}
    for lo, hi in event_slices(ds):
        kinds, n = np.unique(ds["event_kind"][lo:hi].values, return_counts=True)
        for k, c in zip(kinds.tolist(), n.tolist(), strict=True):
            counts[k] = counts.get(k, 0) + c
    return counts


def _largest_wall_maximum(ds: xr.Dataset) -> tuple[float, float]:
    """Largest wall-force maximum from the event table (or the samples if none): the
    first of the largest, the table read in slices."""
    best, best_t = -np.inf, np.nan
    found = False
    for lo, hi in event_slices(ds):
        kind, contact = ds["event_kind"][lo:hi].values, ds["event_contact"][lo:hi].values
        sel = (kind == 3) & (contact == 0)
        if not sel.any():
            continue
        force = ds["event_force"][lo:hi].values
        i = int(np.argmax(np.where(sel, force, -np.inf)))
        if not found or force[i] > best:
            best, best_t, found = force[i], ds["event_time"][lo + i].values, True
    if found:
        return float(best), float(best_t)
    if ds.sizes["time"] == 0:
        return float("nan"), float("nan")
    i = int(np.argmax(ds["wall_force"].values))
    return float(ds["wall_force"].values[i]), float(ds["time"].values[i])


def check_layout(ds: xr.Dataset, what: str = "dataset") -> None:
    """Raise ValueError unless ``ds`` has the hertzode result layout."""
    missing = [v for v in REQUIRED if v not in ds.variables]
    if missing:
        raise ValueError(
            f"{what} is not a hertzode result: it lacks the variables {missing} "
            f"(a result has at least {list(REQUIRED)})"
        )
