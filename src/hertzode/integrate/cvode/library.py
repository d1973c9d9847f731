"""Where SUNDIALS' libraries are, which SUNDIALS they are, and whether this code can drive
it: the library files of scikit-sundae's wheel (or of a conda prefix) on Linux, macOS and
Windows (:func:`find_library`), and the version, index type and precision of the SUNDIALS
found (:class:`SundialsBuild`, read from the library itself and from scikit-sundae).

Only the public interfaces of a SUNDIALS 7 built in double precision with a 32- or 64-bit
index are driven here (else :class:`SundialsVersionError`); the direct backend was
tested on the builds of :data:`TESTED_BUILDS`: on another a
:class:`SundialsVersionWarning` says so.
"""

from __future__ import annotations

import ctypes
import glob
import os
import platform
import sys
import warnings
from dataclasses import dataclass

__all__ = [
    "INDEX_CTYPES",
    "SUPPORTED_MAJOR",
    "TESTED_BUILDS",
    "SundialsBuild",
    "SundialsVersionError",
    "SundialsVersionWarning",
    "find_library",
    "index_type_name",
    "library_patterns",
    "precision_name",
    "read_version",
    "search_roots",
]

#: the SUNDIALS major version whose public interfaces (signatures, error handler) are
#: driven here
SUPPORTED_MAJOR = 7
#: (system, major, minor, index type, precision) of the builds the fast paths were
#: checked on
TESTED_BUILDS = (("Linux", 7, 9, "int32", "double"),)
#: scikit-sundae's ``SUNDIALS_INT_TYPE`` -> the index type by size
_INDEX_NAMES = {
    "int": "int32",
    "int32": "int32",
    "int32_t": "int32",
    "int64": "int64",
    "int64_t": "int64",
    "long long": "int64",
    "long long int": "int64",
}
#: index type -> its ctypes type
INDEX_CTYPES = {"int32": ctypes.c_int32, "int64": ctypes.c_int64}


class SundialsVersionError(RuntimeError):
    """The SUNDIALS found is one this code cannot drive (another major version, another
    precision or index type)."""


class SundialsVersionWarning(UserWarning):
    """The SUNDIALS found was not tested with the direct backend: its fast paths are
    taken only where the tables of its vector and nonlinear-solver API match a layout
    known here and the probes pass."""


#: per system: the patterns of a SUNDIALS library ``{stem}`` (core, cvode, ...) under a
#: search root: scikit-sundae's wheel (auditwheel on Linux, delocate on macOS, delvewheel
#: on Windows) in site-packages, then a conda prefix
_PATTERNS = {
    "Linux": (
        "scikit_sundae.libs/libsundials_{stem}-*.so*",
        "lib/libsundials_{stem}.so*",
    ),
    "Darwin": (
        "sksundae/.dylibs/libsundials_{stem}.*dylib",
        "scikit_sundae.libs/libsundials_{stem}.*dylib",
        "scikit_sundae.libs/libsundials_{stem}-*.dylib",
        "lib/libsundials_{stem}.*dylib",
    ),
    "Windows": (
        "scikit_sundae.libs/sundials_{stem}-*.dll",
        "scikit_sundae.libs/libsundials_{stem}-*.dll",
        "Library/bin/sundials_{stem}.dll",
        "Library/bin/libsundials_{stem}.dll",
    ),
}


def library_patterns(stem: str, system: str) -> tuple[str, ...]:
    """The relative glob patterns of ``libsundials_<stem>`` on ``system`` (``platform.system()``:
    Linux, Darwin, Windows; another is searched as Linux)."""
    return tuple(p.format(stem=stem) for p in _PATTERNS.get(system, _PATTERNS["Linux"]))


def find_library(stem: str, roots, system: str | None = None) -> str:
    """The path of SUNDIALS' library ``stem`` (``"core"``, ``"cvode"``, ``"nvecserial"``, ...)
    under the first of ``roots`` (folders: site-packages, a conda prefix) that holds it.

    Parameters
    ----------
    stem : str
        The library's name after ``sundials_``.
    roots : iterable of str
        The folders searched, in order (:func:`search_roots`); None entries are skipped.
    system : str, optional
        ``"Linux"``, ``"Darwin"`` or ``"Windows"``; by default this machine's.

    Raises
    ------
    OSError
        If no root holds it; the message names the patterns and folders searched.
    """
    system = system or platform.system()
    patterns = library_patterns(stem, system)
    searched = []
    for root in roots:
        if not root:
            continue
        searched.append(str(root))
        for pattern in patterns:
            found = sorted(glob.glob(os.path.join(glob.escape(str(root)), pattern)))
            if found:
                return found[0]
    raise OSError(
        f"libsundials_{stem} not found: looked for {', '.join(patterns)} "
        f"under {', '.join(searched) or 'no folder'}"
    )


