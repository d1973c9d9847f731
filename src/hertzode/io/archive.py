"""netCDF archives of results: the only module of hertzode that writes or reads result files.

Files are netCDF4/HDF5 with zlib compression and chunking, CF-1.11 and ACDD-1.3 global
attributes, ``units``/``long_name`` on every variable, and time as float64 seconds
(``units = "s"``, never "seconds since ...").  Each file carries

* provenance: the case as written (``case_toml``) and fully resolved (``case_json``),
  solver settings, versions of hertzode, scikit-sundae, SUNDIALS, numpy, scipy, numba,
  xarray, netCDF4 and Python, the platform, the git commit of hertzode's source where
  its files are tracked by one (``-dirty`` with local changes; otherwise "unknown"),
  and ``input_sha256``, a hash of the inputs;
* the system itself as variables: masses, radii, stiffnesses and the initial state
  (``initial_velocity``, ``initial_overlap``), which ``hertzode compare`` checks;
* a SHA-256 checksum of every variable's stored values (attribute ``checksum_sha256``);
* ``complete = 1``, or ``0`` for a run cut short (SIGINT/SIGTERM).

Writes never leave a half-written file under the final name: data go to a temporary
file in the same folder, ``.NAME.HOST-PID-XXXXXXXX.part``, which is renamed into place when
complete (``os.replace``); every file hertzode writes (archives, reports, tables,
summaries, figures, LAMMPS decks) goes through :func:`write_atomic` or
:class:`ArchiveWriter` and gets the mode ``0o666 & ~umask``.  Before anything is computed,
:func:`check_output` (a file) and :func:`check_output_folder` (a folder) refuse an output
that cannot or must not be written: a folder, device, FIFO or socket under the name, a
symbolic link (never replaced nor written through: name its target instead), one of the
run's inputs, an existing file without ``overwrite``, or a folder that is missing, not a
folder or not writable.  A run interrupted while replacing a file leaves the previous file
as it was and writes what it has to :func:`partial_path` (``NAME.partial.EXT``, or
``NAME.partial-2.EXT`` ... if that is taken) beside it.
A temporary file left by a process killed outright (SIGKILL, power cut) is removed by the
next write to the same name from the same host, once its process is gone.

With ``SOURCE_DATE_EPOCH`` set, timestamps come from it and wall-clock timings are left
out, so the same case on the same versions, written the same way, gives a byte-identical
file (a streamed run and a Dataset written at once hold the same values in different
HDF5 layouts).
"""

from __future__ import annotations

import datetime as _dt
import functools
import hashlib
import os
import platform
import re
import secrets
import signal
import socket
import stat
import subprocess
import threading
from collections.abc import Callable, Iterable, Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr

from .. import __version__
from .dataset import check_layout, variable_attrs

__all__ = [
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
    "to_archive_dataset",
    "write_archive",
    "write_atomic",
    "write_netcdf",
]

REFERENCES = (
    "L. Ma, D. Huang, W. Chen, T. Jiao, M. Sun, F. Hu, J. Su, 'Oscillating collision of the "
    "granular chain on static wall', Physics Letters A 381 (2017)"
)
CHECKSUM_ATTR = "checksum_sha256"
#: Attributes that hold wall-clock timings, dropped when SOURCE_DATE_EPOCH is set.
TIMING_ATTRS = ("solve_seconds",)

#: UDUNITS units of the dimensional global attributes an archive may carry.  netCDF
#: attributes have no units of their own, so :func:`global_attributes` writes each as a
#: companion attribute ``<name>_units`` (``k0 = 7.2e9`` beside ``k0_units = "N m-1.5"``):
#: ``ncdump -h`` then says what every number is.
ATTRIBUTE_UNITS = {
    # the system and the result (hertzode.io.dataset.build_dataset)
    "k0": "N m-1.5",
    "k_grain": "N m-1.5",
    "k0_over_kg": "1",
    "gravity": "m s-2",
    "end_time": "s",
    "initial_energy": "J",
    "energy_error": "1",
    "largest_wall_force": "N",
    "largest_wall_force_time": "s",
    "length_scale": "m",
    "time_scale": "s",
    "force_scale": "N",
    "solve_seconds": "s",
    # the integrators
    "rtol": "1",
    "cvode_rtol": "1",
    "cvode_atol_overlap": "m",
    "cvode_atol_velocity": "m s-1",
    "cvode_atol_impulse": "N s",
    "event_open_threshold": "m",
    "event_force_maximum_threshold": "m",
    "event_force_maximum_speed_threshold": "m s-1",
    "dt": "s",
    "event_threshold": "m",
    "event_threshold_relative": "1",
    # comparison and convergence reports, the paper's tables
    "v0": "m s-1",
    "peak_wall_force": "N",
    "other_dt": "s",
    "reference_rtol": "1",
    "richardson_order": "1",
    "other_dts": "s",
    "error_estimate_rtols": "1",
    "largest_final_velocity_error_estimate": "1",
    "observed_tolerance_order": "1",
    "grain_mass": "kg",
    "diameter": "m",
    "n_max_rtol": "1",
    "F_A_mono": "N",
    "F_later_mono": "N",
    "position_mass_ratio": "1",
}
_TIME_CHUNK = 1024


