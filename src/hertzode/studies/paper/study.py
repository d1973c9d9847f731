"""The study's computations: F_A against N and n_max, and the impurity tables."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import xarray as xr

from ...api import solve_reference
from ...model.params import OutputOptions
from ...model.system import TAU0_CONSTANT, build_system
from .. import analysis as an
from ..cf import describe
from .grid import DIAMETER, FULL, NMAX_RTOL, V0, StudyGrid, grain_stiffness, paper_case


def _first_maximum(n: int, ratio: float) -> tuple[float, float]:
    """F_A (N) and its time (s) of an N-chain on a wall of k0/kg = ``ratio``."""
    m = an.wall_maxima(solve_reference(paper_case(n, stiffness_ratio=ratio)))
    if m.force.size == 0:
        raise RuntimeError(f"no wall-force maximum for N = {n}, k0/kg = {ratio:g}")
    return float(m.force[0]), float(m.time[0])


def _n_max_search(
    ratio: float, table: Sequence[int], max_length: int, rtol: float
) -> tuple[dict[int, tuple[float, float]], int | None, int]:
    """F_A on ``table``, then longer chains until F_A settles, then bisection for n_max.

    Returns the computed F_A by N, n_max (None if F_A did not settle by
    ``max_length``) and the reference length.
    """
    cache: dict[int, tuple[float, float]] = {}

    def fa(n: int) -> float:
        if n not in cache:
            cache[n] = _first_maximum(n, ratio)
        return cache[n][0]

    for n in table:
        fa(n)
    top = max(table)
    ref_n = None
    while True:
        nxt = min(max_length, math.ceil(1.5 * top))
        if nxt <= top:
            break
        f_top, f_next = fa(top), fa(nxt)
        if abs(f_top - f_next) <= rtol * abs(f_next):
            ref_n = nxt
            break
        top = nxt
    if ref_n is None:
        return cache, None, top
    f_ref = cache[ref_n][0]

    def ok(n: int) -> bool:
        return abs(fa(n) - f_ref) <= rtol * abs(f_ref)

    ns = sorted(cache)
    bad = [n for n in ns if not ok(n)]
    if bad:
        lo = max(bad)
        hi = min(n for n in ns if n > lo)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ok(mid):
                hi = mid
            else:
                lo = mid
    ns = sorted(cache)
    n_max = an.n_max_simulated(ns, [cache[n][0] for n in ns], rtol)
    return cache, n_max, ref_n


def first_maximum_study(
    grid: StudyGrid = FULL, *, rtol: float = NMAX_RTOL, log: Callable[[str], None] | None = None
) -> xr.Dataset:
    """F_A against N, and n_max simulated and from Eq. (7), per wall stiffness.

    For each k0/kg: F_A(N) on ``grid.lengths``; n_max by :func:`_n_max_search`; a
    sampled ``grid.wave_length``-grain run for v_max (:func:`hertzode.studies.analysis.v_max`,
    relative to the incoming chain) and the wave speed; an N = 1 run for tau_0.

    Returns
    -------
    xarray.Dataset
        Dims ``stiffness_ratio`` and ``n_grains``; see the module docstring.
    """
    ratios = np.asarray(grid.stiffness_ratios, dtype=np.float64)
    lengths = np.asarray(grid.lengths, dtype=np.int32)
    nr = ratios.size
    fa_tab = np.full((nr, lengths.size), np.nan)
    ta_tab = np.full((nr, lengths.size), np.nan)
    cols = {
        name: np.full(nr, np.nan)
        for name in (
            "n_max_simulated",
            "n_max_theory",
            "n_max_theory_exact",
            "v_max",
            "F_A_limit",
            "t_A_limit",
            "reference_length",
            "tau0_simulated",
            "tau0_paper",
            "tau0_exact",
            "F_0",
            "wave_speed",
            "nesterenko_speed",
            "k0",
        )
    }
    wall_class = np.zeros(nr, dtype=np.int8)
    sim_class = np.zeros(nr, dtype=np.int8)
    m = build_system(paper_case(1)).mass[0]
    k_g = grain_stiffness()
    for r, ratio in enumerate(ratios):
        cache, n_max, ref_n = _n_max_search(float(ratio), grid.lengths, grid.max_length, rtol)
        for i, n in enumerate(lengths):
            fa_tab[r, i], ta_tab[r, i] = cache[int(n)]
        cols["reference_length"][r] = ref_n
        cols["F_A_limit"][r], cols["t_A_limit"][r] = cache[ref_n]
        if n_max is not None:
            cols["n_max_simulated"][r] = n_max
            sim_class[r] = 1 if n_max == 1 else 2
        k0 = float(ratio * k_g)
        cols["k0"][r] = k0
        # tau_0 from N = 1 (already computed: N = 1 is in every table)
        cols["tau0_simulated"][r] = cache[1][1] if 1 in cache else math.nan
        cols["tau0_paper"][r] = an.tau0(k0, m, V0)
        cols["tau0_exact"][r] = an.tau0(k0, m, V0, TAU0_CONSTANT)
        cols["F_0"][r] = cache[1][0] if 1 in cache else math.nan
        # v_max and the wave from a sampled run
        step = an.tau_w(k_g, m, V0) / 40.0
        ds = solve_reference(
            paper_case(
                grid.wave_length, stiffness_ratio=float(ratio), output=OutputOptions(interval=step)
            )
        )
        vm = an.v_max(ds)
        cols["v_max"][r] = vm
        cols["n_max_theory"][r] = an.n_max_theory(V0, vm, k0, k_g)
        cols["n_max_theory_exact"][r] = an.n_max_theory(V0, vm, k0, k_g, TAU0_CONSTANT)
        wall_class[r] = 1 if an.classify_wall(cols["n_max_theory"][r]) == "rigid" else 2
        ws = an.wave_speed(ds)
        cols["wave_speed"][r], cols["nesterenko_speed"][r] = ws.speed, ws.nesterenko
        if log:
            log(
                f"k0/kg = {ratio:9.4g}: F_A(inf) = {cols['F_A_limit'][r]:.6g} N, "
                f"n_max simulated = {n_max}, theory = {cols['n_max_theory'][r]:.3f}"
            )
    meta = {
        "F_A": ("N", "first maximum of the wall force"),
        "t_A": ("s", "time of the first maximum of the wall force"),
        "n_max_simulated": (
            "1",
            f"shortest chain whose F_A equals the long-chain F_A within {rtol:g} (relative)",
        ),
        "n_max_theory": ("1", "Eq. (7): 1 + 1.47 (v0/v_max)^(-1/5) (k0/kg)^(-2/5)"),
        "n_max_theory_exact": ("1", "Eq. (7) with the exact constant 1.4716375921623523"),
        "v_max": ("m s-1", "leading wave's largest grain velocity relative to the chain"),
        "F_A_limit": ("N", "F_A of the reference (longest) chain"),
        "t_A_limit": ("s", "time of F_A of the reference chain"),
        "reference_length": ("1", "length of the reference chain"),
        "tau0_simulated": ("s", "time of the first wall-force maximum for N = 1"),
        "tau0_paper": ("s", "Eq. (2) with the paper's constant 1.47"),
        "tau0_exact": ("s", "Eq. (2) with the exact constant 1.4716375921623523"),
        "F_0": ("N", "wall-force maximum for N = 1"),
        "wave_speed": ("m s-1", "leading wave speed fitted over contacts N/4..N-3"),
        "nesterenko_speed": ("m s-1", "Nesterenko's long-wave speed at the measured z_m"),
        "k0": ("N m-1.5", "wall stiffness"),
        "wall_class": ("1", "the paper's class from n_max_theory"),
        "wall_class_simulated": ("1", "the paper's class from n_max_simulated"),
        "stiffness_ratio": ("1", "wall stiffness k0 / k_g"),
        "n_grains": ("1", "chain length N"),
    }
    ds_out = xr.Dataset(
        {
            "F_A": (("stiffness_ratio", "n_grains"), fa_tab),
            "t_A": (("stiffness_ratio", "n_grains"), ta_tab),
            **{name: ("stiffness_ratio", v) for name, v in cols.items()},
            "wall_class": ("stiffness_ratio", wall_class),
            "wall_class_simulated": ("stiffness_ratio", sim_class),
        },
        coords={"stiffness_ratio": ratios, "n_grains": lengths},
    )
    describe(ds_out, meta)
    for name in ("wall_class", "wall_class_simulated"):
        ds_out[name].attrs.update(
            flag_values=np.array([0, 1, 2], dtype=np.int8),
            flag_meanings="undetermined rigid soft",
        )
    ds_out.attrs.update(
        title="Ma et al. 2017: first wall-force maximum and n_max",
        n_max_rtol=rtol,
        v0=V0,
        k_grain=k_g,
        grain_mass=float(m),
        diameter=DIAMETER,
        wave_length=grid.wave_length,
        v_max_definition=(
            "largest peak velocity v_i - v_i(0) of grains 2..N-2 in the leading wave, "
            f"from a sampled {grid.wave_length}-grain run"
        ),
    )
    return ds_out


def impurity_study(kind: str, grid: StudyGrid = FULL) -> xr.Dataset:
    """F_A and F_B against the impurity's mass ratio and position.

    Parameters
    ----------
    kind : {"light", "heavy"}
    grid : StudyGrid

    Returns
    -------
    xarray.Dataset
        Dims ``mass_ratio`` (impurity at ``grid.impurity_position``) and ``position``
        (mass ratio ``grid.light_ratio`` or ``grid.heavy_ratio``): ``F_A_*``, ``F_B_*``,
        ``t_B_*``, ``restitution_*`` (``*`` = ``mass_ratio`` or ``position``), and the mono
        chain's ``F_A_mono`` and largest later maximum ``F_later_mono`` as attributes.
    """
    if kind not in ("light", "heavy"):
        raise ValueError(f"`kind` must be 'light' or 'heavy', got {kind!r}")
    ratios = np.asarray(grid.light_ratios if kind == "light" else grid.heavy_ratios)
    ratio0 = grid.light_ratio if kind == "light" else grid.heavy_ratio
    positions = np.asarray(grid.positions, dtype=np.int32)
    n = grid.impurity_length

    mono = solve_reference(paper_case(n))

    def one(pos: int, ratio: float) -> tuple[float, float, float, float, float]:
        ds = solve_reference(paper_case(n, impurity=(pos, ratio)))
        c = an.collision_forces(ds, baseline=mono)
        return c["F_A"], c["F_B"], c["t_A"], c["t_B"], an.com_restitution(ds)

    mono_max = an.wall_maxima(mono)
    by_ratio = np.array([one(grid.impurity_position, float(r)) for r in ratios])
    by_pos = np.array([one(int(p), ratio0) for p in positions])
    out = xr.Dataset(coords={"mass_ratio": ratios, "position": positions})
    names = ("F_A", "F_B", "t_A", "t_B", "restitution")
    meta = {
        "F_A": ("N", "first maximum of the wall force"),
        "F_B": (
            "N",
            "largest wall-force maximum after F_A, if above every later one of the mono chain",
        ),
        "t_A": ("s", "time of F_A"),
        "t_B": ("s", "time of F_B"),
        "restitution": ("1", "centre-of-mass restitution, -V_after / V_before"),
    }
    for dim, table in (("mass_ratio", by_ratio), ("position", by_pos)):
        for i, name in enumerate(names):
            var = f"{name}_{dim}"
            out[var] = (dim, table[:, i])
            where = (
                f"impurity at grain {grid.impurity_position}"
                if dim == "mass_ratio"
                else f"impurity of mass ratio {ratio0:g}"
            )
            describe(out, {var: (meta[name][0], f"{meta[name][1]}, {where}")})
    describe(
        out,
        {
            "mass_ratio": ("1", "impurity mass / grain mass"),
            "position": ("1", "impurity position, 1 = grain at the wall"),
        },
    )
    out.attrs.update(
        title=f"Ma et al. 2017: {kind} impurity in a {n}-grain steel chain on a steel wall",
        n_grains=n,
        v0=V0,
        impurity_position=grid.impurity_position,
        position_mass_ratio=ratio0,
        F_A_mono=float(mono_max.force[0]),
        F_later_mono=float(mono_max.force[1:].max()) if mono_max.force.size > 1 else math.nan,
        F_B_definition=(
            "largest wall-force maximum after the first, reported only for chains with an "
            "impurity and only if it exceeds every later maximum of the same chain without "
            "the impurity (hertzode.studies.analysis.collision_forces with baseline)"
        ),
    )
    return out
