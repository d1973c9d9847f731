"""
A small sweep on Dask
=====================

F_A against the chain length and the wall stiffness, one reference per point, run on a
local Dask cluster; the summary is a Dataset with one dimension per axis.  Dask starts
its workers as new Python processes, which import this script again: the work goes
under ``if __name__ == "__main__"``.
"""

import tempfile

import matplotlib.pyplot as plt

from hertzode.studies import paper
from hertzode.studies.sweep import sweep

if __name__ == "__main__":
    k_g = paper.grain_stiffness()
    spec = {
        "base": {
            "grains": {"count": 1, "diameter": 5e-3, "material": "steel"},
            "wall": {"stiffness": k_g},
            "initial": {"velocity": 0.1},
        },
        "axes": {
            "grains.count": [1, 2, 3, 5, 8],
            "wall.stiffness": [0.1 * k_g, k_g, 10 * k_g],
        },
    }
    summary = sweep(spec, tempfile.mkdtemp(), workers=1, progress=False)
    print(summary.F_A.to_pandas())

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for k0 in summary["wall.stiffness"].values:
        ax.plot(
            summary["grains.count"],
            summary.F_A.sel({"wall.stiffness": k0}),
            "o-",
            label=f"k0/kg = {k0 / k_g:g}",
        )
    ax.set(xlabel="chain length N", ylabel="F_A (N)")
    ax.legend()
    fig.tight_layout()
