"""Wall time of the velocity-Verlet kernel: N = 20 and 1000 grains, dt = 1e-8 s, 1e5 steps.

Run: ``python benchmarks/verlet_bench.py``.  The run has a fixed end time of 1e-3 s
(1e5 steps) and the collision-end check is kept off by a tiny gravity (1e-30 m/s^2, no
effect on the numbers), so every N really takes 1e5 steps.  LAMMPS is timed too if
``lmp`` is on PATH (input generated here: granular wall, hertz/material, same steps):
its own "Loop time" (the time stepping, without start-up and set-up) and the whole
process.  Prints a table with the ratio hertzode / LAMMPS loop time and writes
``benchmarks/results/verlet.json``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from hertzode.integrate.verlet import integrate_verlet
from hertzode.model import build_system
from hertzode.model.params import STEEL, Case, Chain, InitialState, Wall

DT = 1e-8
STEPS = 100_000


def time_verlet(n: int, repeats: int = 7) -> float:
    case = Case(
        chain=Chain.mono(n, 5e-3, STEEL),
        wall=Wall(material=STEEL),
        initial=InitialState(0.1),
        gravity=1e-30,
        end_time=STEPS * DT,
    )
    system = build_system(case)
    integrate_verlet(system, DT, end_time=10 * DT)  # compile / load the cache
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        raw = integrate_verlet(system, DT, end_time=STEPS * DT)
        best = min(best, time.perf_counter() - t)
        assert raw.counters["steps"] == STEPS
    return best


LAMMPS_INPUT = """\
units si
atom_style sphere
dimension 3
boundary f p p
region box block 0 {length} -0.01 0.01 -0.01 0.01
create_box 1 box
{atoms}
set type 1 density 7900
set type 1 diameter 0.005
velocity all set -0.1 0 0
pair_style granular
pair_coeff * * hertz/material 2e11 0.0 0.28 tangential linear_nohistory 0 0
fix wall all wall/gran/region granular hertz/material 2e11 0.0 0.28 \
  tangential linear_nohistory 0 0 region box
fix nve all nve/sphere
comm_modify vel yes
timestep {dt}
run {steps}
"""


def time_lammps(n: int, repeats: int = 3) -> tuple[float, float] | None:
    """Best (loop time, whole process) of LAMMPS over ``repeats`` runs, s; None without
    ``lmp``.  The loop time is LAMMPS's own "Loop time" line (required)."""
    lmp = shutil.which("lmp")
    if lmp is None:
        return None
    atoms = "\n".join(f"create_atoms 1 single {0.0025 + 0.005 * i} 0 0" for i in range(n))
    text = LAMMPS_INPUT.format(length=0.005 * n + 0.01, atoms=atoms, dt=DT, steps=STEPS)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "in.chain"
        path.write_text(text)
        best_loop = best_whole = float("inf")
        for _ in range(repeats):
            t = time.perf_counter()
            done = subprocess.run(
                [lmp, "-in", str(path), "-log", "none"],
                cwd=tmp,
                check=False,
                capture_output=True,
                text=True,
            )
            whole = time.perf_counter() - t
            m = re.search(r"Loop time of ([0-9.eE+-]+)", done.stdout)
            if done.returncode != 0 or m is None:
                return None
            best_loop = min(best_loop, float(m.group(1)))
            best_whole = min(best_whole, whole)
        return best_loop, best_whole


def main() -> None:
    print(f"velocity Verlet, dt = {DT:g} s, {STEPS} steps (best of 7 hertzode, 3 LAMMPS runs)")
    print(
        f"{'N':>6} {'hertzode [s]':>13} {'ns/grain/step':>14} {'LAMMPS loop [s]':>16} "
        f"{'LAMMPS whole [s]':>17} {'ratio':>7}"
    )
    rows = []
    for n in (20, 1000):
        t = time_verlet(n)
        lt = time_lammps(n)
        row = dict(N=n, steps=STEPS, hertzode_seconds=t, lammps_loop_seconds=None)
        if lt is None:
            tail = f"{'(no lmp)':>16} {'':>17} {'':>7}"
        else:
            row.update(lammps_loop_seconds=lt[0], lammps_whole_seconds=lt[1], ratio=t / lt[0])
            tail = f"{lt[0]:16.3f} {lt[1]:17.3f} {t / lt[0]:7.3f}"
        rows.append(row)
        print(f"{n:6d} {t:13.4f} {1e9 * t / (n * STEPS):14.2f} {tail}")
    out = Path(__file__).parent / "results"
    out.mkdir(exist_ok=True)
    (out / "verlet.json").write_text(
        json.dumps(dict(machine=os.uname().nodename, cpus=os.cpu_count(), rows=rows), indent=1)
    )
    print(f"written {out / 'verlet.json'}")


if __name__ == "__main__":
    main()
