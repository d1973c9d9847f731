"""What a result's event table tells exactly: wall-force maxima, F_A and F_B, contacts.

Also the velocities at the start and the end of a run, and what follows from them
(restitution, the final energy's share per grain).  Conventions: see
:mod:`hertzode.studies.analysis`.
"""

from __future__ import annotations

import json
import math
from typing import NamedTuple

import numpy as np
import xarray as xr

from ...integrate.events import CLOSE, FORCE_MAXIMUM, OPEN
from ..cf import describe

#: Relative mass difference below which two grains count as equal (no impurity).
MASS_TOLERANCE = 1e-12


def event_table(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), contact, kind and force (N) of every event, shape (n_events,) each.

    Raises
    ------
    ValueError
        If ``ds`` lacks a variable of the event table.
    """
    for name in ("event_time", "event_contact", "event_kind", "event_force"):
        if name not in ds.variables:
            raise ValueError(
                f"the dataset has no `{name}`: a hertzode result with its event table is needed"
            )
    return (
        np.asarray(ds["event_time"].values, dtype=np.float64),
        np.asarray(ds["event_contact"].values, dtype=np.int64),
        np.asarray(ds["event_kind"].values, dtype=np.int64),
        np.asarray(ds["event_force"].values, dtype=np.float64),
    )


def grain_count(ds: xr.Dataset) -> int:
    """N, the number of grains of a result."""
    if "mass" in ds.variables:
        return int(ds["mass"].size)
    return int(ds.attrs["n_grains"])


# ------------------------------------------------------------------ wall force
class WallMaxima(NamedTuple):
    """Maxima of the wall force, in time order.

    Attributes
    ----------
    time : ndarray, shape (n_maxima,)
        s.
    force : ndarray, shape (n_maxima,)
        N.
    """

    time: np.ndarray
    force: np.ndarray


def wall_maxima(ds: xr.Dataset) -> WallMaxima:
    """Times and sizes of the wall-force maxima, from the event table.

    A wall-force maximum is an event of contact 0 of kind 3 (``force_maximum``): the
    instant grain 1's velocity changes sign while it presses on the wall.  Event times
    are located to a few ulps, so these are exact to the integration tolerance.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result.

    Returns
    -------
    WallMaxima
        ``time`` (s) and ``force`` (N), shape (n_maxima,) each, in time order.
    """
    t, c, k, f = event_table(ds)
    sel = (c == 0) & (k == FORCE_MAXIMUM)
    order = np.argsort(t[sel], kind="stable")
    return WallMaxima(t[sel][order], f[sel][order])


def F_A(ds: xr.Dataset) -> float:
    """The first maximum of the wall force, F_A, N.

    Returns NaN if the wall force has no maximum (e.g. a run stopped before it).
    """
    m = wall_maxima(ds)
    return float(m.force[0]) if m.force.size else math.nan


def impurities(ds: xr.Dataset, rtol: float = MASS_TOLERANCE) -> np.ndarray:
    """Grains whose mass differs from the chain's median mass.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result (needs ``mass``, shape (N,), kg).
    rtol : float
        Relative difference that counts as different (default 1e-12).

    Returns
    -------
    ndarray of int, shape (n_impurities,)
        Grain numbers (1 = at the wall).
    """
    if "mass" not in ds.variables:
        raise ValueError("the dataset has no `mass` (grain,): cannot tell impurities")
    m = np.asarray(ds["mass"].values, dtype=np.float64)
    ref = float(np.median(m))
    return np.flatnonzero(np.abs(m - ref) > rtol * ref) + 1


def collision_forces(
    ds: xr.Dataset, *, min_fraction: float = 0.0, baseline: xr.Dataset | None = None
) -> dict[str, float]:
    """F_A and F_B with their times.

    Definitions
    -----------
    * ``F_A`` is the first wall-force maximum (:func:`F_A`).
    * ``F_B`` is the largest wall-force maximum *after* the first one, reported only when
      the chain has an impurity (a grain whose mass differs from the median mass by more
      than 1e-12 relative, :func:`impurities`) and that maximum is at least
      ``min_fraction * F_A``.  Otherwise ``F_B`` and ``t_B`` are NaN.  A mono-dispersed
      chain therefore never reports an F_B, whatever its later maxima.  In the paper's
      impurity chains (steel wall, v0 = 0.1 m/s, 20 grains) the impurity's maximum is the
      largest later one, except for impurities barely lighter than the grains or at the
      free end: then the largest later maximum is the mono chain's own second one.
    * With ``baseline`` (the same chain without the impurity) F_B is reported only if it
      also exceeds every later maximum of the baseline by more than 1e-9 relative: the
      maximum is then one the impurity made.

    Parameters
    ----------
    ds : xarray.Dataset
        A hertzode result.
    min_fraction : float
        Smallest F_B / F_A reported (default 0: any later maximum).
    baseline : xarray.Dataset, optional
        The chain without its impurity.

    Returns
    -------
    dict
        ``F_A``, ``t_A``, ``F_B``, ``t_B`` (N, s, N, s).
    """
    if not (math.isfinite(min_fraction) and min_fraction >= 0):
        raise ValueError(f"`min_fraction` must be finite and >= 0, got {min_fraction!r}")
    m = wall_maxima(ds)
    out = {"F_A": math.nan, "t_A": math.nan, "F_B": math.nan, "t_B": math.nan}
    if m.force.size == 0:
        return out
    out["F_A"], out["t_A"] = float(m.force[0]), float(m.time[0])
    if m.force.size > 1 and impurities(ds).size:
        i = 1 + int(np.argmax(m.force[1:]))
        above = True
        if baseline is not None:
            later = wall_maxima(baseline).force[1:]
            above = later.size == 0 or m.force[i] > later.max() * (1 + 1e-9)
        if above and m.force[i] >= min_fraction * m.force[0]:
            out["F_B"], out["t_B"] = float(m.force[i]), float(m.time[i])
    return out


def F_B(ds: xr.Dataset, *, min_fraction: float = 0.0, baseline: xr.Dataset | None = None) -> float:
    """The impurity's wall-force maximum F_B, N (NaN if none; see :func:`collision_forces`)."""
    return collision_forces(ds, min_fraction=min_fraction, baseline=baseline)["F_B"]


