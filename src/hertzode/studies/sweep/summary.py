"""The summary of a sweep: one point's collision scalars, and ``summary.nc`` of them all.

:func:`point_scalars` reads what the summary keeps of one result; :func:`read_done` the
same from a finished point's archive; :func:`build_summary` lays every point's outcome
out on the sweep's axes, with its status (:data:`OK`, :data:`FAILED`, :data:`MISSING`).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ... import __version__
from ...io.archive import global_attributes, open_archive, write_netcdf
from ..analysis import collision_forces, final_velocities, wall_leave_time
from .spec import Axis, Point, SweepError, SweepSpec, base_case_json, format_value

#: Status flags of the summary's ``status`` variable.
OK, FAILED, MISSING = 0, 1, 2
STATUS_MEANINGS = "ok failed missing"

_SCALARS = {
    "F_A": ("N", "first maximum of the wall force (F_A)"),
    "t_A": ("s", "time of F_A"),
    "F_B": ("N", "largest later wall-force maximum of a chain with an impurity (F_B)"),
    "t_B": ("s", "time of F_B"),
    "wall_leave_time": ("s", "time grain 1 leaves the wall (last opening of contact 0)"),
    "energy_error": ("1", "largest relative deviation of the total energy"),
    "run_time": ("s", "wall-clock time of the solver (solve_seconds)"),
    "end_time": ("s", "end of the run"),
}


def point_scalars(ds: xr.Dataset) -> dict[str, Any]:
    """The collision scalars of one result, as the summary stores them.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result (in memory or opened lazily from an archive).

    Returns
    -------
    dict
        ``F_A``, ``t_A``, ``F_B``, ``t_B`` (:func:`~hertzode.studies.analysis.collision_forces`),
        ``wall_leave_time``, ``energy_error``, ``run_time``, ``end_time``,
        ``n_grains`` and ``final_velocity`` (list, m/s away from the wall).
    """
    out: dict[str, Any] = dict(collision_forces(ds))
    out["wall_leave_time"] = wall_leave_time(ds)
    out["energy_error"] = float(ds.attrs["energy_error"])
    out["run_time"] = float(ds.attrs.get("solve_seconds", math.nan))
    out["end_time"] = float(ds.attrs["end_time"])
    out["n_grains"] = int(ds.attrs["n_grains"])
    out["final_velocity"] = final_velocities(ds).tolist()
    return out


def read_done(path: Path, case_json: str) -> dict[str, Any] | None:
    """The summary's entry of a finished point from its archive (status :data:`OK`), or
    None if the point must run (again): no file, an unreadable or partial one
    (``complete = 0``), or one of another case than ``case_json``."""
    if not path.is_file():
        return None
    try:
        with open_archive(path, load=False) as ds:
            if int(ds.attrs.get("complete", 0)) != 1 or ds.attrs.get("case_json") != case_json:
                return None
            out = point_scalars(ds)
    except (OSError, ValueError, KeyError, RuntimeError):
        return None
    out.update(status=OK, message="")
    return out


#: Units (UDUNITS) of the numeric case keys a sweep may vary, by their last name.
_KEY_UNITS = {
    "count": "1",
    "diameter": "m",
    "density": "kg m-3",
    "youngs_modulus": "Pa",
    "poisson_ratio": "1",
    "position": "1",
    "mass_ratio": "1",
    "mass": "kg",
    "stiffness": "N m-1.5",
    "velocity": "m s-1",
    "gap": "m",
    "wall_gap": "m",
    "overlap": "m",
    "wall_overlap": "m",
    "gravity": "m s-2",
    "end": "s",
    "rtol": "1",
    "atol_overlap": "m",
    "atol_velocity": "m s-1",
    "max_events": "1",
    "max_order": "1",
    "samples": "1",
    "interval": "s",
}


def _coord_attrs(axis: Axis, values: np.ndarray) -> dict[str, str]:
    """CF attributes of a swept key's coordinate (numbers get their units)."""
    attrs = {"long_name": f"swept case key {axis.key}"}
    units = _KEY_UNITS.get(str(axis.path[-1]))
    if units is not None and values.dtype.kind in "iuf":
        attrs["units"] = units
    return attrs


