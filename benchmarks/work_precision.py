"""Work-precision of hertzode's reference against scipy's solve_ivp, and scaling with N.

Run from the repository root::

    python benchmarks/work_precision.py            # N = 20 and 200, about 5 minutes
    python benchmarks/work_precision.py --quick    # N = 20 only, fewer tolerances
    python benchmarks/work_precision.py --big      # also the 2000-grain chain (long)

Prints tables and writes ``benchmarks/results/work_precision.json``.

What is measured
----------------
* Every method integrates the same right-hand side, :func:`hertzode.model.rhs` (the same
  state layout and contact law), for the paper's barely-touching steel chain on a steel
  wall (v0 = 0.1 m/s) until the collision is over.
* Accuracy: the largest final-velocity error, over v0, against hertzode at rtol 1e-13
  (itself ~1e-12 v0 from exact, README "Accuracy").
* scipy without restarts: one ``solve_ivp`` call with every contact closed (force
  k max(z, 0)^(3/2): continuous, but with the z^(3/2) kink inside steps).  scipy with
  restarts: the same contact state machine as hertzode (terminal events on overlap
  crossings, restart with the contact's mode switched).
* Time: wall clock of the integration (best of ``--repeat`` runs), right-hand-side calls
  counted by a wrapper.
* Crossing cost: the time per right-hand-side call through scikit-sundae minus that of
  the direct (ctypes) backend, which runs the same steps without leaving C.
* Cost per step against N: the direct backend on chains of 50 to 800 grains over a fixed
  simulated time, fitted as time ~ N^p.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from hertzode.model import build_system, initial_closed, initial_state, rhs
from hertzode.params import STEEL, Case, Chain, InitialState, OutputOptions, ReferenceOptions, Wall
from hertzode.reference import solve_reference

V0 = 0.1


def chain_case(n: int, rtol: float = 1e-12, backend: str = "sksundae", end=None) -> Case:
    return Case(
        chain=Chain.mono(n, 5e-3, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=V0),
        end_time=end,
        reference=ReferenceOptions(rtol=rtol, backend=backend),
        output=OutputOptions(times=(0.0,)),
    )


def best_of(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def hertzode_run(n, rtol, backend, repeat):
    sec, ds = best_of(lambda: solve_reference(chain_case(n, rtol, backend)), repeat)
    return sec, ds["final_velocity"].values, int(ds.attrs["count_rhs_calls"]), ds


def scipy_run(n, method, rtol, restarts, t_end, repeat):
    """solve_ivp on hertzode's right-hand side; returns (seconds, v_final, rhs calls)."""
    case = chain_case(n)
    s = build_system(case)
    m, k, v0, g = s.mass, s.stiffness, s.velocity0, s.gravity
    L = s.length_scale
    atol = np.empty(s.n_state)
    atol[0] = rtol * s.m_ref * V0
    atol[1::2] = rtol * L
    atol[2::2] = rtol * V0
    calls = [0]

    def run():
        calls[0] = 0
        closed = initial_closed(s) if restarts else np.ones(n, dtype=np.int8)
        yp = np.empty(s.n_state)

        def f(t, y):
            calls[0] += 1
            rhs(t, y, yp, m, k, closed, v0, g)
            return yp.copy()

        jac_sparsity = None
        if method in ("Radau", "BDF"):
            from scipy.sparse import diags

            jac_sparsity = diags(
                [1.0, 1.0, 1.0], [-1, 0, 1], shape=(s.n_state, s.n_state), dtype=float
            )
        opts = {"rtol": rtol, "atol": atol}
        if jac_sparsity is not None:
            opts["jac_sparsity"] = jac_sparsity
        t0, y0 = 0.0, initial_state(s)
        if not restarts:
            sol = solve_ivp(f, (0.0, t_end), y0, method=method, **opts)
            return sol.y[2::2, -1] + v0
        eps = rtol * L
        while True:
            events = []
            for j in range(n):

                def ev(t, y, j=j, c=closed[j]):
                    return y[1 + 2 * j] + (eps if c else 0.0)

                ev.terminal = True
                ev.direction = -1 if closed[j] else 1
                events.append(ev)
            sol = solve_ivp(f, (t0, t_end), y0, method=method, events=events, **opts)
            hit = [j for j in range(n) if sol.t_events[j].size]
            if not hit:
                return sol.y[2::2, -1] + v0
            j = min(hit, key=lambda i: sol.t_events[i][0])
            t0, y0 = float(sol.t_events[j][0]), sol.y_events[j][0].copy()
            closed[j] = 0 if closed[j] else 1

    sec, v = best_of(run, repeat)
    return sec, v, calls[0]


