"""Materials, grains, the chain and the wall (frozen, validated on construction, SI)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from .checks import (
    MAX_GRAINS,
    check_poisson,
    check_positive,
    names_text,
    show,
)

__all__ = [
    "STEEL",
    "Chain",
    "Grain",
    "Material",
    "Wall",
    "material_preset",
]


@dataclass(frozen=True)
class Material:
    """An isotropic elastic material.

    Parameters
    ----------
    density : float or None
        Mass density, kg/m^3 (> 0).  None for a material that only makes a wall (its
        density plays no part); grains need one.
    youngs_modulus : float
        Young's modulus E, Pa (> 0).
    poisson_ratio : float
        Poisson ratio nu, dimensionless, in (-1, 0.5).
    name : str
        A label recorded in results.
    """

    density: float | None
    youngs_modulus: float
    poisson_ratio: float
    name: str = "custom"

    def __post_init__(self) -> None:
        if self.density is not None:
            object.__setattr__(self, "density", check_positive(self.density, "density"))
        object.__setattr__(
            self, "youngs_modulus", check_positive(self.youngs_modulus, "youngs_modulus")
        )
        object.__setattr__(self, "poisson_ratio", check_poisson(self.poisson_ratio))

    @property
    def plane_modulus(self) -> float:
        """Y = E / (1 - nu^2), Pa: the modulus the paper's pair stiffness uses."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio**2)


#: The paper's steel: rho = 7.9e3 kg/m^3, E = 200 GPa, nu = 0.28.
STEEL = Material(density=7.9e3, youngs_modulus=200e9, poisson_ratio=0.28, name="steel")

_PRESETS = {"steel": STEEL}


def material_preset(name: str) -> Material:
    """Return a named material preset (currently ``"steel"``)."""
    try:
        return _PRESETS[name]
    except KeyError:
        raise ValueError(
            f"`material` must be one of {names_text(sorted(_PRESETS))}, got {show(name)}"
        ) from None


