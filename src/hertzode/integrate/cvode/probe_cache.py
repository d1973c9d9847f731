"""The direct backend's probe verdicts kept on disk, so that a process does not probe again.

Each check of a fast path against SUNDIALS (:mod:`~hertzode.integrate.cvode.checks`)
runs a few hundred CVODE steps; what scikit-sundae says of its SUNDIALS build (index
type, precision) costs an import of scikit-sundae (and of scipy.optimize with it).
Their answers depend only on the machine code on both sides, so they are kept in a JSON
file under a key that changes when any of that can:

* the content (SHA-256) of every SUNDIALS library the backend loads and of
  scikit-sundae's compiled module that states the build's types;
* hertzode's version and the stamp of its sources (path, modification time and size of
  every module: :func:`hertzode._jit_cache.own_stamp`), which also decides when
  numba's cached machine code is dropped;
* Python's, numba's and llvmlite's versions, the processor architecture, and the CPU
  name and features LLVM compiles for.

A new key is a new file (``probes-<key>.json``); nothing is ever read under another
key.  The folder is ``$HERTZODE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/hertzode`` or
``~/.cache/hertzode``; ``HERTZODE_CACHE_DIR=""`` (empty) turns the disk off (every
process probes).  Writes are atomic (a temporary file renamed over the old); a file
that cannot be read or parsed counts as empty, one that cannot be written is skipped:
the cache can make a start-up faster, never make a run fail.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

import llvmlite
import llvmlite.binding as llvm
import numba

from ... import _jit_cache
from ..._version import __version__

__all__ = ["ENV", "cache_dir", "cache_file", "key", "lookup", "remember", "store"]

#: the environment variable naming the folder ("" turns the disk cache off)
ENV = "HERTZODE_CACHE_DIR"


def cache_dir() -> Path | None:
    """The folder of the cache files, or None if the disk cache is off (module docstring)."""
    chosen = os.environ.get(ENV)
    if chosen is not None:
        return Path(chosen) if chosen else None
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "hertzode"


def _file_digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@functools.cache
def key(files: tuple[str, ...]) -> str:
    """The cache key (hex, 32 digits) of this machine's code: ``files`` (the libraries,
    by content) and everything else the module docstring lists."""
    h = hashlib.sha256()
    parts = [
        __version__,
        _jit_cache.own_stamp(),
        sys.version,
        numba.__version__,
        llvmlite.__version__,
        platform.machine(),
        llvm.get_host_cpu_name(),
        llvm.get_host_cpu_features().flatten(),
    ]
    parts += [f"{os.path.basename(p)} {_file_digest(p)}" for p in files]
    for part in parts:
        h.update(part.encode("utf-8", "replace"))
        h.update(b"\0")
    return h.hexdigest()[:32]


def cache_file(files: Iterable[str]) -> Path | None:
    """The cache file of ``files``' key, or None (disk cache off)."""
    folder = cache_dir()
    return None if folder is None else folder / f"probes-{key(tuple(files))}.json"


def _read(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def lookup(files: Iterable[str], name: str):
    """The verdict ``name`` kept for ``files``' key, or None."""
    path = cache_file(files)
    return None if path is None else _read(path).get(name)


def store(files: Iterable[str], name: str, value) -> None:
    """Keep ``value`` (JSON) as the verdict ``name`` under ``files``' key; errors ignored."""
    path = cache_file(files)
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = _read(path)
        data[name] = value
        part = path.with_name(f".{path.name}.{os.getpid()}.part")
        part.write_text(json.dumps(data, indent=1, sort_keys=True))
        os.replace(part, path)
    except OSError:
        pass


def remember(files: Callable[[], Iterable[str]], check: Callable[[], bool]) -> Callable[[], bool]:
    """``check`` (a verdict, True or False) answered from the disk when its key has one,
    else run and kept; once per process either way.

    ``files`` gives the libraries of the key (called on first use; if it raises
    ``OSError`` the check runs uncached).  ``__wrapped__`` of the result is ``check``
    itself: a test calls it to probe afresh.
    """
    name = check.__name__

    @functools.cache
    def cached() -> bool:
        try:
            which = tuple(files())
        except OSError:
            return bool(check())
        hit = lookup(which, name)
        if isinstance(hit, bool):
            return hit
        value = bool(check())
        store(which, name, value)
        return value

    functools.update_wrapper(cached, check)
    cached.__wrapped__ = check
    return cached
