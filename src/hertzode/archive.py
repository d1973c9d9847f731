"""netCDF archives of results: the only module of hertzode that does file I/O on results.

Files are netCDF4/HDF5 with zlib compression, CF-1.11 and ACDD global attributes,
``units``/``long_name`` on every variable, and time as float64 seconds (``units = "s"``,
never "seconds since ...").  Writes are atomic: the file is written under a temporary
name in the target folder and renamed into place, so a failed write leaves nothing
under the final name.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import tempfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import xarray as xr

from . import __version__
from .trajectory import check_layout

__all__ = ["ArchiveError", "open_archive", "provenance", "write_archive"]

REFERENCES = (
    "L. Ma, D. Huang, W. Chen, T. Jiao, M. Sun, F. Hu, J. Su, 'Oscillating collision of the "
    "granular chain on static wall', Physics Letters A 381 (2017)"
)


class ArchiveError(OSError):
    """An archive that cannot be written or read."""


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("hertzode", "scikit-sundae", "numpy", "scipy", "numba", "xarray", "netCDF4"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:  # pragma: no cover
            out[dist] = "not installed"
    import sksundae

    out["sundials"] = str(getattr(sksundae, "SUNDIALS_VERSION", "unknown"))
    return out


def _now() -> _dt.datetime:
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        return _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC)
    return _dt.datetime.now(tz=_dt.UTC).replace(microsecond=0)


def provenance() -> dict[str, str]:
    """Global attributes naming the software, versions and platform."""
    v = _versions()
    attrs = {f"version_{k.replace('-', '_')}": val for k, val in v.items()}
    attrs["platform"] = platform.platform()
    return attrs


def write_archive(ds: xr.Dataset, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write a result Dataset to a netCDF4 file, atomically.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result (:mod:`hertzode.trajectory` layout).
    path : str or Path
        Target file.
    overwrite : bool
        Replace an existing file; without it an existing file is an error.

    Returns
    -------
    Path
        The written file.
    """
    path = Path(path)
    check_layout(ds)
    if path.exists() and not overwrite:
        raise ArchiveError(f"{path} exists; pass overwrite=True (--overwrite) to replace it")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ArchiveError(f"cannot write {path}: folder {folder} does not exist")
    out = ds.copy()
    created = _now().isoformat().replace("+00:00", "Z")
    out.attrs = {
        "Conventions": "CF-1.11, ACDD-1.3",
        "title": ds.attrs.get("title", "hertzode result"),
        "summary": "Hertzian granular chain colliding with a static wall",
        "source": f"hertzode {__version__}",
        "history": f"{created} created by hertzode {__version__} (method {ds.attrs.get('method')})",
        "references": REFERENCES,
        "date_created": created,
        **provenance(),
        **{k: v for k, v in ds.attrs.items() if k != "title"},
    }
    encoding = {}
    for name, var in out.variables.items():
        enc = {"zlib": True, "complevel": 4, "shuffle": True} if var.ndim else {}
        if var.dtype.kind == "f":
            enc["_FillValue"] = None
        if var.ndim and var.size:
            enc["chunksizes"] = tuple(
                min(s, 4096 if i == 0 else 1024) for i, s in enumerate(var.shape)
            )
        encoding[name] = enc
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    os.close(fd)
    try:
        out.to_netcdf(tmp, format="NETCDF4", engine="netcdf4", encoding=encoding)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def open_archive(path: str | Path) -> xr.Dataset:
    """Open a hertzode archive with float64 times (no datetime or timedelta decoding)."""
    path = Path(path)
    if not path.is_file():
        raise ArchiveError(f"no such archive: {path}")
    try:
        ds = xr.open_dataset(path, engine="netcdf4", decode_times=False, decode_timedelta=False)
        ds.load()
        ds.close()
    except (OSError, ValueError) as err:
        raise ArchiveError(f"{path} is not a readable netCDF file: {err}") from err
    check_layout(ds, what=str(path))
    return ds
