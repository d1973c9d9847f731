"""The leading force wave: each contact's first peak, v_max, the wave's speed."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import xarray as xr

from ..cf import describe
from .events import first_peaks, grain_count, initial_velocity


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
    n = grain_count(ds)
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
    describe(out, meta)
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
    n = grain_count(ds)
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
    n = grain_count(ds)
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
