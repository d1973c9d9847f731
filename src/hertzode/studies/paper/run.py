"""``hertzode paper``: the study's tables, archives, figures and markdown in a folder."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import xarray as xr

from ...api import solve_reference
from ...io.archive import write_archive, write_atomic
from ...model.params import OutputOptions
from .. import plot
from ..cf import write_table
from .damped import damped_study
from .grid import FULL, QUICK, V0, paper_case
from .study import first_maximum_study, impurity_study


def _write_table(ds: xr.Dataset, path: Path, seconds: float, overwrite: bool) -> None:
    """A table of the study as netCDF (method ``paper``, its computing time)."""
    write_table(ds, path, {"method": "paper", "solve_seconds": seconds}, overwrite=overwrite)


def _f(x: float, fmt: str = ".6g") -> str:
    return "-" if not np.isfinite(x) else format(float(x), fmt)


def markdown_tables(
    first: xr.Dataset, light: xr.Dataset, heavy: xr.Dataset, damped: xr.Dataset | None = None
) -> str:
    """The study's tables in markdown (the damped study's too, if given)."""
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
    if damped is not None:
        lines += _damped_lines(damped)
    return "\n".join(lines) + "\n"


def _damped_lines(damped: xr.Dataset) -> list[str]:
    """The damped study in markdown: F_A and the restitution against N."""
    model = damped.attrs.get("damping_model", "")
    cs = damped["damping_coefficient"].values
    lines = [f"\n### With {model} damping: F_A (N) / centre-of-mass restitution against N\n"]
    lines.append("| N | " + " | ".join("undamped" if c == 0 else f"c = {c:g}" for c in cs) + " |")
    lines.append("|---:|" + "---:|" * cs.size)
    for j, n in enumerate(damped["n_grains"].values):
        cells = (
            f"{_f(damped['F_A'].values[i, j], '.6g')} / {_f(damped['restitution'].values[i, j])}"
            for i in range(cs.size)
        )
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


OUTPUTS = (
    "first_maximum.nc", "light_impurity.nc", "heavy_impurity.nc", "damped.nc", "tables.md",
)  # fmt: skip


def _figures(out: Path, first: xr.Dataset, tables: dict, runs: dict) -> dict[str, Path]:
    """PNG figures of the study under ``out/figures`` (skipped without matplotlib)."""
    if not plot.has_matplotlib():
        return {}
    folder = out / "figures"
    figs = {"first_maximum": plot.first_maximum_figure(first)}
    for kind in ("light", "heavy"):
        figs[f"{kind}_impurity"] = plot.impurity_figure(tables[kind])
    figs["damped"] = plot.damped_figure(tables["damped"])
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
    ts = time.perf_counter()
    tables["damped"] = damped_study(grid.damped_lengths, log=log)
    _write_table(tables["damped"], out / "damped.nc", time.perf_counter() - ts, overwrite)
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
    text = markdown_tables(first, tables["light"], tables["heavy"], tables["damped"])
    elapsed = time.perf_counter() - t0
    text += f"\nComputed in {elapsed:.1f} s ({'quick' if quick else 'full'} grid).\n"
    md = out / "tables.md"
    write_atomic(md, lambda tmp: tmp.write_text(text, encoding="utf-8"), overwrite=overwrite)
    paths.update(
        {
            "first_maximum.nc": out / "first_maximum.nc",
            "light_impurity.nc": out / "light_impurity.nc",
            "heavy_impurity.nc": out / "heavy_impurity.nc",
            "damped.nc": out / "damped.nc",
            "tables.md": md,
        }
    )
    return paths