@dataclass(frozen=True)
class Grain:
    """One spherical grain.

    Parameters
    ----------
    mass : float
        kg (> 0).
    radius : float
        m (> 0).
    youngs_modulus : float
        Pa (> 0).
    poisson_ratio : float
        In (-1, 0.5).
    """

    mass: float
    radius: float
    youngs_modulus: float
    poisson_ratio: float

    def __post_init__(self) -> None:
        for name in ("mass", "radius", "youngs_modulus"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        object.__setattr__(self, "poisson_ratio", check_poisson(self.poisson_ratio))

    @classmethod
    def sphere(cls, diameter: float, material: Material) -> Grain:
        """A full sphere of ``material``: mass = rho * pi * d^3 / 6.

        Raises
        ------
        ValueError
            For a bad ``diameter``, a material without density, or a mass that
            underflows to 0 or overflows (``diameter = 1e-300``): the message names
            ``diameter`` and ``density``, the fields the user wrote.
        """
        d = check_positive(diameter, "diameter")
        if material.density is None:
            raise ValueError(
                f"grains of material {material.name!r} need a `density` "
                "(their mass is rho pi d^3 / 6), got none"
            )
        mass = material.density * math.pi * d**3 / 6.0
        if not (math.isfinite(mass) and mass > 0.0):
            raise ValueError(
                f"`diameter` = {show(diameter)} m with `density` = "
                f"{show(material.density)} kg/m^3 gives a grain mass rho pi d^3 / 6 of "
                f"{mass!r} kg, which must be finite and > 0"
            )
        return cls(
            mass=mass,
            radius=0.5 * d,
            youngs_modulus=material.youngs_modulus,
            poisson_ratio=material.poisson_ratio,
        )

    @classmethod
    def from_record(cls, record: Mapping[str, float], index: int) -> Grain:
        """A grain from its record in :func:`hertzode.io.cases.case_to_json`.

        Parameters
        ----------
        record : mapping
            ``mass``, ``radius``, ``youngs_modulus``, ``poisson_ratio``.
        index : int
            The grain's number (1 = at the wall), named in every error message.
        """
        where = f" of grain {index}"
        fields = ("mass", "radius", "youngs_modulus", "poisson_ratio")
        if not isinstance(record, Mapping):
            raise ValueError(f"grain {index} must be a record of {names_text(fields)}")
        unknown = sorted(set(record) - set(fields))
        missing = [f for f in fields if f not in record]
        if unknown or missing:
            raise ValueError(
                f"grain {index} must give exactly {names_text(fields)}"
                + (f"; unknown {names_text(unknown)}" if unknown else "")
                + (f"; missing {names_text(missing)}" if missing else "")
            )
        return cls(
            **{f: check_positive(record[f], f, where) for f in fields[:3]},
            poisson_ratio=check_poisson(record["poisson_ratio"], where),
        )

    @property
    def plane_modulus(self) -> float:
        """Y = E / (1 - nu^2), Pa."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio**2)


@dataclass(frozen=True)
class Chain:
    """A straight chain of grains, numbered 1..N from the wall.

    Build a mono-dispersed chain with :meth:`mono` and change single grains with
    :meth:`with_impurity`::

        Chain.mono(20, 5e-3, STEEL).with_impurity(5, mass_ratio=0.5)
    """

    grains: tuple[Grain, ...]

    def __post_init__(self) -> None:
        grains = tuple(self.grains)
        if len(grains) == 0:
            raise ValueError("`grains` must hold at least one grain, got an empty chain")
        if len(grains) > MAX_GRAINS:
            raise ValueError(
                f"`grains` must hold at most {MAX_GRAINS} grains (memory; see "
                f"hertzode.model.params.MAX_GRAINS), got {len(grains)}"
            )
        for i, g in enumerate(grains, start=1):
            if not isinstance(g, Grain):
                raise TypeError(f"grain {i} must be a Grain, got {type(g).__name__}")
        object.__setattr__(self, "grains", grains)

    @classmethod
    def mono(cls, count: int, diameter: float, material: Material = STEEL) -> Chain:
        """``count`` identical spheres of ``diameter`` (m) and ``material``.

        ``count`` is an integer in 1..:data:`MAX_GRAINS`.
        """
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ValueError(f"`count` must be an integer >= 1, got {show(count)}")
        if count > MAX_GRAINS:
            raise ValueError(
                f"`count` must be <= {MAX_GRAINS} (memory; see hertzode.model.params.MAX_GRAINS), "
                f"got {count}"
            )
        return cls((Grain.sphere(diameter, material),) * count)

    def __len__(self) -> int:
        return len(self.grains)

    def with_impurity(
        self,
        position: int,
        *,
        mass: float | None = None,
        mass_ratio: float | None = None,
        radius: float | None = None,
        youngs_modulus: float | None = None,
        poisson_ratio: float | None = None,
        diameter: float | None = None,
    ) -> Chain:
        """Return a copy with grain ``position`` (1 = at the wall) changed.

        Give the new mass either absolutely (``mass``, kg) or relative to the grain it
        replaces (``mass_ratio``).  Radius and elastic constants stay those of the
        replaced grain unless given: the paper changes the mass only.  A new ``radius``
        (or ``diameter``, m; not both) without a mass keeps the replaced grain's
        density: the mass scales as (radius / old radius)^3.  At least one property
        must be given: an impurity that changes nothing is a mistake (a misspelt or
        forgotten key), not a no-op.
        """
        n = len(self.grains)
        if isinstance(position, bool) or not isinstance(position, int):
            raise ValueError(f"impurity `position` must be an integer, got {show(position)}")
        if not 1 <= position <= n:
            raise ValueError(
                f"impurity `position` must lie in 1..{n} (1 = the grain at the wall), "
                f"got {position}"
            )
        if mass is not None and mass_ratio is not None:
            raise ValueError(
                f"impurity at position {position}: give `mass` or `mass_ratio`, not both"
            )
        if radius is not None and diameter is not None:
            raise ValueError(
                f"impurity at position {position}: give `radius` or `diameter`, not both"
            )
        given = {
            "mass": mass,
            "mass_ratio": mass_ratio,
            "diameter": diameter,
            "radius": radius,
            "youngs_modulus": youngs_modulus,
            "poisson_ratio": poisson_ratio,
        }
        if all(v is None for v in given.values()):
            raise ValueError(
                f"the impurity at position {position} changes nothing: give at least one "
                f"of {names_text(given)}"
            )
        old = self.grains[position - 1]
        where = f" of the impurity at position {position}"
        new_mass = old.mass
        if mass is not None:
            new_mass = check_positive(mass, "mass", where)
        elif mass_ratio is not None:
            new_mass = old.mass * check_positive(mass_ratio, "mass_ratio", where)
            if not (math.isfinite(new_mass) and new_mass > 0.0):
                raise ValueError(
                    f"`mass_ratio` = {show(mass_ratio)}{where} gives a mass of {new_mass!r} "
                    f"kg ({old.mass!r} kg times the ratio), which must be finite and > 0"
                )
        changes: dict[str, float] = {"mass": new_mass}
        size_name = "diameter" if diameter is not None else "radius"
        size = diameter if diameter is not None else radius
        if size is not None:
            size_value = check_positive(size, size_name, where)
            changes["radius"] = size_value / 2.0 if diameter is not None else size_value
            if mass is None and mass_ratio is None:
                changes["mass"] = old.mass * (changes["radius"] / old.radius) ** 3
                if not (math.isfinite(changes["mass"]) and changes["mass"] > 0.0):
                    raise ValueError(
                        f"`{size_name}` = {show(size)} m{where} gives it a mass of "
                        f"{changes['mass']!r} kg (the replaced grain's density, "
                        f"{old.mass!r} kg x (new / old radius)^3), which must be finite "
                        "and > 0; give its `mass` too"
                    )
        if youngs_modulus is not None:
            changes["youngs_modulus"] = check_positive(youngs_modulus, "youngs_modulus", where)
        if poisson_ratio is not None:
            changes["poisson_ratio"] = check_poisson(poisson_ratio, where)
        grains = list(self.grains)
        grains[position - 1] = replace(old, **changes)
        return Chain(tuple(grains))


@dataclass(frozen=True)
class Wall:
    """The static wall at x = 0, of infinite mass, or no wall at all.

    Exactly one of ``stiffness``, ``material``, ``rigid=True`` or ``none=True`` must be
    given.

    Parameters
    ----------
    stiffness : float, optional
        k_0 in F = k_0 z^(3/2), N/m^1.5.
    material : Material, optional
        The wall's material; k_0 = (4/3) Y_1 Y_w / (Y_1 + Y_w) sqrt(R_1) (a flat wall is a
        sphere of infinite radius).
    rigid : bool
        Y_wall -> infinity: k_0 = (4/3) Y_1 sqrt(R_1).
    none : bool
        No wall: a free chain (two spheres colliding, a striker hitting a resting
        chain).  Contact 0 stays in every table, always open and carrying no force; x = 0
        is then where grain 1's surface is at t = 0.
    """

    stiffness: float | None = None
    material: Material | None = None
    rigid: bool = False
    none: bool = False

    def __post_init__(self) -> None:
        for name in ("rigid", "none"):
            value = getattr(self, name)
            if not isinstance(value, bool | np.bool_):
                raise ValueError(f"`{name}` of the wall must be true or false, got {show(value)}")
        given = [
            name
            for name, v in (
                ("stiffness", self.stiffness is not None),
                ("material", self.material is not None),
                ("rigid", bool(self.rigid)),
                ("none", bool(self.none)),
            )
            if v
        ]
        if len(given) != 1:
            got = names_text(given) if given else "none of them"
            raise ValueError(
                "the wall must be given exactly one way (`stiffness`, `material`, "
                f"`rigid = true` or `none = true`), got {got}"
            )
        if self.stiffness is not None:
            object.__setattr__(
                self, "stiffness", check_positive(self.stiffness, "stiffness", " of the wall")
            )

    @property
    def present(self) -> bool:
        """Whether there is a wall (not ``none``)."""
        return not self.none

    @property
    def kind(self) -> str:
        """``"stiffness"``, ``"material"``, ``"rigid"`` or ``"none"``: how k_0 was given."""
        if self.none:
            return "none"
        if self.stiffness is not None:
            return "stiffness"
        return "material" if self.material is not None else "rigid"
