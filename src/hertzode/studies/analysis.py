"""Collision analysis of result Datasets, and the paper's theory (Ma et al. 2017).

Every function here is pure: it reads a result :class:`xarray.Dataset` in the layout
of :mod:`hertzode.io.dataset` (or plain numbers) and integrates nothing.  Quantities
that the event table holds exactly (wall-force maxima, contact openings and closings,
force peaks) are taken from it, never from the samples.

Conventions
-----------
* Grains are numbered 1..N from the wall; contact 0 is the wall and grain 1, contact
  ``j`` (1 <= j < N) grains ``j`` and ``j+1``.
* Velocities are positive *away from* the wall; the incoming chain has v = -v0.
* "Relative to the incoming chain" means ``v_i(t) - v_i(0)``: for the paper's initial
  state that is ``v_i + v0``, the velocity in the frame of the chain before impact.

The paper's theory
------------------
``tau_0 = C (4 k_0 / (5 m))^(-2/5) v0^(-1/5)`` (Eq. 2, C = 1.47 in the paper, exactly
:data:`hertzode.model.TAU0_CONSTANT`), ``tau_w = (4 k_g / (5 m))^(-2/5) v_max^(-1/5)``
(Eq. 6) and ``n_max = 1 + tau_0 / tau_w = 1 + C (v0/v_max)^(-1/5) (k_0/k_g)^(-2/5)``
(Eq. 7).  A wall is *rigid* when ``floor(n_max) == 1`` and *soft* when ``n_max >= 2``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import xarray as xr

from ..integrate.events import CLOSE, FORCE_MAXIMUM, OPEN

__all__ = [
    "F_A",
    "F_B",
    "PAPER_TAU0_CONSTANT",
    "WallMaxima",
    "WaveSpeed",
    "classify_wall",
    "collision_forces",
    "com_restitution",
    "contact_table",
    "energy_partition",
    "final_velocities",
    "first_maximum_from_sweep",
    "first_peaks",
    "impurities",
    "initial_velocity",
    "leading_wave",
    "n_max_simulated",
    "n_max_theory",
    "nesterenko_speed",
    "tau0",
    "tau_w",
    "v_max",
    "wall_leave_time",
    "wall_maxima",
    "wave_speed",
]

#: The constant of Eq. (2) as the paper rounds it.
PAPER_TAU0_CONSTANT = 1.47

#: Relative mass difference below which two grains count as equal (no impurity).
MASS_TOLERANCE = 1e-12


def _events(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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


def _n_grains(ds: xr.Dataset) -> int:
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
    t, c, k, f = _events(ds)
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
    t, c, k, f = _events(ds)
    n = _n_grains(ds)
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
    for name, (units, long_name) in attrs.items():
        out[name].attrs.update(units=units, long_name=long_name)
    return out


def first_peaks(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and size (N) of each contact's first force maximum, shape (N,) each.

    NaN for a contact that never had a maximum.
    """
    t, c, k, f = _events(ds)
    n = _n_grains(ds)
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
    t, c, k, _ = _events(ds)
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
    n = _n_grains(ds)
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


