"""Configuration of a chain collision: materials, grains, wall, initial state.

Every class here is a frozen dataclass that validates itself on construction and
holds SI values (kg, m, s, Pa).  Nothing here integrates anything: the resolved
arrays the integrators use are built by :func:`hertzode.model.build_system`.

Conventions
-----------
* Grains are numbered 1..N from the wall; grain 1 is next to the wall.
* Contact 0 is the wall and grain 1; contact ``i`` (1 <= i < N) is grains ``i`` and ``i+1``.
* Speeds given here are *toward the wall* (positive numbers); every output velocity is
  positive *away from* the wall.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

__all__ = [
    "MAX_GRAINS",
    "STEEL",
    "Case",
    "Chain",
    "Grain",
    "InitialState",
    "Material",
    "OutputOptions",
    "ReferenceOptions",
    "Wall",
    "material_preset",
]

#: The longest chain, grains.  Memory sets it: CVODE keeps up to 13 Nordsieck vectors
#: of 2 N + 1 doubles (0.2 GB at 10^6 grains) and every sample stores four doubles per
#: grain (32 MB a sample at 10^6); a tuple of 10^11 grains does not fit at all.  The
#: cost grows as N^2 (the wave crosses N grains; every step costs O(N)), so chains this
#: long are a question of budget, not of validity.
MAX_GRAINS = 1_000_000


def _show(value) -> str:
    """``value`` as a user wrote it: plain numbers (no ``np.float64(...)``), else repr."""
    if isinstance(value, bool | np.bool_):
        return repr(bool(value))
    if isinstance(value, numbers.Integral):
        return repr(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, tuple | list | np.ndarray):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    return repr(value)


def _names(names: Sequence[str]) -> str:
    """```a`, `b` and `c``` (field names as the user writes them, no list repr)."""
    quoted = [f"`{n}`" for n in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " and " + quoted[-1]


def _number(value, name: str, where: str) -> float:
    """``float(value)`` if it is a finite number (not a bool), else raise ValueError."""
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"`{name}`{where} must be a number, got {_show(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}`{where} must be a number, got {_show(value)}") from None
    return v


def _check_positive(value: float, name: str, where: str = "") -> float:
    """Return ``float(value)`` if it is finite and > 0, else raise ValueError."""
    v = _number(value, name, where)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"`{name}`{where} must be finite and > 0, got {_show(value)}")
    return v


def _check_finite(value: float, name: str, where: str = "") -> float:
    """Return ``float(value)`` if it is a finite number, else raise ValueError."""
    v = _number(value, name, where)
    if not math.isfinite(v):
        raise ValueError(f"`{name}`{where} must be finite, got {_show(value)}")
    return v


def _check_nonnegative(value: float, name: str, where: str = "") -> float:
    """Return ``float(value)`` if it is finite and >= 0, else raise ValueError."""
    v = _number(value, name, where)
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"`{name}`{where} must be finite and >= 0, got {_show(value)}")
    return v


def _check_poisson(value: float, where: str = "") -> float:
    v = _number(value, "poisson_ratio", where)
    if not (-1.0 < v < 0.5):
        raise ValueError(f"`poisson_ratio`{where} must lie in (-1, 0.5), got {_show(value)}")
    return v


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
            object.__setattr__(self, "density", _check_positive(self.density, "density"))
        object.__setattr__(
            self, "youngs_modulus", _check_positive(self.youngs_modulus, "youngs_modulus")
        )
        object.__setattr__(self, "poisson_ratio", _check_poisson(self.poisson_ratio))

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
            f"`material` must be one of {_names(sorted(_PRESETS))}, got {_show(name)}"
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
            object.__setattr__(self, name, _check_positive(getattr(self, name), name))
        object.__setattr__(self, "poisson_ratio", _check_poisson(self.poisson_ratio))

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
        d = _check_positive(diameter, "diameter")
        if material.density is None:
            raise ValueError(
                f"grains of material {material.name!r} need a `density` "
                "(their mass is rho pi d^3 / 6), got none"
            )
        mass = material.density * math.pi * d**3 / 6.0
        if not (math.isfinite(mass) and mass > 0.0):
            raise ValueError(
                f"`diameter` = {_show(diameter)} m with `density` = "
                f"{_show(material.density)} kg/m^3 gives a grain mass rho pi d^3 / 6 of "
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
        """A grain from its record in :func:`hertzode.cases.case_to_json`.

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
            raise ValueError(f"grain {index} must be a record of {_names(fields)}")
        unknown = sorted(set(record) - set(fields))
        missing = [f for f in fields if f not in record]
        if unknown or missing:
            raise ValueError(
                f"grain {index} must give exactly {_names(fields)}"
                + (f"; unknown {_names(unknown)}" if unknown else "")
                + (f"; missing {_names(missing)}" if missing else "")
            )
        return cls(
            **{f: _check_positive(record[f], f, where) for f in fields[:3]},
            poisson_ratio=_check_poisson(record["poisson_ratio"], where),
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
                f"hertzode.params.MAX_GRAINS), got {len(grains)}"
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
            raise ValueError(f"`count` must be an integer >= 1, got {_show(count)}")
        if count > MAX_GRAINS:
            raise ValueError(
                f"`count` must be <= {MAX_GRAINS} (memory; see hertzode.params.MAX_GRAINS), "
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
            raise ValueError(f"impurity `position` must be an integer, got {_show(position)}")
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
                f"of {_names(given)}"
            )
        old = self.grains[position - 1]
        where = f" of the impurity at position {position}"
        new_mass = old.mass
        if mass is not None:
            new_mass = _check_positive(mass, "mass", where)
        elif mass_ratio is not None:
            new_mass = old.mass * _check_positive(mass_ratio, "mass_ratio", where)
            if not (math.isfinite(new_mass) and new_mass > 0.0):
                raise ValueError(
                    f"`mass_ratio` = {_show(mass_ratio)}{where} gives a mass of {new_mass!r} "
                    f"kg ({old.mass!r} kg times the ratio), which must be finite and > 0"
                )
        changes: dict[str, float] = {"mass": new_mass}
        size_name = "diameter" if diameter is not None else "radius"
        size = diameter if diameter is not None else radius
        if size is not None:
            size_value = _check_positive(size, size_name, where)
            changes["radius"] = size_value / 2.0 if diameter is not None else size_value
            if mass is None and mass_ratio is None:
                changes["mass"] = old.mass * (changes["radius"] / old.radius) ** 3
                if not (math.isfinite(changes["mass"]) and changes["mass"] > 0.0):
                    raise ValueError(
                        f"`{size_name}` = {_show(size)} m{where} gives it a mass of "
                        f"{changes['mass']!r} kg (the replaced grain's density, "
                        f"{old.mass!r} kg x (new / old radius)^3), which must be finite "
                        "and > 0; give its `mass` too"
                    )
        if youngs_modulus is not None:
            changes["youngs_modulus"] = _check_positive(youngs_modulus, "youngs_modulus", where)
        if poisson_ratio is not None:
            changes["poisson_ratio"] = _check_poisson(poisson_ratio, where)
        grains = list(self.grains)
        grains[position - 1] = replace(old, **changes)
        return Chain(tuple(grains))


@dataclass(frozen=True)
class Wall:
    """The static wall at x = 0, of infinite mass.

    Exactly one of ``stiffness``, ``material`` or ``rigid=True`` must be given.

    Parameters
    ----------
    stiffness : float, optional
        k_0 in F = k_0 z^(3/2), N/m^1.5.
    material : Material, optional
        The wall's material; k_0 = (4/3) Y_1 Y_w / (Y_1 + Y_w) sqrt(R_1) (a flat wall is a
        sphere of infinite radius).
    rigid : bool
        Y_wall -> infinity: k_0 = (4/3) Y_1 sqrt(R_1).
    """

    stiffness: float | None = None
    material: Material | None = None
    rigid: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.rigid, bool | np.bool_):
            raise ValueError(f"`rigid` of the wall must be true or false, got {_show(self.rigid)}")
        given = [
            name
            for name, v in (
                ("stiffness", self.stiffness is not None),
                ("material", self.material is not None),
                ("rigid", bool(self.rigid)),
            )
            if v
        ]
        if len(given) != 1:
            raise ValueError(
                "the wall must be given exactly one way (`stiffness`, `material` or "
                f"`rigid = true`), got {_names(given) if given else 'none'}"
            )
        if self.stiffness is not None:
            object.__setattr__(
                self, "stiffness", _check_positive(self.stiffness, "stiffness", " of the wall")
            )

    @property
    def kind(self) -> str:
        """``"stiffness"``, ``"material"`` or ``"rigid"``: how k_0 was given."""
        if self.stiffness is not None:
            return "stiffness"
        return "material" if self.material is not None else "rigid"


