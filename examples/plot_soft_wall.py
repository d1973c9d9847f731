"""
A soft wall and n_max
=====================

On a wall ten times softer than the grains, more grains add to the first wall-force
maximum F_A.  The simulated n_max (the shortest chain whose F_A equals the long-chain
value) is set against the paper's Eq. (7).
"""

import matplotlib.pyplot as plt
import numpy as np

import hertzode as hz
from hertzode.studies import analysis, paper

d, v0 = 5e-3, 0.1
k_g = paper.grain_stiffness()  # N/m^1.5, the paper's steel grains
wall = hz.Wall(stiffness=0.1 * k_g)
lengths = np.arange(1, 16)
runs = {
    n: hz.solve_reference(
        hz.Case(
            chain=hz.Chain.mono(int(n), d, hz.STEEL),
            wall=wall,
            initial=hz.InitialState(velocity=v0),
        )
    )
    for n in lengths
}
F_A = np.array([analysis.F_A(runs[n]) for n in lengths])
n_sim = analysis.n_max_simulated(lengths, F_A)
n_eq7 = analysis.n_max_theory(v0, analysis.v_max(runs[lengths[-1]]), 0.1 * k_g, k_g)
print(f"n_max simulated: {n_sim}; Eq. (7): {n_eq7:.2f} ({analysis.classify_wall(n_eq7)} wall)")

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(lengths, F_A, "o-")
ax.axvline(n_sim, ls="--", c="k", lw=0.8, label="n_max simulated")
ax.axvline(n_eq7, ls=":", c="r", lw=0.8, label="n_max, Eq. (7)")
ax.set(xlabel="chain length N", ylabel="F_A (N)", title="k0/kg = 0.1")
ax.legend()
fig.tight_layout()