# ------------------------------------------------------------------ the leading wave
def leading_wave(ds: xr.Dataset) -> xr.Dataset:
    """The leading force wave: each contact's first peak, each grain's velocity peak.

    Contact ``j``'s arrival is its first force maximum (exact, from events).  Grain ``i``
    (1 <= i < N) reaches its largest velocity when the forces of contacts ``i-1`` and ``i``
    are equal, i.e. between their first peaks; its peak velocity relative to the incoming
    chain, ``v_i - v_i(0)``, is the largest sample in that window refined by a parabola
    through the largest sample and its two neighbours.  This needs samples much closer
    than the wave's transit time per grain (1/30 of it gives ~1e-5 relative); with too
    few samples in a window the grain's entry is NaN.  Near a soft wall the first peak
    of a contact can come *after* that of the next one (the chain is compressed
    quasi-statically there, and the wave forms further out): such grains are NaN too.

    Returns
    -------
    xarray.Dataset
        ``arrival_time`` (contact,) s, ``peak_force`` (contact,) N, ``peak_overlap``
        (contact,) m (= (F/k)^(2/3)), ``peak_velocity`` (grain,) m/s relative to the
        incoming chain (NaN for grain N), ``peak_velocity_time`` (grain,) s.
    """
    n = _n_grains(ds)
    tp, fp = first_peaks(ds)
    k = np.asarray(ds["stiffness"].values, dtype=np.float64)
    zm = (fp / k) ** (2.0 / 3.0)
    vpk = np.full(n, np.nan)
    vpt = np.full(n, np.nan)
    if "velocity" in ds.variables and ds.sizes.get("time", 0) >= 3:
        tt = np.asarray(ds["time"].values, dtype=np.float64)
        v = np.asarray(ds["velocity"].values, dtype=np.float64) - initial_velocity(ds)[None, :]
        for i in range(1, n):
            lo, hi = tp[i - 1], tp[i]
            if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
                continue
            idx = np.flatnonzero((tt >= lo) & (tt <= hi))
            if idx.size < 3:
                continue
            a = idx[int(np.argmax(v[idx, i - 1]))]
            if 0 < a < tt.size - 1:
                t3, y3 = tt[a - 1 : a + 2], v[a - 1 : a + 2, i - 1]
                c2, c1, c0 = np.polyfit(t3 - t3[1], y3, 2)
                if c2 < 0:
                    s = -c1 / (2 * c2)
                    if abs(s) <= t3[2] - t3[1]:
                        vpk[i - 1], vpt[i - 1] = c0 + c1 * s + c2 * s * s, t3[1] + s
                        continue
            vpk[i - 1], vpt[i - 1] = v[a, i - 1], tt[a]
    out = xr.Dataset(
        {
            "arrival_time": ("contact", tp),
            "peak_force": ("contact", fp),
            "peak_overlap": ("contact", zm),
            "peak_velocity": ("grain", vpk),
            "peak_velocity_time": ("grain", vpt),
        },
        coords={
            "contact": np.arange(n, dtype=np.int32),
            "grain": np.arange(1, n + 1, dtype=np.int32),
        },
    )
    meta = {
        "arrival_time": ("s", "time of the contact's first force maximum"),
        "peak_force": ("N", "the contact's first force maximum"),
        "peak_overlap": ("m", "overlap at the contact's first force maximum, (F/k)^(2/3)"),
        "peak_velocity": ("m s-1", "grain's peak velocity in the leading wave, v - v(0)"),
        "peak_velocity_time": ("s", "time of the grain's peak velocity in the leading wave"),
    }
    for name, (units, long_name) in meta.items():
        out[name].attrs.update(units=units, long_name=long_name)
    return out