class ArchiveError(OSError):
    """An archive that cannot be written or read, or an output that must not be written."""


class ArchiveWriteError(ArchiveError):
    """Writing failed part-way (disk full, I/O error): nothing was left under the name.

    An existing file under the name is unchanged; the message says so.
    """


# ------------------------------------------------------------------ safe outputs
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)
#: What may stand in a temporary file's name for the host that writes it.
_HOST = re.sub(r"[^A-Za-z0-9.-]", "_", socket.gethostname()) or "host"
_PART_TAIL = re.compile(r"-(\d+)-[0-9a-f]{8}\.part")


def _label(path: Path, option: str) -> str:
    return f"{option} {path}" if option else str(path)


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def partial_path(path: str | Path) -> Path:
    """Where a run interrupted while replacing ``path`` writes what it has.

    ``NAME.EXT`` -> ``NAME.partial.EXT`` in the same folder (``keep.nc`` ->
    ``keep.partial.nc``); the previous ``path`` is left as it was.  If that name is
    taken (by the partial file of an earlier interrupted run, say), the first free one
    of ``NAME.partial-2.EXT``, ``NAME.partial-3.EXT``, ...: a partial file is never
    replaced.
    """
    p = Path(path)
    first = p.with_name(f"{p.stem}.partial{p.suffix}")
    candidate, k = first, 1
    while os.path.lexists(candidate):
        k += 1
        candidate = p.with_name(f"{p.stem}.partial-{k}{p.suffix}")
    return candidate


def _probe(path: Path, what: str) -> None:
    """Create and remove a temporary file for ``path``: raises if its folder is not writable.

    Stale temporary files of ``path`` are removed on the way (:func:`_new_temp`).
    """
    try:
        tmp = _new_temp(path)
    except OSError as err:
        raise ArchiveError(
            f"{what}: folder {path.parent} is not writable ({err.strerror or err})"
        ) from None
    tmp.unlink(missing_ok=True)


def check_output(
    path: str | Path,
    *,
    overwrite: bool = False,
    option: str = "",
    inputs: Iterable[str | Path | None] = (),
    probe: bool = True,
) -> Path:
    """Check that a result file may be written to ``path``; call it before computing.

    The rules: an existing ``path`` must be a regular file (not a folder, a device, a
    FIFO or a socket) and not a symbolic link (hertzode neither replaces a link nor
    writes through it: give the link's target, or a new name), must not be one of
    ``inputs``, and is replaced only with ``overwrite``.  Its folder must exist, be a
    folder and be writable (``probe``: a temporary file is created there and removed).

    Parameters
    ----------
    path : str or Path
        The output file.
    overwrite : bool
        An existing regular file may be replaced.
    option : str
        How the caller names the output (e.g. ``"--output"``), put before the path in
        messages.
    inputs : iterable of str or Path
        Files the run reads (``None`` entries are skipped); ``path`` must be none of them.
    probe : bool
        Check the folder is writable by creating a file in it.

    Returns
    -------
    Path

    Raises
    ------
    ArchiveError
        Naming ``option``, the path and the rule broken.
    """
    path = Path(path)
    what = _label(path, option)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    except OSError as err:  # e.g. a component of the path is a file
        if not path.parent.is_dir():
            st = None  # reported below, with the folder
        else:
            raise ArchiveError(f"{what}: cannot be used: {err.strerror or err}") from None
    if st is not None:
        if stat.S_ISLNK(st.st_mode):
            raise ArchiveError(
                f"{what} is a symbolic link (to {os.readlink(path)}); hertzode neither "
                "replaces a link nor writes through it: give its target or a new name"
            )
        if not stat.S_ISREG(st.st_mode):
            raise ArchiveError(
                f"{what} exists and is {_kind(st.st_mode)}; an output must be a new name "
                "or a regular file"
            )
        for other in inputs:
            if other is not None and Path(other).exists() and os.path.samefile(path, other):
                raise ArchiveError(
                    f"{what} is an input of this run ({other}); write the output to another file"
                )
        if not overwrite:
            raise ArchiveError(f"{what} exists; pass --overwrite to replace it")
    _check_folder(path.parent, f"cannot write {what}", path if probe else None)
    return path


