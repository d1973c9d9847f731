"""Files written safely: checked before anything is computed, written atomically.

Writes never leave a half-written file under the final name: data go to a temporary
file in the same folder, ``.NAME.HOST-PID-XXXXXXXX.part``, which is renamed into place when
complete (``os.replace``); every file hertzode writes (archives, reports, tables,
summaries, figures, LAMMPS decks) goes through :func:`write_atomic` or
:class:`hertzode.io.archive.ArchiveWriter` and gets the mode ``0o666 & ~umask``.  Before
anything is computed, :func:`check_output` (a file) and :func:`check_output_folder` (a
folder) refuse an output that cannot or must not be written: a folder, device, FIFO or
socket under the name, a symbolic link (never replaced nor written through: name its
target instead), one of the run's inputs, an existing file without ``overwrite``, or a
folder that is missing, not a folder or not writable.  A run interrupted while replacing
a file leaves the previous file as it was and writes what it has to :func:`partial_path`
(``NAME.partial.EXT``, or ``NAME.partial-2.EXT`` ... if that is taken) beside it.
A temporary file left by a process killed outright (SIGKILL, power cut) is removed by the
next write to the same name from the same host, once its process is gone.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import socket
import stat
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import xarray as xr

__all__ = [
    "HOST",
    "ArchiveError",
    "ArchiveWriteError",
    "check_output",
    "check_output_folder",
    "commit_file",
    "commit_to_free_name",
    "new_temp_file",
    "partial_path",
    "remove_stale_parts",
    "temp_folder",
    "write_atomic",
    "write_error",
    "write_netcdf",
]


class ArchiveError(OSError):
    """An archive that cannot be written or read, or an output that must not be written."""


class ArchiveWriteError(ArchiveError):
    """Writing failed part-way (disk full, I/O error): nothing was left under the name.

    An existing file under the name is unchanged; the message says so.
    """


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)
#: What may stand in a temporary file's name for the host that writes it.
HOST = re.sub(r"[^A-Za-z0-9.-]", "_", socket.gethostname()) or "host"
#: The tail of a temporary name after ``HOST``: the writer's PID, 8 hex digits, and
#: ``.part`` (a file being written) or ``.events`` (a folder of work files).
_TEMP_TAIL = re.compile(r"-(\d+)-[0-9a-f]{8}\.(part|events)")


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

    Stale temporary files of ``path`` are removed on the way (:func:`new_temp_file`).
    """
    try:
        tmp = new_temp_file(path)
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
    remove_stale_parts(path.parent, f".{path.name}.{HOST}")


def remove_stale_parts(folder: str | Path, head: str | None = None) -> None:
    """Remove the temporary files and folders in ``folder`` of hertzode writers of this
    host that are gone (killed before their rename or clean-up); ``head`` limits it to
    names starting so.

    A temporary file is ``.NAME.HOST-PID-XXXXXXXX.part``, a folder of work files
    (:func:`temp_folder`) ``.NAME.HOST-PID-XXXXXXXX.events``: one whose process still
    runs, or that another host wrote, is left alone.
    """
    if os.name != "posix":  # pragma: no cover - os.kill(pid, 0) is a liveness test on POSIX
        return
    marker = f".{HOST}"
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
        m = _TEMP_TAIL.fullmatch(name, start)
        if m is None or _alive(int(m.group(1))):
            continue
        if m.group(2) == "events":
            shutil.rmtree(entry.path, ignore_errors=True)
        else:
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


def new_temp_file(path: Path) -> Path:
    """Create an empty temporary file for ``path`` in its folder, mode 0o666 & ~umask.

    Its name, ``.NAME.HOST-PID-XXXXXXXX.part``, lets a later write to ``path`` remove
    it if the process that made it was killed (see :func:`remove_stale_parts`).
    """
    _remove_stale_parts(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{HOST}-{os.getpid()}-{secrets.token_hex(4)}.part")
        try:
            fd = os.open(tmp, flags, 0o666)  # the umask applies, as for any new file
        except FileExistsError:  # pragma: no cover - 2**32 names
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"no free temporary name for {path}")  # pragma: no cover


@contextlib.contextmanager
def temp_folder(path: Path) -> Iterator[Path]:
    """A temporary folder for the work files of a write to ``path`` (a long event table,
    :mod:`hertzode.integrate.event_files`), in ``path``'s folder, removed with everything
    in it on leaving the block, whatever ends it.

    Its name, ``.NAME.HOST-PID-XXXXXXXX.events``, lets a later write to ``path`` remove
    it if the process that made it was killed.
    """
    path = Path(path)
    _remove_stale_parts(path)
    for _ in range(100):
        folder = path.with_name(f".{path.name}.{HOST}-{os.getpid()}-{secrets.token_hex(4)}.events")
        try:
            folder.mkdir()
        except FileExistsError:  # pragma: no cover - 2**32 names
            continue
        break
    else:  # pragma: no cover
        raise FileExistsError(f"no free temporary folder name for {path}")
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def write_error(path: Path, existed: bool, err: BaseException) -> ArchiveWriteError:
    kept = "the previous file is unchanged" if existed else "nothing was written"
    reason = getattr(err, "strerror", None) or str(err) or type(err).__name__
    if isinstance(err, RuntimeError):  # netCDF4's message for HDF5 failures
        reason += " (disk full or an I/O error?)"
    return ArchiveWriteError(f"cannot write {path}: {reason}; {kept}")


def commit_file(tmp: Path, path: Path, *, overwrite: bool, existed: bool) -> None:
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
        raise write_error(path, existed, err) from None


def commit_to_free_name(tmp: Path, path: Path) -> Path:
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
            commit_file(tmp, target, overwrite=False, existed=False)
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
        tmp = new_temp_file(path)
    except OSError as err:
        raise write_error(path, existed, err) from None
    try:
        try:
            write(tmp)
        except ArchiveError:
            raise
        except (OSError, RuntimeError) as err:
            raise write_error(path, existed, err) from None
        commit_file(tmp, path, overwrite=overwrite, existed=existed)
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