def _window(n: int, first: int | None, last: int | None) -> tuple[int, int]:
    """Default fit window of contacts: from N/4 to N - 1 - max(1, N/10)."""
    lo = max(1, n // 4) if first is None else int(first)
    hi = n - 1 - max(1, n // 10) if last is None else int(last)
    if not 0 <= lo < hi <= n - 1 or hi - lo < 2:
        raise ValueError(
            f"the wave window must hold >= 3 contacts within 0..{n - 1}, got "
            f"first_contact = {lo}, last_contact = {hi} (N = {n})"
        )
    return lo, hi


def v_max(ds: xr.Dataset, *, first_grain: int = 2, last_grain: int | None = None) -> float:
    """The leading wave's largest grain velocity, relative to the incoming chain, m/s.

    The largest :func:`leading_wave` ``peak_velocity`` over grains ``first_grain`` to
    ``last_grain`` (default N - 2: the last grains are thrown off by the free end and
    the wall's own grain is excluded).  The value of Eq. (6)-(7).  NaN if no grain of
    the range has a peak (too few samples).
    """
    n = _n_grains(ds)
    hi = n - 2 if last_grain is None else int(last_grain)
    if not 1 <= first_grain <= hi <= n:
        raise ValueError(
            f"grain range must lie within 1..{n}, got first_grain = {first_grain}, "
            f"last_grain = {hi}"
        )
    pk = leading_wave(ds)["peak_velocity"].values[first_grain - 1 : hi]
    return float(np.nanmax(pk)) if np.isfinite(pk).any() else math.nan


def nesterenko_speed(diameter: float, stiffness: float, mass: float, overlap) -> np.ndarray:
    """Nesterenko's long-wave solitary wave speed V = (2/sqrt5) d sqrt(k/m) z_m^(1/4), m/s.

    Parameters
    ----------
    diameter : float
        Grain diameter d, m.
    stiffness : float
        Contact stiffness k, N/m^1.5.
    mass : float
        Grain mass m, kg.
    overlap : float or array_like
        Peak overlap z_m of the wave, m.
    """
    z = np.asarray(overlap, dtype=np.float64)
    return 2.0 / math.sqrt(5.0) * diameter * math.sqrt(stiffness / mass) * z**0.25


class WaveSpeed(NamedTuple):
    """The leading wave's speed fitted over a window of contacts.

    Attributes
    ----------
    grains_per_second : float
        1 / slope of the first-peak time against contact index, grain diameters / s.
    speed : float
        ``grains_per_second * d``, m/s: the speed relative to the uncompressed chain
        ahead of the wave (grain spacing d there), i.e. in the incoming chain's frame.
    nesterenko : float
        Nesterenko's V with the mean of z_m^(1/4) over the window, m/s.
    ratio : float
        speed / nesterenko.
    peak_force : float
        Mean first-peak force over the window, N.
    peak_overlap : float
        Mean peak overlap z_m over the window, m.
    first_contact, last_contact : int
        The window (inclusive).
    """

    grains_per_second: float
    speed: float
    nesterenko: float
    ratio: float
    peak_force: float
    peak_overlap: float
    first_contact: int
    last_contact: int


def wave_speed(
    ds: xr.Dataset, *, first_contact: int | None = None, last_contact: int | None = None
) -> WaveSpeed:
    """Speed of the leading wave from its exact arrival times, with Nesterenko's beside it.

    The arrival at contact j is its first force maximum (event time, exact).  A straight
    line ``t = a + j / s`` is fitted (least squares) over contacts ``first_contact`` to
    ``last_contact``; the default window, N/4 to N - 1 - max(1, N/10), leaves out the wall
    region where the wave forms and the free end.  d, k and m are the medians over the
    window's grains and contacts.

    Returns
    -------
    WaveSpeed
    """
    n = _n_grains(ds)
    lo, hi = _window(n, first_contact, last_contact)
    tp, fp = first_peaks(ds)
    j = np.arange(lo, hi + 1)
    if not np.isfinite(tp[j]).all():
        raise ValueError(
            f"contacts {lo}..{hi} do not all have a force maximum; choose another window"
        )
    slope = np.polyfit(j.astype(np.float64), tp[j], 1)[0]
    if not slope > 0:
        raise ValueError(f"the first peaks of contacts {lo}..{hi} do not move away from the wall")
    k = float(np.median(ds["stiffness"].values[j]))
    grains = np.arange(lo, hi + 1)  # grain numbers lo..hi are the right grains of contacts
    m = float(np.median(ds["mass"].values[grains]))
    d = 2.0 * float(np.median(ds["radius"].values[grains]))
    zm = (fp[j] / ds["stiffness"].values[j]) ** (2.0 / 3.0)
    vn = float(np.mean(nesterenko_speed(d, k, m, zm)))
    gps = 1.0 / slope
    return WaveSpeed(
        grains_per_second=float(gps),
        speed=float(gps * d),
        nesterenko=vn,
        ratio=float(gps * d / vn),
        peak_force=float(np.mean(fp[j])),
        peak_overlap=float(np.mean(zm)),
        first_contact=lo,
        last_contact=hi,
    )


# ------------------------------------------------------------------ the paper's theory
def tau0(k0: float, mass: float, v0: float, constant: float = PAPER_TAU0_CONSTANT) -> float:
    """Eq. (2): tau_0 = C (4 k_0 / (5 m))^(-2/5) v0^(-1/5), s.

    Parameters
    ----------
    k0 : float
        Wall stiffness, N/m^1.5.
    mass : float
        Grain mass, kg.
    v0 : float
        Impact speed, m/s (> 0).
    constant : float
        C: the paper's 1.47 (default) or :data:`hertzode.model.TAU0_CONSTANT`
        (1.4716375921623523, exact).
    """
    for name, v in (("k0", k0), ("mass", mass), ("v0", v0), ("constant", constant)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"`{name}` must be finite and > 0, got {v!r}")
    return constant * (4.0 * k0 / (5.0 * mass)) ** -0.4 * v0**-0.2


def tau_w(k_grain: float, mass: float, v_max: float) -> float:
    """Eq. (6): tau_w = (4 k_g / (5 m))^(-2/5) v_max^(-1/5), s."""
    for name, v in (("k_grain", k_grain), ("mass", mass), ("v_max", v_max)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"`{name}` must be finite and > 0, got {v!r}")
    return (4.0 * k_grain / (5.0 * mass)) ** -0.4 * v_max**-0.2


def n_max_theory(
    v0: float, v_max: float, k0: float, k_grain: float, constant: float = PAPER_TAU0_CONSTANT
) -> float:
    """Eq. (7): n_max = 1 + C (v0 / v_max)^(-1/5) (k_0 / k_g)^(-2/5) = 1 + tau_0 / tau_w.

    ``v_max`` is the measured largest grain velocity of the wave (:func:`v_max`); the
    grains' mass cancels.  Equal masses of grain 1 and the chain are assumed.
    """
    for name, v in (("v0", v0), ("v_max", v_max), ("k0", k0), ("k_grain", k_grain)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"`{name}` must be finite and > 0, got {v!r}")
    return 1.0 + constant * (v0 / v_max) ** -0.2 * (k0 / k_grain) ** -0.4


def classify_wall(n_max: float) -> str:
    """``"rigid"`` if floor(n_max) == 1, ``"soft"`` if n_max >= 2 (the paper's definition)."""
    if not (math.isfinite(n_max) and n_max >= 1):
        raise ValueError(f"`n_max` must be finite and >= 1, got {n_max!r}")
    return "rigid" if math.floor(n_max) == 1 else "soft"


def n_max_simulated(
    lengths: Sequence[int], first_maxima: Sequence[float], rtol: float = 1e-6
) -> int | None:
    """The simulated n_max: the shortest chain whose F_A is the long-chain F_A.

    Definition: with F_A(N) the first wall-force maximum of a chain of N grains and
    F_A,ref = F_A at the longest chain given, n_max is the smallest N such that
    ``|F_A(N') - F_A,ref| <= rtol * F_A,ref`` for *every* given N' >= N.  Grains beyond
    n_max then no longer change the first collision: the waves they send (and the
    free end's reflection) reach the wall only after F_A.  That is what Eq. (7) predicts
    from ``tau_0 = (n_max - 1) tau_w``.  Strictly every grain changes F_A, by amounts that
    fall super-exponentially with N; ``rtol`` (default 1e-6, far above the integration
    error of ~1e-12) decides what counts as a change, and n_max moves by a grain or
    two between rtol = 1e-3 and 1e-9.

    Parameters
    ----------
    lengths : sequence of int, shape (n,)
        Chain lengths N, increasing; must include every N near n_max for the answer to
        be exact (a gap gives the first computed N past it).
    first_maxima : sequence of float, shape (n,)
        F_A(N), N.
    rtol : float
        Relative tolerance of "unchanged".

    Returns
    -------
    int or None
        n_max, or None when only the longest chain agrees with itself (not converged).
    """
    n = np.asarray(lengths, dtype=np.int64)
    f = np.asarray(first_maxima, dtype=np.float64)
    if n.shape != f.shape or n.ndim != 1 or n.size == 0:
        raise ValueError(
            f"`lengths` and `first_maxima` must be 1-D of one length, got {n.shape}, {f.shape}"
        )
    if np.any(np.diff(n) <= 0):
        raise ValueError(f"`lengths` must be strictly increasing, got {n.tolist()}")
    if not (math.isfinite(rtol) and rtol > 0):
        raise ValueError(f"`rtol` must be finite and > 0, got {rtol!r}")
    ref = f[-1]
    ok = np.abs(f - ref) <= rtol * abs(ref)
    bad = np.flatnonzero(~ok)
    first = 0 if bad.size == 0 else int(bad[-1]) + 1
    if first >= n.size - 1 and n.size > 1:
        return None
    return int(n[first])


def first_maximum_from_sweep(summary: xr.Dataset, rtol: float = 1e-6) -> xr.Dataset:
    """The first-maximum table of a sweep over chain length and wall stiffness.

    Parameters
    ----------
    summary : xarray.Dataset
        ``summary.nc`` of :func:`hertzode.studies.sweep.sweep` with the axes ``grains.count`` and
        ``wall.stiffness`` (N/m^1.5) and the variable ``F_A`` (N).
    rtol : float
        Tolerance of :func:`n_max_simulated`.

    Returns
    -------
    xarray.Dataset
        The layout of ``first_maximum.nc`` of ``hertzode paper``: ``F_A`` on
        (``stiffness_ratio``, ``n_grains``), ``F_A_limit`` (the longest chain's F_A) and
        ``n_max_simulated`` on ``stiffness_ratio`` = k_0 / k_g, with k_g from the sweep's
        base case.  ``n_max_theory`` is NaN: Eq. (7) needs v_max, which a summary lacks.
    """
    from ..io.cases import case_from_json, case_from_text
    from ..model.system import build_system

    dims = set(map(str, summary.dims))
    if not {"grains.count", "wall.stiffness"} <= dims or "F_A" not in summary.variables:
        raise ValueError(
            "a first-maximum table needs a sweep summary with the axes `grains.count` and "
            f"`wall.stiffness` and the variable `F_A`; got axes {sorted(dims)}"
        )
    if summary.attrs.get("base_case_json"):
        base = case_from_json(summary.attrs["base_case_json"])
    elif summary.attrs.get("base_toml"):
        base = case_from_text(summary.attrs["base_toml"])
    else:
        raise ValueError("the sweep summary does not record its base case (`base_case_json`)")
    k_g = build_system(base).k_grain
    fa = summary["F_A"].transpose("wall.stiffness", "grains.count")
    lengths = np.asarray(summary["grains.count"].values, dtype=np.int64)
    ratios = np.asarray(summary["wall.stiffness"].values, dtype=np.float64) / k_g
    n_sim = np.array(
        [
            np.nan if (v := n_max_simulated(lengths, row, rtol)) is None else float(v)
            for row in fa.values
        ]
    )
    out = xr.Dataset(
        {
            "F_A": (("stiffness_ratio", "n_grains"), fa.values),
            "F_A_limit": (("stiffness_ratio",), fa.values[:, -1]),
            "n_max_simulated": (("stiffness_ratio",), n_sim),
            "n_max_theory": (("stiffness_ratio",), np.full(ratios.size, np.nan)),
        },
        coords={"stiffness_ratio": ratios, "n_grains": lengths},
        attrs={"n_max_rtol": rtol, "title": summary.attrs.get("title", "hertzode sweep")},
    )
    out["F_A"].attrs.update(units="N", long_name="first wall-force maximum F_A")
    out["F_A_limit"].attrs.update(units="N", long_name="F_A of the longest chain")
    out["n_max_simulated"].attrs.update(units="1", long_name="simulated n_max")
    out["n_max_theory"].attrs.update(units="1", long_name="n_max of Eq. (7) (not known)")
    out["stiffness_ratio"].attrs.update(units="1", long_name="k0 / k_g")
    out["n_grains"].attrs.update(units="1", long_name="chain length N")
    return out
