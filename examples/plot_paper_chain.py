"""
The paper's chain
=================

Twenty steel grains (d = 5 mm) barely touching, moving toward a steel wall at
0.1 m/s: solve it with the reference, read the first wall-force maximum F_A and the
event table, and plot the wall force.
"""

import matplotlib.pyplot as plt

import hertzode as hz
from hertzode.studies import analysis

case = hz.Case(
    chain=hz.Chain.mono(20, 5e-3, hz.STEEL),
    wall=hz.Wall(material=hz.STEEL),
    initial=hz.InitialState(velocity=0.1),
)
ds = hz.solve_reference(case)
print(f"F_A = {analysis.F_A(ds):.6f} N; {ds.sizes['event']} events")

# %%
# The event table: time, contact (0 = the wall), kind and force of every event.
events = ds[["event_time", "event_contact", "event_kind", "event_force"]].to_dataframe()
kinds = dict(zip(ds.event_kind.flag_values, ds.event_kind.flag_meanings.split(), strict=True))
events["event_kind"] = events["event_kind"].map(kinds)
print(events.head(8))

# %%
# Per contact: when it first closed and last opened, and its largest force.
print(analysis.contact_table(ds).to_dataframe().head())

# %%
# The wall force, with its maxima (located events, not samples) marked.
maxima = analysis.wall_maxima(ds)
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.plot(1e6 * ds.time, ds.wall_force, lw=1)
ax.plot(1e6 * maxima.time, maxima.force, "o", ms=4, label="maxima")
ax.set(xlabel="time (us)", ylabel="wall force (N)", title=ds.attrs["title"])
ax.legend()
fig.tight_layout()
