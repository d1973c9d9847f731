"""What the restart at every opening and closing buys: one collision of two grains.

Run from the repository root::

    python benchmarks/restart_value.py        # a few seconds

Two steel grains of 5 mm (no wall), one at rest, the other arriving at v0 = 0.1 m/s
across a gap of 0.1 um: an elastic collision that exchanges their velocities exactly.
Integrated two ways at each tolerance:

* one CVODE (scikit-sundae, Adams with Newton, maximum order 5, 8 and 12) through the
  whole collision, the force max(z, 0)^(3/2) never switched: its steps cross the
  closing and the opening, where the force's derivatives grow without bound;
* hertzode (backend "direct"), which locates the closing and the opening and restarts
  CVODE at each.

The table is the largest final velocity's distance from the exact exchange, in units
of v0.
"""

from __future__ import annotations

import numpy as np
from sksundae.cvode import CVODE

from hertzode import STEEL, Case, Chain, InitialState, Wall, solve_reference
from hertzode.model import build_system
from hertzode.model.params import OutputOptions, ReferenceOptions

V0 = 0.1  # m/s
GAP = 1e-7  # m


def case(rtol: float) -> Case:
    return Case(
        chain=Chain.mono(2, 5e-3, STEEL),
        wall=Wall(none=True),
        initial=InitialState(velocity=(0.0, V0), gap=(GAP,)),
        reference=ReferenceOptions(rtol=rtol, backend="direct"),
        output=OutputOptions(times=(0.0,)),
    )


def through(rtol: float, max_order: int) -> float:
    """The relative motion z'' = -k z^(3/2) / mu across the collision by one CVODE: the
    final closing speed's distance from -v0, in units of v0."""
    system = build_system(case(rtol))
    k, mu = float(system.stiffness[1]), float(system.mass[0]) / 2.0

    def rhs(t, y, yp):
        yp[0] = y[1]
        yp[1] = -k * max(y[0], 0.0) ** 1.5 / mu

    # the tolerances hertzode derives from rtol (1e-3 rtol times the length and speed)
    atol = np.array([rtol * 1e-3 * float(system.radius[0]), rtol * 1e-3 * V0])
    solver = CVODE(rhs, method="Adams", rtol=rtol, atol=atol, max_order=max_order,
                   max_num_steps=10**7)  # fmt: skip
    end = 2.0 * GAP / V0 + 1e-4  # past the collision (about 45 us)
    got = solver.solve(np.array([0.0, end]), np.array([-GAP, V0]))
    return abs(got.y[-1][1] / V0 + 1.0)


def main() -> None:
    print("two steel grains at 0.1 m/s: final speed's distance from the exact exchange / v0")
    print(f"{'rtol':>8s}  {'one CVODE, q<=5':>16s} {'q<=8':>10s} {'q<=12':>10s}  {'restarts':>10s}")
    for rtol in (1e-10, 1e-12):
        one = [through(rtol, q) for q in (5, 8, 12)]
        v = solve_reference(case(rtol)).final_velocity.values
        restart = float(np.abs(v - np.array([-V0, 0.0])).max() / V0)
        print(f"{rtol:8.0e}  {one[0]:16.1e} {one[1]:10.1e} {one[2]:10.1e}  {restart:10.1e}")


if __name__ == "__main__":
    main()
