"""The paper's study (Ma et al. 2017) regenerated with the reference integrator.

:func:`run_paper` (``hertzode paper --output DIR [--quick]``) answers the paper's
questions for steel grains (d = 5 mm, v0 = 0.1 m/s) and writes, in ``DIR``:

``first_maximum.nc``
    F_A against the chain length N (dims ``stiffness_ratio`` x ``n_grains``), and per
    wall stiffness k0/kg (dim ``stiffness_ratio``): ``n_max_simulated`` (the shortest
    chain whose F_A is the long-chain F_A within 1e-6,
    :func:`hertzode.studies.analysis.n_max_simulated`), ``n_max_theory`` (Eq. 7 with the
    measured ``v_max``), tau_0 simulated and from Eq. (2), the leading wave's speed and
    Nesterenko's.
``light_impurity.nc``, ``heavy_impurity.nc``
    F_A and F_B (:func:`hertzode.studies.analysis.collision_forces`) of a 20-grain chain on a
    steel wall against the impurity's mass ratio (at position 5) and against its
    position (at mass ratio 0.5, resp. 2).
``runs/*.nc``
    Three full results (mono, light, heavy impurity at grain 5) as archives.
``tables.md``
    The tables in markdown.

Every run uses the reference integrator at its default rtol = 1e-12; runs that only
need events sample t = 0 alone (events are exact and one pass is cheapest); runs are
sequential.  Measured on the 2-core development machine: the full study takes about
32 s (about 150 runs, up to 102 grains), ``--quick`` about 5 s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from ..api import solve_reference
from ..model.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall
from ..model.system import TAU0_CONSTANT, build_system
from . import analysis as an

__all__ = [
    "FULL",
    "QUICK",
    "StudyGrid",
    "first_maximum_study",
    "impurity_study",
    "markdown_tables",
    "paper_case",
    "run_paper",
]

DIAMETER = 5.0e-3
V0 = 0.1
NMAX_RTOL = 1e-6


@dataclass(frozen=True)
class StudyGrid:
    """What the study computes.

    Attributes
    ----------
    stiffness_ratios : tuple of float
        Wall stiffnesses k0 / k_g.
    lengths : tuple of int
        Chain lengths of the F_A table.
    max_length : int
        Longest chain tried while looking for n_max.
    wave_length : int
        Chain length of the sampled runs that measure v_max and the wave speed.
    impurity_length, impurity_position : int
        Chain and default impurity position of the impurity studies.
    light_ratios, heavy_ratios : tuple of float
        Impurity mass ratios m_1 / m.
    light_ratio, heavy_ratio : float
        Mass ratio used when the position varies.
    positions : tuple of int
        Impurity positions (1 = at the wall).
    archives : bool
        Also write three full results under ``runs/``.
    """

    stiffness_ratios: tuple[float, ...]
    lengths: tuple[int, ...]
    max_length: int
    wave_length: int
    impurity_length: int
    impurity_position: int
    light_ratios: tuple[float, ...]
    heavy_ratios: tuple[float, ...]
    light_ratio: float
    heavy_ratio: float
    positions: tuple[int, ...]
    archives: bool = True


FULL = StudyGrid(
    stiffness_ratios=tuple(float(x) for x in np.geomspace(0.01, 100.0, 9)),
    lengths=(*range(1, 13), 20),
    max_length=240,
    wave_length=20,
    impurity_length=20,
    impurity_position=5,
    light_ratios=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
    heavy_ratios=(1.0, 1.25, 1.5, 2.0, 3.0, 5.0, 10.0),
    light_ratio=0.5,
    heavy_ratio=2.0,
    positions=tuple(range(1, 20)),
)

QUICK = StudyGrid(
    stiffness_ratios=(0.1, 1.0, 10.0),
    lengths=(1, 2, 3, 4, 6, 12),
    max_length=60,
    wave_length=20,
    impurity_length=20,
    impurity_position=5,
    light_ratios=(0.25, 0.5, 1.0),
    heavy_ratios=(1.0, 2.0, 4.0),
    light_ratio=0.5,
    heavy_ratio=2.0,
    positions=(2, 5, 8),
    archives=False,
)


def _attrs(units: str, long_name: str) -> dict:
    return {"units": units, "long_name": long_name}


def grain_stiffness() -> float:
    """k_g of two of the paper's steel grains, N/m^1.5 (about 5.1e9)."""
    return float(build_system(paper_case(2, wall=Wall(material=STEEL))).k_grain)


