"""How far one trajectory is from another: errors, observed order, tolerance sweeps.

* :func:`compare` measures a result (a Verlet run, another code's output in the hertzode
  layout) against a reference result.
* :func:`convergence` runs the reference once and Verlet at several steps, and fits the
  observed order of convergence of every error.
* :func:`error_estimate` runs the reference at looser tolerances as well and attaches
  per-quantity error estimates to the result (CF ``ancillary_variables``).

All functions are pure: they take and return :class:`xarray.Dataset` objects.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import xarray as xr
from scipy.interpolate import CubicHermiteSpline

from ..api import solve_reference, solve_verlet
from ..integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from ..io.cases import case_to_json
from ..io.dataset import check_layout
from ..model.params import Case, OutputOptions
from ..model.system import build_system, contact_forces

__all__ = [
    "ERROR_METRICS",
    "check_reference",
    "check_same_system",
    "compare",
    "convergence",
    "error_estimate",
    "wall_force_at",
]

#: The scalar errors of a :func:`compare` report, and the names of their fitted orders.
ERROR_METRICS = {
    "largest_final_velocity_error": "observed_order_final_velocity",
    "largest_wall_force_error_relative": "observed_order_wall_force",
    "largest_wall_maximum_time_error": "observed_order_wall_maximum_time",
    "largest_wall_maximum_force_error": "observed_order_wall_maximum_force",
    "largest_contact_event_time_error": "observed_order_contact_event_time",
}


#: The variables that define the system a result was computed for, with their units.
_SYSTEM_VARIABLES = {
    "mass": "kg",
    "radius": "m",
    "stiffness": "N m-1.5",
    "initial_velocity": "m s-1",
    "initial_overlap": "m",
}

#: Relative agreement two results' system arrays need to count as the same system: far
#: below any physical difference, far above the round-off of a text round trip (LAMMPS
#: decks carry 17 significant digits).
SAME_SYSTEM_RTOL = 1e-9


def _system_arrays(ds: xr.Dataset) -> dict[str, np.ndarray]:
    """The system arrays ``ds`` carries (older archives lack the initial state)."""
    out = {
        name: np.asarray(ds[name].values, dtype=np.float64)
        for name in _SYSTEM_VARIABLES
        if name in ds
    }
    out["gravity"] = np.array([float(ds.attrs.get("gravity", 0.0))])
    return out


def _system_arrays_of_case(case: Case) -> dict[str, np.ndarray]:
    s = build_system(case)
    return {
        "mass": s.mass,
        "radius": s.radius,
        "stiffness": s.stiffness,
        "initial_velocity": s.velocity0,
        "initial_overlap": s.overlap0,
        "gravity": np.array([s.gravity]),
    }


def _item(name: str, i: int) -> str:
    if name == "gravity":
        return "gravity"
    if name in ("stiffness", "initial_overlap"):
        return f"{name} of contact {i}" + (" (the wall)" if i == 0 else "")
    return f"{name} of grain {i + 1}"


def _system_differences(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray]) -> list[str]:
    """What differs between two systems' arrays (names present in both only)."""
    diffs = []
    for name in ours.keys() & theirs.keys():
        a, b = ours[name], theirs[name]
        if a.shape != b.shape:
            diffs.append(f"{name} has {b.size} entries, not {a.size}")
            continue
        scale = max(float(np.abs(a).max(initial=0.0)), float(np.abs(b).max(initial=0.0)))
        bad = np.flatnonzero(np.abs(a - b) > SAME_SYSTEM_RTOL * scale)
        units = _SYSTEM_VARIABLES.get(name, "m s-2")
        diffs.extend(
            f"{_item(name, int(i))} is {float(b[i])!r} {units}, not {float(a[i])!r}" for i in bad
        )
    return sorted(diffs)


def _raise_if_different(diffs: list[str], what: str) -> None:
    if diffs:
        more = f" (and {len(diffs) - 3} more differences)" if len(diffs) > 3 else ""
        raise ValueError(f"{what}: " + "; ".join(diffs[:3]) + more)