def work_precision(sizes, rtols, scipy_rtols, methods, repeat):
    rows = []
    for n in sizes:
        ref = solve_reference(chain_case(n, 1e-13))
        v_ref = ref["final_velocity"].values
        t_end = 1.05 * ref.attrs["end_time"]  # past the last opening: velocities constant
        for backend in ("sksundae", "direct"):
            for rtol in rtols:
                sec, v, calls, _ = hertzode_run(n, rtol, backend, repeat)
                rows.append(
                    dict(
                        N=n,
                        method=f"hertzode/{backend}",
                        restarts=True,
                        rtol=rtol,
                        seconds=sec,
                        rhs_calls=calls,
                        error=float(np.abs(v - v_ref).max() / V0),
                    )
                )
                print_row(rows[-1])
        for method in methods:
            for restarts in (False, True):
                for rtol in scipy_rtols:
                    try:
                        sec, v, calls = scipy_run(n, method, rtol, restarts, t_end, 1)
                        err = float(np.abs(v - v_ref).max() / V0)
                    except Exception as exc:  # record, do not stop the table
                        sec, calls, err = float("nan"), 0, float("nan")
                        print(f"  {method} rtol {rtol}: failed: {exc}", file=sys.stderr)
                    rows.append(
                        dict(
                            N=n,
                            method=f"scipy/{method}",
                            restarts=restarts,
                            rtol=rtol,
                            seconds=sec,
                            rhs_calls=calls,
                            error=err,
                        )
                    )
                    print_row(rows[-1])
    return rows


def print_row(r):
    print(
        f"{r['N']:>5} {r['method']:<20} {'yes' if r['restarts'] else 'no ':<4} "
        f"{r['rtol']:>8.0e} {r['seconds']:>10.3f} {r['rhs_calls']:>10} {r['error']:>10.2e}",
        flush=True,
    )


def scaling(sizes, repeat):
    """Cost per step against N with the direct backend over a fixed simulated time."""
    rows = []
    end = 2e-4  # the wave crosses ~20 grains: every chain does comparable work per grain
    for n in sizes:
        sec, ds = best_of(
            lambda n=n: solve_reference(chain_case(n, backend="direct", end=end)), repeat
        )
        steps = int(ds.attrs["count_steps"])
        rows.append(dict(N=n, seconds=sec, steps=steps, us_per_step=1e6 * sec / steps))
        print(f"{n:>6} {sec:>9.3f} s {steps:>8} steps {rows[-1]['us_per_step']:>9.2f} us/step")
    p = np.polyfit(np.log([r["N"] for r in rows]), np.log([r["us_per_step"] for r in rows]), 1)
    print(f"fitted cost per step ~ N^{p[0]:.3f}")
    return rows, float(p[0])


def compile_time() -> float:
    """Seconds to import hertzode and run N = 1 with an empty numba cache (subprocess)."""
    import tempfile

    code = (
        "import time; t=time.perf_counter();"
        "from hertzode.params import *; from hertzode.reference import solve_reference;"
        "solve_reference(Case(chain=Chain.mono(1,5e-3,STEEL), wall=Wall(material=STEEL),"
        "initial=InitialState(0.1), output=OutputOptions(times=(0.0,))));"
        "print(time.perf_counter()-t)"
    )
    out = {}
    with tempfile.TemporaryDirectory() as d:
        for label in ("cold", "cached"):
            env = {**os.environ, "NUMBA_CACHE_DIR": d}
            r = subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
            )
            out[label] = float(r.stdout.strip().splitlines()[-1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--big", action="store_true", help="also N = 2000 (hertzode only)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sizes = [20] if args.quick else [20, 200]
    rtols = [1e-8, 1e-10, 1e-12, 1e-13]
    scipy_rtols = [1e-8, 1e-10, 1e-12] if args.quick else [1e-8, 1e-10, 1e-12, 1e-13]
    methods = ["DOP853", "LSODA", "Radau"]
    print("work-precision (final-velocity error over v0 against hertzode at rtol 1e-13)")
    print(
        f"{'N':>5} {'method':<20} {'rst':<4} {'rtol':>8} {'seconds':>10} {'rhs calls':>10} "
        f"{'error':>10}"
    )
    rows = work_precision(sizes, rtols, scipy_rtols, methods, args.repeat)
    print("\ncost per step against N (direct backend, 2e-4 s of simulated time)")
    scale_rows, exponent = scaling(
        [50, 100, 200, 400, 800] if not args.quick else [50, 200], args.repeat
    )
    print("\nnumba: import + first N = 1 run, empty cache vs cached")
    comp = compile_time()
    print(f"cold {comp['cold']:.2f} s, cached {comp['cached']:.2f} s")
    big = None
    if args.big:
        import resource

        sec, _, calls, ds = hertzode_run(2000, 1e-12, "direct", 1)
        big = dict(
            seconds=sec,
            rhs_calls=calls,
            steps=int(ds.attrs["count_steps"]),
            events=int(ds.attrs["count_events"]),
            maxrss_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        )
        print(f"\nN = 2000 (direct backend, rtol 1e-12): {big}")
    out = Path(__file__).parent / "results"
    out.mkdir(exist_ok=True)
    (out / "work_precision.json").write_text(
        json.dumps(
            dict(
                machine=os.uname().nodename,
                cpus=os.cpu_count(),
                work_precision=rows,
                scaling=scale_rows,
                cost_exponent=exponent,
                compile=comp,
                n2000=big,
            ),
            indent=1,
        )
    )
    print(f"\nwritten {out / 'work_precision.json'}")


if __name__ == "__main__":
    main()