def paper_case(
    n: int,
    *,
    wall: Wall | None = None,
    stiffness_ratio: float | None = None,
    impurity: tuple[int, float] | None = None,
    v0: float = V0,
    output: OutputOptions | None = None,
    end_time: float | None = None,
) -> Case:
    """A chain of ``n`` of the paper's steel grains (d = 5 mm) hitting a wall at ``v0``.

    Parameters
    ----------
    n : int
        Number of grains.
    wall : Wall, optional
        The wall; or give ``stiffness_ratio`` k0 / k_g.  Default: a steel wall.
    impurity : (position, mass_ratio), optional
        One grain of another mass.
    v0 : float
        Impact speed, m/s.
    output : OutputOptions, optional
        Default: sample t = 0 only (events are all that is needed).
    end_time : float, optional
        End of the run, s (default: the end of the collision).
    """
    if wall is not None and stiffness_ratio is not None:
        raise ValueError("give `wall` or `stiffness_ratio`, not both")
    chain = Chain.mono(n, DIAMETER, STEEL)
    if stiffness_ratio is not None:
        if not (math.isfinite(stiffness_ratio) and stiffness_ratio > 0):
            raise ValueError(f"`stiffness_ratio` must be finite and > 0, got {stiffness_ratio!r}")
        k_g = build_system(
            Case(
                chain=Chain.mono(2, DIAMETER, STEEL),
                wall=Wall(rigid=True),
                initial=InitialState(velocity=v0),
            )
        ).k_grain
        wall = Wall(stiffness=stiffness_ratio * k_g)
    if wall is None:
        wall = Wall(material=STEEL)
    if impurity is not None:
        chain = chain.with_impurity(int(impurity[0]), mass_ratio=float(impurity[1]))
    return Case(
        chain=chain,
        wall=wall,
        initial=InitialState(velocity=v0),
        output=output if output is not None else OutputOptions(times=(0.0,)),
        end_time=end_time,
        title=f"hertzode paper study: N = {n}",
    )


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
    for name, (units, long_name) in meta.items():
        ds_out[name].attrs.update(_attrs(units, long_name))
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
            out[var].attrs.update(_attrs(meta[name][0], f"{meta[name][1]}, {where}"))
    out["mass_ratio"].attrs.update(_attrs("1", "impurity mass / grain mass"))
    out["position"].attrs.update(_attrs("1", "impurity position, 1 = grain at the wall"))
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


# ------------------------------------------------------------------ output
def _write_table(ds: xr.Dataset, path: Path, seconds: float, overwrite: bool) -> None:
    """Atomic netCDF write (:func:`hertzode.io.archive.write_netcdf`)."""
    from ..io.archive import global_attributes, write_netcdf

    out = ds.copy()
    out.attrs = global_attributes({**ds.attrs, "method": "paper", "solve_seconds": seconds})
    write_netcdf(out, path, overwrite=overwrite)


def _f(x: float, fmt: str = ".6g") -> str:
    return "-" if not np.isfinite(x) else format(float(x), fmt)


