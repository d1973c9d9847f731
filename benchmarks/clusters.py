"""The "clusters" backend against the direct backend on barely-touching chains.

Run from the repository root::

    python benchmarks/clusters.py                 # N = 20, 200 (a few seconds)
    python benchmarks/clusters.py --n 2000        # about 4 minutes (both backends)
    python benchmarks/clusters.py --n 2000 --only clusters

Each run goes to the chain's own end at the default tolerance, one sample.  Prints a
table (seconds of the solve, steps, restarts, events, CVODE memories, largest
final-velocity difference between the backends in units of v0, energy error) and
writes it to benchmarks/results/clusters.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from work_precision import V0, chain_case

from hertzode.api import solve_reference


def one(n: int, backend: str) -> dict:
    t0 = time.perf_counter()
    ds = solve_reference(chain_case(n, backend=backend))
    wall = time.perf_counter() - t0
    return {
        "n": n,
        "backend": backend,
        "seconds": ds.attrs["solve_seconds"],
        "wall_seconds": wall,
        "steps": int(ds.attrs["count_steps"]),
        "restarts": int(ds.attrs["count_restarts"]),
        "events": int(ds.attrs["count_events"]),
        "memories": int(ds.attrs.get("count_cvode_memories", 1)),
        "energy_error": float(ds.attrs["energy_error"]),
        "end_time": float(ds.attrs["end_time"]),
        "final_velocity": ds.final_velocity.values.tolist(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[20, 200])
    ap.add_argument("--only", choices=["clusters", "direct"])
    args = ap.parse_args()
    solve_reference(chain_case(20, backend="clusters"))  # compile / load the caches
    solve_reference(chain_case(20, backend="direct"))
    backends = [args.only] if args.only else ["direct", "clusters"]
    rows = []
    print("| N | backend | solve s | steps | restarts | events | memories | dv/v0 | energy error |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for n in args.n:
        runs = {b: one(n, b) for b in backends}
        for b, r in runs.items():
            other = runs.get("direct" if b == "clusters" else "clusters")
            dv = (
                np.abs(np.subtract(r["final_velocity"], other["final_velocity"])).max() / V0
                if other
                else float("nan")
            )
            r["dv_over_v0"] = float(dv)
            print(
                f"| {n} | {b} | {r['seconds']:.3f} | {r['steps']:,} | {r['restarts']:,} | "
                f"{r['events']:,} | {r['memories']} | {dv:.1e} | {r['energy_error']:.1e} |"
            )
            rows.append({k: v for k, v in r.items() if k != "final_velocity"})
    out = Path(__file__).parent / "results" / "clusters.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")
    print(f"written: {out}")


if __name__ == "__main__":
    main()
