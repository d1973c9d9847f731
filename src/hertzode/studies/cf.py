"""The tables the studies write: their variables' CF attributes, their netCDF files."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import xarray as xr

from ..io.archive import global_attributes, write_netcdf


def describe(ds: xr.Dataset, meta: Mapping[str, tuple[str, str]]) -> None:
    """Give each variable of ``ds`` named in ``meta`` its ``units`` and ``long_name``.

    Parameters
    ----------
    ds : xarray.Dataset
        Changed in place.
    meta : mapping of str to (str, str)
        Variable name -> (UDUNITS units, long name).
    """
    for name, (units, long_name) in meta.items():
        ds[name].attrs.update(units=units, long_name=long_name)


def write_table(
    ds: xr.Dataset, path: str | Path, attrs: Mapping[str, object], *, overwrite: bool = False
) -> Path:
    """Write a table that is not a run (a report, a study's table) as netCDF4, atomically.

    Its global attributes are those of an archive (:func:`hertzode.io.archive.
    global_attributes`: provenance first) of ``ds``'s own attributes updated by
    ``attrs`` (e.g. ``{"method": "compare"}``).
    """
    out = ds.copy()
    out.attrs = global_attributes({**ds.attrs, **attrs})
    return write_netcdf(out, path, overwrite=overwrite)