def markdown_tables(first: xr.Dataset, light: xr.Dataset, heavy: xr.Dataset) -> str:
    """The study's tables in markdown."""
    lines: list[str] = []
    ratios = first["stiffness_ratio"].values
    lines.append("### F_A (N) against the chain length N, v0 = 0.1 m/s\n")
    lines.append("| N | " + " | ".join(f"k0/kg = {r:.3g}" for r in ratios) + " |")
    lines.append("|---:|" + "---:|" * ratios.size)
    for i, n in enumerate(first["n_grains"].values):
        row = " | ".join(_f(first["F_A"].values[r, i], ".7g") for r in range(ratios.size))
        lines.append(f"| {n} | {row} |")
    lines.append(
        "| ref. | "
        + " | ".join(
            f"{_f(first['F_A_limit'].values[r], '.7g')} (N={int(first['reference_length'][r])})"
            for r in range(ratios.size)
        )
        + " |"
    )
    cls = {0: "-", 1: "rigid", 2: "soft"}
    lines.append(f"\n### n_max: simulated (F_A within {first.attrs['n_max_rtol']:g}) and Eq. (7)\n")
    lines.append(
        "| k0/kg | v_max/v0 | n_max Eq. (7) | class Eq. (7) | n_max simulated | class sim. "
        "| tau0 sim. (µs) | tau0 Eq. (2) 1.47 (µs) | tau0 Eq. (2) exact (µs) "
        "| wave speed (m/s) | Nesterenko (m/s) |"
    )
    lines.append("|" + "---:|" * 11)
    for r, ratio in enumerate(ratios):
        g = first.isel(stiffness_ratio=r)
        nm = g["n_max_simulated"].values
        nm_text = str(int(nm)) if np.isfinite(nm) else f"> {int(g['reference_length'])}"
        lines.append(
            f"| {ratio:.4g} | {float(g['v_max']) / V0:.4f} | {float(g['n_max_theory']):.3f} "
            f"| {cls[int(g['wall_class'])]} | {nm_text} "
            f"| {cls[int(g['wall_class_simulated'])]} "
            f"| {float(g['tau0_simulated']) * 1e6:.6f} | {float(g['tau0_paper']) * 1e6:.6f} "
            f"| {float(g['tau0_exact']) * 1e6:.6f} | {float(g['wave_speed']):.2f} "
            f"| {float(g['nesterenko_speed']):.2f} |"
        )
    for name, ds in (("Light", light), ("Heavy", heavy)):
        lines.append(
            f"\n### {name} impurity, {ds.attrs['n_grains']}-grain steel chain on a steel wall "
            f"(mono chain: F_A = {ds.attrs['F_A_mono']:.6g} N, largest later maximum "
            f"{ds.attrs['F_later_mono']:.6g} N)\n"
        )
        lines.append(
            f"Against the mass ratio (impurity at grain {ds.attrs['impurity_position']}):\n"
        )
        lines.append("| m1/m | F_A (N) | F_B (N) | t_B (µs) | restitution |")
        lines.append("|---:|---:|---:|---:|---:|")
        for i, x in enumerate(ds["mass_ratio"].values):
            lines.append(
                f"| {x:g} | {_f(ds['F_A_mass_ratio'].values[i])} | "
                f"{_f(ds['F_B_mass_ratio'].values[i])} | "
                f"{_f(ds['t_B_mass_ratio'].values[i] * 1e6, '.2f')} | "
                f"{_f(ds['restitution_mass_ratio'].values[i], '.4f')} |"
            )
        lines.append(f"\nAgainst the position (mass ratio {ds.attrs['position_mass_ratio']:g}):\n")
        lines.append("| position | F_A (N) | F_B (N) | t_B (µs) | restitution |")
        lines.append("|---:|---:|---:|---:|---:|")
        for i, x in enumerate(ds["position"].values):
            lines.append(
                f"| {x} | {_f(ds['F_A_position'].values[i])} | "
                f"{_f(ds['F_B_position'].values[i])} | "
                f"{_f(ds['t_B_position'].values[i] * 1e6, '.2f')} | "
                f"{_f(ds['restitution_position'].values[i], '.4f')} |"
            )
    return "\n".join(lines) + "\n"


OUTPUTS = ("first_maximum.nc", "light_impurity.nc", "heavy_impurity.nc", "tables.md")


