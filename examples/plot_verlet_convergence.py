"""
A Verlet convergence study
==========================

Run the paper's velocity Verlet at three steps, measure each against the reference and
fit the observed order: 2 for a correct implementation.
"""

import matplotlib.pyplot as plt

import hertzode as hz
from hertzode.studies import verify

case = hz.Case(
    chain=hz.Chain.mono(20, 5e-3, hz.STEEL),
    wall=hz.Wall(material=hz.STEEL),
    initial=hz.InitialState(velocity=0.1),
)
report = verify.convergence(case, [4e-8, 2e-8, 1e-8])
for name in report.data_vars:
    if name.startswith("observed_order_"):
        print(f"{name}: {float(report[name]):.3f}")

# %%
# ``hertzode.studies.plot`` draws the report (what ``hertzode plot R.nc`` writes).
from hertzode.studies import plot  # noqa: E402

fig = plot.convergence_figure(report)
plt.show()
