"""What the commands print on stdout: a result's summary, a comparison report's table."""

from __future__ import annotations

import xarray as xr

from ..integrate.events import CLOSE, FORCE_MAXIMUM, OPEN, RELOAD, UNLOAD
from ..io.dataset import event_kind_counts
from ..studies.verify import ERROR_METRICS


def result_summary(ds: xr.Dataset) -> str:
    """A result's global attributes and event counts, one aligned line each."""
    counts = event_kind_counts(ds)  # in slices: a long table is never read whole
    closed, opened, maxima = (counts.get(kind, 0) for kind in (CLOSE, OPEN, FORCE_MAXIMUM))
    free = ds.attrs.get("wall") == "none"
    wall = (
        "none (a free chain)"
        if free
        else f"k0 = {ds.attrs['k0']:.6g} N/m^1.5, k0/kg = {ds.attrs['k0_over_kg']:.6g}"
    )
    lines = [
        f"title            {ds.attrs['title']}",
        f"grains           N = {ds.attrs['n_grains']}",
        f"wall             {wall}",
        f"end time         {ds.attrs['end_time']:.12g} s "
        f"({'collision over' if ds.attrs['collision_ended'] else 'end time reached'})",
        f"events           {ds.sizes.get('event', 0)} "
        f"({closed} close, {opened} open, {maxima} force maxima"
        + (
            f", {counts.get(UNLOAD, 0)} unload, {counts.get(RELOAD, 0)} reload)"
            if counts.get(UNLOAD, 0) or counts.get(RELOAD, 0)
            else ")"
        ),
        *(
            []
            if free
            else [
                f"largest F_wall   {ds.attrs['largest_wall_force']:.12g} N at "
                f"{ds.attrs['largest_wall_force_time']:.12g} s"
            ]
        ),
        f"energy error     {ds.attrs['energy_error']:.3e} (relative"
        + (", dissipated energy included)" if "energy_dissipated" in ds.attrs else ")"),
        *(
            [
                f"dissipated       {ds.attrs['energy_dissipated']:.12g} J "
                f"({ds.attrs['energy_dissipated'] / ds.attrs['initial_energy']:.6g} of the "
                "initial energy)"
            ]
            if "energy_dissipated" in ds.attrs
            else []
        ),
        *(
            [f"backend          {ds.attrs['cvode_backend']}: {ds.attrs['cvode_backend_reason']}"]
            if "cvode_backend_reason" in ds.attrs
            else []
        ),
        f"solve time       {ds.attrs['solve_seconds']:.3f} s, "
        f"{ds.attrs.get('count_steps', '?')} steps"
        + (
            f", {ds.attrs['count_rhs_calls']} rhs calls"
            if "count_rhs_calls" in ds.attrs
            else f" of dt = {ds.attrs.get('dt', float('nan')):.6g} s"
        ),
    ]
    return "\n".join(lines)


def report_table(report: xr.Dataset) -> str:
    """The errors of a comparison or convergence report, one line each."""
    names = list(ERROR_METRICS)
    short = [n.removeprefix("largest_") for n in names]
    if "dt" in report.dims:
        lines = [f"{'dt [s]':>10} " + " ".join(f"{n:>33}" for n in short)]
        for i, dt in enumerate(report["dt"].values):
            row = " ".join(f"{float(report[n].values[i]):33.3e}" for n in names)
            lines.append(f"{dt:10.3e} {row}")
        lines.append(
            f"{'order':>10} " + " ".join(f"{float(report[ERROR_METRICS[n]]):33.3f}" for n in names)
        )
        lines.append(
            f"Richardson (order {report.attrs['richardson_order']:g}) final velocity: error "
            f"{float(report['richardson_final_velocity_error']):.3e} v0; estimated error of "
            f"the smallest step {float(report['richardson_error_estimate']):.3e} v0"
        )
        lines.append(
            "errors: velocity / v0, wall force / peak wall force, time / T, contact force / "
            "peak contact force"
        )
        return "\n".join(lines)
    return "\n".join(f"{n:<34} {float(report[m]):.3e}" for n, m in zip(short, names, strict=True))
