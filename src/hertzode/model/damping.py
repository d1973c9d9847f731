"""Dissipative normal contacts: the damping models of LAMMPS's ``pair granular``.

A contact with overlap z > 0 and closing speed w = dz/dt (positive while it
compresses) carries the normal force

    F = k z^(3/2) + eta(z) w,

with eta(z) = a z^p: a prefactor ``a`` per contact and a power ``p`` per model.
The models and the meaning of their coefficient c are those of LAMMPS's ``pair
granular`` and ``fix wall/gran granular`` (``damping`` keyword; LAMMPS 29 Sep 2021,
``PairGranular::compute`` and ``PairGranular::coeff``):

=====================  ================================  =====  ==============
model                  eta(z)                            p      c, unit
=====================  ================================  =====  ==============
``none``               0                                 -      -
``velocity``           c                                 0      N s/m
``mass_velocity``      c m_eff                           0      1/s
``viscoelastic``       c m_eff sqrt(R_eff z)             1/2    1/(m s)
``tsuji``              alpha(e) sqrt(m_eff k) z^(1/4)    1/4    e (0 < e <= 1)
``coeff_restitution``  beta(e) sqrt(m_eff k) z^(1/4)     1/4    e (0 < e <= 1)
=====================  ================================  =====  ==============

m_eff = m_i m_j / (m_i + m_j) and R_eff = R_i R_j / (R_i + R_j) for two grains,
m_1 and R_1 for grain 1 on the flat wall.  LAMMPS writes the Hertz force as
k_n a z with a = sqrt(R_eff z), so its ``tsuji`` factor sqrt(m_eff k_n a) is
sqrt(m_eff k) z^(1/4) in hertzode's k = k_n sqrt(R_eff); alpha(e) is LAMMPS's
polynomial fit (:func:`tsuji_alpha`).  ``coeff_restitution`` is the damping of that
name in LAMMPS releases newer than 29 Sep 2021 (``GranSubModDampingCoeffRestitution``,
its Hertzian branch): the same form with beta(e) = -sqrt(5) ln e / sqrt(pi^2 + ln^2 e)
(:func:`restitution_beta`; LAMMPS writes sqrt(3/2) 2 sqrt(5/6) for sqrt(5)) and
sqrt(m_eff F_n / z) = sqrt(m_eff k) z^(1/4).  Without ``limit`` the force of a damped
contact turns attractive (F < 0) near the end of its contact, as in LAMMPS; with
``limit`` (LAMMPS's ``limit_damping``) a net attractive force is set to 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import show

__all__ = [
    "CF_UNITS",
    "DAMPING_MODELS",
    "LAW_LIMIT",
    "LAW_NONE",
    "RESTITUTION_MODELS",
    "Damping",
    "damping_law",
    "damping_prefactors",
    "restitution_beta",
    "tsuji_alpha",
]

#: The models, in the order of the table in the module docstring.
DAMPING_MODELS = (
    "none", "velocity", "mass_velocity", "viscoelastic", "tsuji", "coeff_restitution",
)  # fmt: skip
#: The models whose coefficient is a coefficient of restitution e, 0 < e <= 1
RESTITUTION_MODELS = ("tsuji", "coeff_restitution")

#: The power p of eta(z) = a z^p, as the compiled contact law's integer code
#: (:func:`hertzode.model.contact.damping_factor`): 0 none, 1 p = 0, 2 p = 1/2, 3 p = 1/4;
#: plus :data:`LAW_LIMIT` with ``limit``.
LAW_NONE, LAW_CONSTANT, LAW_SQRT, LAW_QUARTER = 0, 1, 2, 3
#: The bit of the law's code that sets a net attractive force to 0 (``limit``).
LAW_LIMIT = 4
_LAWS = {
    "none": LAW_NONE,
    "velocity": LAW_CONSTANT,
    "mass_velocity": LAW_CONSTANT,
    "viscoelastic": LAW_SQRT,
    "tsuji": LAW_QUARTER,
    "coeff_restitution": LAW_QUARTER,
}
#: The coefficient's unit as UDUNITS writes it (CF's ``units``), by model
CF_UNITS = {"none": "1", "velocity": "N s m-1", "mass_velocity": "s-1",
            "viscoelastic": "m-1 s-1", "tsuji": "1", "coeff_restitution": "1"}  # fmt: skip
_UNITS = {
    "velocity": "N s/m",
    "mass_velocity": "1/s",
    "viscoelastic": "1/(m s)",
    "tsuji": "the coefficient of restitution e",
    "coeff_restitution": "the coefficient of restitution e",
}


def tsuji_alpha(e: float) -> float:
    """LAMMPS's fit alpha(e) of Tsuji's damping to a coefficient of restitution e.

    alpha = 1.2728 - 4.2783 e + 11.087 e^2 - 22.348 e^3 + 27.467 e^4 - 18.022 e^5
    + 4.8218 e^6 (``PairGranular::coeff``); alpha(1) = 0.0003, not exactly 0.
    """
    c = (1.2728, -4.2783, 11.087, -22.348, 27.467, -18.022, 4.8218)
    return float(sum(ci * e**i for i, ci in enumerate(c)))


def restitution_beta(e: float) -> float:
    """beta(e) = -sqrt(5) ln e / sqrt(pi^2 + ln^2 e) of ``coeff_restitution`` (LAMMPS's
    ``GranSubModDampingCoeffRestitution::init`` for Hertzian contacts); 0 at e = 1."""
    log_e = math.log(e)
    return -math.sqrt(5.0) * log_e / math.sqrt(math.pi**2 + log_e**2)


@dataclass(frozen=True)
class Damping:
    """The ``[damping]`` table of a case: one model for every contact.

    Parameters
    ----------
    model : {"none", "velocity", "mass_velocity", "viscoelastic", "tsuji", \
"coeff_restitution"}
        The damping model (module docstring); "none" (default) is the undamped chain.
    coefficient : float
        c of the grain contacts in the model's unit (for "tsuji" and
        "coeff_restitution": e); >= 0 (0 < e <= 1 for those two).
    limit : bool
        Set a net attractive force to 0 (LAMMPS's ``limit_damping``).
    wall_coefficient : float, optional
        The wall contact's own c (default: ``coefficient``).

    Raises
    ------
    ValueError
        For an unknown model, a negative or non-finite coefficient, an e outside
        (0, 1] for "tsuji" or "coeff_restitution", or coefficients given with model
        "none".
    """

    model: str = "none"
    coefficient: float = 0.0
    limit: bool = False
    wall_coefficient: float | None = None

    def __post_init__(self) -> None:
        if self.model not in DAMPING_MODELS:
            rule = ", ".join(repr(m) for m in DAMPING_MODELS)
            raise ValueError(f"`model` of [damping] must be one of {rule}, got {self.model!r}")
        if not isinstance(self.limit, bool):
            raise ValueError(f"`limit` of [damping] must be true or false, got {self.limit!r}")
        if self.model in RESTITUTION_MODELS and self.coefficient == 0.0:
            raise ValueError(
                f"`coefficient` of [damping] (e) must be given with model {self.model!r}, in (0, 1]"
            )
        for name in ("coefficient", "wall_coefficient"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"`{name}` of [damping] must be a number, got {value!r}")
            value = float(value)
            object.__setattr__(self, name, value)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(
                    f"`{name}` of [damping] must be finite and >= 0, got {show(value)}"
                )
            if self.model in RESTITUTION_MODELS and not 0.0 < value <= 1.0:
                raise ValueError(
                    f"`{name}` of [damping] is the coefficient of restitution e with model "
                    f"{self.model!r} and must be in (0, 1], got {show(value)}"
                )
        if self.model == "none" and (
            self.coefficient != 0.0 or self.wall_coefficient or self.limit
        ):
            raise ValueError(
                "`coefficient` and `limit` of [damping] must be 0 and false with model "
                f"'none', got {show(self.coefficient)} and {str(self.limit).lower()} (choose a "
                "model: " + ", ".join(repr(m) for m in DAMPING_MODELS[1:]) + ")"
            )

    @property
    def active(self) -> bool:
        """Whether any contact is damped."""
        return self.model != "none"

    @property
    def wall(self) -> float:
        """The wall contact's coefficient c."""
        return self.coefficient if self.wall_coefficient is None else self.wall_coefficient

    @property
    def unit(self) -> str:
        """The unit of the coefficient ("" for "none")."""
        return _UNITS.get(self.model, "")


def damping_law(damping: Damping) -> int:
    """The compiled contact law's code for ``damping``: its power p (``LAW_*``), plus
    :data:`LAW_LIMIT` with ``limit``."""
    code = _LAWS[damping.model]
    return code | LAW_LIMIT if damping.limit and code != LAW_NONE else code


def damping_prefactors(
    damping: Damping, mass: np.ndarray, radius: np.ndarray, stiffness: np.ndarray
) -> np.ndarray:
    """The prefactor a_j of eta_j(z) = a_j z^p of every contact.

    Parameters
    ----------
    damping : Damping
    mass, radius : ndarray, shape (N,)
        Grain masses (kg) and radii (m).
    stiffness : ndarray, shape (N,)
        Contact stiffnesses k_j, N/m^1.5 (index 0: the wall).

    Returns
    -------
    ndarray, shape (N,)
        a_j in N s/m^(1+p): c, c m_eff, c m_eff sqrt(R_eff), alpha(e) sqrt(m_eff k_j) or
        beta(e) sqrt(m_eff k_j); zeros for "none".
    """
    n = mass.size
    model = damping.model
    if model == "none":
        return np.zeros(n)
    # (m1 / (m1 + m2)) m2: no overflow for masses near the largest float
    m_eff = np.empty(n)
    r_eff = np.empty(n)
    m_eff[0], r_eff[0] = mass[0], radius[0]
    m_eff[1:] = mass[:-1] / (mass[:-1] + mass[1:]) * mass[1:]
    r_eff[1:] = radius[:-1] / (radius[:-1] + radius[1:]) * radius[1:]
    c = np.full(n, damping.coefficient)
    c[0] = damping.wall
    if model == "velocity":
        return c
    if model == "mass_velocity":
        return c * m_eff
    if model == "viscoelastic":
        return c * m_eff * np.sqrt(r_eff)
    fit = tsuji_alpha if model == "tsuji" else restitution_beta
    alpha = np.array([fit(e) for e in c])
    return alpha * np.sqrt(m_eff * stiffness)