def check_same_system(reference_ds: xr.Dataset, other_ds: xr.Dataset) -> None:
    """Raise ValueError unless two results were computed for the same system.

    Compares the grain masses, radii, contact stiffnesses, initial velocities and
    overlaps (each to :data:`SAME_SYSTEM_RTOL` of its largest entry) and gravity.
    Arrays that a result does not carry (archives written before they were recorded)
    are not compared.

    Raises
    ------
    ValueError
        Naming the first differences, e.g. "mass of grain 3 is 0.0052 kg, not 0.00052".
    """
    n_ref = reference_ds.sizes["grain"]
    n_oth = other_ds.sizes["grain"]
    if n_ref != n_oth:
        raise ValueError(
            f"`other_ds` has {n_oth} grains but `reference_ds` has {n_ref}: not the same chain"
        )
    ours, theirs = _system_arrays(reference_ds), _system_arrays(other_ds)
    _raise_if_different(
        _system_differences(ours, theirs),
        "`other_ds` is not the same system as `reference_ds` (other, not reference)",
    )


def check_reference(reference_ds: xr.Dataset, case: Case | None = None) -> None:
    """Raise ValueError unless ``reference_ds`` can serve as the reference of ``case``.

    It must be a complete run of hertzode's reference integrator (``method =
    "reference"``, ``complete = 1``) and, if ``case`` is given, of ``case``'s system
    (:func:`check_same_system`).
    """
    check_layout(reference_ds, "the reference")
    method = reference_ds.attrs.get("method", "unknown")
    if method != "reference":
        raise ValueError(
            f"the reference must be a run of hertzode's reference integrator "
            f"(method 'reference'), got method {method!r}"
        )
    if int(reference_ds.attrs.get("complete", 1)) != 1:
        raise ValueError(
            "the reference is a partial run (complete = 0, interrupted at t = "
            f"{float(reference_ds.attrs.get('end_time', float('nan'))):.6g} s); "
            "it cannot measure a whole run"
        )
    if case is not None:
        _raise_if_different(
            _system_differences(_system_arrays_of_case(case), _system_arrays(reference_ds)),
            "the reference was computed for another system than the case (reference, not case)",
        )


def _speed_scale(ds: xr.Dataset) -> float:
    """v0, m/s: the largest initial speed (length_scale / time_scale of the result)."""
    if "length_scale" in ds.attrs and "time_scale" in ds.attrs:
        return float(ds.attrs["length_scale"]) / float(ds.attrs["time_scale"])
    return float(np.abs(ds["velocity"].values[0]).max())


