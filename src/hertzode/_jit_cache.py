"""numba's disk cache kept consistent across hertzode's modules.

numba keys each cached function on the source file that defines it (its modification
time and size), not on the files of the functions it calls and compiles into itself:
after an edit of :func:`hertzode.model.rhs`, the compiled step loop of
:mod:`hertzode.integrate.cvode.direct` would go on loading its cached machine code, with the
old right-hand side inside.  :func:`keep_consistent` runs when hertzode is imported:
it keeps one stamp of all of hertzode's source files, in every subpackage, next to
numba's cache, and when any of them changed (an edit, a checkout, an upgrade, a file
added, moved or removed) it removes all of hertzode's cached machine code, in every
subpackage's ``__pycache__``, which is then compiled afresh, once (about 12 s).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

__all__ = ["keep_consistent", "own_stamp", "sources_stamp"]

#: name of the stamp file in the package's ``__pycache__``
STAMP_NAME = "hertzode-sources.stamp"


def sources_stamp(package: Path) -> str:
    """One line per source file of ``package`` and of its subpackages, at any depth:
    path relative to ``package`` (POSIX), modification time (ns), size."""
    lines = []
    for path in sorted(package.rglob("*.py")):
        st = path.stat()
        lines.append(f"{path.relative_to(package).as_posix()} {st.st_mtime_ns} {st.st_size}\n")
    return "".join(lines)


@functools.cache
def own_stamp() -> str:
    """:func:`sources_stamp` of hertzode itself, taken once per process (when hertzode is
    imported): the sources the machine code loaded in this process was checked against."""
    return sources_stamp(Path(__file__).parent)


def keep_consistent(package: Path | None = None) -> int:
    """Remove the package's cached machine code if its sources changed since the stamp.

    Parameters
    ----------
    package : Path, optional
        The package folder (default: hertzode's own).

    Returns
    -------
    int
        The number of numba cache files (``*.nbi``, ``*.nbc``) removed.

    Nothing is raised: on a read-only installation numba caches elsewhere and this
    does nothing.
    """
    own = package is None
    package = Path(__file__).parent if own else Path(package)
    cache = package / "__pycache__"
    try:
        stamp = own_stamp() if own else sources_stamp(package)
        if (cache / STAMP_NAME).read_text() == stamp:
            return 0
    except OSError:
        pass
    removed = 0
    for pattern in ("*.nbi", "*.nbc"):
        for path in package.rglob(f"__pycache__/{pattern}"):
            try:
                path.unlink()
                removed += 1
            except OSError:
                pass
    try:
        cache.mkdir(exist_ok=True)
        part = cache / f".{STAMP_NAME}.{os.getpid()}.part"
        part.write_text(stamp)
        os.replace(part, cache / STAMP_NAME)
    except OSError:
        pass
    return removed