def check_output_folder(path: str | Path, *, option: str = "") -> Path:
    """Check that files may be written into the folder ``path`` (created if missing).

    An existing ``path`` (a link to a folder is followed) must be a writable folder;
    otherwise its parent must be an existing, writable folder.

    Parameters
    ----------
    path : str or Path
        The output folder.
    option : str
        How the caller names it (e.g. ``"--output"``), put before the path in messages.

    Returns
    -------
    Path

    Raises
    ------
    ArchiveError
        Naming ``option``, the path and the rule broken.
    """
    path = Path(path)
    what = _label(path, option)
    if path.exists():
        if not path.is_dir():
            raise ArchiveError(f"{what} exists and is not a folder; give a folder")
        _probe(path / ".hertzode-probe", f"cannot write into {what}")
        return path
    if path.is_symlink():
        raise ArchiveError(f"{what} is a broken symbolic link (to {os.readlink(path)})")
    _check_folder(path.parent, f"cannot create {what}", path.parent / ".hertzode-probe")
    return path


def _check_folder(folder: Path, doing: str, probe: Path | None) -> None:
    """Raise ArchiveError (``doing: ...``) unless ``folder`` is an existing folder where
    ``probe`` (if given) can be created."""
    if not folder.exists():
        raise ArchiveError(f"{doing}: folder {folder} does not exist")
    if not folder.is_dir():
        raise ArchiveError(f"{doing}: {folder} is not a folder")
    if probe is not None:
        _probe(probe, doing)


def _remove_stale_parts(path: Path) -> None:
    """Remove temporary files for ``path`` left by processes of this host that are gone."""
    remove_stale_parts(path.parent, f".{path.name}.{_HOST}")


