"""One grain's impact: the undamped Hertz impact in closed form, the coefficient of
restitution, and its known forms.

An undamped Hertz contact F = k z^(3/2) between a grain and a rigid flat wall (or the
relative motion of two grains, with their reduced mass m_eff) hit at the speed v
reaches its largest overlap z_max = (5 m_eff v^2 / (4 k))^(2/5) (energy: m v^2 / 2 =
(2/5) k z^(5/2)), the force k z_max^(3/2) there, and lasts
t_c = 2 int_0^z_max dz / sqrt(v^2 - (4 k / (5 m)) z^(5/2)) = C z_max / v with
C = 2 sqrt(pi) Gamma(7/5) / Gamma(9/10) = 2.9432... (:data:`CONTACT_TIME_CONSTANT`,
twice :data:`hertzode.model.TAU0_CONSTANT`; Chung & Ooi's 2.94): :func:`hertz_impact`.

One grain on the wall (contact 0) is the impact test of DEM codes: ``e`` is its
rebound speed over its impact speed.  For weak damping the coefficient has closed
forms, written here in the scaled Hertz bounce x'' = -x^(3/2) (x = z / L, time in
L / v, L = (m v^2 / k)^(2/5), x(0) = 0, x'(0) = 1):

* linear damping eta (``velocity``: eta = c; ``mass_velocity``: eta = c m):
  x'' = -x^(3/2) - gamma x' with gamma = eta L / (m v), and to first order
  1 - e = gamma I_0, I_0 = int x'^2 dtau = 2 int_0^xm sqrt(1 - 0.8 x^(5/2)) dx
  (:data:`LINEAR_INTEGRAL`; xm = 1.25^(2/5));
* ``viscoelastic`` (eta = a sqrt(z)): e = 1 - C1 b + C2 b^2 - ... with
  b = (a / k) (k / m)^(2/5) v^(1/5), C1 = 1.15344, C2 = 0.79826 (Schwager & Poeschel,
  Phys. Rev. E 57, 650 (1998); Ramirez et al., Phys. Rev. E 60, 4465 (1999));
  C1 = 2 int_0^xm sqrt(x) sqrt(1 - 0.8 x^(5/2)) dx;
* ``tsuji`` (eta = alpha sqrt(m k) z^(1/4)): x'' = -x^(3/2) - alpha x^(1/4) x', so e
  depends on alpha alone, not on the speed or the mass.

A grain dropped from rest under gravity g with its surface a height h above the wall
(MFIX's DEM01) meets it at t_1 = sqrt(2 h / g) with v_1 = sqrt(2 g h); gravity keeps
pushing during the contact, so undamped the largest overlap solves
m v_1^2 / 2 + m g z = (2/5) k z^(5/2) (:func:`hertz_drop`), and the grain leaves at
v_1 again.  A hard sphere of restitution e rebounds to the heights
h_k = (h_0 - r) e^(2k) + r of its centre (DEM02, :func:`hard_sphere_bounce_heights`);
a Hertz contact takes a time t_c, during which gravity acts, so a soft sphere's heights
differ from these by a fraction of order g t_c / v_1.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import xarray as xr

__all__ = [
    "CONTACT_TIME_CONSTANT",
    "LINEAR_INTEGRAL",
    "VISCOELASTIC_C1",
    "VISCOELASTIC_C2",
    "HertzDrop",
    "HertzImpact",
    "hard_sphere_bounce_heights",
    "hertz_drop",
    "hertz_impact",
    "linear_damping_restitution",
    "restitution",
    "viscoelastic_restitution",
]

#: t_c v / z_max of an undamped Hertz impact: 2 sqrt(pi) Gamma(7/5) / Gamma(9/10)
CONTACT_TIME_CONSTANT = 2.0 * math.sqrt(math.pi) * math.gamma(1.4) / math.gamma(0.9)


class HertzImpact(NamedTuple):
    """The undamped Hertz impact in closed form (module docstring)."""

    max_overlap: float  #: z_max, m
    max_force: float  #: k z_max^(3/2), N
    contact_time: float  #: t_c, s


def hertz_impact(mass: float, stiffness: float, speed: float) -> HertzImpact:
    """Largest overlap, largest force and contact time of an undamped Hertz impact.

    Parameters
    ----------
    mass : float
        The grain's mass, or the pair's reduced mass m1 m2 / (m1 + m2), kg.
    stiffness : float
        k of F = k z^(3/2), N/m^1.5 ((4/3) E* sqrt(R*)).
    speed : float
        Impact (relative) speed, m/s, > 0.

    Returns
    -------
    HertzImpact
    """
    for name, value in (("mass", mass), ("stiffness", stiffness), ("speed", speed)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"`{name}` must be finite and > 0, got {value!r}")
    z = (1.25 * mass * speed**2 / stiffness) ** 0.4
    return HertzImpact(z, stiffness * z**1.5, CONTACT_TIME_CONSTANT * z / speed)


class HertzDrop(NamedTuple):
    """A grain dropped on the wall under gravity, in closed form (module docstring)."""

    contact_time: float  #: t_1, when it meets the wall, s
    impact_speed: float  #: v_1, m/s
    max_overlap: float  #: z_max of the undamped contact, gravity included, m
    max_force: float  #: k z_max^(3/2), N


def hertz_drop(mass: float, stiffness: float, height: float, gravity: float) -> HertzDrop:
    """First contact, impact speed and undamped largest overlap of a drop from rest.

    Parameters
    ----------
    mass : float
        The grain's mass, kg.
    stiffness : float
        k_0 of the wall contact, N/m^1.5.
    height : float
        The fall of its surface to the wall (the wall gap), m, > 0.
    gravity : float
        g, m/s^2, > 0.

    Returns
    -------
    HertzDrop
        z_max is the root of (2/5) k z^(5/2) - m g z - m v_1^2 / 2 (the energy at the
        turning point), found to the last bits by bisection refined by Newton's method.
    """
    for name, value in (
        ("mass", mass),
        ("stiffness", stiffness),
        ("height", height),
        ("gravity", gravity),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"`{name}` must be finite and > 0, got {value!r}")
    v1 = math.sqrt(2.0 * gravity * height)
    t1 = math.sqrt(2.0 * height / gravity)

    def f(z: float) -> float:
        return 0.4 * stiffness * z**2.5 - mass * gravity * z - 0.5 * mass * v1 * v1

    # f < 0 on (0, z_max), > 0 beyond: the gravity-free overlap is below the root,
    # and the overlap of twice the energy above it
    lo = (1.25 * mass * v1 * v1 / stiffness) ** 0.4
    hi = 2.0 * lo
    while f(hi) <= 0.0:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if f(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    z = 0.5 * (lo + hi)
    for _ in range(3):  # Newton on the bracketed root: exact to round-off
        z -= f(z) / (stiffness * z**1.5 - mass * gravity)
    return HertzDrop(t1, v1, z, stiffness * z**1.5)


def hard_sphere_bounce_heights(
    drop_height: float, radius: float, restitution: float, bounces: int
) -> list[float]:
    """Heights h_k = (h_0 - r) e^(2k) + r of a hard sphere's centre after bounce k.

    Parameters
    ----------
    drop_height : float
        h_0, the centre's height at rest before the first fall, m.
    radius : float
        r, m.
    restitution : float
        e, 0 <= e <= 1.
    bounces : int
        How many heights, k = 1 .. bounces.
    """
    if not 0.0 <= restitution <= 1.0:
        raise ValueError(f"`restitution` must be in [0, 1], got {restitution!r}")
    if not drop_height > radius > 0.0:
        raise ValueError(
            f"`drop_height` must be > `radius` > 0, got {drop_height!r} and {radius!r}"
        )
    return [(drop_height - radius) * restitution ** (2 * k) + radius for k in range(1, bounces + 1)]


#: int x'^2 dtau over the undamped scaled Hertz bounce (scipy's quad, to about 1e-13).
LINEAR_INTEGRAL = 1.787814144288355
#: The viscoelastic series' first two coefficients.
VISCOELASTIC_C1 = 1.15344
VISCOELASTIC_C2 = 0.79826


def restitution(ds: xr.Dataset) -> float:
    """e of a one-grain result: its rebound speed over its impact speed.

    Parameters
    ----------
    ds : xarray.Dataset
        A result (:mod:`hertzode.io.dataset`) of one grain that arrives at the wall
        (``initial_velocity`` < 0) and whose collision ended.

    Returns
    -------
    float
        ``final_velocity / -initial_velocity``: 1 undamped, < 1 damped.

    Raises
    ------
    ValueError
        For more than one grain (a chain's centre-of-mass restitution is
        :func:`hertzode.studies.analysis.com_restitution`), a grain that does not
        approach the wall, or a collision that did not end.
    """
    n = ds.sizes.get("grain", 0)
    if n != 1:
        raise ValueError(
            f"`restitution` needs a one-grain result, got {n} grains; use com_restitution "
            "for a chain's centre of mass"
        )
    v_in = float(ds["initial_velocity"].values[0])
    if v_in >= 0.0:
        raise ValueError(f"the grain must approach the wall, got initial velocity {v_in!r} m/s")
    if not int(ds.attrs.get("collision_ended", 1)):
        raise ValueError("the collision did not end: no rebound speed")
    return float(ds["final_velocity"].values[0]) / -v_in


def linear_damping_restitution(eta: float, mass: float, stiffness: float, speed: float) -> float:
    """First-order e = 1 - gamma I_0 of weak linear damping (module docstring).

    Parameters
    ----------
    eta : float
        Damping coefficient, N s/m (``velocity``: c; ``mass_velocity``: c m).
    mass : float
        kg.
    stiffness : float
        k, N/m^1.5.
    speed : float
        Impact speed, m/s.

    Returns
    -------
    float
        Accurate to O(gamma^2).
    """
    length = (mass * speed**2 / stiffness) ** 0.4
    gamma = eta * length / (mass * speed)
    return 1.0 - gamma * LINEAR_INTEGRAL


def viscoelastic_restitution(a: float, mass: float, stiffness: float, speed: float) -> float:
    """e = 1 - C1 b + C2 b^2 of the viscoelastic damping eta = a sqrt(z) (module
    docstring); accurate to O(b^3).

    Parameters
    ----------
    a : float
        Prefactor, N s/m^1.5 (hertzode's ``damping_prefactor``: c m_eff sqrt(R_eff)).
    mass, stiffness, speed : float
        kg, N/m^1.5, m/s.
    """
    b = (a / stiffness) * (stiffness / mass) ** 0.4 * speed**0.2
    return 1.0 - VISCOELASTIC_C1 * b + VISCOELASTIC_C2 * b * b
