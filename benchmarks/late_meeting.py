"""The late meeting that ends the 10,000-grain chain (t = 5.789 s): is it physical?

Grains 2237 and 2238 (contact 2237) collide at t = 5.789 s, approaching at about
4.3e-9 m/s, a speed set by their collisions with their other neighbours at 0.2137 to
0.2139 s.  From the chain's state at t = 0.2125 s this integrates the whole chain for
1.8 ms (past those collisions) by hertzode's clusters backend at rtol 1e-12 and 1e-13,
by the same with every velocity moved by a random 1e-11 m/s (twice), and by the
independent integrator (``tests/oracle.py``, DOP853 at rtol 1e-13, about 5 minutes), and
prints the pair's approach speed from each.

Run from the repository root, first the chain to t = 0.2125 s with a sample there
(about 35 minutes on a 2-core machine), then this::

    sed 's/^times = .*/times = [0.0, 0.2125]/' cases/long/mono-steel-10000.toml > a.toml
    hertzode run a.toml --end 0.2125 -o a.nc
    python benchmarks/late_meeting.py a.nc
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from hertzode.integrate.reference import integrate_reference  # noqa: E402
from hertzode.io.cases import load_case  # noqa: E402
from hertzode.model import build_system  # noqa: E402
from hertzode.model.params import ReferenceOptions  # noqa: E402
from oracle import Oracle  # noqa: E402

#: the contact of the last meeting (between grains 2237 and 2238, counted from 1)
CONTACT = 2237
WINDOW = 1.8e-3  # s


def approach_speed(velocity: np.ndarray) -> float:
    """How fast the pair of :data:`CONTACT` approaches, m/s (velocities positive away
    from the wall)."""
    return float(velocity[CONTACT - 1] - velocity[CONTACT])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("archive", help="the run to t = 0.2125 s with a sample there")
    args = ap.parse_args()
    ds = xr.open_dataset(args.archive)
    i = int(np.argmin(abs(ds.time.values - 0.2125)))
    z = ds.overlap.values[i].astype(np.float64)
    v = ds.velocity.values[i].astype(np.float64)
    base = build_system(load_case(ROOT / "cases" / "long" / "mono-steel-10000.toml"))
    system = dataclasses.replace(base, overlap0=z.copy(), velocity0=v.copy())
    print(f"from t = {float(ds.time[i])} s, {WINDOW * 1e3} ms: contact {CONTACT}'s approach speed")
    rng = np.random.default_rng(1)
    for rtol, dv in ((1e-12, 0.0), (1e-13, 0.0), (1e-12, 1e-11), (1e-12, 1e-11)):
        run_sys = system
        if dv:
            run_sys = dataclasses.replace(system, velocity0=v + dv * rng.standard_normal(v.size))
        t0 = time.perf_counter()
        options = ReferenceOptions(backend="clusters", rtol=rtol, max_events=10**9)
        raw = integrate_reference(run_sys, options, end_time=WINDOW)
        w = approach_speed(raw.y_end[2::2] + run_sys.velocity0)
        label = f"hertzode rtol {rtol:.0e}" + (f", velocities moved by {dv:.0e} m/s" if dv else "")
        print(f"  {label:48s} {w:.6e} m/s  ({time.perf_counter() - t0:.0f} s)", flush=True)
    t0 = time.perf_counter()
    got = Oracle.from_system(system).solve(rtol=1e-13, t_end=WINDOW)
    w = approach_speed(got["v_end"])
    print(f"  {'oracle, DOP853 rtol 1e-13':48s} {w:.6e} m/s  ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
