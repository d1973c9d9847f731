"""The errors of one result against a reference result (:func:`compare`)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ...integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from ...io.dataset import check_layout
from ...model.system import contact_forces
from .system import check_same_system

#: The scalar errors of a :func:`compare` report, and the names of their fitted orders.
ERROR_METRICS = {
    "largest_final_velocity_error": "observed_order_final_velocity",
    "largest_wall_force_error_relative": "observed_order_wall_force",
    "largest_wall_maximum_time_error": "observed_order_wall_maximum_time",
    "largest_wall_maximum_force_error": "observed_order_wall_maximum_force",
    "largest_contact_event_time_error": "observed_order_contact_event_time",
    "largest_contact_force_error_relative": "observed_order_contact_force",
}


def speed_scale(ds: xr.Dataset) -> float:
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


def max_or_nan(x: np.ndarray) -> float:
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
    return _hermite_forces(ds, t, 1, "the wall force")[:, 0]


def contact_forces_at(ds: xr.Dataset, t: np.ndarray) -> np.ndarray:
    """The force of every contact of a sampled run at times ``t`` inside its samples, N.

    :func:`wall_force_at` for each contact j: its overlap z_j interpolated as a cubic
    Hermite from its samples and its rate (dz_0/dt = -v_1 for the wall, dz_j/dt =
    v_j - v_(j+1) between grains j and j + 1, velocities positive away from the wall),
    then k_j max(z_j, 0)^(3/2).  A contact of stiffness 0 (the absent wall of a free
    chain, whose overlap is NaN) carries 0.

    Parameters
    ----------
    ds : xarray.Dataset
        As for :func:`wall_force_at`.
    t : ndarray, shape (m,)
        Times within ``ds``'s first and last sample, s.

    Returns
    -------
    ndarray, shape (m, N)
        Contact 0 (the wall) first.

    Raises
    ------
    ValueError
        As :func:`wall_force_at`.
    """
    return _hermite_forces(ds, t, None, "the contact forces")


def _hermite_forces(ds: xr.Dataset, t: np.ndarray, first: int | None, what: str) -> np.ndarray:
    """The contact law on cubic Hermite overlaps of the first ``first`` contacts (all if
    None) at ``t``, shape (m, contacts)."""
    for name in ("overlap", "velocity", "stiffness"):
        if name not in ds.variables:
            raise ValueError(f"`{name}` is needed to interpolate {what}; the run has none")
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
    # imported here, not at the top: scipy.interpolate takes about 0.35 s to import, and
    # every command of the command line imports this module
    from scipy.interpolate import CubicHermiteSpline

    n = ds["overlap"].shape[1] if first is None else first
    z = ds["overlap"].values[keep, :n]
    v = ds["velocity"].values[keep]
    rate = np.empty_like(z)
    rate[:, 0] = -v[:, 0]
    rate[:, 1:] = v[:, : n - 1] - v[:, 1:n]
    k = np.ascontiguousarray(ds["stiffness"].values[:n], dtype=np.float64)
    loaded = k != 0.0  # (a free chain's absent wall: NaN overlap, no force)
    z = np.where(loaded, z, 0.0)
    rate = np.where(loaded, rate, 0.0)
    zt = CubicHermiteSpline(times[keep], z, rate, axis=0)(t)
    return contact_forces(k, np.ascontiguousarray(zt.reshape(-1, n)))


def _other_forces(
    other_ds: xr.Dataset, grid: np.ndarray, wall_only: bool
) -> tuple[np.ndarray, str]:
    """The other run's wall force (``wall_only``: shape (m,)) or contact forces (shape
    (m, N)) on ``grid``, and how they were obtained.

    From its overlaps (:func:`wall_force_at`, :func:`contact_forces_at`) if its recorded
    forces follow from its recorded overlaps at its own samples (within
    :data:`WALL_FORCE_CONSISTENCY` of the peak); otherwise, and when the overlaps cannot
    be interpolated, the recorded forces are interpolated linearly, so that what is
    measured is always the recorded force.
    """
    what = "wall force" if wall_only else "contact forces"
    recorded = other_ds["wall_force" if wall_only else "force"].values
    t_oth = other_ds["time"].values
    peak = float(np.max(np.abs(recorded))) if recorded.size else 0.0
    rebuild = wall_force_at if wall_only else contact_forces_at
    try:
        # one interpolant for both: at the run's own samples (the check) and on grid
        both = rebuild(other_ds, np.concatenate([t_oth, grid]))
    except ValueError as err:
        why = f"linear in the recorded {what} ({err})"
    else:
        rebuilt, on_grid = both[: t_oth.size], both[t_oth.size :]
        off = float(np.max(np.abs(rebuilt - recorded))) / peak if peak > 0 else 0.0
        if off <= WALL_FORCE_CONSISTENCY:
            return on_grid, (
                "cubic Hermite of the other run's wall overlap from its samples of z0 and "
                "dz0/dt = -v1, then k0 max(z0, 0)^(3/2)"
                if wall_only
                else "cubic Hermite of the other run's overlaps from their samples and "
                "rates, then k max(z, 0)^(3/2)"
            )
        why = (
            f"linear in the recorded {what} (it differs from k max(z, 0)^(3/2) of the "
            f"recorded overlap by {off:.3g} of its peak)"
        )
    if wall_only:
        return np.interp(grid, t_oth, recorded), why
    return np.stack([np.interp(grid, t_oth, f) for f in recorded.T], axis=-1), why


def _contact_force_errors(
    reference_ds: xr.Dataset, other_ds: xr.Dataset, grid: np.ndarray, inside: np.ndarray | None
) -> tuple[np.ndarray, float, str]:
    """Contact forces, other - reference, on ``grid`` (the reference's sample times
    ``inside`` both runs; None: both runs have the same sample times), shape (m, N); the
    peak |force| of the reference; how the other run's forces were obtained (as the wall
    force's: :func:`_other_forces`)."""
    n = reference_ds.sizes.get("contact", 0)
    if "force" not in reference_ds.variables or "force" not in other_ds.variables:
        return np.full((grid.size, n), np.nan), float("nan"), "none (a run has no `force`)"
    f_ref_all = reference_ds["force"].values
    peak = float(np.max(np.abs(f_ref_all))) if f_ref_all.size else float("nan")
    if not peak > 0.0:  # no contact ever loaded
        peak = float("nan")
    if inside is None:
        return other_ds["force"].values - f_ref_all, peak, "none (the same sample times)"
    if not grid.size:
        return np.empty((0, n)), peak, "none"
    f_oth, how = _other_forces(other_ds, grid, False)
    return f_oth - f_ref_all[inside], peak, how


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
        * ``contact_force_error`` (time, contact), N: every contact's force (the wall's
          first) on the same grid as the wall force, the other run's from
          :func:`contact_forces_at` when its recorded forces follow from its overlaps
          (attribute ``contact_force_interpolation``): for a chain without a wall the
          forces to compare;

        and the scalar summaries of :data:`ERROR_METRICS` (0-d variables, dimensionless):
        largest final-velocity error / v0, largest wall-force error / peak reference wall
        force (also ``largest_wall_force_error``, N), largest maximum-time error / time
        scale T, largest maximum-force error / peak wall force, largest contact-event time
        error / T, largest contact-force error / peak reference contact force (NaN where
        the reference has no such force: the wall's of a free chain).  Counts of
        unmatched items are attributes.

    Raises
    ------
    ValueError
        If a dataset lacks the hertzode layout or the two results are not of the same
        system (:func:`check_same_system`).

    Examples
    --------
    Velocity Verlet at the paper's step against the reference, on the paper's chain:

    >>> import hertzode as hz
    >>> from hertzode.studies.verify import compare
    >>> case = hz.load_case("cases/paper/mono-steel.toml")
    >>> report = compare(hz.solve_reference(case), hz.solve_verlet(case, dt=1e-8))
    >>> print(f"{report.largest_final_velocity_error.item():.1e}")
    9.5e-07
    """
    check_layout(reference_ds, "reference_ds")
    check_layout(other_ds, "other_ds")
    check_same_system(reference_ds, other_ds)
    v0 = speed_scale(reference_ds)
    t_scale = float(reference_ds.attrs.get("time_scale", 1.0))

    dv = other_ds["final_velocity"].values - reference_ds["final_velocity"].values

    # wall force on a common grid
    t_ref = reference_ds["time"].values
    t_oth = other_ds["time"].values
    f_ref_all = reference_ds["wall_force"].values
    peak = float(np.max(f_ref_all)) if f_ref_all.size else float("nan")
    if not peak > 0.0:  # no wall, or a wall never touched: no relative wall errors
        peak = float("nan")
    if t_oth.size == t_ref.size and np.array_equal(t_oth, t_ref):
        grid = t_ref
        f_oth = other_ds["wall_force"].values
        f_ref = f_ref_all
        inside = None
        how = "none (the same sample times)"
    else:
        lo = max(t_ref[0], t_oth[0]) if t_ref.size and t_oth.size else 0.0
        hi = min(t_ref[-1], t_oth[-1]) if t_ref.size and t_oth.size else -1.0
        inside = (t_ref >= lo) & (t_ref <= hi)
        grid = t_ref[inside]
        f_ref = f_ref_all[inside]
        f_oth, how = _other_forces(other_ds, grid, True) if grid.size else (grid, "none")
    df = f_oth - f_ref

    # every contact's force on the same grid (free chains: the only forces there are)
    dfc, peak_c, how_c = _contact_force_errors(reference_ds, other_ds, grid, inside)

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

    ev = "contact_event"
    order = np.array(rows_o, dtype=np.int32)
    event_dt = np.array(rows_dt, dtype=np.float64)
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
                ev, order, "1", "0 = that contact's first event of that kind"
            ),
            "contact_event_reference_time": var(ev, np.array(rows_tr, dtype=np.float64), "s"),
            "contact_event_time_error": var(ev, event_dt, "s", "event time, other - reference"),
            "largest_final_velocity_error": scalar(
                max_or_nan(dv) / v0, "1", "largest |final velocity error| / v0"
            ),
            "largest_wall_force_error": scalar(
                max_or_nan(df), "N", "largest |wall force error| on the common grid"
            ),
            "largest_wall_force_error_relative": scalar(
                max_or_nan(df) / peak, "1", "largest |wall force error| / peak wall force"
            ),
            "largest_wall_maximum_time_error": scalar(
                max_or_nan(dtm) / t_scale, "1", "largest |wall-maximum time error| / T"
            ),
            "largest_wall_maximum_force_error": scalar(
                max_or_nan(dfm) / peak, "1", "largest |wall-maximum size error| / peak"
            ),
            "largest_contact_event_time_error": scalar(
                max_or_nan(np.array(rows_dt)) / t_scale,
                "1",
                "largest |opening or closing time error| / T",
            ),
            "contact_force_error": xr.Variable(
                ("time", "contact"),
                dfc,
                {"units": "N", "long_name": "contact force, other - reference"},
            ),
            "largest_contact_force_error_relative": scalar(
                max_or_nan(dfc) / peak_c,
                "1",
                "largest |contact force error| / peak contact force",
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
            "wall_force_interpolated": int(inside is not None),
            "wall_force_interpolation": how,
            "peak_contact_force": peak_c,
            "contact_force_interpolation": how_c,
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
