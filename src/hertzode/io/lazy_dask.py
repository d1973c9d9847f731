"""Building a Dataset without importing dask.

xarray checks every array it wraps against ``dask.array.Array`` and, the first time,
imports :mod:`dask.array` to have that class when dask is installed (hertzode's sweeps
install it); it also asks :func:`dask.base.is_dask_collection` of every index it makes,
importing :mod:`dask`.  About 0.5 s of a short run's whole process, for checks that
cannot succeed: no array is a ``dask.array.Array`` before :mod:`dask.array` is imported,
and dask's own test answers no for an object without a ``__dask_graph__`` attribute.
:func:`install` gives xarray the same answers without the imports: a stand-in in its
record of dask that has no dask array class while :mod:`dask.array` is not imported
(and is xarray's own record as soon as it is), and a collection test that answers no
for objects without ``__dask_graph__`` and asks dask about the others.  Every dask
array and collection is still recognised as one.

xarray keeps the record in a private dictionary
(``xarray.namedarray.pycompat._cached_duck_array_modules``; ``xarray.core.pycompat``
before 2024.2) and the test beside ``is_duck_dask_array``: where they are not found,
:func:`install` leaves xarray as it is, which then imports dask as before.
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["install"]

_RECORD_HOMES = ("xarray.namedarray.pycompat", "xarray.core.pycompat")
_TEST_HOMES = ("xarray.namedarray.utils", "xarray.core.pycompat")


def _modules(names, *attributes):
    """The modules of ``names`` that import and have every one of ``attributes``."""
    found = []
    for name in names:
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        if all(hasattr(module, a) for a in attributes):
            found.append(module)
    return found


class _LazyDask:
    """xarray's record of dask, made only when :mod:`dask.array` is imported or asked for."""

    def __init__(self, pycompat) -> None:
        self._pycompat = pycompat
        self._real = None

    def _load(self):
        if self._real is None:
            self._real = self._pycompat.DuckArrayModule("dask")
        return self._real

    @property
    def type(self) -> tuple:
        if self._real is None and "dask.array" not in sys.modules:
            return ()  # no object is a dask array before dask.array is imported
        return self._load().type

    def __getattr__(self, name: str):  # module, version, available: xarray's own
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._load(), name)


def _collection_test(dask_test):
    """xarray's ``is_dask_collection`` (``dask_test``), answering no without importing
    dask for an object that has no ``__dask_graph__`` (as dask's own test does)."""
    if getattr(dask_test, "_hertzode_lazy", False):
        return dask_test

    def is_dask_collection(x) -> bool:
        if not hasattr(x, "__dask_graph__"):
            return False
        return dask_test(x)

    is_dask_collection._hertzode_lazy = True
    is_dask_collection.__doc__ = dask_test.__doc__
    return is_dask_collection


def install() -> bool:
    """Give xarray its dask checks without importing dask (module docstring).

    Returns
    -------
    bool
        True if the stand-in is in xarray's record of dask (put there now or before),
        False if xarray already holds its own record or keeps it where this module does
        not look.  The collection test is replaced wherever it is found, either way.
    """
    for module in _modules(_TEST_HOMES, "is_dask_collection", "is_duck_dask_array"):
        module.is_dask_collection = _collection_test(module.is_dask_collection)
    homes = _modules(_RECORD_HOMES, "_cached_duck_array_modules", "DuckArrayModule")
    if not homes:
        return False
    pycompat = homes[0]
    record = pycompat._cached_duck_array_modules
    if "dask" not in record:
        if "dask.array" in sys.modules:
            return False  # dask.array is loaded: nothing to save, xarray's own record
        record["dask"] = _LazyDask(pycompat)
    return isinstance(record["dask"], _LazyDask)
