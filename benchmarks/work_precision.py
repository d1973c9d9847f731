"""Work-precision of hertzode's reference against scipy's solve_ivp, and scaling with N.

Run from the repository root::

    python benchmarks/work_precision.py            # N = 20 and 200, about 6 minutes
    python benchmarks/work_precision.py --quick    # N = 20 only, fewer tolerances
    python benchmarks/work_precision.py --big      # also N = 2000 (about 25 minutes more)

Prints tables and writes ``benchmarks/results/work_precision.json``.

What is measured
----------------
* Every method integrates the same right-hand side, :func:`hertzode.model.rhs` (the same
  state layout and contact law), for the paper's barely-touching steel chain on a steel
  wall (v0 = 0.1 m/s) until the collision is over.
* Accuracy: the largest final-velocity error, over v0, against a reference solution.
  Up to 200 grains it comes from an independent integrator (``tests/oracle.py``: scipy's
  DOP853 at rtol 3e-14 in overlaps and closing speeds, with its own event location),
  whose own error is printed: the change of its result from rtol 1e-13, atol x 100 to
  rtol 3e-14 (1.6e-13 v0 at N = 20; 1.1e-11 at N = 200, so there errors below ~1e-11
  are not resolved).  For 2000 grains the oracle is too slow (a Python event scan
  every step) and the reference is hertzode at rtol 1e-13 with Newton and order 12.
* scipy without restarts: one ``solve_ivp`` call with every contact closed (force
  k max(z, 0)^(3/2): continuous, but with the z^(3/2) kink inside steps).  scipy with
  restarts: the same contact state machine as hertzode (terminal events on overlap
  crossings, restart with the contact's mode switched).
* Time: wall clock of the integration (best of ``--repeat`` runs; scipy runs longer than
  1 s once), right-hand-side calls counted by a wrapper.  hertzode's time is that of the
  whole ``solve_reference`` call, building the result Dataset included.
* Crossing cost: one CVODE solve to the end of the collision (every contact closed, no
  events, Newton, order 8) through scikit-sundae, with a Python right-hand side that calls
  the compiled one, and through the direct backend, whose right-hand side CVODE calls as
  a C function: the same library and settings, so the same steps and calls; the time
  difference per right-hand-side call is the cost of crossing from C into Python, and
  its share of the scikit-sundae time is printed.
* Summary: for each N, the fastest run of each method family reaching 1e-10 v0 and the
  ratio to hertzode's; the same ratio with each method's time at exactly 1e-10 v0,
  interpolated log-log between the two runs of its sweep that bracket it (tolerance grids
  are a decade or half a decade apart, so the first figure depends on where the grid
  falls); and the best error scipy reaches in the time hertzode needs for 1e-12 v0.
  scipy rows slower than ``--budget`` seconds stop that method's sweep of
  tighter tolerances (noted in the table).
* Cost per step against N: the default settings on chains of 50 to 3200 grains over a
  fixed simulated time, fitted as time ~ N^p over all sizes and from N = 400 on.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from hertzode.api import solve_reference
from hertzode.model import build_system, initial_closed, initial_state, rhs
from hertzode.model.params import (
    STEEL,
    Case,
    Chain,
    InitialState,
    OutputOptions,
    ReferenceOptions,
    Wall,
)

V0 = 0.1


#: hertzode configurations: label -> ReferenceOptions keywords (besides rtol)
CONFIGS = {
    "hertzode": {},  # the default: direct backend, fixed point, order 8
    "hertzode/newton": {"backend": "direct", "nonlinear_solver": "newton"},
    "hertzode/sksundae": {"backend": "sksundae"},  # Newton, order 8, bit-identical to the above
}
REFERENCE = {"backend": "direct", "nonlinear_solver": "newton", "max_order": 12}


def chain_case(n: int, rtol: float = 1e-12, backend: str = "auto", end=None, **options) -> Case:
    return Case(
        chain=Chain.mono(n, 5e-3, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(velocity=V0),
        end_time=end,
        reference=ReferenceOptions(rtol=rtol, backend=backend, **options),
        output=OutputOptions(times=(0.0,)),
    )


def best_of(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def hertzode_run(n, rtol, config, repeat, configs=CONFIGS):
    case = chain_case(n, rtol, **configs[config])
    sec, ds = best_of(lambda: solve_reference(case), repeat)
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
            rhs(t, y, yp, m, k, closed, v0, g, m, 0)
            return yp.copy()

        jac_sparsity = None
        if method in ("Radau", "BDF"):
            from scipy.sparse import diags

            jac_sparsity = diags(
                [1.0, 1.0, 1.0], [-1, 0, 1], shape=(s.n_state, s.n_state), dtype=float
            )
        # only the end state is kept (else solve_ivp stores every step: 80 GB at N = 2000)
        opts = {"rtol": rtol, "atol": atol, "t_eval": [t_end]}
        if jac_sparsity is not None:
            opts["jac_sparsity"] = jac_sparsity
        if method == "LSODA":
            opts.update(lband=1, uband=1)  # the tridiagonal Jacobian, as hertzode's
        t0, y0 = 0.0, initial_state(s)
        if not restarts:
            sol = solve_ivp(f, (0.0, t_end), y0, method=method, **opts)
            assert sol.status == 0, sol.message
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
            assert sol.status >= 0, sol.message
            hit = [j for j in range(n) if sol.t_events[j].size]
            if not hit:
                return sol.y[2::2, -1] + v0
            j = min(hit, key=lambda i: sol.t_events[i][0])
            t0, y0 = float(sol.t_events[j][0]), sol.y_events[j][0].copy()
            closed[j] = 0 if closed[j] else 1

    sec, v = best_of(run, repeat)
    return sec, v, calls[0]


#: scipy runs on chains this long go to a subprocess with a wall-clock limit (s)
BIG_N, BIG_LIMIT = 1000, 1200.0


def scipy_run_limited(n, method, rtol, restarts, t_end):
    """:func:`scipy_run` in its own process, stopped after BIG_LIMIT s (then None)."""
    arg = json.dumps([n, method, rtol, restarts, t_end])
    try:
        r = subprocess.run(
            [sys.executable, __file__, "--scipy-one", arg],
            capture_output=True,
            text=True,
            check=True,
            timeout=BIG_LIMIT,
        )
    except subprocess.TimeoutExpired:
        return None
    d = json.loads(r.stdout.strip().splitlines()[-1])
    return d["seconds"], np.array(d["v"]), d["calls"]


_REFERENCES: dict[int, tuple[np.ndarray, float]] = {}


ORACLE_MAX_N = 200
_ORACLE_ERRORS: dict[int, float] = {}


def reference_run(n: int) -> tuple[np.ndarray, float]:
    """Final velocities and end time of the reference solution for N grains (cached):
    the independent oracle up to ``ORACLE_MAX_N`` grains, else hertzode's tightest run."""
    if n not in _REFERENCES:
        if n <= ORACLE_MAX_N:
            sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
            from oracle import Oracle

            s = build_system(chain_case(n))
            o = Oracle.from_system(s)
            tight = o.solve(rtol=3e-14, atol_fac=1e-5)
            loose = o.solve(rtol=1e-13, atol_fac=1e-3)
            _ORACLE_ERRORS[n] = float(np.abs(tight["v_end"] - loose["v_end"]).max() / V0)
            print(
                f"  reference for N = {n}: the oracle (DOP853, rtol 3e-14), its own error "
                f"{_ORACLE_ERRORS[n]:.1e} v0",
                flush=True,
            )
            _REFERENCES[n] = (tight["v_end"], float(tight["t_end"]))
        else:
            ref = solve_reference(chain_case(n, 1e-13, **REFERENCE))
            print(f"  reference for N = {n}: hertzode, rtol 1e-13, Newton, order 12")
            _REFERENCES[n] = (ref["final_velocity"].values, float(ref.attrs["end_time"]))
    return _REFERENCES[n]


