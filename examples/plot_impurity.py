"""
A light impurity
================

The same chain with grain 5 half as heavy: F_A is unchanged, and a second large
maximum F_B appears.
"""

import matplotlib.pyplot as plt

import hertzode as hz
from hertzode.studies import analysis

chain = hz.Chain.mono(20, 5e-3, hz.STEEL)
wall, initial = hz.Wall(material=hz.STEEL), hz.InitialState(velocity=0.1)
mono = hz.solve_reference(hz.Case(chain=chain, wall=wall, initial=initial))
light = hz.solve_reference(
    hz.Case(chain=chain.with_impurity(5, mass_ratio=0.5), wall=wall, initial=initial)
)
print(f"F_A: {analysis.F_A(mono):.5f} N without, {analysis.F_A(light):.5f} N with the impurity")
print(f"F_B = {analysis.F_B(light, baseline=mono):.4f} N")

fig, ax = plt.subplots(figsize=(7, 3.5))
for ds, label in ((mono, "mono-dispersed"), (light, "light impurity at grain 5")):
    ax.plot(1e6 * ds.time, ds.wall_force, lw=1, label=label)
ax.set(xlabel="time (us)", ylabel="wall force (N)")
ax.legend()
fig.tight_layout()
