"""Long chains to their end against the independent integrator (tests/oracle.py).

Run from the repository root::

    python benchmarks/long_chain_oracle.py            # 300 grains, about 2 minutes
    python benchmarks/long_chain_oracle.py --n 2000 --cache benchmarks/results/oracle-2000.npz
    #   the oracle alone takes about 20 minutes on 2000 grains; --cache keeps its result

The chain is benchmarks/work_precision.py's: barely touching 5 mm steel grains on a
steel wall at 0.1 m/s.  The oracle (scipy's DOP853 at rtol 2.2e-14, its own event
location) integrates it to just past the end hertzode finds; hertzode runs it to its own
end on the direct backend at rtol 1e-12 and 1e-13 and on the clusters backend at 1e-12
(the grains are free after the end, so final velocities compare at any later time).
Printed per run: the largest final-velocity difference from the oracle (v0), the largest
difference of the wall-force maxima's times in windows of time, the counts of closings,
openings and force maxima beside the oracle's, hertzode's energy error and solve time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))
from work_precision import V0, chain_case  # noqa: E402

from hertzode.api import solve_reference  # noqa: E402
from hertzode.integrate.events import CLOSE, FORCE_MAXIMUM, OPEN  # noqa: E402
from hertzode.model import build_system  # noqa: E402
from oracle import Oracle  # noqa: E402

#: The oracle's rtol (scipy's DOP853 raises it to 100 ulps, 2.2e-14; the oracle's
#: absolute tolerances are 1e-3 of it times its scales)
ORACLE_RTOL = 1e-14
#: hertzode's runs: (label, backend, rtol)
RUNS = (("direct 1e-12", "direct", 1e-12), ("direct 1e-13", "direct", 1e-13),
        ("clusters 1e-12", "clusters", 1e-12))  # fmt: skip
#: windows of the wall-force maxima's times: (label, from, to), s
WINDOWS = (("<5 ms", 0.0, 5e-3), ("5-20 ms", 5e-3, 20e-3), ("20-50 ms", 20e-3, 50e-3),
           (">50 ms", 50e-3, np.inf))  # fmt: skip
KINDS = (CLOSE, OPEN, FORCE_MAXIMUM)


def oracle_run(n: int, t_end: float, cache: Path | None) -> dict:
    """The oracle's final velocities and events (t, contact, kind), from the cache if it
    holds this chain."""
    if cache is not None and cache.exists():
        got = dict(np.load(cache))
        if int(got["n"]) == n and float(got["t_end"]) >= t_end:
            return got
    t0 = time.perf_counter()
    with warnings.catch_warnings():  # (scipy raising rtol to 2.2e-14)
        warnings.filterwarnings("ignore", "At least one element of `rtol` is too small")
        oracle = Oracle.from_system(build_system(chain_case(n)))
        res = oracle.solve(rtol=ORACLE_RTOL, t_end=t_end)
    ev = np.array(res["events"], dtype=float).reshape(-1, 3)
    got = {"n": n, "t_end": t_end, "v_end": res["v_end"], "ev_t": ev[:, 0],
           "ev_c": ev[:, 1].astype(int), "ev_k": ev[:, 2].astype(int),
           "seconds": time.perf_counter() - t0, "steps": res["nsteps"]}  # fmt: skip
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_name(cache.name + ".part.npz")
        np.savez(tmp, **got)
        tmp.replace(cache)  # (atomic: a half-written cache is never read)
    return got


def wall_maxima(t, c, k) -> np.ndarray:
    """The times of the wall-force maxima of an event table, sorted, s."""
    return np.sort(np.asarray(t)[(np.asarray(c) == 0) & (np.asarray(k) == FORCE_MAXIMUM)])


def counts(kinds) -> list[int]:
    """Closings, openings and force maxima of an event table."""
    return [int((np.asarray(kinds) == k).sum()) for k in KINDS]


def compare(label: str, ds, oracle: dict, oracle_wall: np.ndarray) -> dict:
    ow = oracle_wall
    hw = wall_maxima(ds.event_time.values, ds.event_contact.values, ds.event_kind.values)
    m = min(ow.size, hw.size)
    d = np.abs(hw[:m] - ow[:m])
    windows = []
    for _, lo, hi in WINDOWS:
        sel = (ow[:m] >= lo) & (ow[:m] < hi)
        windows.append(float(d[sel].max()) if sel.any() else None)
    return {
        "run": label,
        "final_dv_v0": float(np.abs(ds.final_velocity.values - oracle["v_end"]).max() / V0),
        "wall_maxima": int(hw.size),
        "wall_maxima_dt_s": windows,
        "counts": counts(ds.event_kind.values),
        "energy_error": float(ds.attrs["energy_error"]),
        "solve_seconds": float(ds.attrs["solve_seconds"]),
        "end_time": float(ds.attrs["end_time"]),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=300, help="grains (default 300)")
    ap.add_argument("--cache", type=Path, help="keep the oracle's result in this .npz")
    ap.add_argument("--json", type=Path, help="write the table here too")
    args = ap.parse_args(argv)
    rows, results = [], {}
    for label, backend, rtol in RUNS:
        results[label] = solve_reference(chain_case(args.n, rtol=rtol, backend=backend))
    t_end = 1.001 * max(ds.attrs["end_time"] for ds in results.values())
    oracle = oracle_run(args.n, t_end, args.cache)
    ow = wall_maxima(oracle["ev_t"], oracle["ev_c"], oracle["ev_k"])
    print(f"{args.n} grains, barely touching, 0.1 m/s; oracle DOP853 rtol 2.2e-14 to "
          f"t = {float(oracle['t_end']):.6g} s: {int(oracle['steps'])} steps, "
          f"{float(oracle['seconds']):.0f} s; {ow.size} wall-force maxima; closings, "
          f"openings, maxima {counts(oracle['ev_k'])}")  # fmt: skip
    heads = " / ".join(name for name, _, _ in WINDOWS)
    print(
        f"{'run':16s} {'final dv/v0':>12s}  wall maxima |dt|, s ({heads})   "
        "closings, openings, maxima   energy error   solve s"
    )
    for label, ds in results.items():
        r = compare(label, ds, oracle, ow)
        rows.append(r)
        dts = " / ".join("-" if x is None else f"{x:.1e}" for x in r["wall_maxima_dt_s"])
        print(
            f"{label:16s} {r['final_dv_v0']:12.2e}  {dts:44s}  {r['counts']!s:26s} "
            f"{r['energy_error']:12.1e}   {r['solve_seconds']:7.1f}"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"n": args.n, "oracle_rtol": ORACLE_RTOL,
                                         "oracle_steps": int(oracle["steps"]),
                                         "oracle_seconds": float(oracle["seconds"]),
                                         "rows": rows}, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