def _per_item(value, n: int, name: str, check, unit_word: str) -> tuple[float, ...]:
    """Broadcast a scalar or check a sequence of length ``n``; apply ``check``."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != n:
            raise ValueError(
                f"`{name}` must hold {n} values (one per {unit_word}), got {len(value)}"
            )
        return tuple(check(v, name, f" of {unit_word} {i}") for i, v in enumerate(value, 1))
    v = check(value, name)
    return (v,) * n


@dataclass(frozen=True)
class InitialState:
    """Initial positions and velocities.

    Parameters
    ----------
    velocity : float or sequence of float
        Speed toward the wall, m/s: one value for every grain (> 0), or one per grain
        (grain 1 first; finite, 0 for a grain at rest, negative for one moving away
        from the wall, not all 0).
    gap : float or sequence of float
        Gap between neighbouring grains, m (>= 0): one value, or N - 1 values (the gap
        between grains i and i+1 at index i-1).  Default 0: barely touching.
    wall_gap : float
        Gap between the wall and grain 1, m (>= 0).  Default 0: grain 1 touches the wall.
    overlap : float or sequence of float, optional
        Initial overlap (precompression) between neighbours, m (>= 0); replaces ``gap``.
        Overlaps are only ever set when asked for here.
    wall_overlap : float
        Initial overlap between the wall and grain 1, m (>= 0).
    """

    velocity: float | tuple[float, ...]
    gap: float | tuple[float, ...] = 0.0
    wall_gap: float = 0.0
    overlap: float | tuple[float, ...] | None = None
    wall_overlap: float = 0.0

    def __post_init__(self) -> None:
        for name in ("velocity", "gap", "overlap"):
            v = getattr(self, name)
            if isinstance(v, np.ndarray) and v.ndim == 1:
                v = v.tolist()
            if isinstance(v, Sequence) and not isinstance(v, str):
                object.__setattr__(self, name, tuple(v))
        if isinstance(self.velocity, tuple):
            if len(self.velocity) == 0:
                raise ValueError("`velocity` must hold at least one value")
            speeds = [
                _check_finite(v, "velocity", f" of grain {i}")
                for i, v in enumerate(self.velocity, 1)
            ]
            if not any(speeds):
                raise ValueError(
                    f"`velocity` must be nonzero for at least one grain (a chain at rest "
                    f"has no velocity scale), got {_show(self.velocity)}"
                )
        else:
            _check_positive(self.velocity, "velocity")
        if isinstance(self.gap, tuple):
            for i, v in enumerate(self.gap, 1):
                self._check_gap(v, f" between grains {i} and {i + 1}")
        else:
            self._check_gap(self.gap, "")
        self._check_gap(self.wall_gap, "", name="wall_gap")
        _check_nonnegative(self.wall_overlap, "wall_overlap")
        if self.overlap is not None:
            if (isinstance(self.gap, tuple) and any(g != 0 for g in self.gap)) or (
                not isinstance(self.gap, tuple) and self.gap != 0
            ):
                raise ValueError(
                    f"give `gap` or `overlap` between neighbours, not both; got gap = "
                    f"{_show(self.gap)} and overlap = {_show(self.overlap)}"
                )
            vals = self.overlap if isinstance(self.overlap, tuple) else (self.overlap,)
            for i, v in enumerate(vals, 1):
                _check_nonnegative(
                    v,
                    "overlap",
                    f" between grains {i} and {i + 1}" if isinstance(self.overlap, tuple) else "",
                )
        if self.wall_overlap != 0 and self.wall_gap != 0:
            raise ValueError("give `wall_gap` or `wall_overlap`, not both")

    @staticmethod
    def _check_gap(value, where: str, name: str = "gap") -> None:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"`{name}`{where} must be a number, got {_show(value)}") from None
        if not math.isfinite(v):
            raise ValueError(f"`{name}`{where} must be finite, got {_show(value)}")
        if v < 0:
            raise ValueError(
                f"`{name}`{where} must be >= 0, got {_show(value)}; an overlap (precompression) "
                f"is only set when asked for: give it as "
                f"`{'wall_overlap' if name == 'wall_gap' else 'overlap'}`"
            )

    def speeds(self, n: int) -> tuple[float, ...]:
        """Speeds toward the wall of the ``n`` grains, m/s."""
        if isinstance(self.velocity, tuple):
            return _per_item(self.velocity, n, "velocity", _check_finite, "grain")
        return _per_item(self.velocity, n, "velocity", _check_positive, "grain")

    def contact_overlaps(self, n: int) -> tuple[float, ...]:
        """Signed initial overlap of the ``n`` contacts (contact 0 = wall), m.

        Positive = overlap, negative = gap.
        """
        wall = self.wall_overlap - self.wall_gap
        if n == 1:
            for name in ("gap", "overlap"):
                v = getattr(self, name)
                if isinstance(v, tuple) and len(v) != 0:
                    raise ValueError(
                        f"`{name}` must hold 0 values (one per contact between grains), "
                        f"got {len(v)}"
                    )
            return (wall,)
        if self.overlap is not None:
            inner = _per_item(self.overlap, n - 1, "overlap", _check_nonnegative, "contact")
        else:
            inner = tuple(
                -g for g in _per_item(self.gap, n - 1, "gap", _check_nonnegative, "contact")
            )
        return (wall, *inner)


@dataclass(frozen=True)
class ReferenceOptions:
    """Options of the CVODE reference integrator.

    Parameters
    ----------
    rtol : float
        Relative tolerance (default 1e-12), in [1e-13, 1e-3].  A target for the global
        error of the velocities in units of the largest initial speed: CVODE is given
        ``rtol * 3e-4`` (:data:`hertzode.reference.CVODE_SAFETY`; less on chains longer
        than 20 grains), never below 2.5e-16, so that tightening below about 1e-12
        gains little (README, "Tolerances").
    atol_overlap : float, optional
        Absolute tolerance of the overlaps, m.  Default ``rtol * L`` with
        L = (5 m v0^2 / (4 k_g))^(2/5) the chain's overlap scale.
    atol_velocity : float, optional
        Absolute tolerance of the velocities, m/s.  Default ``rtol * v0``.
    method : {"Adams", "BDF"}
        CVODE's linear multistep family; Adams suits this non-stiff problem.
    max_events : int
        Safety limit on contact events before the run stops with an error.
    backend : {"auto", "sksundae", "direct"}
        How CVODE is called: through scikit-sundae's Python interface, or directly
        through ctypes with a compiled right-hand side and step loop (the same SUNDIALS
        library shipped with scikit-sundae; with the same settings bit-identical
        results, 2-5x faster; see :mod:`hertzode._cvode_direct`).  ``"auto"`` (default)
        takes ``"direct"`` when its libraries load, else ``"sksundae"``.  With
        ``nonlinear_solver = "auto"`` the two backends differ in their solver (fixed
        point against Newton), so their numbers agree within the tolerance, not bit for
        bit; archives record what ran and ``hertzode verify`` re-runs with it.
    nonlinear_solver : {"auto", "fixedpoint", "newton"}
        How CVODE solves each step's corrector equation.  ``"newton"``: Newton with a
        banded (tridiagonal) difference-quotient Jacobian, the only choice of
        scikit-sundae.  ``"fixedpoint"``: functional iteration, the classical partner of
        Adams on non-stiff problems; no Jacobian and no linear solve, about half the
        cost per step (direct backend only).  ``"auto"`` (default): ``"fixedpoint"``
        for Adams on the direct backend, else ``"newton"``.
    max_order : int, optional
        Largest order CVODE may use: 1-12 for Adams, 1-5 for BDF.  Default 8 for Adams
        (measured as fast as 12 or faster at these tolerances, with a cheaper Nordsieck
        predictor per step) and 5 for BDF.
    """

    rtol: float = 1e-12
    atol_overlap: float | None = None
    atol_velocity: float | None = None
    method: str = "Adams"
    max_events: int = 10_000_000
    backend: str = "auto"
    nonlinear_solver: str = "auto"
    max_order: int | None = None

    def __post_init__(self) -> None:
        r = _check_positive(self.rtol, "rtol")
        if not 1e-13 <= r <= 1e-3:
            raise ValueError(f"`rtol` must lie in [1e-13, 1e-3], got {_show(self.rtol)}")
        object.__setattr__(self, "rtol", r)
        for name in ("atol_overlap", "atol_velocity"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _check_positive(v, name))
        if self.backend not in ("auto", "sksundae", "direct"):
            raise ValueError(
                f"`backend` must be 'auto', 'sksundae' or 'direct', got {_show(self.backend)}"
            )
        if self.method not in ("Adams", "BDF"):
            raise ValueError(f"`method` must be 'Adams' or 'BDF', got {_show(self.method)}")
        if (
            isinstance(self.max_events, bool)
            or not isinstance(self.max_events, int)
            or (self.max_events < 1)
        ):
            raise ValueError(f"`max_events` must be an integer >= 1, got {_show(self.max_events)}")
        if self.nonlinear_solver not in ("auto", "fixedpoint", "newton"):
            raise ValueError(
                "`nonlinear_solver` must be 'auto', 'fixedpoint' or 'newton', "
                f"got {_show(self.nonlinear_solver)}"
            )
        if self.nonlinear_solver == "fixedpoint" and self.backend == "sksundae":
            raise ValueError(
                "`nonlinear_solver` 'fixedpoint' needs backend 'direct' or 'auto' "
                "(scikit-sundae offers Newton only), got backend 'sksundae'"
            )
        top = 12 if self.method == "Adams" else 5
        if self.max_order is not None and (
            isinstance(self.max_order, bool)
            or not isinstance(self.max_order, int)
            or not 1 <= self.max_order <= top
        ):
            raise ValueError(
                f"`max_order` must be an integer in [1, {top}] for {self.method}, "
                f"got {_show(self.max_order)}"
            )

    @property
    def order(self) -> int:
        """The largest order CVODE may use (``max_order`` or its default)."""
        if self.max_order is not None:
            return self.max_order
        return 8 if self.method == "Adams" else 5


@dataclass(frozen=True)
class OutputOptions:
    """What to sample.

    Exactly one of ``samples`` (evenly spaced over the run, both ends included),
    ``interval`` (s) or ``times`` (s, increasing) applies; default 1000 samples.

    Parameters
    ----------
    samples : int, optional
        Number of evenly spaced sample times, >= 2.
    interval : float, optional
        Spacing of sample times from t = 0, s.
    times : sequence of float, optional
        Explicit sample times, s, >= 0 and strictly increasing.
    event_states : bool
        Also store the full state at every event.
    """

    samples: int | None = None
    interval: float | None = None
    times: tuple[float, ...] | None = None
    event_states: bool = False

    def __post_init__(self) -> None:
        given = [n for n in ("samples", "interval", "times") if getattr(self, n) is not None]
        if len(given) > 1:
            raise ValueError(f"give one of `samples`, `interval`, `times`, got {_names(given)}")
        if not given:
            object.__setattr__(self, "samples", 1000)
        if self.samples is not None and (
            isinstance(self.samples, bool)
            or not isinstance(self.samples, numbers.Integral)
            or self.samples < 2
        ):
            raise ValueError(f"`samples` must be an integer >= 2, got {_show(self.samples)}")
        if self.interval is not None:
            object.__setattr__(self, "interval", _check_positive(self.interval, "interval"))
        if self.times is not None:
            if isinstance(self.times, np.ndarray):
                object.__setattr__(self, "times", tuple(self.times.tolist()))
            if not isinstance(self.times, Sequence) or isinstance(self.times, str):
                raise ValueError(f"`times` must be a list of times in s, got {_show(self.times)}")
            t = []
            for i, x in enumerate(self.times):
                if isinstance(x, bool) or not isinstance(x, numbers.Real):
                    raise ValueError(f"`times` entry {i} must be a number, got {_show(x)}")
                t.append(float(x))
            t = tuple(t)
            if len(t) == 0:
                raise ValueError("`times` must hold at least one time")
            for i, x in enumerate(t):
                if not math.isfinite(x) or x < 0:
                    raise ValueError(f"`times` entry {i} must be finite and >= 0, got {_show(x)}")
                if i and x <= t[i - 1]:
                    raise ValueError(
                        "`times` must be strictly increasing, got "
                        f"{_show(t[i - 1])} then {_show(x)}"
                    )
            object.__setattr__(self, "times", t)


@dataclass(frozen=True)
class Case:
    """A complete, validated collision problem.

    Parameters
    ----------
    chain : Chain
    wall : Wall
    initial : InitialState
    gravity : float
        Constant acceleration toward the wall, m/s^2 (>= 0; default 0).
    end_time : float, optional
        End of the run, s.  Default: the end of the collision (no contact closed and
        no pair able to meet again); required when ``gravity > 0``.
    reference : ReferenceOptions
    output : OutputOptions
    title : str
    source_text : str
        The case file as written, if it came from one (recorded in archives).
    """

    chain: Chain
    wall: Wall
    initial: InitialState
    gravity: float = 0.0
    end_time: float | None = None
    reference: ReferenceOptions = field(default_factory=ReferenceOptions)
    output: OutputOptions = field(default_factory=OutputOptions)
    title: str = "hertzode case"
    source_text: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "gravity", _check_nonnegative(self.gravity, "gravity"))
        if self.end_time is not None:
            object.__setattr__(self, "end_time", _check_positive(self.end_time, "end"))
        if self.gravity > 0 and self.end_time is None:
            raise ValueError(
                f"`gravity` = {_show(self.gravity)} > 0: grains fall back forever, so the "
                "collision has no natural end; give `[time] end`"
            )
        n = len(self.chain)
        self.initial.speeds(n)  # validates lengths
        self.initial.contact_overlaps(n)
        if (
            self.output.times is not None
            and self.end_time is not None
            and (self.output.times[-1] > self.end_time)
        ):
            raise ValueError(
                f"`times` must not pass the end time {_show(self.end_time)}, "
                f"got {_show(self.output.times[-1])}"
            )

    def replace(self, **changes) -> Case:
        """A copy with fields replaced (validated again)."""
        return replace(self, **changes)