def search_roots(sksundae_file: str) -> list[str]:
    """Where :func:`find_library` looks: the folder holding the ``sksundae`` package (the
    wheel's libraries sit beside it), this Python's prefix and ``$CONDA_PREFIX``."""
    roots = [os.path.dirname(os.path.dirname(os.path.abspath(sksundae_file))), sys.prefix]
    conda = os.environ.get("CONDA_PREFIX")
    if conda:
        roots.append(conda)
    return list(dict.fromkeys(roots))


@dataclass(frozen=True)
class SundialsBuild:
    """Which SUNDIALS was loaded.

    Attributes
    ----------
    version : tuple of int
        (major, minor, patch), from ``SUNDIALSGetVersionNumber``.
    label : str
        The version label (empty for a release).
    index_type : str
        ``"int32"`` or ``"int64"`` (``sunindextype``).
    precision : str
        ``"double"``, ``"single"`` or ``"extended"`` (``sunrealtype``).
    """

    version: tuple[int, int, int]
    label: str
    index_type: str
    precision: str

    @property
    def version_text(self) -> str:
        """``"7.9.0"`` (with ``-label`` if any)."""
        text = ".".join(str(v) for v in self.version)
        return f"{text}-{self.label}" if self.label else text

    @property
    def tested(self) -> bool:
        """The fast paths were checked on this build (:data:`TESTED_BUILDS`)."""
        key = (platform.system(), *self.version[:2], self.index_type, self.precision)
        return key in TESTED_BUILDS

    def check(self) -> None:
        """Raise :class:`SundialsVersionError` if this code cannot drive this build; warn
        (:class:`SundialsVersionWarning`) if the fast paths were not checked on it."""
        tested = ", ".join(f"{a}.{b} ({i}, {p}, {s})" for s, a, b, i, p in TESTED_BUILDS)
        if (
            self.version[0] != SUPPORTED_MAJOR
            or self.precision != "double"
            or self.index_type not in INDEX_CTYPES
        ):
            raise SundialsVersionError(
                f"SUNDIALS {self.version_text} ({self.index_type} index, {self.precision} "
                f"precision) cannot be driven by the direct backend: it supports SUNDIALS "
                f"{SUPPORTED_MAJOR}.x in double precision with an int32 or int64 index "
                f"(tested: {tested}); use backend = 'sksundae'"
            )
        if not self.tested:
            warnings.warn(
                f"SUNDIALS {self.version_text} ({self.index_type} index, {platform.system()}) "
                f"was not tested with the direct backend (tested: {tested}): it runs "
                "through SUNDIALS' public interfaces only, its fast paths where the "
                "tables of SUNDIALS' vector and nonlinear-solver API match a known layout "
                "and the checks against SUNDIALS pass (else slower)",
                SundialsVersionWarning,
                stacklevel=3,
            )

    def attributes(self) -> dict:
        """The build as attributes of a result (``sundials_version``, ...)."""
        return {
            "sundials_version": self.version_text,
            "sundials_index_type": self.index_type,
            "sundials_precision": self.precision,
        }


def index_type_name(name: str) -> str:
    """``"int32"``/``"int64"`` for scikit-sundae's ``SUNDIALS_INT_TYPE`` (``"int"``,
    ``"int64_t"``, ...); the name itself if unknown."""
    return _INDEX_NAMES.get(name.strip().lower(), name)


def precision_name(name: str) -> str:
    """``"double"``, ``"single"``, ``"extended"`` for scikit-sundae's
    ``SUNDIALS_FLOAT_TYPE`` (``"double"``, ``"float"``, ``"long double"``)."""
    return {"float": "single", "long double": "extended"}.get(name.strip().lower(), name)


def read_version(core) -> tuple[tuple[int, int, int], str]:
    """(major, minor, patch) and label of the SUNDIALS library ``core`` (a ctypes
    library of libsundials_core): ``SUNDIALSGetVersionNumber``."""
    fn = core.SUNDIALSGetVersionNumber
    fn.restype = ctypes.c_int
    out = [ctypes.c_int() for _ in range(3)]
    label = ctypes.create_string_buffer(64)
    fn.argtypes = [ctypes.POINTER(ctypes.c_int)] * 3 + [ctypes.c_char_p, ctypes.c_int]
    if fn(*(ctypes.byref(v) for v in out), label, len(label)) != 0:
        raise OSError("SUNDIALSGetVersionNumber failed")
    major, minor, patch = (v.value for v in out)
    return (major, minor, patch), label.value.decode("ascii", "replace")