def _figures(out: Path, first: xr.Dataset, tables: dict, runs: dict) -> dict[str, Path]:
    """PNG figures of the study under ``out/figures`` (skipped without matplotlib)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return {}
    from . import plot

    folder = out / "figures"
    figs = {"first_maximum": plot.first_maximum_figure(first)}
    for kind in ("light", "heavy"):
        figs[f"{kind}_impurity"] = plot.impurity_figure(tables[kind])
    for name, ds in runs.items():
        for fig_name, fig in plot.figures_for(ds).items():
            figs[f"{name}-{fig_name}"] = fig
    written = plot.save_figures(figs, folder)
    return {f"figures/{p.name}": p for p in written.values()}


def run_paper(
    output: str | Path,
    *,
    quick: bool = False,
    overwrite: bool = False,
    log: Callable[[str], None] | None = None,
) -> dict[str, Path]:
    """Regenerate the paper's study into the folder ``output``.

    Parameters
    ----------
    output : str or Path
        Folder for the files (created if its parent exists).
    quick : bool
        The reduced :data:`QUICK` grid (~5 s) instead of :data:`FULL` (~32 s).
    overwrite : bool
        Replace existing files.
    log : callable, optional
        Takes progress lines.

    Returns
    -------
    dict
        Output name -> path.  Each netCDF table records its computing time in the
        ``solve_seconds`` attribute (left out when SOURCE_DATE_EPOCH is set).
    """
    from ..io.archive import write_archive, write_atomic

    out = Path(output)
    if out.exists() and not out.is_dir():
        raise ValueError(f"`output` must be a folder, got the file {out}")
    if not out.exists():
        if not out.parent.is_dir():
            raise ValueError(f"cannot create {out}: folder {out.parent} does not exist")
        out.mkdir()
    names = list(OUTPUTS)
    grid = QUICK if quick else FULL
    if grid.archives:
        names += ["runs/mono.nc", "runs/light.nc", "runs/heavy.nc"]
    existing = [n for n in names if (out / n).exists()]
    if existing and not overwrite:
        raise ValueError(f"{out} already holds {existing}; pass --overwrite to replace them")
    paths: dict[str, Path] = {}
    t0 = time.perf_counter()
    first = first_maximum_study(grid, log=log)
    t1 = time.perf_counter()
    _write_table(first, out / "first_maximum.nc", t1 - t0, overwrite)
    tables = {"first": first}
    for kind in ("light", "heavy"):
        ts = time.perf_counter()
        tables[kind] = impurity_study(kind, grid)
        seconds = time.perf_counter() - ts
        _write_table(tables[kind], out / f"{kind}_impurity.nc", seconds, overwrite)
        if log:
            log(f"{kind} impurity study done")
    runs: dict[str, xr.Dataset] = {}
    if grid.archives:
        (out / "runs").mkdir(exist_ok=True)
        step = OutputOptions(samples=2000)
        for name, imp in (
            ("mono", None),
            ("light", (grid.impurity_position, grid.light_ratio)),
            ("heavy", (grid.impurity_position, grid.heavy_ratio)),
        ):
            ds = solve_reference(paper_case(grid.impurity_length, impurity=imp, output=step))
            runs[name] = ds
            paths[f"runs/{name}.nc"] = write_archive(
                ds, out / "runs" / f"{name}.nc", overwrite=overwrite
            )
    paths.update(_figures(out, first, tables, runs))
    text = markdown_tables(first, tables["light"], tables["heavy"])
    elapsed = time.perf_counter() - t0
    text += f"\nComputed in {elapsed:.1f} s ({'quick' if quick else 'full'} grid).\n"
    md = out / "tables.md"
    write_atomic(md, lambda tmp: tmp.write_text(text, encoding="utf-8"), overwrite=overwrite)
    paths.update(
        {
            "first_maximum.nc": out / "first_maximum.nc",
            "light_impurity.nc": out / "light_impurity.nc",
            "heavy_impurity.nc": out / "heavy_impurity.nc",
            "tables.md": md,
        }
    )
    return paths