def reference_velocities(n: int) -> np.ndarray:
    return reference_run(n)[0]


def make_row(n, method, restarts, rtol, seconds, rhs_calls, error, **extra) -> dict:
    """One row of the work-precision table (printed as it is made)."""
    row = dict(N=n, method=method, restarts=restarts, rtol=rtol, seconds=seconds)
    row.update(rhs_calls=rhs_calls, error=error, **extra)
    print_row(row)
    return row


def measure_scipy(n, method, rtol, restart, t_end, v_ref, repeat) -> dict:
    """One scipy row: best of ``repeat`` for runs under 1 s, in a subprocess with a time
    limit for long chains; failures are recorded, not raised."""
    extra = {}
    try:
        if n >= BIG_N:
            got = scipy_run_limited(n, method, rtol, restart, t_end)
            if got is None:
                raise TimeoutError(f"not finished in {BIG_LIMIT:.0f} s")
            sec, v, calls = got
        else:
            sec, v, calls = scipy_run(n, method, rtol, restart, t_end, 1)
            if sec < 1.0 and repeat > 1:  # short: best of `repeat`, as hertzode
                sec = min(sec, scipy_run(n, method, rtol, restart, t_end, repeat - 1)[0])
        err = float(np.abs(v - v_ref).max() / V0)
    except Exception as exc:  # record, do not stop the table
        print(f"  {method} rtol {rtol}: {exc}", file=sys.stderr)
        sec = float("inf") if isinstance(exc, TimeoutError) else float("nan")
        calls, err, extra = 0, float("nan"), {"note": str(exc)}
    return make_row(n, f"scipy/{method}", restart, rtol, sec, calls, err, **extra)