def sweep_digest(spec: SweepSpec) -> str:
    """SHA-256 of what a sweep computes: its mode, its axes and their values, its base.

    Recorded in the summary (``sweep_sha256``); another sweep into the same folder is
    refused unless it is this one.
    """
    text = json.dumps(
        {
            "mode": spec.mode,
            "axes": [[a.key, [format_value(v) for v in a.values]] for a in spec.axes],
            "base": base_case_json(spec),
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def check_same_sweep(spec: SweepSpec, summary_path: Path) -> None:
    """Raise SweepError if ``summary_path`` holds the summary of another sweep."""
    if not summary_path.exists():
        return
    try:
        with open_archive(summary_path, result=False, load=False) as old:
            recorded = old.attrs.get("sweep_sha256")
            title = old.attrs.get("title", "")
            # summaries written before the digest was recorded: the same sweep file
            # text and base case
            # (the texts as written: a later version may resolve the same base case
            # into another case_json)
            same_text = recorded is None and (
                old.attrs.get("sweep_toml") == spec.text
                and old.attrs.get("base_toml") == spec.base_text
            )
    except (OSError, ValueError):
        recorded, title, same_text = None, "", False
    if same_text or recorded == sweep_digest(spec):
        return
    what = f"another sweep ({title!r})" if recorded else "a file that is not this sweep's summary"
    raise SweepError(
        f"--output {summary_path.parent} holds {what} in {summary_path.name}; "
        "choose another folder, or pass --overwrite to replace that summary"
    )


def _coord(axis: Axis) -> np.ndarray:
    vals = axis.values
    if any(isinstance(v, list) for v in vals):
        return np.array([format_value(v) for v in vals], dtype=object)
    if all(isinstance(v, str) for v in vals):
        return np.array(vals, dtype=object)
    return np.asarray(vals)


def build_summary(spec: SweepSpec, points: list[Point], results: dict[str, dict]) -> xr.Dataset:
    """The summary of a sweep: every point's scalars and status on the sweep's axes.

    Parameters
    ----------
    spec : SweepSpec
    points : list of Point
        ``spec.points()``.
    results : dict
        Outcome by :attr:`Point.digest`: :func:`point_scalars` with ``status`` and
        ``message``; a point without one is :data:`MISSING`.
    """
    shape = spec.shape
    if spec.mode == "zip":
        dims: tuple[str, ...] = ("point",)
        coords: dict[str, Any] = {"point": np.arange(shape[0])}
        for a in spec.axes:
            c = _coord(a)
            coords[a.key] = ("point", c, _coord_attrs(a, c))
    else:
        dims = tuple(a.key for a in spec.axes)
        coords = {}
        for a in spec.axes:
            c = _coord(a)
            coords[a.key] = (a.key, c, _coord_attrs(a, c))
    scal = {k: np.full(shape, np.nan) for k in _SCALARS}
    status = np.full(shape, MISSING, dtype=np.int8)
    message = np.full(shape, "", dtype=object)
    files = np.full(shape, "", dtype=object)
    hashes = np.full(shape, "", dtype=object)
    n_grains = np.zeros(shape, dtype=np.int32)
    sizes = {len(p.case.chain) for p in points if p.case is not None}
    fixed_n = sizes.pop() if len(sizes) == 1 else None
    final_v = np.full((*shape, fixed_n), np.nan) if fixed_n else None
    for p in points:
        i = p.index
        if p.case is None:
            status[i], message[i] = FAILED, f"invalid case: {p.error}"
            continue
        n_grains[i] = len(p.case.chain)
        hashes[i] = p.digest
        r = results.get(p.digest)
        if r is None:
            message[i] = "not run (the sweep was interrupted)"
            continue
        status[i], message[i] = r["status"], r["message"]
        if r["status"] != OK:
            continue
        files[i] = f"points/{p.filename}"
        for k in _SCALARS:
            scal[k][i] = r[k]
        if final_v is not None:
            final_v[i] = r["final_velocity"]
    data_vars: dict[str, Any] = {
        k: (dims, v, {"units": _SCALARS[k][0], "long_name": _SCALARS[k][1]})
        for k, v in scal.items()
    }
    if final_v is not None:
        data_vars["final_velocity"] = (
            (*dims, "grain"),
            final_v,
            {"units": "m s-1", "long_name": "final grain velocity, positive away from the wall"},
        )
        coords["grain"] = (
            "grain",
            np.arange(1, fixed_n + 1),
            {"long_name": "grain, 1 = at the wall"},
        )
    data_vars["n_grains"] = (
        dims,
        n_grains,
        {
            "units": "1",
            "long_name": "number of grains",
            "comment": "0 where the point's case is invalid",
        },
    )
    data_vars["status"] = (
        dims,
        status,
        {
            "long_name": "outcome of the point",
            "flag_values": np.array([OK, FAILED, MISSING], dtype=np.int8),
            "flag_meanings": STATUS_MEANINGS,
        },
    )
    data_vars["message"] = (dims, message, {"long_name": "why the point failed"})
    data_vars["file"] = (dims, files, {"long_name": "the point's archive, relative to the summary"})
    data_vars["input_sha256"] = (
        dims,
        hashes,
        {"long_name": "SHA-256 of the point's resolved case (case_json)"},
    )
    ds = xr.Dataset(data_vars, coords=coords)
    counts = {
        name: int((status == flag).sum()) for flag, name in enumerate(STATUS_MEANINGS.split())
    }
    attrs = {
        "title": spec.title,
        "method": "sweep",
        "sweep_mode": spec.mode,
        "sweep_axes": json.dumps([a.key for a in spec.axes]),
        "sweep_toml": spec.text,
        "base_case": spec.base_path,
        "base_toml": spec.base_text,
        "base_case_json": base_case_json(spec),
        "sweep_sha256": sweep_digest(spec),
        "hertzode_version": __version__,
        "n_points": int(status.size),
        "n_ok": counts["ok"],
        "n_failed": counts["failed"],
        "n_missing": counts["missing"],
        "complete": int(counts["missing"] == 0),
    }
    ds.attrs = global_attributes(attrs)
    ds.attrs.pop("input_sha256", None)
    ds.attrs["summary"] = "Parameter sweep of a Hertzian granular chain colliding with a wall"
    return ds


def write_summary(ds: xr.Dataset, path: Path) -> None:
    """Write (or replace) ``summary.nc`` atomically."""
    write_netcdf(ds, path, overwrite=True)
