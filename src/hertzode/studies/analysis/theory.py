"""The paper's time scales and n_max (Eqs. 2, 6, 7), and n_max measured on F_A(N)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import xarray as xr

from ...io.cases import case_from_json, case_from_text
from ...model.system import build_system
from ..cf import describe

#: The constant of Eq. (2) as the paper rounds it.
PAPER_TAU0_CONSTANT = 1.47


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
    describe(
        out,
        {
            "F_A": ("N", "first wall-force maximum F_A"),
            "F_A_limit": ("N", "F_A of the longest chain"),
            "n_max_simulated": ("1", "simulated n_max"),
            "n_max_theory": ("1", "n_max of Eq. (7) (not known)"),
            "stiffness_ratio": ("1", "k0 / k_g"),
            "n_grains": ("1", "chain length N"),
        },
    )
    return out
