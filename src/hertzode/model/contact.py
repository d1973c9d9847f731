"""The one Hertz contact law and the paper's pair stiffness, shared by every integrator.

Both the CVODE reference and the velocity-Verlet kernel call :func:`hertz_force`, so a
difference between them measures the integrators, not two physics.
"""

from __future__ import annotations

import math

import numba

__all__ = [
    "contact_force",
    "damping_factor",
    "hertz_energy",
    "hertz_force",
    "net_force_and_slope",
    "pair_stiffness",
    "rigid_wall_stiffness",
    "wall_stiffness",
]


@numba.njit(cache=True, inline="always")
def hertz_force(k: float, z: float) -> float:
    """Hertz normal force F = k z^(3/2) for z > 0, else 0.

    Parameters
    ----------
    k : float
        Contact stiffness, N/m^1.5.
    z : float
        Overlap, m (positive = compressed).

    Returns
    -------
    float
        Repulsive force, N (>= 0).
    """
    if z > 0.0:
        return k * z * math.sqrt(z)
    return 0.0


@numba.njit(cache=True, inline="always")
def damping_factor(law: int, z: float) -> float:
    """z^p of the damping coefficient eta(z) = a z^p, for z > 0.

    ``law`` is :mod:`hertzode.model.damping`'s code of p: 1 (p = 0), 2 (p = 1/2),
    3 (p = 1/4), with or without its limit bit 4; 0 (no damping) gives 0.
    """
    p = law & 3
    if p == 1:
        return 1.0
    if p == 2:
        return math.sqrt(z)
    if p == 3:
        return math.sqrt(math.sqrt(z))
    return 0.0


@numba.njit(cache=True, inline="always")
def contact_force(k: float, a: float, law: int, z: float, w: float) -> float:
    """The normal force F = k z^(3/2) + a z^p w of a (damped) contact, 0 if z <= 0.

    Parameters
    ----------
    k : float
        Contact stiffness, N/m^1.5.
    a : float
        Damping prefactor, N s/m^(1+p) (:func:`hertzode.model.damping.damping_prefactors`).
    law : int
        The code of the power p (:func:`damping_factor`); 0: undamped, F = k z^(3/2).
        With the limit bit (4, :data:`hertzode.model.damping.LAW_LIMIT`) a negative
        force is set to 0 (LAMMPS's ``limit_damping``).
    z : float
        Overlap, m (positive = compressed).
    w : float
        Closing speed dz/dt, m/s (positive while compressing).

    Returns
    -------
    float
        Force, N; negative (attractive) where the damping term outweighs the elastic
        one, as in LAMMPS without ``limit_damping`` (0 there with it).
    """
    if z > 0.0:
        f = k * z * math.sqrt(z)
        if law != 0:
            f += a * damping_factor(law, z) * w
            if law & 4 and f < 0.0:
                f = 0.0
        return f
    return 0.0


@numba.njit(cache=True, inline="always")
def net_force_and_slope(k: float, a: float, law: int, z: float, w: float, dw: float):
    """G = k z^(3/2) + a z^p w, the force before ``limit`` sets it to max(G, 0), and
    dG/dt, for z > 0: the root function of the events where a limited contact's force
    vanishes or returns.

    Parameters
    ----------
    k, a, law, z, w
        As in :func:`contact_force` (z > 0).
    dw : float
        d^2 z / dt^2, m/s^2.

    Returns
    -------
    g, dg : float
        N and N/s.
    """
    r = math.sqrt(z)
    f = damping_factor(law, z)
    p = law & 3
    # d(z^p)/dt = p z^(p-1) w: 0, w / (2 sqrt(z)), w / (4 z^(3/4))
    df = 0.0 if p == 1 else (0.5 * w / r if p == 2 else 0.25 * w * f / z)
    g = k * z * r + a * f * w
    dg = 1.5 * k * r * w + a * (df * w + f * dw)
    return g, dg


@numba.njit(cache=True, inline="always")
def hertz_energy(k: float, z: float) -> float:
    """Elastic energy (2/5) k z^(5/2) of a contact with overlap ``z`` (J), 0 if z <= 0."""
    if z > 0.0:
        return 0.4 * k * z * z * math.sqrt(z)
    return 0.0


def pair_stiffness(y1: float, y2: float, r1: float, r2: float) -> float:
    """The paper's pair stiffness k = (4/3) Y1 Y2/(Y1+Y2) sqrt(R1 R2/(R1+R2)).

    Parameters
    ----------
    y1, y2 : float
        Plane moduli Y = E / (1 - nu^2) of the two grains, Pa.
    r1, r2 : float
        Radii, m.

    Returns
    -------
    float
        k in F = k z^(3/2), N/m^1.5.
    """
    return (4.0 / 3.0) * (y1 * y2 / (y1 + y2)) * math.sqrt(r1 * r2 / (r1 + r2))


def wall_stiffness(y_grain: float, y_wall: float, r_grain: float) -> float:
    """Stiffness of a flat wall of plane modulus ``y_wall`` against a grain.

    A flat wall is a sphere of infinite radius, so sqrt(R*) -> sqrt(R_1):
    k_0 = (4/3) Y1 Yw/(Y1+Yw) sqrt(R1).  N/m^1.5.
    """
    return (4.0 / 3.0) * (y_grain * y_wall / (y_grain + y_wall)) * math.sqrt(r_grain)


def rigid_wall_stiffness(y_grain: float, r_grain: float) -> float:
    """The limit Y_wall -> infinity of :func:`wall_stiffness`: (4/3) Y1 sqrt(R1), N/m^1.5."""
    return (4.0 / 3.0) * y_grain * math.sqrt(r_grain)