def work_precision(
    sizes, rtols, scipy_rtols, methods, repeat, budget, configs=CONFIGS, restarts=(False, True)
):
    rows = []
    for n in sizes:
        v_ref, end = reference_run(n)
        t_end = 1.05 * end  # past the last opening: velocities constant
        for config in configs:
            for rtol in rtols:
                sec, v, calls, _ = hertzode_run(n, rtol, config, repeat, configs)
                err = float(np.abs(v - v_ref).max() / V0)
                rows.append(make_row(n, config, True, rtol, sec, calls, err))
        for method in methods:
            for restart in restarts:
                for rtol in scipy_rtols:
                    rows.append(measure_scipy(n, method, rtol, restart, t_end, v_ref, repeat))
                    if rows[-1]["seconds"] > budget:  # slow: no tighter tolerances
                        print(f"  {method}: tighter tolerances skipped (last run > {budget} s)")
                        break
    return rows


def time_at(curve: list[dict], tol: float) -> float | None:
    """Seconds one method needs for an error of exactly ``tol``, interpolated log-log
    between the two runs of its sweep that bracket ``tol`` (None if none do).

    ``curve`` is one method's rows (one configuration, with or without restarts) in the
    order of its tolerance sweep.  The runs are ordered by error; the first pair with
    errors on both sides of ``tol`` is used, as in a work-precision diagram.
    """
    pts = sorted(
        (r["error"], r["seconds"])
        for r in curve
        if np.isfinite(r["error"]) and np.isfinite(r["seconds"]) and r["error"] > 0
    )
    for (e_lo, s_lo), (e_hi, s_hi) in itertools.pairwise(pts):
        if e_lo <= tol <= e_hi:
            if e_hi == e_lo:
                return min(s_lo, s_hi)
            w = np.log(tol / e_lo) / np.log(e_hi / e_lo)
            return float(np.exp((1 - w) * np.log(s_lo) + w * np.log(s_hi)))
    return None


def interpolated(mine: list[dict], prefix: str, tol: float) -> tuple[str, float] | None:
    """The method of family ``prefix`` with the smallest interpolated time at ``tol``."""
    best = None
    keys = {(r["method"], r["restarts"]) for r in mine if r["method"].startswith(prefix)}
    for key in sorted(keys):
        curve = [r for r in mine if (r["method"], r["restarts"]) == key]
        sec = time_at(curve, tol)
        if sec is not None and (best is None or sec < best[1]):
            label = key[0] + (" with restarts" if key[1] and prefix == "scipy" else "")
            best = (label, sec)
    return best


