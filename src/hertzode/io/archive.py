"""netCDF archives of results: the only module of hertzode that writes or reads result files.

Files are netCDF4/HDF5 with zlib compression and chunking, CF-1.11 and ACDD-1.3 global
attributes, ``units``/``long_name`` on every variable, and time as float64 seconds
(``units = "s"``, never "seconds since ...").  Each file carries

* provenance (:mod:`hertzode.io.provenance`): the case as written (``case_toml``) and
  fully resolved (``case_json``), solver settings, versions of hertzode, scikit-sundae,
  SUNDIALS, numpy, scipy, numba, xarray, netCDF4 and Python, the platform, the git
  commit of hertzode's source where its files are tracked by one (``-dirty`` with local
  changes; otherwise "unknown"), and ``input_sha256``, a hash of the inputs;
* the system itself as variables: masses, radii, stiffnesses and the initial state
  (``initial_velocity``, ``initial_overlap``), which ``hertzode compare`` checks;
* a SHA-256 checksum of every variable's stored values (attribute ``checksum_sha256``);
* ``complete = 1``, or ``0`` for a run cut short (SIGINT/SIGTERM).

Writes never leave a half-written file under the final name, and an output that cannot
or must not be written is refused before anything is computed
(:mod:`hertzode.io.outputs`, whose names this module offers too: :func:`check_output`,
:func:`write_atomic`, :func:`partial_path`, ...).

With ``SOURCE_DATE_EPOCH`` set, timestamps come from it and wall-clock timings are left
out, so the same case on the same versions, written the same way, gives a byte-identical
file (a streamed run and a Dataset written at once hold the same values in different
HDF5 layouts).
"""

from __future__ import annotations

import hashlib
import inspect
import os
import signal
import threading
from collections.abc import Mapping
from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr

from .dataset import check_layout, event_coordinate, variable_attrs
from .outputs import (
    ArchiveError,
    ArchiveWriteError,
    check_output,
    check_output_folder,
    commit_file,
    commit_to_free_name,
    new_temp_file,
    partial_path,
    remove_stale_parts,
    temp_folder,
    write_atomic,
    write_error,
    write_netcdf,
)
from .provenance import ATTRIBUTE_UNITS, REFERENCES, TIMING_ATTRS, global_attributes, input_hash

__all__ = [
    "ATTRIBUTE_UNITS",
    "CHECKSUM_ATTR",
    "REFERENCES",
    "TIMING_ATTRS",
    "ArchiveError",
    "ArchiveWriteError",
    "ArchiveWriter",
    "check_output",
    "check_output_folder",
    "checksum",
    "global_attributes",
    "input_hash",
    "open_archive",
    "partial_path",
    "read_checksums",
    "remove_stale_parts",
    "temp_folder",
    "to_archive_dataset",
    "write_archive",
    "write_atomic",
    "write_netcdf",
]

CHECKSUM_ATTR = "checksum_sha256"
_TIME_CHUNK = 1024
_SLICE_BYTES = 8 << 20  # a variable larger than this is written in slices of about it


# ------------------------------------------------------------------ checksums

#: xarray's open_dataset takes ``create_default_indexes`` (newer releases than the
#: oldest hertzode supports; see :func:`open_archive`)
_OPENS_WITHOUT_INDEXES = "create_default_indexes" in inspect.signature(xr.open_dataset).parameters


def checksum(values: np.ndarray) -> str:
    """SHA-256 of an array's values: C order, little-endian, its own dtype."""
    a = np.ascontiguousarray(values)
    return hashlib.sha256(a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes()).hexdigest()


def read_checksums(path: str | Path) -> dict[str, tuple[str, str]]:
    """Stored and recomputed checksums of every variable of a file, from its values as
    stored (no CF decoding).

    Returns
    -------
    dict
        ``name -> (stored, recomputed)``; stored is "" if the variable has none.

    Raises
    ------
    ArchiveError
        If the file is missing or not readable netCDF.
    """
    with open_archive(path, result=False, raw=True, load=False) as ds:
        return {
            str(name): (str(var.attrs.get(CHECKSUM_ATTR, "")), checksum(var.values))
            for name, var in ds.variables.items()
        }


