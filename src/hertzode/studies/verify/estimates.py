"""Runs that estimate errors: Verlet's convergence to the reference, the reference's own
error from looser tolerances; and what the command line writes of them."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import xarray as xr

from ...api import solve_reference, solve_verlet
from ...integrate.verlet import DEFAULT_DT, check_dt
from ...io.archive import write_archive
from ...io.cases import case_to_json
from ...model.params import Case, OutputOptions
from ...model.system import build_system
from ..cf import write_table
from .compare import ERROR_METRICS, compare, max_or_nan, speed_scale
from .system import check_reference


def _fit_order(dts: np.ndarray, err: np.ndarray) -> float:
    """Least-squares slope of log(err) against log(dt); NaN with < 2 usable points."""
    ok = np.isfinite(err) & (err > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(dts[ok]), np.log(err[ok]), 1)[0])


def _check_dts(dts: Sequence[float]) -> np.ndarray:
    vals = []
    for i, dt in enumerate(dts):
        try:
            v = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"`dt` entry {i} must be a number, got {dt!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise ValueError(f"`dt` must be finite and > 0, got {dt!r}")
        vals.append(v)
    if len(vals) < 2:
        raise ValueError(f"`dts` must hold at least 2 steps, got {len(vals)}")
    if len(set(vals)) != len(vals):
        raise ValueError(f"`dts` must hold distinct steps, got {list(dts)}")
    return np.array(sorted(vals, reverse=True))


def convergence(
    case: Case,
    dts: Sequence[float],
    reference: xr.Dataset | None = None,
    *,
    scheme_order: float = 2.0,
) -> xr.Dataset:
    """Run Verlet at each step in ``dts`` and measure its convergence to the reference.

    Parameters
    ----------
    case : Case
        The problem.
    dts : sequence of float
        Verlet steps, s (>= 2 distinct, finite, > 0).
    reference : xarray.Dataset, optional
        A reference result of ``case``; solved with
        :func:`hertzode.api.solve_reference` if not given.
    scheme_order : float
        The order assumed by the Richardson extrapolation (Verlet: 2).

    Returns
    -------
    xarray.Dataset
        On a ``dt`` dimension (largest step first): every scalar error of
        :func:`compare` and ``final_velocity`` (dt, grain); the fitted log-log slopes
        ``observed_order_*`` (:data:`ERROR_METRICS`); ``richardson_final_velocity``
        (grain), the extrapolation of the two smallest steps, with its error
        ``richardson_final_velocity_error`` (/ v0), and ``richardson_error_estimate``,
        the Richardson estimate (/ v0) of the smallest step's error.

    Notes
    -----
    Verlet samples at the reference's sample times, so the wall force is compared
    without interpolation.
    """
    steps = _check_dts(dts)
    if reference is None:
        reference = solve_reference(case)
    else:
        check_reference(reference, case)
    vcase = case.replace(output=OutputOptions(times=tuple(float(t) for t in reference["time"])))
    reports = []
    finals = []
    for dt in steps:
        run = solve_verlet(vcase, float(dt))
        reports.append(compare(reference, run))
        finals.append(run["final_velocity"].values)
    out = xr.Dataset(coords={"dt": ("dt", steps, {"units": "s", "long_name": "Verlet step"})})
    for name in ERROR_METRICS:
        vals = np.array([float(r[name]) for r in reports])
        out[name] = xr.Variable(("dt",), vals, dict(reports[0][name].attrs))
    out["final_velocity"] = xr.Variable(
        ("dt", "grain"), np.array(finals), {"units": "m s-1", "long_name": "Verlet final velocity"}
    )
    out["reference_final_velocity"] = reference["final_velocity"]
    for name, order_name in ERROR_METRICS.items():
        out[order_name] = xr.Variable(
            (),
            _fit_order(steps, out[name].values),
            {"units": "1", "long_name": f"log-log slope of {name} against dt"},
        )
    v0 = speed_scale(reference)
    r = steps[-2] / steps[-1]
    fine, coarse = np.array(finals[-1]), np.array(finals[-2])
    corr = (fine - coarse) / (r**scheme_order - 1.0)
    rich = fine + corr
    out["richardson_final_velocity"] = xr.Variable(
        ("grain",), rich, {"units": "m s-1", "long_name": "Richardson-extrapolated final velocity"}
    )
    out["richardson_final_velocity_error"] = xr.Variable(
        (),
        max_or_nan(rich - reference["final_velocity"].values) / v0,
        {"units": "1", "long_name": "largest |Richardson final velocity error| / v0"},
    )
    out["richardson_error_estimate"] = xr.Variable(
        (),
        max_or_nan(corr) / v0,
        {"units": "1", "long_name": "Richardson estimate of the smallest step's error / v0"},
    )
    out.attrs.update(
        {
            "title": f"hertzode Verlet convergence: {case.title}",
            "reference_rtol": float(reference.attrs.get("rtol", float("nan"))),
            "richardson_order": float(scheme_order),
            "v0": v0,
            "other_dts": " ".join(repr(float(dt)) for dt in steps),
            "case_json": case_to_json(case),
            "case_toml": case.source_text,
        }
    )
    if "input_sha256" in reference.attrs:
        out.attrs["reference_input_sha256"] = str(reference.attrs["input_sha256"])
    return out


def error_estimate(case: Case, factors: Sequence[float] = (10.0,)) -> xr.Dataset:
    """The reference result of ``case`` with estimates of its errors.

    The reference is run at ``rtol`` and at ``rtol * f`` for each ``f`` in ``factors``.
    The error of the ``rtol`` run is estimated, conservatively, by its difference from the
    ``rtol * factors[0]`` run (that difference is the looser run's error to first order,
    about ``factors[0]`` times the error of the tighter run).

    Parameters
    ----------
    case : Case
    factors : sequence of float
        Tolerance factors (> 1); ``rtol * max(factors)`` must stay <= 1e-3.

    Returns
    -------
    xarray.Dataset
        The result of :func:`hertzode.api.solve_reference` with
        ``final_velocity_error`` (grain), ``wall_force_error`` (time) and
        ``event_time_error`` (event; NaN where the looser run has no matching event),
        linked by ``ancillary_variables``; with two or more factors also the attribute
        ``observed_tolerance_order`` (slope of the final-velocity difference against
        the tolerance).
    """
    fs = []
    for f in factors:
        v = float(f)
        if not math.isfinite(v) or v <= 1.0:
            raise ValueError(f"`factors` must be finite and > 1, got {f!r}")
        fs.append(v)
    if not fs:
        raise ValueError("`factors` must hold at least one factor")
    rtol = case.reference.rtol
    if rtol * max(fs) > 1e-3:
        raise ValueError(
            f"`rtol` * factor must be <= 1e-3 for the error estimate, got {rtol!r} * {max(fs)!r}"
        )
    ds = solve_reference(case)
    loose_case = case.replace(output=OutputOptions(times=tuple(float(t) for t in ds["time"])))
    loose = []
    for f in fs:
        c = loose_case.replace(reference=replace(case.reference, rtol=rtol * f))
        loose.append(solve_reference(c))
    first = loose[0]
    dv = np.abs(first["final_velocity"].values - ds["final_velocity"].values)
    dfw = np.abs(first["wall_force"].values - ds["wall_force"].values)
    ev_err = np.full(ds.sizes["event"], np.nan)
    keys = list(
        zip(ds["event_contact"].values.tolist(), ds["event_kind"].values.tolist(), strict=True)
    )
    seen: dict[tuple[int, int], int] = {}
    other: dict[tuple[int, int], list[float]] = {}
    for c, k, t in zip(
        first["event_contact"].values.tolist(),
        first["event_kind"].values.tolist(),
        first["event_time"].values.tolist(),
        strict=True,
    ):
        other.setdefault((c, k), []).append(t)
    for i, key in enumerate(keys):
        j = seen.get(key, 0)
        seen[key] = j + 1
        lst = other.get(key, [])
        if j < len(lst):
            ev_err[i] = abs(lst[j] - float(ds["event_time"].values[i]))
    out = ds.copy()
    what = f"difference from a run at rtol * {fs[0]:g} (a conservative estimate)"
    out["final_velocity_error"] = xr.Variable(
        ("grain",),
        dv,
        {"units": "m s-1", "long_name": f"estimated error of final_velocity: {what}"},
    )
    out["wall_force_error"] = xr.Variable(
        ("time",), dfw, {"units": "N", "long_name": f"estimated error of wall_force: {what}"}
    )
    out["event_time_error"] = xr.Variable(
        ("event",), ev_err, {"units": "s", "long_name": f"estimated error of event_time: {what}"}
    )
    out["final_velocity"].attrs["ancillary_variables"] = "final_velocity_error"
    out["wall_force"].attrs["ancillary_variables"] = "wall_force_error"
    out["event_time"].attrs["ancillary_variables"] = "event_time_error"
    out.attrs["error_estimate_rtols"] = np.array([rtol, *(rtol * f for f in fs)])
    out.attrs["largest_final_velocity_error_estimate"] = float(dv.max() / speed_scale(ds))
    if len(fs) >= 2:
        diffs = [
            max_or_nan(r["final_velocity"].values - ds["final_velocity"].values) for r in loose
        ]
        out.attrs["observed_tolerance_order"] = _fit_order(np.array(fs), np.array(diffs))
    return out


# ------------------------------------------------------------------ hertzode compare, run
class VerletStepError(ValueError):
    """A Verlet step that cannot integrate a case.

    Attributes
    ----------
    dt : float or None
        The step, s (None: :data:`hertzode.integrate.verlet.DEFAULT_DT`, not given).
    reason : str
        Why, as :func:`hertzode.integrate.verlet.check_dt` says it.
    """

    def __init__(self, dt: float | None, reason: str):
        self.dt, self.reason = dt, reason
        super().__init__(f"`dt` = {DEFAULT_DT if dt is None else dt!r}: {reason}")


def check_verlet_steps(case: Case, dts: Sequence[float | None]) -> None:
    """Check every Verlet step against ``case``'s contact time scales, before any solve.

    Parameters
    ----------
    case : Case
    dts : sequence of float or None
        Steps, s; None stands for the default step
        (:data:`hertzode.integrate.verlet.DEFAULT_DT`).

    Raises
    ------
    VerletStepError
        For the first step :func:`hertzode.integrate.verlet.check_dt` refuses.
    """
    system = build_system(case)
    for dt in dts:
        try:
            check_dt(DEFAULT_DT if dt is None else dt, system)
        except ValueError as err:
            raise VerletStepError(dt, str(err)) from err


def compare_case(
    case: Case,
    *,
    dts: Sequence[float] | None = None,
    against: xr.Dataset | None = None,
    reference: xr.Dataset | None = None,
) -> xr.Dataset:
    """The report of ``hertzode compare``: a result, or Verlet, against ``case``'s reference.

    Parameters
    ----------
    case : Case
    dts : sequence of float, optional
        Verlet steps, s: the report of :func:`convergence`.
    against : xarray.Dataset, optional
        A result of ``case`` to measure: the report of :func:`compare`.  Give ``dts`` or
        ``against``.
    reference : xarray.Dataset, optional
        The reference result of ``case`` (checked with :func:`check_reference`); solved
        if not given.

    Raises
    ------
    ValueError
        Neither or both of ``dts`` and ``against``; a reference not of ``case``; results
        not of one system.
    """
    if (dts is None) == (against is None):
        raise ValueError("give `dts` (a convergence study) or `against` (a result), one of two")
    if against is None:
        return convergence(case, dts, reference=reference)
    if reference is None:
        reference = solve_reference(case)
    else:
        check_reference(reference, case)  # (convergence checks its own)
    return compare(reference, against)


def write_report(report: xr.Dataset, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write a :func:`compare` or :func:`convergence` report as netCDF, atomically, with
    the provenance attributes of an archive (method ``compare``)."""
    return write_table(report, path, {"method": "compare"}, overwrite=overwrite)


def error_estimate_to_archive(
    case: Case,
    path: str | Path,
    factors: Sequence[float] = (10.0,),
    *,
    overwrite: bool = False,
    attrs: Mapping[str, str] | None = None,
) -> xr.Dataset:
    """:func:`error_estimate` of ``case``, written to the archive ``path``.

    Parameters
    ----------
    case, factors
        As :func:`error_estimate`.
    path : str or Path
        The archive to write (atomically, once every run is done).
    overwrite : bool
        Replace an existing file.
    attrs : mapping, optional
        Extra global attributes (a re-run's provenance: ``derived_from`` ...).

    Returns
    -------
    xarray.Dataset
        The result with its error estimates, as written.
    """
    ds = error_estimate(case, factors)
    ds.attrs.update(attrs or {})
    write_archive(ds, path, overwrite=overwrite)
    return ds