# ------------------------------------------------------------------ contacts
def contact_table(ds: xr.Dataset) -> xr.Dataset:
    """Per contact: closings, openings and force peaks, from the event table.

    A contact that is closed at t = 0 (barely touching, the paper's start) has no close
    event; it is counted as closing at t = 0.  It is recognised as initially closed when
    its first open/close event is an opening, or when it has force maxima but no
    open/close event at all.

    Returns
    -------
    xarray.Dataset
        On dimension ``contact`` (N,): ``first_close_time`` (s), ``last_open_time``
        (s; NaN if it never opens), ``n_closings`` and ``n_openings`` (counts),
        ``peak_force`` and ``peak_time`` (largest force maximum, N and s; NaN if the
        contact had no maximum), ``first_peak_force`` and ``first_peak_time`` (its first
        force maximum, N and s).
    """
    t, c, k, f = event_table(ds)
    n = grain_count(ds)
    cols = {
        name: np.full(n, np.nan)
        for name in (
            "first_close_time",
            "last_open_time",
            "peak_force",
            "peak_time",
            "first_peak_force",
            "first_peak_time",
        )
    }
    n_close = np.zeros(n, dtype=np.int32)
    n_open = np.zeros(n, dtype=np.int32)
    for j in range(n):
        sel = c == j
        tj, kj, fj = t[sel], k[sel], f[sel]
        order = np.argsort(tj, kind="stable")
        tj, kj, fj = tj[order], kj[order], fj[order]
        switch = np.flatnonzero((kj == CLOSE) | (kj == OPEN))
        if switch.size:
            closed0 = kj[switch[0]] == OPEN
        else:
            closed0 = bool((kj == FORCE_MAXIMUM).any())
        closes = tj[kj == CLOSE]
        opens = tj[kj == OPEN]
        n_close[j] = closes.size + int(closed0)
        n_open[j] = opens.size
        if closed0:
            cols["first_close_time"][j] = 0.0
        elif closes.size:
            cols["first_close_time"][j] = closes[0]
        if opens.size:
            cols["last_open_time"][j] = opens[-1]
        peaks = np.flatnonzero(kj == FORCE_MAXIMUM)
        if peaks.size:
            i = peaks[int(np.argmax(fj[peaks]))]
            cols["peak_force"][j], cols["peak_time"][j] = fj[i], tj[i]
            cols["first_peak_force"][j], cols["first_peak_time"][j] = fj[peaks[0]], tj[peaks[0]]
    attrs = {
        "first_close_time": ("s", "first closing of the contact (0 if closed at the start)"),
        "last_open_time": ("s", "last opening of the contact"),
        "n_closings": ("1", "number of closings, the closed start included"),
        "n_openings": ("1", "number of openings"),
        "peak_force": ("N", "largest force maximum of the contact"),
        "peak_time": ("s", "time of the largest force maximum"),
        "first_peak_force": ("N", "first force maximum of the contact"),
        "first_peak_time": ("s", "time of the first force maximum"),
        "contact": ("1", "contact index, 0 = wall and grain 1, i = grains i and i+1"),
    }
    out = xr.Dataset(
        {
            **{name: ("contact", v) for name, v in cols.items()},
            "n_closings": ("contact", n_close),
            "n_openings": ("contact", n_open),
        },
        coords={"contact": np.arange(n, dtype=np.int32)},
    )
    describe(out, attrs)
    return out