# ------------------------------------------------------------------ writing
def _netcdf_attr(value):
    if isinstance(value, bool | np.bool_):
        return int(value)
    return value


class ArchiveWriter:
    """Write a result file incrementally: samples appended during the run.

    Use as a context manager; an exception inside the block removes the temporary file
    and leaves nothing under ``path``::

        with ArchiveWriter(path) as w:
            w.define_samples(specs, sizes)
            w.append({...})          # as often as needed
            w.finish(ds)             # the rest of the result; renames into place

    Parameters
    ----------
    path : str or Path
        Final file name, checked at once with :func:`check_output` (and, when it exists,
        so is :func:`partial_path` of it, where an interrupted run would go).
    overwrite : bool
        Replace an existing file (only at :meth:`finish`); without it an existing file
        is an error at once.
    """

    def __init__(self, path: str | Path, *, overwrite: bool = False) -> None:
        self.path = check_output(path, overwrite=overwrite, probe=False)
        self.overwrite = overwrite
        if self.path.exists():
            check_output(partial_path(self.path), overwrite=True, probe=False)
        try:
            self.tmp = new_temp_file(self.path)
        except OSError as err:
            raise write_error(self.path, self.path.exists(), err) from None
        try:
            self.nc = netCDF4.Dataset(self.tmp, "w", format="NETCDF4")
        except BaseException as err:
            self.tmp.unlink(missing_ok=True)
            if isinstance(err, OSError | RuntimeError):
                raise write_error(self.path, self.path.exists(), err) from None
            raise
        self._hashes: dict[str, hashlib._Hash] = {}
        self._rows = 0
        self._done = False

    def __enter__(self) -> ArchiveWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self._done:
            self.abort()

    def abort(self) -> None:
        """Close and delete the temporary file."""
        try:
            self.nc.close()
        except (RuntimeError, OSError):
            pass
        self.tmp.unlink(missing_ok=True)
        self._done = True

    def _dim(self, name: str, size: int | None) -> None:
        if name not in self.nc.dimensions:
            self.nc.createDimension(name, size)

    def _create(self, name: str, dims: tuple, dtype, attrs: Mapping, shape: tuple):
        kw: dict = {}
        if dims:
            kw.update(zlib=True, complevel=4, shuffle=True)
            chunks = []
            for d, s in zip(dims, shape, strict=True):
                chunks.append(_TIME_CHUNK if d == "time" else max(1, min(int(s), 1024)))
            kw["chunksizes"] = tuple(chunks)
        var = self.nc.createVariable(name, np.dtype(dtype), dims, fill_value=False, **kw)
        for key, value in attrs.items():
            if key == CHECKSUM_ATTR:
                continue
            var.setncattr(key, _netcdf_attr(value))
        return var

    def define_samples(self, specs: Mapping[str, tuple[tuple, dict]], sizes: Mapping) -> None:
        """Create the appendable variables.

        Parameters
        ----------
        specs : mapping
            ``name -> (dims, attrs)`` with ``dims[0] == "time"``; ``time`` itself is
            created as the coordinate.
        sizes : mapping
            Sizes of the other dimensions, e.g. ``{"grain": N, "contact": N}``.
        """
        self._dim("time", None)
        for d, s in sizes.items():
            self._dim(d, int(s))
        self._create(
            "time", ("time",), np.float64, {**variable_attrs("time"), "axis": "T"}, (_TIME_CHUNK,)
        )
        self._hashes["time"] = hashlib.sha256()
        for name, (dims, attrs) in specs.items():
            shape = tuple(_TIME_CHUNK if d == "time" else sizes[d] for d in dims)
            self._create(name, tuple(dims), np.float64, attrs, shape)
            self._hashes[name] = hashlib.sha256()

    def append(self, variables: Mapping[str, np.ndarray]) -> None:
        """Append rows to every appendable variable (``time`` included).

        A SIGINT or SIGTERM that arrives while a chunk is being written is held back and
        delivered right after (main thread only), so a chunk is written whole or not at
        all.  (Blocking the signal with ``pthread_sigmask`` is not enough: another
        thread, e.g. OpenBLAS's, would take it and Python would still raise here.)
        """
        if threading.current_thread() is not threading.main_thread():
            self._append(variables)
            return
        held: list[int] = []

        def hold(signum, frame):
            held.append(signum)

        previous = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            self._append(variables)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
        if held:
            signal.raise_signal(held[0])

    def _append(self, variables: Mapping[str, np.ndarray]) -> None:
        t = np.asarray(variables["time"], dtype=np.float64)
        n = t.size
        lo, hi = self._rows, self._rows + n
        for name, h in self._hashes.items():
            a = np.ascontiguousarray(variables[name], dtype=np.float64)
            if a.shape[0] != n:
                raise ValueError(f"`{name}` has {a.shape[0]} rows, `time` has {n}")
            try:
                self.nc.variables[name][lo:hi] = a
            except (OSError, RuntimeError) as err:  # e.g. the disk is full
                raise write_error(self.path, self.path.exists(), err) from None
            h.update(a.astype("<f8", copy=False).tobytes())
        self._rows = hi

    def finish(self, ds: xr.Dataset, *, complete: bool | None = None) -> Path:
        """Write the rest of ``ds``, the attributes and checksums; rename into place.

        Variables of ``ds`` that were defined as appendable are skipped (their rows
        came through :meth:`append`); every other variable and coordinate is written.

        With ``complete=False`` (an interrupted run) an existing file under ``path`` is
        not replaced: the file goes to :func:`partial_path` beside it instead.

        Returns
        -------
        Path
            Where the file went: ``path``, or its partial path.

        Raises
        ------
        ArchiveWriteError
            Writing failed (the temporary file is removed by the context manager).
        """
        attrs = dict(ds.attrs)
        if complete is not None:
            attrs["complete"] = int(complete)
        partial = complete is False and os.path.lexists(self.path)
        target = partial_path(self.path) if partial else self.path
        existed = os.path.lexists(target)
        try:
            self._write_rest(ds, attrs)
        except (OSError, RuntimeError) as err:
            if isinstance(err, ArchiveError):
                raise
            raise write_error(target, existed, err) from None
        if partial:
            # an earlier partial file is kept too: the first name still free now
            target = commit_to_free_name(self.tmp, self.path)
        else:
            commit_file(self.tmp, target, overwrite=self.overwrite, existed=existed)
        self._done = True
        return target

    def _write_rest(self, ds: xr.Dataset, attrs: dict) -> None:
        for name, size in ds.sizes.items():
            if name != "time" or "time" not in self.nc.dimensions:
                self._dim(str(name), None if name == "time" else int(size))
        for name, var in ds.variables.items():
            name = str(name)
            if name in self._hashes:
                continue
            if var.dtype.kind in "OUS":
                raise ArchiveError(f"variable `{name}` has a non-numeric dtype {var.dtype}")
            dims = tuple(map(str, var.dims))
            v = self._create(name, dims, var.dtype, var.attrs, var.shape)
            if not var.shape:
                values = np.asarray(var.values)
                v[...] = values
                v.setncattr(CHECKSUM_ATTR, checksum(values))
                continue
            h = hashlib.sha256()
            for lo, hi in _row_slices(dims, var.shape, var.dtype.itemsize):
                values = np.ascontiguousarray(var[lo:hi].values)
                if values.size:
                    v[(slice(lo, hi), *(slice(0, n) for n in values.shape[1:]))] = values
                h.update(values.astype(values.dtype.newbyteorder("<"), copy=False).tobytes())
            v.setncattr(CHECKSUM_ATTR, h.hexdigest())
        for name, h in self._hashes.items():
            self.nc.variables[name].setncattr(CHECKSUM_ATTR, h.hexdigest())
        for key, value in global_attributes(attrs).items():
            self.nc.setncattr(key, _netcdf_attr(value))
        self.nc.close()


