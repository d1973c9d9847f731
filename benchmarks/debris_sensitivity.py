"""How far apart two runs of a long chain end when their walls differ by a hair: the
debris' sensitivity, and so what one run of it can claim.

The barely touching steel chain of ``--n`` grains (``cases/long/mono-steel-2000.toml``
with another count) is run twice to the end of its collision by ``hertzode run``: with
its steel wall's stiffness k_0, and with k_0 (1 + dk) (``--dk``, default 1e-13: a
hundred times below the integration's own error).  Moving the wall leaves every grain's
start as it was (moving their velocities instead would open and close the barely
touching contacts before the wave arrives, events that one run has and the other not);
the difference enters at the wall and travels with the wave.  The two event tables
are then compared contact by contact: each contact's openings and closings in order,
matched while their kinds agree and their times lie within 1e-9 s; the table prints,
by time window, how many events match and how far apart their times are, then how many
contacts' sequences part, the runs' ends and their final velocities' largest
difference.

Two archives already written (any two runs of the same chain) are compared with
``--compare A.nc B.nc``.  Run from the repository root::

    python benchmarks/debris_sensitivity.py --n 2000          # about 2 x 1 minute
    python benchmarks/debris_sensitivity.py --n 5000          # about 2 x 8 minutes
    python benchmarks/debris_sensitivity.py --compare a.nc b.nc
"""

from __future__ import annotations

import argparse
import itertools
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hertzode.io.archive import open_archive
from hertzode.io.cases import load_case
from hertzode.model import build_system

ROOT = Path(__file__).resolve().parents[1]
BASE_CASE = ROOT / "cases" / "long" / "mono-steel-2000.toml"
#: event kinds in an archive's ``event_kind`` (:mod:`hertzode.integrate.events`)
CLOSE, OPEN = 1, 2
#: two matched events are the same event if their times lie this close, s
SAME = 1e-9
#: the time windows of the table, s
EDGES = (0.0, 0.02, 0.05, 0.08, 0.09, 0.095, 0.098, 0.1, 0.12, 0.2, 0.3, 1.0, np.inf)


def wall_stiffness() -> float:
    """k_0 of the base case's steel wall, N/m^1.5."""
    return float(build_system(load_case(BASE_CASE)).stiffness[0])


def case_text(n: int, k0: float) -> str:
    """The base case with ``n`` grains and a wall of stiffness ``k0`` (N/m^1.5)."""
    text = BASE_CASE.read_text()
    text = re.sub(r"(?m)^count = \d+", f"count = {n}", text)
    text = re.sub(r"(?m)^title = .*$", f'title = "{n}-grain steel chain, wall k_0 = {k0!r}"', text)
    text = re.sub(r"(?m)^rtol = .*$", "rtol = 1e-12\nmax_events = 1000000000", text)
    wall = text.index("[wall]")
    text = text[:wall] + re.sub(
        r'(?m)^material = "steel"', f"stiffness = {k0!r}", text[wall:], count=1
    )
    return text


def run_case(text: str, path: Path) -> float:
    """``hertzode run`` of the case ``text`` into ``path``; the whole process's time, s."""
    toml = path.with_suffix(".toml")
    toml.write_text(text)
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "hertzode", "run", str(toml), "-o", str(path), "--quiet"]
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def openings_and_closings(path: Path) -> dict:
    """The archive's openings and closings sorted by contact then time, its end and its
    final velocities."""
    with open_archive(path, load=False, indexes=False) as ds:
        kind = ds["event_kind"].values
        keep = (kind == CLOSE) | (kind == OPEN)
        t = ds["event_time"].values[keep]
        c = ds["event_contact"].values[keep].astype(np.int64)
        v = ds["final_velocity"].values.astype(np.float64)
        v0 = float(np.max(np.abs(ds["initial_velocity"].values)))
        end = float(ds.attrs["end_time"])
    order = np.lexsort((t, c))
    return {"t": t[order], "c": c[order], "k": kind[keep][order], "v": v, "v0": v0, "end": end}


def compare(a: dict, b: dict) -> None:
    """Print the table of the module docstring for two runs ``a`` and ``b``."""
    n_contacts = int(max(a["c"].max(initial=0), b["c"].max(initial=0))) + 1
    starts_a = np.searchsorted(a["c"], np.arange(n_contacts + 1))
    starts_b = np.searchsorted(b["c"], np.arange(n_contacts + 1))
    gaps, times, parted = [], [], []
    for j in range(n_contacts):
        ta, ka = a["t"][starts_a[j] : starts_a[j + 1]], a["k"][starts_a[j] : starts_a[j + 1]]
        tb, kb = b["t"][starts_b[j] : starts_b[j + 1]], b["k"][starts_b[j] : starts_b[j + 1]]
        m = min(ta.size, tb.size)
        same = (ka[:m] == kb[:m]) & (np.abs(ta[:m] - tb[:m]) < SAME)
        upto = m if same.all() else int(np.argmin(same))
        gaps.append(np.abs(ta[:upto] - tb[:upto]))
        times.append(ta[:upto])
        if upto < max(ta.size, tb.size):
            first = min(
                ta[upto] if upto < ta.size else np.inf, tb[upto] if upto < tb.size else np.inf
            )
            parted.append((first, j))
    gap, at = np.concatenate(gaps), np.concatenate(times)
    print(f"{'window, s':>18}  {'matched':>9}  {'largest |dt|, s':>15}  {'median |dt|, s':>14}")
    for lo, hi in itertools.pairwise(EDGES):
        s = (at >= lo) & (at < hi)
        if s.any():
            print(f"{f'[{lo:g}, {hi:g})':>18}  {int(s.sum()):9d}  {gap[s].max():15.2e}  "
                  f"{np.median(gap[s]):14.1e}")  # fmt: skip
    parted.sort()
    print(f"openings and closings: {a['t'].size} and {b['t'].size}; "
          f"contacts whose sequences part: {len(parted)} of {n_contacts}")  # fmt: skip
    for first, j in parted[:5]:
        print(f"  contact {j}: first difference at t = {first:.9f} s")
    dv = np.abs(a["v"] - b["v"]) / a["v0"]
    worst = int(np.argmax(dv)) + 1
    print(f"ends: {a['end']:.6f} and {b['end']:.6f} s; final velocities: largest difference "
          f"{dv.max():.2e} v0 (grain {worst}), median {np.median(dv):.1e} v0")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="grains (default 2000)")
    ap.add_argument("--dk", type=float, default=1e-13, help="relative change of k_0")
    ap.add_argument("--compare", nargs=2, metavar="ARCHIVE", help="compare two archives")
    ap.add_argument("--keep", metavar="FOLDER", help="write the two runs' archives here")
    args = ap.parse_args()
    if args.compare:
        compare(*(openings_and_closings(Path(p)) for p in args.compare))
        return
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        k0 = wall_stiffness()
        runs = []
        for name, k in (("k0", k0), ("moved", k0 * (1.0 + args.dk))):
            path = folder / f"{name}-{args.n}.nc"
            seconds = run_case(case_text(args.n, k), path)
            print(f"wall {k!r} N/m^1.5: {seconds:.0f} s whole process", flush=True)
            runs.append(openings_and_closings(path))
        print(f"{args.n} grains, k0 and k0 (1 + {args.dk:g}):")
        compare(*runs)


if __name__ == "__main__":
    main()
