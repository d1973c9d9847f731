"""High-level entry points: solve a case, solve it straight into an archive.

These wire the integrators to the archive writer; the CLI calls them and nothing else.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import xarray as xr

from .integrate.reference import RunInterrupted, solve_reference
from .io.archive import ArchiveWriter, check_output, write_archive
from .io.dataset import SAMPLE_DIMS, SampleStream, variable_attrs
from .model.params import Case
from .model.system import build_system

__all__ = ["run_to_archive", "solve"]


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
        from .integrate.verlet import solve_verlet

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
    kept; then :class:`~hertzode.integrate.reference.RunInterrupted` is raised again with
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
        final state.
    """
    extra = dict(attrs or {})
    if method != "reference":
        check_output(path, overwrite=overwrite)
        ds = solve(case, method=method, dt=dt, progress=progress)
        ds.attrs.update(extra)
        write_archive(ds, path, overwrite=overwrite)
        return ds
    system = build_system(case)
    specs = {name: (dims, variable_attrs(name)) for name, dims in SAMPLE_DIMS.items()}
    with ArchiveWriter(path, overwrite=overwrite) as writer:
        writer.define_samples(specs, {"grain": system.n, "contact": system.n})
        stream = SampleStream(system, writer.append)
        try:
            ds = solve_reference(case, progress=progress, stream=stream)
        except RunInterrupted as stop:
            stop.result.attrs.update(extra)
            stop.path = writer.finish(stop.result, complete=False)
            raise
        ds.attrs.update(extra)
        writer.finish(ds)
    return ds
