"""High-level entry points: solve a case into a result Dataset, or straight into an
archive.

This layer joins the integrators (:mod:`hertzode.integrate`), which return raw runs, to
the result layout and the files (:mod:`hertzode.io`); the studies and the CLI call it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import xarray as xr

from .integrate.reference import run_reference
from .integrate.run import RunInterrupted, SampleStream
from .integrate.verlet import DEFAULT_DT, run_verlet
from .io.archive import ArchiveWriter, check_output, open_archive, temp_folder, write_archive
from .io.cases import case_to_json
from .io.dataset import build_dataset, sample_dims, variable_attrs
from .model.params import Case
from .model.system import build_system

__all__ = ["run_to_archive", "solve", "solve_reference", "solve_verlet"]


def _case_attrs(case: Case) -> dict:
    """The case as the result records it: JSON (exact) and the file's own text."""
    return {"case_json": case_to_json(case), "case_toml": case.source_text}


def solve_reference(
    case: Case,
    *,
    progress: Callable[[float, int, float | None], None] | None = None,
    stream: SampleStream | None = None,
    event_folder: str | Path | None = None,
) -> xr.Dataset:
    """Solve a case with the CVODE reference integrator.

    Parameters
    ----------
    case : Case
        The validated problem.
    progress : callable, optional
        ``progress(t, n_events, end_time)``, called about twice a second.
    stream : SampleStream, optional
        Hand the samples to this stream (e.g. an archive being written) instead of
        keeping them: the returned Dataset then has an empty ``time`` dimension.
    event_folder : str or Path, optional
        On the "clusters" backend, keep a long event table in files in a temporary folder
        made there (:func:`hertzode.integrate.reference.integrate_reference`): the
        returned Dataset's event variables are then read from those files lazily
        (:mod:`hertzode.io.dataset`), and the folder must stay until they are read or
        written (:func:`run_to_archive` does this, then removes it).

    Returns
    -------
    xarray.Dataset
        The standard result layout (:mod:`hertzode.io.dataset`), ``method =
        "reference"``, with the case (``case_json``, ``case_toml``), the solver settings
        and counters as attributes.

    Raises
    ------
    RunInterrupted
        On KeyboardInterrupt; its ``result`` is the Dataset up to the interruption, with
        ``complete = 0``.

    Notes
    -----
    ``[output] samples = n`` spreads ``n`` samples over the whole run.  Without an end
    time the end of the collision is not known in advance, so the run is made twice
    (:func:`hertzode.integrate.run.run_with_samples`); ``interval`` or ``times`` need
    one pass.

    Examples
    --------
    The paper's chain: 20 steel grains of 5 mm at 0.1 m/s on a steel wall.

    >>> import hertzode as hz
    >>> from hertzode.studies import analysis
    >>> case = hz.Case(
    ...     chain=hz.Chain.mono(20, 5e-3, hz.STEEL),
    ...     wall=hz.Wall(material=hz.STEEL),
    ...     initial=hz.InitialState(velocity=0.1),
    ... )
    >>> ds = hz.solve_reference(case)
    >>> print(f"F_A = {analysis.F_A(ds):.4f} N, end at {ds.attrs['end_time']:.4e} s")
    F_A = 6.9233 N, end at 4.6271e-04 s
    >>> print(ds.event_kind.attrs["flag_meanings"])
    close open force_maximum
    >>> print({int(k): int((ds.event_kind == k).sum()) for k in (1, 2, 3)})
    {1: 0, 2: 20, 3: 184}

    Every contact of this barely touching chain is closed at t = 0 and opens once; the
    184 other events are force maxima.
    """
    system = build_system(case)
    complete = True
    try:
        raw = run_reference(case, system, progress=progress, sink=stream, event_folder=event_folder)
    except RunInterrupted as stop:
        raw, complete = stop.result, False
    attrs = {**raw.solver_attrs, "complete": int(complete), **_case_attrs(case)}
    ds = build_dataset(
        system, raw, method="reference", title=case.title, solver_attrs=attrs, stream=stream
    )
    if not complete:
        raise RunInterrupted(ds)
    return ds


def solve_verlet(
    case: Case,
    dt: float = DEFAULT_DT,
    progress: Callable[[float, int, float | None], None] | None = None,
    *,
    damping_velocity: str = "half_step",
) -> xr.Dataset:
    """Solve a case with the paper's fixed-step velocity Verlet.

    Parameters
    ----------
    case : Case
        The validated problem; its ``output`` options choose the samples as for the
        reference (``[reference]`` options are ignored).
    dt : float
        Step, s (default 1.0e-8, the paper's).
    progress : callable, optional
        ``progress(t, n_events, end_time)``, called after each chunk of steps.
    damping_velocity : {"half_step", "implicit"}
        For a damped chain, the velocities of the damping force: the half-step ones, as
        LAMMPS (first order), or v(t + dt) solved per step (second order)
        (:mod:`hertzode.integrate.verlet`, "Damped contacts").

    Returns
    -------
    xarray.Dataset
        The standard result layout (:mod:`hertzode.io.dataset`), ``method = "verlet"``,
        with attributes ``dt``, ``interpolation``, ``event_threshold`` and the case
        (``case_json``, ``case_toml``).

    Raises
    ------
    ValueError
        For a ``dt`` Verlet cannot integrate the case with
        (:func:`hertzode.integrate.verlet.check_dt`), before any step is taken, a bad
        ``damping_velocity``, or ``event_states``.
    VerletError
        If the collision does not end by the time cap.

    Examples
    --------
    >>> import hertzode as hz
    >>> case = hz.load_case("cases/paper/mono-steel.toml")
    >>> ds = hz.solve_verlet(case, dt=1e-8)
    >>> print(ds.attrs["method"], ds.attrs["dt"])
    verlet 1e-08
    """
    system = build_system(case)
    raw = run_verlet(case, system, dt, progress=progress, damping_velocity=damping_velocity)
    attrs = {**raw.solver_attrs, **_case_attrs(case)}
    return build_dataset(system, raw, method="verlet", title=case.title, solver_attrs=attrs)