def summary(rows):
    """Equal-accuracy ratios and the crossing cost, per N, from the table's rows."""
    out = {}
    for n in sorted({r["N"] for r in rows}):
        mine = [r for r in rows if r["N"] == n]

        def fastest(prefix, tol, mine=mine):
            ok = [r for r in mine if r["method"].startswith(prefix) and r["error"] <= tol]
            return min(ok, key=lambda r: r["seconds"]) if ok else None

        h10, s10 = fastest("hertzode", 1e-10), fastest("scipy", 1e-10)
        h12 = fastest("hertzode", 1e-12)
        res = {
            "hertzode_1e-10": h10,
            "scipy_1e-10": s10,
            "ratio_1e-10": (s10["seconds"] / h10["seconds"]) if h10 and s10 else None,
            "hertzode_1e-12": h12,
        }
        hi, si = interpolated(mine, "hertzode", 1e-10), interpolated(mine, "scipy", 1e-10)
        res["interpolated_1e-10"] = {"hertzode": hi, "scipy": si}
        res["interpolated_ratio_1e-10"] = si[1] / hi[1] if hi and si else None
        if h12:
            limit = h12["seconds"]
            within = [r for r in mine if r["method"].startswith("scipy") and r["seconds"] <= limit]
            res["scipy_best_error_in_that_time"] = min(
                (r["error"] for r in within), default=float("nan")
            )
        out[n] = res
        print(f"\nN = {n}:")
        if h10 and s10:
            print(
                f"  1e-10 v0: hertzode {h10['seconds']:.4f} s (rtol {h10['rtol']:.0e}), fastest "
                f"scipy {s10['method']} {s10['seconds']:.4f} s (rtol {s10['rtol']:.0e}): "
                f"ratio {res['ratio_1e-10']:.2f}"
            )
        else:
            print("  1e-10 v0: not reached by one of the two")
        if hi and si:
            print(
                f"  1e-10 v0 interpolated on each method's curve: hertzode {hi[1]:.4f} s "
                f"({hi[0]}), fastest scipy method {si[0]} {si[1]:.4f} s: ratio "
                f"{res['interpolated_ratio_1e-10']:.2f}"
            )
        if h12:
            best = res["scipy_best_error_in_that_time"]
            print(
                f"  1e-12 v0: hertzode {h12['seconds']:.4f} s (error {h12['error']:.1e}); "
                + (
                    f"best scipy error within that time: {best:.1e}"
                    if np.isfinite(best)
                    else "no scipy run finished within that time"
                )
            )
        if h10:
            print(f"  (fastest hertzode configuration at 1e-10: {h10['method']})")
    return out


def crossing_cost(n: int, repeat: int) -> dict:
    """The cost of crossing from CVODE into Python per right-hand-side call (see top)."""
    import ctypes

    from sksundae.cvode import CVODE

    from hertzode.integrate.cvode import direct as cd
    from hertzode.integrate.reference import tolerances

    case = chain_case(n, 1e-12, backend="sksundae")
    s = build_system(case)
    rtol, az, av, aj = tolerances(s, case.reference)
    atol = np.empty(s.n_state)
    atol[0], atol[1::2], atol[2::2] = aj, az, av
    t_end = reference_run(n)[1]
    m, k, v0, g = s.mass, s.stiffness, s.velocity0, s.gravity
    closed = np.ones(n, dtype=np.int8)
    calls = [0]

    def rhsfn(t, y, yp):
        calls[0] += 1
        rhs(t, y, yp, m, k, closed, v0, g, m, 0)

    def via_python():
        calls[0] = 0
        solver = CVODE(
            rhsfn, method="Adams", rtol=rtol, atol=atol, linsolver="band", lband=1, uband=1,
            max_order=8, max_num_steps=10**8,
        )  # fmt: skip
        r = solver.solve([0.0, t_end], initial_state(s))
        assert r.success, r.message
        return calls[0]

    def via_c():
        params = cd.pack_params(m, k, np.ones(n), v0, g)
        cv = cd.DirectCVODE(
            params, s.n_state, method="Adams", rtol=rtol, atol=atol, t0=0.0,
            y0=initial_state(s), nonlinear_solver="newton", max_order=8,
        )  # fmt: skip
        cv.lib["CVodeSetMaxNumSteps"](cv.mem, 10**8)
        t = ctypes.c_double()
        assert cv.lib["CVode"](cv.mem, t_end, cv.y, ctypes.byref(t), cd.CV_NORMAL) >= 0
        return cv.rhs_calls()

    t_py, n_py = best_of(via_python, repeat)
    t_c, n_c = best_of(via_c, repeat)
    per_call = (t_py - t_c) / n_py
    out = dict(
        N=n,
        rhs_calls_python=n_py,
        rhs_calls_c=n_c,
        seconds_python=t_py,
        seconds_c=t_c,
        crossing_us_per_call=1e6 * per_call,
        share_of_python_time=per_call * n_py / t_py,
    )
    same = abs(n_py - n_c) <= 1e-3 * n_c
    print(
        f"{n:>6} {n_py:>9} {t_py:>9.4f} s {t_c:>9.4f} s {1e6 * per_call:>8.2f} us "
        f"{100 * out['share_of_python_time']:>6.1f} %" + ("" if same else " (calls differ!)")
    )
    return out


