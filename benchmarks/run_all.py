"""hertzode's benchmark suite: one command for every table.

Run from the repository root::

    python benchmarks/run_all.py            # work-precision N = 20, 200; Verlet; ~8 minutes
    python benchmarks/run_all.py --quick    # N = 20 only
    python benchmarks/run_all.py --big      # also N = 2000 (about 25 minutes more)

It runs ``work_precision.py`` (reference against scipy's solve_ivp, C-to-Python crossing
cost, cost per step against N, numba compile time, the 2000-grain run) and then
``verlet_bench.py`` (velocity Verlet against LAMMPS, 1e5 steps).  Tables go to stdout,
JSON to ``benchmarks/results/``.  Timings are of this machine; other work running at the
same time makes them noisy, so the ratios within one run are the figures to quote.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main() -> int:
    args = sys.argv[1:]
    for script, extra in (("work_precision.py", args), ("verlet_bench.py", [])):
        print(f"\n=== {script} {' '.join(extra)}", flush=True)
        code = subprocess.call([sys.executable, str(HERE / script), *extra])
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
