"""
Checking LAMMPS against the reference
=====================================

Export a case as a LAMMPS deck, run LAMMPS, read its dump back and measure it against
the reference like any other run.  Without ``lmp`` on the PATH this example reads the
output LAMMPS 29 Sep 2021 wrote for the same deck (``examples/data/lammps-five-grains``).
"""

import shutil
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import hertzode as hz
from hertzode.io import lammps
from hertzode.studies import verify

case = hz.Case(
    chain=hz.Chain.mono(5, 5e-3, hz.STEEL),
    wall=hz.Wall(material=hz.STEEL),
    initial=hz.InitialState(velocity=0.1),
)
folder = Path(tempfile.mkdtemp()) / "deck"
deck = lammps.write_deck(case, folder, dt=1e-8, every=50, lammps_version="29 Sep 2021")
print(sorted(p.name for p in folder.iterdir()))

if shutil.which("lmp"):
    seconds = lammps.run_lammps(folder)
    print(f"LAMMPS ran in {seconds:.2f} s")
else:
    recorded = Path(__file__).resolve().parent / "data" / "lammps-five-grains"
    for name in ("dump.hertzode", "final.dump", "log.lammps"):
        shutil.copy(recorded / name, folder / name)
    print("lmp not found: reading the recorded LAMMPS output")

run = lammps.read_run(folder, case)
print(
    f"{run.attrs['lammps_version']}: {run.sizes['time']} samples, "
    f"force check {run.attrs['lammps_force_check']:.1e} of the peak force"
)

# %%
# The errors of LAMMPS's velocity Verlet against the reference.
ref = hz.solve_reference(case)
report = verify.compare(ref, run)
v0 = 0.1
print(f"final velocities: {float(abs(report.final_velocity_error).max()) / v0:.2e} v0")

fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(1e6 * ref.time, ref.wall_force, lw=2, label="reference")
ax.plot(1e6 * run.time, run.wall_force, "--", lw=1, label="LAMMPS, dt = 1e-8 s")
ax.set(xlabel="time (us)", ylabel="wall force (N)")
ax.legend()
fig.tight_layout()