def _row_slices(dims: tuple, shape: tuple, itemsize: int):
    """``(lo, hi)`` rows of a variable written at a time: all at once up to
    :data:`_SLICE_BYTES`, else whole file chunks of about that size (each chunk is
    compressed once), so a variable read lazily (a long event table) is never held
    whole."""
    rows = int(shape[0])
    row_bytes = itemsize * int(np.prod(shape[1:], dtype=np.int64))
    if rows * row_bytes <= _SLICE_BYTES:
        yield 0, rows
        return
    chunk = _TIME_CHUNK if dims[0] == "time" else max(1, min(rows, 1024))
    step = chunk * max(1, _SLICE_BYTES // max(1, row_bytes) // chunk)
    for lo in range(0, rows, step):
        yield lo, min(lo + step, rows)


def write_archive(ds: xr.Dataset, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write a result Dataset held in memory to a netCDF4 archive, atomically.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result (:mod:`hertzode.io.dataset` layout).
    path : str or Path
        Target file.
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    Path
    """
    check_layout(ds)
    specs = {
        str(name): (tuple(map(str, var.dims)), dict(var.attrs))
        for name, var in ds.data_vars.items()
        if var.dims and var.dims[0] == "time" and var.dtype.kind == "f"
    }
    sizes = {str(d): int(s) for d, s in ds.sizes.items() if d != "time"}
    with ArchiveWriter(path, overwrite=overwrite) as w:
        w.define_samples(specs, sizes)
        if ds.sizes.get("time", 0):
            w.append({"time": ds["time"].values, **{k: ds[k].values for k in specs}})
        return w.finish(ds)


def to_archive_dataset(ds: xr.Dataset) -> xr.Dataset:
    """The Dataset exactly as :func:`write_archive` stores it (attributes, checksums)."""
    out = ds.copy()
    out.attrs = global_attributes(ds.attrs)
    for var in out.variables.values():
        var.attrs = {**var.attrs, CHECKSUM_ATTR: checksum(np.asarray(var.values))}
    return out


# ------------------------------------------------------------------ reading
def open_archive(
    path: str | Path,
    *,
    result: bool = True,
    raw: bool = False,
    load: bool = True,
    indexes: bool = True,
) -> xr.Dataset:
    """Open a netCDF file hertzode wrote, ``time`` as float64 seconds.

    The one reader of hertzode's files: results, and with ``result=False`` comparison
    reports, the paper's tables and sweep summaries.  No datetime or timedelta decoding
    is applied.

    Parameters
    ----------
    path : str or Path
        The file.
    result : bool
        Require the layout of a result (:func:`hertzode.io.dataset.check_layout`).
    raw : bool
        No CF decoding at all: the values as stored (what the checksums are of).
    load : bool
        Read the whole file into memory and close it.  False: values are read when used,
        and the caller closes the Dataset (``with open_archive(p, load=False) as ds``).
    indexes : bool
        Give the dimension coordinates their indexes (read whole).  False (with
        ``load=False``): no index, nothing read before it is used and nothing kept once
        used, e.g. for a long event table.

    Raises
    ------
    ArchiveError
        If the file is missing, not readable netCDF, or (``result``) not a result.
    """
    path = Path(path)
    if not path.is_file():
        raise ArchiveError(f"no such archive: {path}")
    decoding = {"decode_cf": False} if raw else {"decode_times": False, "decode_timedelta": False}
    try:
        if not indexes:  # nor a copy kept of what is read
            decoding["cache"] = False
            if _OPENS_WITHOUT_INDEXES:
                decoding["create_default_indexes"] = False
            else:  # (older xarray: the event coordinate, 0 .. n - 1, made lazily instead)
                decoding["drop_variables"] = ["event"]
        ds = xr.open_dataset(path, engine="netcdf4", **decoding)
        if not indexes and not _OPENS_WITHOUT_INDEXES and "event" in ds.dims:
            ds = ds.assign_coords(event_coordinate(ds.sizes["event"]))
        if load:
            with ds:
                ds = ds.load()
    except (OSError, ValueError, RuntimeError) as err:
        raise ArchiveError(f"{path} is not a readable netCDF file: {err}") from err
    if result:
        try:
            check_layout(ds, what=str(path))
        except ValueError as err:
            ds.close()
            raise ArchiveError(str(err)) from None
    return ds
