"""How time and memory grow with the chain's length on the default backend.

    python benchmarks/scaling.py [--sizes 500 1000 2000 5000 10000]
        [--json benchmarks/results/scaling.json]

Each size runs as its own process (after one unmeasured 400-grain run that makes or
checks numba's cache), ``hertzode run`` of the barely touching steel chain
on a steel wall (cases/long/mono-steel-10000.toml with its count changed) to the end of
the collision, with no backend option.  Prints, per N: the whole process's wall time and
peak memory (the child's maximum resident set), the backend "auto" chose, the steps,
the events, the openings and the wall-force maxima, the energy error, and what the
paper's velocity Verlet at dt = 1e-8 s would take for the same chain to the same end:
its time per step, measured in the same process after the run (the fastest of three
runs of ``VERLET_STEPS`` steps of hertzode's Verlet kernel on that chain), times the
steps to the end; then the ratio
of the two, and the exponents p of time ~ N^p and memory ~ N^p fitted (least squares in
log-log) over the sizes run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hertzode.integrate.events import FORCE_MAXIMUM, OPEN

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "long" / "mono-steel-10000.toml"

#: steps of the Verlet kernel timed after each run, and their time step (s)
VERLET_STEPS = 5000
VERLET_DT = 1e-8

CHILD = r"""
import json, resource, sys, time
from hertzode.cli.main import main
code = main(["run", sys.argv[1], "-o", sys.argv[2], "--overwrite", "--quiet"])
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
# the paper's Verlet on the same chain, in the same process
t_verlet = time.perf_counter()
from hertzode.integrate.verlet import integrate_verlet
from hertzode.io.cases import load_case
from hertzode.model import build_system
system = build_system(load_case(sys.argv[1]))
dt, steps = float(sys.argv[4]), int(sys.argv[3])
integrate_verlet(system, dt, end_time=10 * dt)  # numba's cache loaded
per_step = float("inf")
for _ in range(3):  # the fastest of three: the kernel's own cost, not the machine's noise
    t = time.perf_counter()
    raw = integrate_verlet(system, dt, end_time=steps * dt)
    per_step = min(per_step, (time.perf_counter() - t) / raw.counters["steps"])
print(json.dumps({"code": code, "peak_kib": peak, "verlet_step": per_step,
                  "verlet_timing": time.perf_counter() - t_verlet}))
"""


def run_one(n: int, folder: Path) -> dict:
    case = folder / f"mono-{n}.toml"
    case.write_text(CASE.read_text().replace("count = 10000", f"count = {n}"))
    out = folder / f"mono-{n}.nc"
    t = time.perf_counter()
    child = subprocess.run([sys.executable, "-c", CHILD, str(case), str(out),
                            str(VERLET_STEPS), repr(VERLET_DT)],
                           capture_output=True, text=True, check=False)  # fmt: skip
    wall = time.perf_counter() - t
    if child.returncode != 0:
        raise SystemExit(f"N = {n} failed:\n{child.stderr}")
    info = json.loads(child.stdout.strip().splitlines()[-1])
    wall -= info["verlet_timing"]  # the run's whole process, without the Verlet timing
    import xarray as xr

    with xr.open_dataset(out) as ds:
        kinds = ds["event_kind"].values
        row = {
            "n": n,
            "seconds": wall,
            "peak_mib": info["peak_kib"] / 1024.0,
            "backend": ds.attrs["cvode_backend"],
            "steps": int(ds.attrs["count_steps"]),
            "events": int(kinds.size),
            "openings": int((kinds == OPEN).sum()),
            "force_maxima_wall": int(
                ((kinds == FORCE_MAXIMUM) & (ds["event_contact"].values == 0)).sum()
            ),
            "energy_error": float(ds.attrs["energy_error"]),
            "end_time": float(ds.attrs["end_time"]),
            "verlet_step_seconds": info["verlet_step"],
        }
        row["verlet_seconds"] = info["verlet_step"] * row["end_time"] / VERLET_DT
        row["over_verlet"] = wall / row["verlet_seconds"]
    out.unlink()
    return row


def exponent(x, y) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0]) if len(x) > 1 else float("nan")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 2000, 5000, 10000])
    p.add_argument("--json", type=Path)
    a = p.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="hertzode-scaling-"))
    # a first, unmeasured run: numba's cache is made or checked once (after a change of
    # hertzode's sources the first process compiles its kernels for about 30 s)
    run_one(400, folder)
    rows = []
    head = f"{'N':>6} {'s':>9} {'MiB':>8} {'backend':>9} {'steps':>10} {'events':>9}"
    print(f"{head} {'openings':>9} {'wall maxima':>11} {'energy err':>10} "
          f"{'Verlet s':>9} {'/ Verlet':>8}")  # fmt: skip
    for n in a.sizes:
        r = run_one(n, folder)
        rows.append(r)
        print(f"{r['n']:6d} {r['seconds']:9.2f} {r['peak_mib']:8.0f} {r['backend']:>9} "
              f"{r['steps']:10d} {r['events']:9d} {r['openings']:9d} "
              f"{r['force_maxima_wall']:11d} {r['energy_error']:10.1e} "
              f"{r['verlet_seconds']:9.1f} {r['over_verlet']:8.3f}", flush=True)  # fmt: skip
    ns = [r["n"] for r in rows]
    print(f"time ~ N^{exponent(ns, [r['seconds'] for r in rows]):.2f}, "
          f"memory ~ N^{exponent(ns, [r['peak_mib'] for r in rows]):.2f} "
          f"(fitted over N = {', '.join(map(str, ns))})")  # fmt: skip
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