def print_row(r):
    print(
        f"{r['N']:>5} {r['method']:<20} {'yes' if r['restarts'] else 'no ':<4} "
        f"{r['rtol']:>8.0e} {r['seconds']:>10.3f} {r['rhs_calls']:>10} {r['error']:>10.2e}",
        flush=True,
    )


def scaling(sizes, repeat):
    """Cost per step against N with the default settings over a fixed simulated time."""
    rows = []
    end = 2e-4  # the wave crosses ~20 grains: every chain does comparable work per grain
    for n in sizes:
        sec, ds = best_of(lambda n=n: solve_reference(chain_case(n, end=end)), repeat)
        steps = int(ds.attrs["count_steps"])
        rows.append(dict(N=n, seconds=sec, steps=steps, us_per_step=1e6 * sec / steps))
        print(f"{n:>6} {sec:>9.3f} s {steps:>8} steps {rows[-1]['us_per_step']:>9.2f} us/step")
    ns = np.array([r["N"] for r in rows], dtype=float)
    cost = np.array([r["us_per_step"] for r in rows])
    p = np.polyfit(np.log(ns), np.log(cost), 1)
    print(f"fitted cost per step ~ N^{p[0]:.3f} over all sizes", end="")
    big = ns >= 400
    if big.sum() >= 2:
        q = np.polyfit(np.log(ns[big]), np.log(cost[big]), 1)
        print(f", N^{q[0]:.3f} from N = 400 (fixed costs no longer weigh)")
    else:
        q = [float("nan")]
        print()
    return rows, {"all": float(p[0]), "from_400": float(q[0])}