def solve(
    case: Case,
    *,
    method: str = "reference",
    dt: float | None = None,
    progress: Callable | None = None,
) -> xr.Dataset:
    """Solve ``case`` with ``method`` (``"reference"`` or ``"verlet"``) in memory."""
    if method == "reference":
        return solve_reference(case, progress=progress)
    if method == "verlet":
        kwargs = {} if dt is None else {"dt": dt}
        return solve_verlet(case, progress=progress, **kwargs)
    raise ValueError(f"`method` must be 'reference' or 'verlet', got {method!r}")


def run_to_archive(
    case: Case,
    path: str | Path,
    *,
    method: str = "reference",
    dt: float | None = None,
    overwrite: bool = False,
    progress: Callable | None = None,
    attrs: Mapping[str, str] | None = None,
) -> xr.Dataset:
    """Solve ``case`` and write it to ``path``; reference samples stream to the file.

    ``path`` is checked before the run starts (:func:`hertzode.io.archive.check_output`).
    With the reference integrator the samples are appended to the file while the run
    goes on, so memory does not grow with the number of samples.  An interruption
    (KeyboardInterrupt: SIGINT, or SIGTERM as the CLI maps it) still leaves a valid file
    holding everything up to the interruption, with ``complete = 0``: under ``path``,
    or, if a file is there already (``overwrite``), beside it under
    :func:`hertzode.io.archive.partial_path` (``NAME.partial.EXT``, or the first free
    ``NAME.partial-K.EXT``) so the previous file and any earlier partial file are
    kept; then :class:`~hertzode.integrate.run.RunInterrupted` is raised again with
    ``path`` set to that file.  Other methods (``"verlet"``) write the file at the end
    only: interrupted, they write nothing and leave ``path`` as it was.

    Parameters
    ----------
    case : Case
        The case to solve.
    path : str or Path
        The archive to write.
    method : {"reference", "verlet"}
        The integrator.
    dt : float, optional
        Verlet's time step, s.
    overwrite : bool
        Replace an existing file.
    progress : callable, optional
        ``progress(t, n_events, end_time)`` now and then (see
        :func:`hertzode.integrate.reference.integrate_reference`).
    attrs : mapping of str to str, optional
        Added to the result's global attributes before it is written: the CLI records
        there the archive a re-run took its case from (``derived_from``,
        ``derived_from_input_sha256``; :func:`hertzode.io.archive.global_attributes` names
        it in ``history`` too).

    Returns
    -------
    xarray.Dataset
        The result without its samples (they are in the file): attributes, event table,
        final state.  A long event table of the "clusters" backend is kept in files in
        a temporary folder beside ``path`` while the run goes on
        (:mod:`hertzode.integrate.event_files`), written to the archive in slices, and
        then read from the archive lazily: its ``event`` coordinate has no index
        (:mod:`hertzode.io.dataset`).  The folder is removed however the run ends.
    """
    extra = dict(attrs or {})
    if method != "reference":
        check_output(path, overwrite=overwrite)
        ds = solve(case, method=method, dt=dt, progress=progress)
        ds.attrs.update(extra)
        write_archive(ds, path, overwrite=overwrite)
        return ds
    system = build_system(case)
    specs = {name: (dims, variable_attrs(name)) for name, dims in sample_dims(system).items()}
    with ArchiveWriter(path, overwrite=overwrite) as writer, temp_folder(writer.path) as folder:
        writer.define_samples(specs, {"grain": system.n, "contact": system.n})
        stream = SampleStream(system, writer.append)
        try:
            ds = solve_reference(case, progress=progress, stream=stream, event_folder=folder)
        except RunInterrupted as stop:
            stop.result.attrs.update(extra)
            stop.path = writer.finish(stop.result, complete=False)
            stop.result = _events_from_archive(stop.result, stop.path)
            raise
        ds.attrs.update(extra)
        target = writer.finish(ds)
        return _events_from_archive(ds, target)


def _events_from_archive(ds: xr.Dataset, path: Path) -> xr.Dataset:
    """``ds`` with its event table read lazily from the archive ``path`` it was written
    to, if it was read from temporary files (:mod:`hertzode.io.dataset`); else ``ds``."""
    if "event" in ds.indexes:  # held in memory
        return ds
    on_file = open_archive(path, load=False, indexes=False)
    names = [str(n) for n, v in ds.variables.items() if v.dims == ("event",)]
    lazy = {}
    for name in names:
        var = on_file.variables[name].copy(deep=False)
        var.attrs = dict(ds.variables[name].attrs)
        lazy[name] = var
    coords = xr.Coordinates({"event": lazy.pop("event")}, indexes={})
    return ds.drop_vars(names).assign(lazy).assign_coords(coords)