def first_peaks(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and size (N) of each contact's first force maximum, shape (N,) each.

    NaN for a contact that never had a maximum.
    """
    t, c, k, f = event_table(ds)
    n = grain_count(ds)
    tp = np.full(n, np.nan)
    fp = np.full(n, np.nan)
    sel = k == FORCE_MAXIMUM
    for j in range(n):
        idx = np.flatnonzero(sel & (c == j))
        if idx.size:
            i = idx[int(np.argmin(t[idx]))]
            tp[j], fp[j] = t[i], f[i]
    return tp, fp


def wall_leave_time(ds: xr.Dataset) -> float:
    """When grain 1 leaves the wall: the last opening of contact 0, s (NaN if never)."""
    t, c, k, _ = event_table(ds)
    sel = (c == 0) & (k == OPEN)
    return float(t[sel].max()) if sel.any() else math.nan


# ------------------------------------------------------------------ velocities, energy
def initial_velocity(ds: xr.Dataset) -> np.ndarray:
    """Initial grain velocities, m/s, positive away from the wall, shape (N,).

    Taken from the sample at t = 0 if there is one, else from the case recorded in the
    ``case_json`` attribute.
    """
    if "velocity" in ds.variables and ds.sizes.get("time", 0) and ds["time"].values[0] == 0.0:
        return np.asarray(ds["velocity"].values[0], dtype=np.float64)
    n = grain_count(ds)
    if "case_json" in ds.attrs:
        v = json.loads(ds.attrs["case_json"])["initial"]["velocity"]
        speeds = np.broadcast_to(np.asarray(v, dtype=np.float64), (n,))
        return -speeds.copy()
    raise ValueError(
        "the initial velocities are unknown: the dataset has no sample at t = 0 and no "
        "`case_json` attribute"
    )


def final_velocities(ds: xr.Dataset) -> np.ndarray:
    """Grain velocities at the end of the run, m/s, positive away from the wall, (N,)."""
    return np.asarray(ds["final_velocity"].values, dtype=np.float64)


def com_restitution(ds: xr.Dataset) -> float:
    """Centre-of-mass restitution coefficient, dimensionless.

    ``e = -V_after / V_before`` with ``V = sum(m_i v_i) / sum(m_i)`` and velocities
    positive away from the wall: the chain arrives with V_before < 0, so e > 0 when the
    centre of mass rebounds; e = 1 for N = 1, e < 1 when energy stays in relative motion
    of the grains.  V_after is taken from ``final_velocity`` (the end of the collision).
    """
    m = np.asarray(ds["mass"].values, dtype=np.float64)
    before = float((m * initial_velocity(ds)).sum() / m.sum())
    after = float((m * final_velocities(ds)).sum() / m.sum())
    if before >= 0.0:
        raise ValueError(
            f"the centre of mass does not approach the wall at the start (V = {before!r} "
            "m/s, positive away from it): no restitution"
        )
    return -after / before


def energy_partition(ds: xr.Dataset) -> np.ndarray:
    """Share of the final kinetic energy held by each grain, shape (N,), sums to 1.

    ``m_i v_i^2 / sum_j m_j v_j^2`` at the end of the run (all contacts open when the
    collision is over, so the total equals the initial energy).
    """
    m = np.asarray(ds["mass"].values, dtype=np.float64)
    e = m * final_velocities(ds) ** 2
    return e / e.sum()
