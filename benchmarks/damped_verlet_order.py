"""Observed order of velocity Verlet on damped chains, both damping velocities.

Run: ``python benchmarks/damped_verlet_order.py [--dt 4e-8 2e-8 ...]``.  For each case
of ``cases/damped/`` (the paper's 20-grain steel chain at 0.1 m/s, one damping model
each), the reference at the case's rtol (1e-12) and Verlet at each step with
``damping_velocity = "half_step"`` (LAMMPS's: the damping force from the half-step
velocities) and ``"implicit"`` (from v(t + dt), solved per step).  Prints, per model and
step, the largest final-velocity error over v0 and the observed order
log2(e(dt) / e(dt/2)) between successive steps, and writes
``benchmarks/results/damped_verlet_order.json``.  About a minute on one core.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
from pathlib import Path

import numpy as np

from hertzode.api import solve_reference, solve_verlet
from hertzode.io.cases import load_case
from hertzode.model import build_system
from hertzode.model.params import OutputOptions

ROOT = Path(__file__).resolve().parent.parent
CASES = sorted((ROOT / "cases" / "damped").glob("*.toml"))
STEPS = (4e-8, 2e-8, 1e-8, 5e-9, 2.5e-9)
VARIANTS = ("half_step", "implicit")


def errors(case, dts) -> dict[str, list[float]]:
    """The largest |v_Verlet - v_ref| / v0 of the final velocities at each step."""
    case = case.replace(output=OutputOptions(times=(0.0,)))
    ref = solve_reference(case)["final_velocity"].values
    v0 = float(np.abs(build_system(case).velocity0).max())
    out = {}
    for variant in VARIANTS:
        out[variant] = [
            float(
                np.abs(
                    solve_verlet(case, dt, damping_velocity=variant)["final_velocity"].values - ref
                ).max()
            )
            / v0
            for dt in dts
        ]
    return out


def orders(errs: list[float]) -> list[float]:
    """log2 of successive error ratios (the steps halve)."""
    return [math.log2(a / b) for a, b in itertools.pairwise(errs)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", type=float, nargs="+", default=list(STEPS))
    args = parser.parse_args()
    rows = []
    head = ("model", "dt (s)", "half_step", "order", "implicit", "order")
    print("{:<14} {:>9} {:>11} {:>6} {:>11} {:>6}".format(*head))
    for path in CASES:
        case = load_case(path)
        model = case.damping.model
        errs = errors(case, args.dt)
        o = {v: [math.nan, *orders(errs[v])] for v in VARIANTS}
        for i, dt in enumerate(args.dt):
            row = {"model": model, "coefficient": case.damping.coefficient, "dt": dt}
            for v in VARIANTS:
                row[v] = errs[v][i]
                row[f"{v}_order"] = o[v][i]
            rows.append(row)
            print(
                f"{model:<14} {dt:>9.3g} {errs['half_step'][i]:>11.3e} "
                f"{o['half_step'][i]:>6.2f} {errs['implicit'][i]:>11.3e} {o['implicit'][i]:>6.2f}"
            )
    results = ROOT / "benchmarks" / "results"
    results.mkdir(exist_ok=True)
    out = {"machine": os.uname().nodename, "cpus": os.cpu_count(), "rows": rows}
    (results / "damped_verlet_order.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
