"""Where a long chain's openings and closings happen, and what a split into clusters would save.

Run from the repository root::

    python benchmarks/event_structure.py              # 200 grains (about 1 s)
    python benchmarks/event_structure.py --n 2000     # about 3 minutes
    python benchmarks/event_structure.py --archive FILE.nc   # a finished run's event table

CVODE steps the whole chain at once, so every opening or closing restarts all N grains
and its short steps are paid by all of them.  A *cluster* is a run of grains joined by
closed contacts (the wall contact belongs to grain 1's); between events clusters do not
interact.  For every opening or closing this prints the size of the cluster it changes
(at an opening the cluster it splits, at a closing the two it joins), in windows of
time, and the ratio

    (events x N) / (sum over the events of the cluster size)

which is how much less restart work an integrator with one solver per cluster would do
(the cost of an event taken as proportional to the number of grains it restarts).  A
barely-touching mono-dispersed steel chain on a steel wall at 0.1 m/s, default tolerance.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

from hertzode.io.cases import case_from_json
from hertzode.model import build_system, initial_closed

sys.path.insert(0, str(Path(__file__).parent))

CLOSE, OPEN = 1, 2


def cluster_sizes(contact: np.ndarray, kind: np.ndarray, closed0: np.ndarray) -> np.ndarray:
    """Size (grains) of the cluster each opening or closing changes, shape (n_events,).

    Parameters
    ----------
    contact, kind : ndarray, shape (n_events,)
        The openings and closings in time order (contact j joins grains j and j + 1,
        1-based; contact 0 is the wall), kind 1 = close, 2 = open.
    closed0 : ndarray of bool, shape (N,)
        Contact modes at t = 0.
    """
    closed = closed0.copy()
    n = closed.size
    out = np.empty(contact.size, dtype=np.int64)
    for i, (j, k) in enumerate(zip(contact, kind, strict=True)):
        lo = j - 1  # 0-based grain on the wall side of contact j
        while lo >= 0 and closed[lo]:  # contact lo joins grains lo - 1 and lo
            lo -= 1
        hi = j  # 0-based grain on the far side
        while hi + 1 < n and closed[hi + 1]:
            hi += 1
        out[i] = min(hi, n - 1) - max(lo, 0) + 1
        closed[j] = k == CLOSE
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=200, help="grains (default 200)")
    parser.add_argument("--archive", type=Path, help="read the events of a finished run")
    parser.add_argument("--windows", type=int, default=10, help="time windows (default 10)")
    args = parser.parse_args()

    if args.archive is not None:
        from hertzode.io.archive import open_archive

        ds = open_archive(args.archive)
        seconds = float(ds.attrs.get("solve_seconds", float("nan")))
    else:
        from work_precision import chain_case

        from hertzode.api import solve_reference

        ds = solve_reference(chain_case(args.n))
        seconds = float(ds.attrs["solve_seconds"])
    n = int(ds.attrs["n_grains"])
    kind = ds["event_kind"].values
    switch = (kind == CLOSE) | (kind == OPEN)
    t = ds["event_time"].values[switch]
    j = ds["event_contact"].values[switch].astype(np.int64)
    k = kind[switch]
    closed0 = initial_closed(build_system(case_from_json(ds.attrs["case_json"]))) != 0
    size = cluster_sizes(j, k, closed0)
    end = float(ds.attrs["end_time"])
    print(
        f"N = {n}: {t.size} openings and closings, {int(ds.attrs.get('count_steps', 0))} "
        f"steps, run ends at {end:.4g} s, solve {seconds:.1f} s"
    )
    print(f"{'window (ms)':>17} {'events':>8} {'in clusters <50':>16} {'median size':>12}")
    edges = np.linspace(0.0, end, args.windows + 1)
    for a, b in itertools.pairwise(edges):
        m = (t >= a) & (t < b)
        if not m.any():
            print(f"{a * 1e3:7.2f} - {b * 1e3:7.2f} {0:8d}")
            continue
        small = (size[m] < 50).mean()
        print(
            f"{a * 1e3:7.2f} - {b * 1e3:7.2f} {m.sum():8d} {small:16.1%} {np.median(size[m]):12.0f}"
        )
    print(f"{'cluster size':>14} {'events':>8} {'grain-restarts':>15}")
    for lo, hi in ((1, 10), (10, 50), (50, 200), (200, 1000), (1000, 10**9)):
        m = (size >= lo) & (size < hi)
        if m.any():
            print(f"{lo:>6} - {min(hi - 1, n):<6} {m.sum():8d} {size[m].sum():15d}")
    total = int(size.sum())
    if total:
        print(
            f"restart work, one solver for the chain / one per cluster: "
            f"{t.size * n} / {total} = {t.size * n / total:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