def compile_time() -> float:
    """Seconds to import hertzode and run N = 1 with an empty numba cache (subprocess)."""
    import tempfile

    code = (
        "import time; t=time.perf_counter();"
        "from hertzode.model.params import *;"
        "from hertzode.api import solve_reference;"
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


def one_run(n: int) -> None:
    """The default run of N grains; prints JSON (for :func:`big_run`, in its own process)."""
    import resource

    t0 = time.perf_counter()
    ds = solve_reference(chain_case(n))
    print(
        json.dumps(
            dict(
                seconds=time.perf_counter() - t0,
                solve_seconds=float(ds.attrs["solve_seconds"]),
                rhs_calls=int(ds.attrs["count_rhs_calls"]),
                steps=int(ds.attrs["count_steps"]),
                restarts=int(ds.attrs["count_restarts"]),
                events=int(ds.attrs["count_events"]),
                end_time=float(ds.attrs["end_time"]),
                energy_error=float(ds.attrs["energy_error"]),
                maxrss_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                final_velocity=ds["final_velocity"].values.tolist(),
            )
        )
    )


def big_run(n: int) -> dict:
    """The default run of N grains in a fresh process: whole time, memory, accuracy."""
    t0 = time.perf_counter()
    r = subprocess.run(
        [sys.executable, __file__, "--one", str(n)], capture_output=True, text=True, check=True
    )
    whole = time.perf_counter() - t0
    d = json.loads(r.stdout.strip().splitlines()[-1])
    v_ref = reference_velocities(n)
    err = float(np.abs(np.array(d.pop("final_velocity")) - v_ref).max() / V0)
    d.update(whole=whole, error=err)
    d["row"] = make_row(n, "hertzode", True, 1e-12, d["seconds"], d["rhs_calls"], err)
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--big", action="store_true", help="also N = 2000 (about 25 minutes)")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)  # N, in a subprocess
    ap.add_argument("--scipy-one", help=argparse.SUPPRESS)  # JSON arguments, in a subprocess
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--budget", type=float, default=30.0, help="s; slower scipy runs end a method's sweep"
    )
    args = ap.parse_args()
    if args.one:
        return one_run(args.one)
    if args.scipy_one:
        n, method, rtol, restarts, t_end = json.loads(args.scipy_one)
        sec, v, calls = scipy_run(n, method, rtol, restarts, t_end, 1)
        print(json.dumps(dict(seconds=sec, v=v.tolist(), calls=calls)))
        return None
    sizes = [20] if args.quick else [20, 200]
    rtols = [1e-8, 1e-10, 3e-11, 1e-11, 1e-12, 1e-13]
    scipy_rtols = [1e-10, 1e-12, 1e-13] if args.quick else [1e-8, 1e-10, 1e-12, 3e-13, 1e-13]
    methods = ["DOP853", "LSODA", "Radau"]
    print("work-precision (final-velocity error over v0 against the independent oracle up")
    print("to 200 grains, hertzode at rtol 1e-13, Newton, order 12 beyond)")
    print(
        f"{'N':>5} {'method':<20} {'rst':<4} {'rtol':>8} {'seconds':>10} {'rhs calls':>10} "
        f"{'error':>10}"
    )
    rows = work_precision(sizes, rtols, scipy_rtols, methods, args.repeat, args.budget)
    big = None
    if args.big:
        # N = 2000: hertzode at rtol 1e-10 and LSODA (the fastest scipy method at N = 200)
        # without restarts (with them, solve_ivp evaluates 2000 Python event functions a
        # step and restarts 46,579 times: hours)
        rows += work_precision(
            [2000], [1e-10], [1e-12], ["LSODA"], 1, args.budget, {"hertzode": {}}, (False,)
        )
        big = big_run(2000)
        rows.append(big["row"])
    summ = summary(rows)
    print("\nC-to-Python crossing per right-hand-side call (same CVODE solve, Python vs C rhs)")
    print(
        f"{'N':>6} {'rhs calls':>9} {'Python rhs':>11} {'C rhs':>11} {'per call':>11} {'share':>8}"
    )
    cross = [crossing_cost(n, args.repeat) for n in sizes]
    print("\ncost per step against N (default settings, 2e-4 s of simulated time)")
    scale_rows, exponent = scaling(
        [50, 100, 200, 400, 800, 1600, 3200] if not args.quick else [50, 200], args.repeat
    )
    print("\nnumba: import + first N = 1 run, empty cache vs cached")
    comp = compile_time()
    print(f"cold {comp['cold']:.2f} s, cached {comp['cached']:.2f} s")
    if big:
        print(
            f"\nN = 2000 at the default tolerance, its own process: whole {big['whole']:.1f} s, "
            f"solve {big['seconds']:.1f} s, peak RSS {big['maxrss_MiB']:.0f} MiB, "
            f"{big['steps']} steps, {big['restarts']} restarts, {big['events']} events, "
            f"collision over at t = {big['end_time']:.4f} s, energy error {big['energy_error']:.1e}"
        )
    out = Path(__file__).parent / "results"
    out.mkdir(exist_ok=True)
    (out / "work_precision.json").write_text(
        json.dumps(
            dict(
                machine=os.uname().nodename,
                cpus=os.cpu_count(),
                work_precision=rows,
                summary={str(k): v for k, v in summ.items()},
                reference_own_error={str(k): v for k, v in _ORACLE_ERRORS.items()},
                crossing=cross,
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
