"""Where one CVODE per cluster ("clusters") overtakes one CVODE for the chain ("direct"):
solve time of both on the same chains, by chain length and by the kind of chain.

    python benchmarks/backend_choice.py [--sizes 20 50 100 200 500 1000] [--repeat 1]
        [--json benchmarks/results/backend_choice.json]

Kinds: steel grains of 5 mm at 0.1 m/s on a steel wall, barely touching; precompressed
(every contact closed with an overlap of 1e-7 m, the wall's too); with gaps (1e-6 m
between neighbours); mixed speeds (0.05 to 0.15 m/s, alternating).  Each run goes to
the end of the barely touching chain's collision of the same N (gaps and mixed speeds
leave pairs that meet again much later), with the case's defaults (rtol 1e-12).  The
solve time is the CPU time of ``solve_reference`` (numba's machine code already loaded;
best of ``--repeat``).  Prints one row per (kind, N) with both times and clusters /
direct, and, per kind, the smallest N from which clusters was faster at every larger
size measured.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import hertzode as hz

KINDS = {
    "barely touching": lambda n: hz.InitialState(velocity=0.1),
    "precompressed": lambda n: hz.InitialState(velocity=0.1, overlap=1e-7, wall_overlap=1e-7),
    "gaps": lambda n: hz.InitialState(velocity=0.1, gap=1e-6),
    "mixed speeds": lambda n: hz.InitialState(
        velocity=tuple(0.05 + 0.1 * (i % 2) for i in range(n))
    ),
}


def solve_time(n: int, kind: str, backend: str, repeat: int, end=None) -> tuple[float, int, float]:
    """Best CPU time of ``repeat`` solves, the events and the end time reached."""
    case = hz.Case(
        chain=hz.Chain.mono(n, 5e-3, hz.STEEL),
        wall=hz.Wall(material=hz.STEEL),
        initial=KINDS[kind](n),
        reference=hz.ReferenceOptions(backend=backend),
        output=hz.OutputOptions(times=(0.0,)),
        end_time=end,
    )
    best, events = float("inf"), 0
    for _ in range(repeat):
        t = time.process_time()
        ds = hz.solve_reference(case)
        best = min(best, time.process_time() - t)
        events = int(ds.sizes.get("event", 0))
    return best, events, float(ds.attrs["end_time"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[20, 50, 100, 200, 500, 1000])
    p.add_argument("--kinds", nargs="+", default=list(KINDS), choices=list(KINDS))
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--json", type=Path)
    a = p.parse_args()
    solve_time(5, "barely touching", "direct", 1)  # load the compiled code of both
    solve_time(5, "barely touching", "clusters", 1)
    rows = []
    print(f"{'kind':16s} {'N':>6s} {'direct s':>10s} {'clusters s':>11s} {'ratio':>7s} events")
    ends = {}
    for kind in a.kinds:
        for n in a.sizes:
            if n not in ends:  # every kind runs as long as the barely touching chain
                ends[n] = solve_time(n, "barely touching", "direct", 1)[2]
            td, ev, _ = solve_time(n, kind, "direct", a.repeat, ends[n])
            tc, ev_c, _ = solve_time(n, kind, "clusters", a.repeat, ends[n])
            rows.append({"kind": kind, "n": n, "direct": td, "clusters": tc, "events": ev,
                         "events_clusters": ev_c})  # fmt: skip
            print(f"{kind:16s} {n:6d} {td:10.3f} {tc:11.3f} {tc / td:7.3f} {ev}", flush=True)
    print("clusters faster from (at every larger N measured):")
    for kind in a.kinds:
        mine = [r for r in rows if r["kind"] == kind]
        start = None
        for r in reversed(mine):
            if r["clusters"] < r["direct"]:
                start = r["n"]
            else:
                break
        print(f"  {kind:16s} {start if start is not None else 'never (in these sizes)'}")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
