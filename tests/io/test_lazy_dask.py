"""hertzode's Datasets are built without importing dask, and dask arrays and
collections are still dask's to xarray (hertzode.io.lazy_dask)."""

import json
import subprocess
import sys

import pytest

pytest.importorskip("dask")


def _run(code: str) -> dict:
    """Run ``code`` in a fresh interpreter (sys.modules starts empty); its last line
    printed is JSON."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    return json.loads(out.strip().splitlines()[-1])


def test_a_dataset_is_built_without_dask_array_and_dask_arrays_still_count():
    got = _run(
        """
import json, sys
import numpy as np
import xarray as xr
import hertzode.io.dataset  # installs the stand-in
ds = xr.Dataset({"a": ("x", np.arange(3.0))}, coords={"x": [0.0, 1.0, 2.0]})
before = "dask.array" in sys.modules or "dask" in sys.modules
import dask
import dask.array as da
from hertzode.io import lazy_dask
arr = xr.DataArray(da.zeros(4, chunks=2), dims="x")
try:
    from xarray.namedarray.pycompat import array_type, mod_version
    from xarray.namedarray.utils import is_duck_dask_array
except ImportError:
    from xarray.core.pycompat import array_type, is_duck_dask_array, mod_version
print(json.dumps({"before": before, "installed": lazy_dask.install(),
                  "duck": [is_duck_dask_array(da.zeros(3)), is_duck_dask_array(np.zeros(3)),
                           is_duck_dask_array(arr.data + 1)],
                  "chunks": list(arr.chunks[0]), "is_dask": isinstance(arr.data, da.Array),
                  "type_is_dask": array_type("dask") == (da.Array,),
                  "version": str(mod_version("dask")) == str(dask.__version__),
                  "sum": float(arr.sum().compute())}))
"""
    )
    if not got["installed"]:
        pytest.skip("this xarray keeps its record of dask where lazy_dask does not look")
    assert got["before"] is False  # no dask for a Dataset of numpy arrays
    assert got["duck"] == [True, False, True]
    # once dask.array is imported, xarray sees dask arrays as before
    assert got["chunks"] == [2, 2]
    assert got["is_dask"] and got["type_is_dask"] and got["version"]
    assert got["sum"] == 0.0


def test_not_installed_over_xarrays_own_record():
    got = _run(
        """
import json
import numpy as np
import xarray as xr
import dask.array as da
xr.Dataset({"a": ("x", np.arange(3.0))})  # xarray makes its own record of dask
from hertzode.io import lazy_dask
print(json.dumps({"installed": lazy_dask.install()}))
"""
    )
    assert got["installed"] is False


def test_the_collection_test_asks_dask_about_objects_with_a_dask_graph():
    from hertzode.io.lazy_dask import _collection_test

    asked = []

    def dask_test(x):
        asked.append(x)
        return x.__dask_graph__() is not None

    class Graph:
        def __dask_graph__(self):
            return {"k": 1}

    class NoGraph:
        def __dask_graph__(self):
            return None

    test = _collection_test(dask_test)
    assert test(object()) is False and asked == []  # answered without dask
    g, n = Graph(), NoGraph()
    assert test(g) is True and test(n) is False and asked == [g, n]
    assert _collection_test(test) is test  # installed twice: wrapped once