def _wall_maxima(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    sel = (ds["event_kind"].values == FORCE_MAXIMUM) & (ds["event_contact"].values == 0)
    return ds["event_time"].values[sel], ds["event_force"].values[sel]


def _contact_events(ds: xr.Dataset) -> dict[tuple[int, int], np.ndarray]:
    """Open and close times by (contact, kind), in time order."""
    out: dict[tuple[int, int], np.ndarray] = {}
    kinds = ds["event_kind"].values
    contacts = ds["event_contact"].values
    times = ds["event_time"].values
    for kind in (CLOSE, OPEN):
        for c in np.unique(contacts[kinds == kind]):
            sel = (kinds == kind) & (contacts == c)
            out[(int(c), kind)] = np.sort(times[sel])
    return out


def _max_or_nan(x: np.ndarray) -> float:
    x = np.abs(np.asarray(x, dtype=np.float64))
    return float(x.max()) if x.size else float("nan")


#: largest difference (/ peak) between a run's recorded wall force and k0 max(z0, 0)^1.5 of
#: its recorded wall overlap at its own samples for :func:`compare` to rebuild the force
#: between samples from the overlap (LAMMPS imports differ by ~5e-16, hertzode's by 0)
WALL_FORCE_CONSISTENCY = 1e-9


def wall_force_at(ds: xr.Dataset, t: np.ndarray) -> np.ndarray:
    """The wall force of a sampled run at times ``t`` inside its samples, N.

    The wall overlap z0 is interpolated as a cubic Hermite between samples, from its
    values and its rate dz0/dt = -v1 (grain 1's velocity, positive away from the wall:
    both are sampled), and the force is the contact law k0 max(z0, 0)^(3/2) there.
    Where the contact stays loaded its error is O(h^4) in the sample spacing h, against
    O(h^2) for the sampled force interpolated linearly; next to an opening or closing,
    where the overlap's derivatives grow without bound, it converges more slowly.

    Parameters
    ----------
    ds : xarray.Dataset
        A result (:mod:`hertzode.io.dataset` layout) with ``overlap``, ``velocity`` and
        ``stiffness``, sampled at two or more increasing times (a sample repeated at the
        same time counts once).
    t : ndarray, shape (m,)
        Times within ``ds``'s first and last sample, s.

    Returns
    -------
    ndarray, shape (m,)

    Raises
    ------
    ValueError
        If ``ds`` lacks a variable, has fewer than two sample times or decreasing ones,
        or a time of ``t`` lies outside its samples.
    """
    for name in ("overlap", "velocity", "stiffness"):
        if name not in ds.variables:
            raise ValueError(f"`{name}` is needed to interpolate the wall force; the run has none")
    times = np.asarray(ds["time"].values, dtype=np.float64)
    step = np.diff(times)
    if times.size < 2 or (step < 0).any():
        raise ValueError(
            f"`time` must hold two or more increasing sample times, got {times.size} "
            + ("(decreasing)" if times.size >= 2 else "")
        )
    keep = np.concatenate([[True], step > 0])  # a repeated time is one knot
    t = np.asarray(t, dtype=np.float64)
    if t.size and (t.min() < times[0] or t.max() > times[-1]):
        raise ValueError(
            f"times must lie within the samples [{float(times[0])!r}, {float(times[-1])!r}] "
            f"s, got [{float(t.min())!r}, {float(t.max())!r}]"
        )
    z0 = ds["overlap"].values[keep, 0]
    z = CubicHermiteSpline(times[keep], z0, -ds["velocity"].values[keep, 0])(t)
    k0 = np.ascontiguousarray(ds["stiffness"].values[:1], dtype=np.float64)
    return contact_forces(k0, np.ascontiguousarray(z.reshape(-1, 1))).ravel()


def _other_wall_force(other_ds: xr.Dataset, grid: np.ndarray) -> tuple[np.ndarray, str]:
    """The other run's wall force on ``grid`` and how it was obtained.

    From its overlap (:func:`wall_force_at`) if its recorded wall force follows from its
    recorded overlap at its own samples (within :data:`WALL_FORCE_CONSISTENCY` of the
    peak); otherwise, and when the overlap cannot be interpolated, the recorded force is
    interpolated linearly, so that what is measured is always the recorded force.
    """
    recorded = other_ds["wall_force"].values
    t_oth = other_ds["time"].values
    peak = float(np.max(np.abs(recorded))) if recorded.size else 0.0
    try:
        # one interpolant for both: at the run's own samples (the check) and on grid
        both = wall_force_at(other_ds, np.concatenate([t_oth, grid]))
    except ValueError as err:
        why = f"linear in the recorded wall force ({err})"
    else:
        rebuilt, on_grid = both[: t_oth.size], both[t_oth.size :]
        off = float(np.max(np.abs(rebuilt - recorded))) / peak if peak > 0 else 0.0
        if off <= WALL_FORCE_CONSISTENCY:
            return on_grid, (
                "cubic Hermite of the other run's wall overlap from its samples of z0 and "
                "dz0/dt = -v1, then k0 max(z0, 0)^(3/2)"
            )
        why = (
            "linear in the recorded wall force (it differs from k0 max(z0, 0)^(3/2) of the "
            f"recorded overlap by {off:.3g} of its peak)"
        )
    return np.interp(grid, t_oth, recorded), why


def compare(reference_ds: xr.Dataset, other_ds: xr.Dataset) -> xr.Dataset:
    """Errors of ``other_ds`` against ``reference_ds`` (both in the hertzode layout).

    Parameters
    ----------
    reference_ds : xarray.Dataset
        The reference result.
    other_ds : xarray.Dataset
        The result to measure (same chain, same initial state).

    Returns
    -------
    xarray.Dataset
        Per-item errors (other - reference):

        * ``final_velocity_error`` (grain), m/s;
        * ``wall_force_error`` (time), N, on the reference's sample times inside both runs
          (if the other run's times differ, its wall force there comes from
          :func:`wall_force_at`, a cubic Hermite interpolant of its own wall overlap,
          when its recorded force follows from its recorded overlap, else from its
          recorded force interpolated linearly; attribute
          ``wall_force_interpolation``);
        * ``wall_maximum_time_error``, ``wall_maximum_force_error`` (wall_maximum), s and
          N: the wall-force maxima matched by order;
        * ``contact_event_time_error`` (contact_event), s, with ``contact_event_contact``,
          ``contact_event_kind``, ``contact_event_order``: opening and closing times
          matched by contact and order;

        and the scalar summaries of :data:`ERROR_METRICS` (0-d variables, dimensionless):
        largest final-velocity error / v0, largest wall-force error / peak reference wall
        force (also ``largest_wall_force_error``, N), largest maximum-time error / time
        scale T, largest maximum-force error / peak wall force, largest contact-event time
        error / T.  Counts of unmatched items are attributes.

    Raises
    ------
    ValueError
        If a dataset lacks the hertzode layout or the two results are not of the same
        system (:func:`check_same_system`).
    """
    check_layout(reference_ds, "reference_ds")
    check_layout(other_ds, "other_ds")
    check_same_system(reference_ds, other_ds)
    v0 = _speed_scale(reference_ds)
    t_scale = float(reference_ds.attrs.get("time_scale", 1.0))

    dv = other_ds["final_velocity"].values - reference_ds["final_velocity"].values

    # wall force on a common grid
    t_ref = reference_ds["time"].values
    t_oth = other_ds["time"].values
    f_ref_all = reference_ds["wall_force"].values
    peak = float(np.max(f_ref_all)) if f_ref_all.size else float("nan")
    if t_oth.size == t_ref.size and np.array_equal(t_oth, t_ref):
        grid = t_ref
        f_oth = other_ds["wall_force"].values
        f_ref = f_ref_all
        interpolated = 0
        how = "none (the same sample times)"
    else:
        lo = max(t_ref[0], t_oth[0]) if t_ref.size and t_oth.size else 0.0
        hi = min(t_ref[-1], t_oth[-1]) if t_ref.size and t_oth.size else -1.0
        inside = (t_ref >= lo) & (t_ref <= hi)
        grid = t_ref[inside]
        f_ref = f_ref_all[inside]
        f_oth, how = _other_wall_force(other_ds, grid) if grid.size else (grid, "none")
        interpolated = 1
    df = f_oth - f_ref

    # wall-force maxima, matched by order
    tr, fr = _wall_maxima(reference_ds)
    to, fo = _wall_maxima(other_ds)
    m = min(tr.size, to.size)
    dtm = to[:m] - tr[:m]
    dfm = fo[:m] - fr[:m]

    # contact openings and closings, matched by contact and order
    er = _contact_events(reference_ds)
    eo = _contact_events(other_ds)
    rows_c, rows_k, rows_o, rows_tr, rows_dt = [], [], [], [], []
    unmatched = 0
    for key in sorted(set(er) | set(eo)):
        a = er.get(key, np.empty(0))
        b = eo.get(key, np.empty(0))
        k = min(a.size, b.size)
        unmatched += abs(a.size - b.size)
        for i in range(k):
            rows_c.append(key[0])
            rows_k.append(key[1])
            rows_o.append(i)
            rows_tr.append(a[i])
            rows_dt.append(b[i] - a[i])

    def var(dim: str, values, units: str, long_name: str = "", **attrs) -> xr.Variable:
        named = {"long_name": long_name} if long_name else {}
        return xr.Variable((dim,), values, {"units": units, **named, **attrs})

    def scalar(value: float, units: str, long_name: str) -> xr.Variable:
        return xr.Variable((), float(value), {"units": units, "long_name": long_name})

    report = xr.Dataset(
        {
            "final_velocity_error": var("grain", dv, "m s-1", "final velocity, other - reference"),
            "wall_force_error": var("time", df, "N", "wall force, other - reference"),
            "wall_maximum_reference_time": var(
                "wall_maximum", tr[:m], "s", "reference maximum time"
            ),
            "wall_maximum_reference_force": var(
                "wall_maximum", fr[:m], "N", "reference maximum force"
            ),
            "wall_maximum_time_error": var(
                "wall_maximum", dtm, "s", "time of wall-force maximum, other - reference"
            ),
            "wall_maximum_force_error": var(
                "wall_maximum", dfm, "N", "size of wall-force maximum, other - reference"
            ),
            "contact_event_contact": var("contact_event", np.array(rows_c, dtype=np.int32), "1"),
            "contact_event_kind": var(
                "contact_event",
                np.array(rows_k, dtype=np.int8),
                "1",
                flag_values=np.array([CLOSE, OPEN], dtype=np.int8),
                flag_meanings="close open",
            ),
            "contact_event_order": var(
                "contact_event",
                np.array(rows_o, dtype=np.int32),
                "1",
                "0 = that contact's first event of that kind",
            ),
            "contact_event_reference_time": var(
                "contact_event", np.array(rows_tr, dtype=np.float64), "s"
            ),
            "contact_event_time_error": var(
                "contact_event",
                np.array(rows_dt, dtype=np.float64),
                "s",
                "event time, other - reference",
            ),
            "largest_final_velocity_error": scalar(
                _max_or_nan(dv) / v0, "1", "largest |final velocity error| / v0"
            ),
            "largest_wall_force_error": scalar(
                _max_or_nan(df), "N", "largest |wall force error| on the common grid"
            ),
            "largest_wall_force_error_relative": scalar(
                _max_or_nan(df) / peak, "1", "largest |wall force error| / peak wall force"
            ),
            "largest_wall_maximum_time_error": scalar(
                _max_or_nan(dtm) / t_scale, "1", "largest |wall-maximum time error| / T"
            ),
            "largest_wall_maximum_force_error": scalar(
                _max_or_nan(dfm) / peak, "1", "largest |wall-maximum size error| / peak"
            ),
            "largest_contact_event_time_error": scalar(
                _max_or_nan(np.array(rows_dt)) / t_scale,
                "1",
                "largest |opening or closing time error| / T",
            ),
        },
        coords={"time": ("time", grid, {"units": "s", "long_name": "common time grid"})},
    )
    report.attrs.update(
        {
            "title": "hertzode comparison",
            "reference_method": str(reference_ds.attrs.get("method", "unknown")),
            "other_method": str(other_ds.attrs.get("method", "unknown")),
            "v0": v0,
            "time_scale": t_scale,
            "peak_wall_force": peak,
            "wall_force_interpolated": interpolated,
            "wall_force_interpolation": how,
            "reference_wall_maxima": int(tr.size),
            "other_wall_maxima": int(to.size),
            "unmatched_contact_events": int(unmatched),
        }
    )
    if "dt" in other_ds.attrs:
        report.attrs["other_dt"] = float(other_ds.attrs["dt"])
    # provenance: what was compared (the case, and a hash of each side's inputs)
    for side, ds in (("reference", reference_ds), ("other", other_ds)):
        if "input_sha256" in ds.attrs:
            report.attrs[f"{side}_input_sha256"] = str(ds.attrs["input_sha256"])
    for key in ("case_json", "case_toml"):
        if key in reference_ds.attrs:
            report.attrs[key] = reference_ds.attrs[key]
    return report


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
    v0 = _speed_scale(reference)
    r = steps[-2] / steps[-1]
    fine, coarse = np.array(finals[-1]), np.array(finals[-2])
    corr = (fine - coarse) / (r**scheme_order - 1.0)
    rich = fine + corr
    out["richardson_final_velocity"] = xr.Variable(
        ("grain",), rich, {"units": "m s-1", "long_name": "Richardson-extrapolated final velocity"}
    )
    out["richardson_final_velocity_error"] = xr.Variable(
        (),
        _max_or_nan(rich - reference["final_velocity"].values) / v0,
        {"units": "1", "long_name": "largest |Richardson final velocity error| / v0"},
    )
    out["richardson_error_estimate"] = xr.Variable(
        (),
        _max_or_nan(corr) / v0,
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
    out.attrs["largest_final_velocity_error_estimate"] = float(dv.max() / _speed_scale(ds))
    if len(fs) >= 2:
        diffs = [
            _max_or_nan(r["final_velocity"].values - ds["final_velocity"].values) for r in loose
        ]
        out.attrs["observed_tolerance_order"] = _fit_order(np.array(fs), np.array(diffs))
    return out