def remove_stale_parts(folder: str | Path, head: str | None = None) -> None:
    """Remove the temporary files in ``folder`` of hertzode writers of this host that are
    gone (killed before their rename); ``head`` limits it to names starting so.

    A temporary file is ``.NAME.HOST-PID-XXXXXXXX.part``: one whose process still runs,
    or that another host wrote, is left alone.
    """
    if os.name != "posix":  # pragma: no cover - os.kill(pid, 0) is a liveness test on POSIX
        return
    marker = f".{_HOST}"
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        name = entry.name
        if head is not None:
            if not name.startswith(head):
                continue
            start = len(head)
        else:
            if not name.startswith("."):
                continue
            start = name.rfind(marker)
            if start <= 0:
                continue
            start += len(marker)
        m = _PART_TAIL.fullmatch(name, start)
        if m is None:
            continue
        if not _alive(int(m.group(1))):
            Path(entry.path).unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` of this host exists and can still write (not a zombie)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. PermissionError: the process exists
        return True
    try:  # a killed process whose parent has not reaped it yet (Linux)
        with open(f"/proc/{pid}/stat", "rb") as fh:
            state = fh.read().rsplit(b")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in (b"Z", b"X")


def _new_temp(path: Path) -> Path:
    """Create an empty temporary file for ``path`` in its folder, mode 0o666 & ~umask.

    Its name, ``.NAME.HOST-PID-XXXXXXXX.part``, lets a later write to ``path`` remove
    it if the process that made it was killed (see :func:`_remove_stale_parts`).
    """
    _remove_stale_parts(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{_HOST}-{os.getpid()}-{secrets.token_hex(4)}.part")
        try:
            fd = os.open(tmp, flags, 0o666)  # the umask applies, as for any new file
        except FileExistsError:  # pragma: no cover - 2**32 names
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"no free temporary name for {path}")  # pragma: no cover


def _write_failed(path: Path, existed: bool, err: BaseException) -> ArchiveWriteError:
    kept = "the previous file is unchanged" if existed else "nothing was written"
    reason = getattr(err, "strerror", None) or str(err) or type(err).__name__
    if isinstance(err, RuntimeError):  # netCDF4's message for HDF5 failures
        reason += " (disk full or an I/O error?)"
    return ArchiveWriteError(f"cannot write {path}: {reason}; {kept}")


def _commit(tmp: Path, path: Path, *, overwrite: bool, existed: bool) -> None:
    """Rename the complete ``tmp`` to ``path``, checking ``path`` again first.

    The run may have lasted hours since :func:`check_output`: something that must not
    be replaced may have appeared under the name.
    """
    try:
        check_output(path, overwrite=overwrite, probe=False)
    except ArchiveError as err:
        raise ArchiveWriteError(f"{err}; the result was not written") from None
    try:
        os.replace(tmp, path)
    except OSError as err:
        raise _write_failed(path, existed, err) from None


def _commit_to_free_name(tmp: Path, path: Path) -> Path:
    """Give the complete ``tmp`` the first free name of :func:`partial_path` of ``path``.

    Nothing is ever replaced, even by a name taken while the file was written: a hard
    link fails on a taken name (the next one is tried), then the temporary name is
    removed.  Where hard links are refused (some network and FAT file systems) the name
    is checked and the file renamed instead.
    """
    for _ in range(10_000):
        target = partial_path(path)
        try:
            os.link(tmp, target)
        except FileExistsError:
            continue
        except OSError:
            _commit(tmp, target, overwrite=False, existed=False)
            return target
        os.unlink(tmp)
        return target
    raise ArchiveWriteError(f"no free name beside {path} for the partial file")


def write_atomic(
    path: str | Path, write: Callable[[Path], object], *, overwrite: bool = False
) -> Path:
    """Write a file atomically: ``write(tmp)`` fills a temporary file, renamed to ``path``.

    The temporary file is in the folder of ``path`` and has the mode
    ``0o666 & ~umask``.  On any exception, KeyboardInterrupt included, it is removed and
    an existing ``path`` is left as it was.

    Parameters
    ----------
    path : str or Path
        Final name (checked with :func:`check_output`).
    write : callable
        Takes the temporary file's path and writes the whole content to it.
    overwrite : bool
        Replace an existing regular file.

    Returns
    -------
    Path

    Raises
    ------
    ArchiveError
        ``path`` may not be written (:func:`check_output`).
    ArchiveWriteError
        The writing failed: an OSError, or the RuntimeError netCDF4 raises for an HDF5
        failure such as a full disk.
    """
    path = check_output(path, overwrite=overwrite, probe=False)
    existed = path.exists()
    try:
        tmp = _new_temp(path)
    except OSError as err:
        raise _write_failed(path, existed, err) from None
    try:
        try:
            write(tmp)
        except ArchiveError:
            raise
        except (OSError, RuntimeError) as err:
            raise _write_failed(path, existed, err) from None
        _commit(tmp, path, overwrite=overwrite, existed=existed)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_netcdf(ds: xr.Dataset, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write a Dataset that is not a run (a report, a table, a summary) as netCDF4.

    Atomic, as :func:`write_atomic`; the attributes are written as they are (give them
    :func:`global_attributes` first for the provenance).
    """
    return write_atomic(
        path,
        lambda tmp: ds.to_netcdf(tmp, format="NETCDF4", engine="netcdf4"),
        overwrite=overwrite,
    )


# ------------------------------------------------------------------ provenance
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("hertzode", "scikit-sundae", "numpy", "scipy", "numba", "xarray", "netCDF4"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:  # pragma: no cover
            out[dist] = "not installed"
    # heavy (it loads SUNDIALS, seconds on a busy machine) and needed only here, for the
    # provenance of a file being written: importing the module must not pay for it
    import sksundae

    out["sundials"] = str(getattr(sksundae, "SUNDIALS_VERSION", "unknown"))
    return out


def _git(here: Path, *args: str) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run(
            ["git", "-C", str(here), *args],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None


@functools.cache
def _git_commit() -> str:
    """The commit of the hertzode source in use: ``HEAD``, ``-dirty`` with local changes.

    "unknown" unless this package's own files are tracked by the repository around
    them (an installed copy inside some other repository is not that repository's).
    """
    here = Path(__file__).resolve().parent
    tracked = _git(here, "ls-files", "--error-unmatch", Path(__file__).name)
    if tracked is None or tracked.returncode != 0:
        return "unknown"
    head = _git(here, "rev-parse", "HEAD")
    if head is None or head.returncode != 0:
        return "unknown"
    status = _git(here, "status", "--porcelain", "--untracked-files=no", "--", ".")
    dirty = status is not None and status.returncode == 0 and status.stdout.strip() != ""
    return head.stdout.strip() + ("-dirty" if dirty else "")


def _reproducible() -> bool:
    return "SOURCE_DATE_EPOCH" in os.environ


def _now() -> str:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        when = _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC)
    else:
        when = _dt.datetime.now(tz=_dt.UTC).replace(microsecond=0)
    return when.isoformat().replace("+00:00", "Z")


def input_hash(attrs: Mapping) -> str:
    """``input_sha256`` of a result with global attributes ``attrs``: a hash of its inputs."""

    def plain(value):
        # a file read back gives numpy scalars (np.float64(1e-08)): hash the Python value
        return value.item() if isinstance(value, np.generic) else value

    h = hashlib.sha256()
    for key in ("method", "case_json", "dt"):
        h.update(f"{key}={plain(attrs.get(key, ''))!r};".encode())
    # a comparison report's inputs are the two results it compares
    for key in ("reference_input_sha256", "other_input_sha256", "other_dts"):
        if key in attrs:
            h.update(f"{key}={plain(attrs[key])!r};".encode())
    return h.hexdigest()


def global_attributes(attrs: Mapping) -> dict:
    """The global attributes of an archive of a result with attributes ``attrs``.

    CF/ACDD attributes first, then provenance, then the result's own attributes, each
    dimensional one with its units beside it (:data:`ATTRIBUTE_UNITS`).  A result read
    back from an archive keeps its ``date_created`` and ``history``.
    """
    created = attrs.get("date_created") or _now()
    history = attrs.get("history")
    if not history:
        history = f"{created} created by hertzode {__version__} (method {attrs.get('method')})"
        if attrs.get("derived_from"):
            history += (
                f" from the case recorded in {attrs['derived_from']} (input_sha256 "
                f"{attrs.get('derived_from_input_sha256', 'unknown')})"
            )
    out = {
        "Conventions": "CF-1.11, ACDD-1.3",
        "title": attrs.get("title", "hertzode result"),
        "summary": "Hertzian granular chain colliding with a static wall",
        "source": f"hertzode {__version__}",
        "history": history,
        "references": REFERENCES,
        "date_created": created,
        "platform": platform.platform(),
        "git_commit": _git_commit(),
        **{f"version_{k.replace('-', '_')}": v for k, v in _versions().items()},
    }
    for key, value in attrs.items():
        if key not in out or key in ("title",):
            out[key] = value
    out["input_sha256"] = input_hash(out)
    if _reproducible():
        for key in TIMING_ATTRS:
            out.pop(key, None)
    for key, units in ATTRIBUTE_UNITS.items():
        if key in out:
            out[f"{key}_units"] = units
    out.setdefault("complete", 1)
    return out


# ------------------------------------------------------------------ checksums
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
            self.tmp = _new_temp(self.path)
        except OSError as err:
            raise _write_failed(self.path, self.path.exists(), err) from None
        try:
            self.nc = netCDF4.Dataset(self.tmp, "w", format="NETCDF4")
        except BaseException as err:
            self.tmp.unlink(missing_ok=True)
            if isinstance(err, OSError | RuntimeError):
                raise _write_failed(self.path, self.path.exists(), err) from None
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
                raise _write_failed(self.path, self.path.exists(), err) from None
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
            raise _write_failed(target, existed, err) from None
        if partial:
            # an earlier partial file is kept too: the first name still free now
            target = _commit_to_free_name(self.tmp, self.path)
        else:
            _commit(self.tmp, target, overwrite=self.overwrite, existed=existed)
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
            values = np.asarray(var.values)
            if values.dtype.kind in "OUS":
                raise ArchiveError(f"variable `{name}` has a non-numeric dtype {values.dtype}")
            v = self._create(name, tuple(map(str, var.dims)), values.dtype, var.attrs, values.shape)
            if values.size:
                v[tuple(slice(0, n) for n in values.shape)] = values
            v.setncattr(CHECKSUM_ATTR, checksum(values))
        for name, h in self._hashes.items():
            self.nc.variables[name].setncattr(CHECKSUM_ATTR, h.hexdigest())
        for key, value in global_attributes(attrs).items():
            self.nc.setncattr(key, _netcdf_attr(value))
        self.nc.close()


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
    path: str | Path, *, result: bool = True, raw: bool = False, load: bool = True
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
        ds = xr.open_dataset(path, engine="netcdf4", **decoding)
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
