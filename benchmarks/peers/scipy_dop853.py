"""A plain scipy script for a chain of N steel grains hitting a steel wall (Hertz
contacts, the grains barely touching and moving at v0 toward the wall at t = 0), the way
a user would write it without hertzode: numpy right-hand side, DOP853, no events.

    python benchmarks/peers/scipy_dop853.py --n 200 --end 2.0e-3 --rtol 1e-10

Prints the right-hand-side calls and the relative energy error at the end (the energy
of the grains and of the contacts, from the state's positions and velocities).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.integrate import solve_ivp

RHO, E, NU = 7.9e3, 200e9, 0.28  # steel: kg/m^3, Pa


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=200)
    p.add_argument("--diameter", type=float, default=5.0e-3)
    p.add_argument("--v0", type=float, default=0.1)
    p.add_argument("--end", type=float, required=True, help="end time, s")
    p.add_argument("--rtol", type=float, default=1e-10)
    a = p.parse_args()
    n, r = a.n, a.diameter / 2
    mass = RHO * 4.0 / 3.0 * math.pi * r**3
    e_star = E / (2.0 * (1.0 - NU**2))  # two steel spheres (and a sphere on steel: E/(...) too)
    k = 4.0 / 3.0 * e_star * math.sqrt(r / 2.0)  # grain-grain, R* = R/2
    k0 = 4.0 / 3.0 * e_star * math.sqrt(r)  # grain-wall, R* = R
    x0 = r + 2.0 * r * np.arange(n)  # centres, m; the wall at x = 0
    y0 = np.concatenate([x0, np.full(n, -a.v0)])

    def forces(x):
        z = np.empty(n)  # z[0]: the wall contact, z[i]: grains i-1 and i
        z[0] = r - x[0]
        z[1:] = 2.0 * r - np.diff(x)
        zp = np.maximum(z, 0.0)
        f = np.empty(n)
        f[0] = k0 * zp[0] ** 1.5
        f[1:] = k * zp[1:] ** 1.5
        return z, zp, f

    def rhs(t, y):
        x, v = y[:n], y[n:]
        _, _, f = forces(x)
        acc = f.copy()  # the contact on the left pushes away from the wall
        acc[:-1] -= f[1:]  # the one on the right pushes toward it
        return np.concatenate([v, acc / mass])

    def energy(y):
        x, v = y[:n], y[n:]
        _, zp, _ = forces(x)
        ks = np.full(n, k)
        ks[0] = k0
        return 0.5 * mass * np.dot(v, v) + np.sum(0.4 * ks * zp**2.5)

    sol = solve_ivp(rhs, (0.0, a.end), y0, method="DOP853", rtol=a.rtol, atol=1e-16)
    if not sol.success:
        raise SystemExit(f"DOP853 failed: {sol.message}")
    e_start, e_end = energy(y0), energy(sol.y[:, -1])
    print(f"rhs_calls {sol.nfev}")
    print(f"energy_error {abs(e_end - e_start) / e_start:.3e}")


if __name__ == "__main__":
    main()
