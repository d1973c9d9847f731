"""What damping costs the reference: solve time of damped chains against the same
undamped chain, side by side in one process (CPU time of ``solve_reference``, best
of ``--repeat``), with the steps, the energy balance and the dissipated share.

    python benchmarks/damped_cost.py [--sizes 20 200] [--repeat 3]

The damped chains are those of ``cases/damped/`` (the paper's steel chain with each
model at its shipped coefficient) with their count changed, with and without
``limit``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hertzode.api import solve_reference
from hertzode.io.cases import case_from_text, load_case
from hertzode.model import Damping
from hertzode.model.options import OutputOptions

ROOT = Path(__file__).resolve().parents[1]


def timed(case, repeat: int):
    best, ds = float("inf"), None
    for _ in range(repeat):
        t = time.process_time()
        ds = solve_reference(case)
        best = min(best, time.process_time() - t)
    return best, ds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 200])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    files = sorted((ROOT / "cases" / "damped").glob("*.toml"))
    print(
        "| N | damping | limit | CPU s | / undamped | steps | events | energy error "
        "| dissipated / E(0) |"
    )
    print("|---:|---|---|---:|---:|---:|---:|---:|---:|")
    for n in args.sizes:
        text = files[0].read_text().replace("count = 20", f"count = {n}")
        base = case_from_text(text).replace(output=OutputOptions(samples=2))
        t0, ds0 = timed(base.replace(damping=Damping()), args.repeat)
        print(f"| {n} | none | - | {t0:.3f} | 1.00 | {ds0.attrs['count_steps']} | "
              f"{ds0.sizes['event']} | {ds0.attrs['energy_error']:.1e} | 0 |")  # fmt: skip
        for f in files:
            d = load_case(f).damping
            for limit in (False, True):
                case = base.replace(damping=Damping(d.model, d.coefficient, limit=limit))
                t, ds = timed(case, args.repeat)
                share = ds.attrs["energy_dissipated"] / ds.attrs["initial_energy"]
                print(f"| {n} | {d.model} {d.coefficient:g} | {str(limit).lower()} | {t:.3f} | "
                      f"{t / t0:.2f} | {ds.attrs['count_steps']} | {ds.sizes['event']} | "
                      f"{ds.attrs['energy_error']:.1e} | {share:.4f} |")  # fmt: skip


if __name__ == "__main__":
    main()
