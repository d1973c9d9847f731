"""One grain's impact: its coefficient of restitution, and the known forms.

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
"""

from __future__ import annotations

import xarray as xr

__all__ = [
    "LINEAR_INTEGRAL",
    "VISCOELASTIC_C1",
    "VISCOELASTIC_C2",
    "linear_damping_restitution",
    "restitution",
    "viscoelastic_restitution",
]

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
