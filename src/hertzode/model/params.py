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

Limits
------
Besides each field's own rule, :class:`Case` checks that the problem as a whole is one
the Hertz model describes and double precision can represent, before anything is
solved (the constants below; :meth:`Case.__post_init__` gives the reasons):

* at most :data:`MAX_GRAINS` grains;
* every contact stiffness and every contact's compression, time and force scales
  (physics.md: L, T = L / v0, F* = k L^(3/2)) within :data:`SCALE_RANGE` in SI units;
* no contact compressed, initially or by the collision, by a grain radius or more
  (:class:`HertzValidityWarning` above :data:`HERTZ_OVERLAP_WARNING` of it);
* end time, sample times and gaps within :data:`MAX_SCALE_TIMES` collision times,
  sample interval at least :data:`MIN_INTERVAL_FRACTION` of one;
* at most :data:`MAX_SAMPLE_VALUES` stored values (samples x grains);
* absolute tolerances below :data:`MAX_ATOL_FRACTION` of their scales.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .backends import BACKENDS, unsupported
from .system import build_system, contact_scales

__all__ = [
    "HERTZ_OVERLAP_WARNING",
    "MAX_ATOL_FRACTION",
    "MAX_GRAINS",
    "MAX_SAMPLE_VALUES",
    "MAX_SCALE_TIMES",
    "MIN_INTERVAL_FRACTION",
    "SCALE_RANGE",
    "STEEL",
    "Case",
    "Chain",
    "Grain",
    "HertzValidityWarning",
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
#: Bounds, SI units, of every contact stiffness (N/m^1.5) and of every contact's
#: compression (m), time (s) and force (N) scale.  They hold any granular system from
#: nanoparticles to boulders by dozens of decades, and keep the products and powers the
#: solver forms of them (energies m v^2, forces k z^(3/2), tolerances 1e-16 L) far from
#: the limits of double precision (1e-308, 1e308), where they would underflow to 0 or
#: overflow to inf (velocity = 1e300 or 1e-300, youngs_modulus = 1e-300).
SCALE_RANGE = (1e-100, 1e100)
#: Above this fraction of a grain radius an overlap (initial, or the compression scale
#: the collision reaches) raises :class:`HertzValidityWarning`: Hertz theory assumes a
#: contact radius sqrt(R z) small against R.  At a whole radius (or, initially, when
#: the centres would cross) the case is rejected: that is geometry, not theory.
HERTZ_OVERLAP_WARNING = 0.1
#: End time, sample times and the time to close a gap must stay below this many
#: collision times T (the shortest contact's).  A double carries 16 digits: at
#: t = 10^12 T it still resolves T to 2e-4, at 4.5e15 T not at all (t + T == t), and
#: CVODE's first step, set from the far end, fails long before (end = 1e50 s).
MAX_SCALE_TIMES = 1e12
#: The smallest sample interval, in collision times T.  Contact events and force
#: maxima are located, not sampled, so finer samples resolve nothing new; they would
#: make over a million samples per collision time (interval = 1e-300 s would make
#: about 1e297 and run until killed).
MIN_INTERVAL_FRACTION = 1e-6
#: The most stored sample values, samples x grains: each stores four doubles (position,
#: velocity, overlap, force), 32 GB at this limit, in memory for Verlet and in the
#: archive for the reference (samples = 1e12 asked numpy for 7.3 TiB at once).
MAX_SAMPLE_VALUES = 10**9
#: Absolute tolerances must stay below this fraction of their scale (overlaps: the
#: smaller of L and the wall's delta_max; velocities: the largest initial speed), as
#: ``rtol`` stays <= 1e-3: a tolerance as large as the overlaps themselves leaves
#: nothing of them (atol_overlap = 1e300 ran until the time cap).
MAX_ATOL_FRACTION = 1e-3


class HertzValidityWarning(UserWarning):
    """An overlap that Hertz theory does not describe well (more than
    :data:`HERTZ_OVERLAP_WARNING` of a grain radius), though geometry allows it."""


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
            raise ValueError(f"`count` must be an integer >= 1, got {_show(count)}")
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
        Overlaps are only ever set when asked for here.  :class:`Case` requires each to
        be below R_i + R_(i+1) and warns above a tenth of the smaller radius.
    wall_overlap : float
        Initial overlap between the wall and grain 1, m (>= 0); :class:`Case` requires
        it below R_1 and warns above R_1 / 10.

    Notes
    -----
    Rules that need the grains (radii, the number of values in a list) are checked by
    :class:`Case`, which knows them.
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
        ``rtol * 3e-4`` (:data:`hertzode.integrate.reference.CVODE_SAFETY`; less on chains longer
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
    backend : {"auto", "sksundae", "direct", "clusters"}
        How CVODE is called: through scikit-sundae's Python interface, or directly
        through ctypes with a compiled right-hand side and step loop (the same SUNDIALS
        library shipped with scikit-sundae; with the same settings bit-identical
        results, 2-5x faster; see :mod:`hertzode.integrate.cvode.direct`).  ``"auto"`` (default)
        takes ``"direct"`` when its libraries load, else ``"sksundae"``.
        ``"clusters"``: the direct backend's CVODE, one per cluster of grains in
        contact, free grains in closed form (:mod:`hertzode.integrate.cvode.clusters`); the same
        events and numbers within the tolerance, faster on long chains that break up
        (2.5x on 2000 grains, README); Adams with fixed-point iteration, no gravity,
        no event states.  With
        ``nonlinear_solver = "auto"`` the two backends differ in their solver (fixed
        point against Newton), so their numbers agree within the tolerance, not bit for
        bit; archives record what ran and ``hertzode verify`` re-runs with it.
    nonlinear_solver : {"auto", "fixedpoint", "newton"}
        How CVODE solves each step's corrector equation.  ``"newton"``: Newton with a
        banded (tridiagonal) difference-quotient Jacobian, the only choice of
        scikit-sundae.  ``"fixedpoint"``: functional iteration, the classical partner of
        Adams on non-stiff problems; no Jacobian and no linear solve, about half the
        cost per step (direct backend only).  ``"auto"`` (default): ``"fixedpoint"``
        for Adams on the direct and clusters backends, else ``"newton"``.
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
        if self.backend != "auto" and self.backend not in BACKENDS:
            *first, last = (repr(b) for b in ("auto", *BACKENDS))
            raise ValueError(
                f"`backend` must be {', '.join(first)} or {last}, got {_show(self.backend)}"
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
        problems = unsupported(
            self.backend, method=self.method, nonlinear_solver=self.nonlinear_solver
        )
        if problems:
            raise ValueError("; ".join(problems))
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


def _pow10(log10: float, unit: str = "") -> str:
    """10**log10 written like ``1.2e+305`` even where a double would overflow."""
    if not math.isfinite(log10):
        return ("inf" if log10 > 0 else "0") + unit
    e = math.floor(log10)
    mantissa = f"{10.0 ** (log10 - e):.3g}"
    if mantissa == "10":
        mantissa, e = "1", e + 1
    return f"{mantissa}e{e:+03d}{unit}"


def _range_text(unit: str) -> str:
    lo, hi = SCALE_RANGE
    return f"[{lo:g}, {hi:g}] {unit}".rstrip()


def _contact_name(j: int) -> str:
    return "the wall contact" if j == 0 else f"the contact of grains {j} and {j + 1}"


def _radius_name(j: int) -> str:
    return "the radius of grain 1" if j == 0 else f"the smaller radius of grains {j} and {j + 1}"


def _grain_text(g: Grain) -> str:
    return (
        f"`youngs_modulus` {g.youngs_modulus:.6g} Pa, `poisson_ratio` {g.poisson_ratio:.6g}, "
        f"radius {g.radius:.6g} m"
    )


def _stiffness_source(case: Case, j: int) -> str:
    """Which fields the user wrote make the stiffness of contact ``j``."""
    grains = case.chain.grains
    if j > 0:
        return f"grains {j} ({_grain_text(grains[j - 1])}) and {j + 1} ({_grain_text(grains[j])})"
    wall = case.wall
    if wall.kind == "stiffness":
        return f"`stiffness` = {_show(wall.stiffness)} of the wall"
    if wall.kind == "rigid":
        return f"a rigid wall and grain 1 ({_grain_text(grains[0])})"
    w = wall.material
    return (
        f"the wall's `youngs_modulus` {w.youngs_modulus:.6g} Pa and `poisson_ratio` "
        f"{w.poisson_ratio:.6g} and grain 1 ({_grain_text(grains[0])})"
    )


def _stiffness_origin(case: Case, j: int) -> str:
    """A short form of :func:`_stiffness_source`."""
    if j > 0:
        return f"the materials and radii of grains {j} and {j + 1}"
    kind = case.wall.kind
    if kind == "stiffness":
        return "`stiffness` of the wall"
    return "a rigid wall and grain 1" if kind == "rigid" else "the wall's material and grain 1's"


def _hertz_warning(text: str) -> None:
    warnings.warn(
        f"{text}: Hertz theory assumes overlaps of a small fraction of the radii (here "
        f"above {HERTZ_OVERLAP_WARNING:g}); the results are those of the Hertz law, not "
        "of real spheres",
        HertzValidityWarning,
        stacklevel=4,
    )


def _check_initial_overlaps(case: Case, system) -> None:
    """Initial overlaps: the geometric limit (error) and Hertz's (warning)."""
    radius = system.radius
    z = system.overlap0
    if z[0] >= radius[0]:
        raise ValueError(
            f"`wall_overlap` must be < the radius of grain 1, {radius[0]:.6g} m (its centre "
            f"would be at or behind the wall), got {_show(case.initial.wall_overlap)}"
        )
    reach = radius[:-1] + radius[1:]
    bad = np.flatnonzero(z[1:] >= reach)
    if bad.size:
        j = int(bad[0]) + 1
        raise ValueError(
            f"`overlap` between grains {j} and {j + 1} must be < R_{j} + R_{j + 1} = "
            f"{reach[j - 1]:.6g} m (their centres would meet or cross), got {_show(z[j])}"
        )
    smaller = np.minimum(radius[:-1], radius[1:])
    if z[0] > HERTZ_OVERLAP_WARNING * radius[0]:
        _hertz_warning(
            f"`wall_overlap` = {_show(z[0])} m is {z[0] / radius[0]:.3g} of the radius of "
            f"grain 1 ({radius[0]:.6g} m)"
        )
    big = np.flatnonzero(z[1:] > HERTZ_OVERLAP_WARNING * smaller)
    if big.size:
        j = int(big[0]) + 1
        _hertz_warning(
            f"`overlap` between grains {j} and {j + 1} = {_show(z[j])} m is "
            f"{z[j] / smaller[j - 1]:.3g} of their smaller radius ({smaller[j - 1]:.6g} m)"
        )


def _check_grains(case: Case, system) -> None:
    """Grain masses and radii within SCALE_RANGE (diameter = 1e100 m, mass = 1e-300 kg)."""
    lo, hi = SCALE_RANGE
    for name, values, unit in (("mass", system.mass, "kg"), ("radius", system.radius, "m")):
        bad = np.flatnonzero((values < lo) | (values > hi))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"the {name} of grain {i + 1}, {values[i]:.6g} {unit} (from its "
                f"{'`diameter`, `density`' if name == 'mass' else '`diameter`'} or `{name}`), "
                f"must lie in {_range_text(unit)} (far beyond any grain, and the solver's "
                "products of it would over- or underflow)"
            )


def _check_stiffnesses(case: Case, system) -> None:
    """Every contact stiffness (and k_g, the reference) finite and within SCALE_RANGE."""
    lo, hi = SCALE_RANGE
    k = system.stiffness
    bad = np.flatnonzero(~(np.isfinite(k) & (k >= lo) & (k <= hi)))
    if bad.size:
        j = int(bad[0])
        rule = (
            f"must lie in {_range_text('N/m^1.5')} (no material is that far out, and the "
            "solver's products of it would over- or underflow)"
        )
        if j == 0 and case.wall.kind == "stiffness":
            raise ValueError(f"`stiffness` of the wall {rule}, got {_show(case.wall.stiffness)}")
        raise ValueError(
            f"the stiffness of {_contact_name(j)}, {k[j]:.6g} N/m^1.5 from "
            f"{_stiffness_source(case, j)}, {rule}"
        )
    kg = system.k_grain
    if not (math.isfinite(kg) and lo <= kg <= hi):
        raise ValueError(
            f"the reference stiffness of grain 1 against its own kind, {kg:.6g} N/m^1.5 from "
            f"{_grain_text(case.chain.grains[0])}, must lie in {_range_text('N/m^1.5')}"
        )


def _speed_text(case: Case, system, speed: float, height: float) -> str:
    if isinstance(case.initial.velocity, tuple):
        v0 = f"the largest `velocity`, {system.v_ref:.6g} m/s"
    else:
        v0 = f"`velocity` = {_show(case.initial.velocity)} m/s"
    if case.gravity == 0.0:
        return v0
    return (
        f"the speed sqrt(v0^2 + 2 g h) = {speed:.6g} m/s ({v0}, `gravity` = "
        f"{_show(case.gravity)} m/s^2 over a fall h = {height:.6g} m, the initial gaps)"
    )


def _check_gravity(case: Case, system) -> None:
    """The chain's own weight must not crush a contact by a radius (Hertz: warn at 0.1)."""
    g = case.gravity
    if g == 0.0:
        return
    carried = np.cumsum(system.mass[::-1])[::-1]  # contact j carries grains j+1..N
    radius = np.empty(system.n)
    radius[0] = system.radius[0]
    radius[1:] = np.minimum(system.radius[:-1], system.radius[1:])
    log_z = (2.0 / 3.0) * (math.log10(g) + np.log10(carried) - np.log10(system.stiffness))
    ratio = log_z - np.log10(radius)
    for limit, fail in ((0.0, True), (math.log10(HERTZ_OVERLAP_WARNING), False)):
        over = np.flatnonzero(ratio >= limit if fail else ratio > limit)
        if not over.size:
            continue
        j = int(over[0])
        carried_text = "the whole chain" if j == 0 else f"grains {j + 1} to {system.n}"
        text = (
            f"the weight of {carried_text}, {g * carried[j]:.3g} N, compresses "
            f"{_contact_name(j)} by (g M / k)^(2/3) = {_pow10(log_z[j], ' m')}, "
            f"{_pow10(ratio[j])} of {_radius_name(j)} ({radius[j]:.6g} m)"
        )
        if fail:
            raise ValueError(
                f"`gravity` = {_show(g)} m/s^2 is too strong for these grains: {text}; that "
                "compression must be less than one radius"
            )
        _hertz_warning(f"under `gravity` = {_show(g)} m/s^2 {text}")
        return


def _check_compression(case: Case, system, scales) -> None:
    """Compression, time and force scales: geometry (error), range (error), Hertz (warn)."""

    def origin(j: int) -> str:
        return (
            f"from {_speed_text(case, system, scales.speed, _height(system))}, "
            f"m = {scales.lighter_mass[j]:.6g} kg (the lighter grain) and "
            f"k = {system.stiffness[j]:.6g} N/m^1.5 (from {_stiffness_origin(case, j)})"
        )

    z, r = scales.log_compression, scales.log_radius
    bad = np.flatnonzero(z >= r)
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"{_contact_name(j)} would be compressed by more than a grain radius: its Hertz "
            f"compression scale (5 m v^2 / (4 k))^(2/5) = {_pow10(z[j], ' m')} must be < "
            f"{_radius_name(j)} ({10.0 ** r[j]:.6g} m), {origin(j)}; lower `velocity` or "
            "make the contact stiffer"
        )
    lo, hi = (math.log10(x) for x in SCALE_RANGE)
    logs = np.stack([z, scales.log_time, scales.log_force])
    out = np.flatnonzero(((logs < lo) | (logs > hi)).any(axis=0))
    if out.size:
        j = int(out[0])
        raise ValueError(
            f"{_contact_name(j)} has a compression scale {_pow10(z[j], ' m')}, a time scale "
            f"{_pow10(scales.log_time[j], ' s')} and a force scale "
            f"{_pow10(scales.log_force[j], ' N')} {origin(j)}; each must lie in "
            f"{_range_text('(SI units)')} for double precision to represent the collision"
        )
    big = np.flatnonzero(z > r + math.log10(HERTZ_OVERLAP_WARNING))
    if big.size:
        j = int(big[0])
        _hertz_warning(
            f"the collision compresses {_contact_name(j)} by about {_pow10(z[j], ' m')} (its "
            f"Hertz compression scale {origin(j)}), {10.0 ** (z[j] - r[j]):.3g} of "
            f"{_radius_name(j)}"
        )


def _height(system) -> float:
    """The largest free fall a grain can make before it meets the chain or the wall, m:
    the sum of the initial gaps (wall gap included) below the top grain.  Touching
    grains do not fall freely; their weight is the static load of :func:`_check_gravity`.
    """
    return float(np.maximum(-system.overlap0, 0.0).sum())


def _check_times(case: Case, system, scales) -> None:
    """End, sample times, gaps and the sample interval against the collision time T."""
    t_min, j = scales.shortest_time
    tau = f"collision times T = {t_min:.3g} s (the shortest contact time scale, {_contact_name(j)})"
    why = "double-precision times resolve T no further"
    far = MAX_SCALE_TIMES * t_min
    end = case.end_time
    if end is not None and end > far:
        raise ValueError(
            f"`end` must be <= {MAX_SCALE_TIMES:g} {tau}, i.e. <= {far:.3g} s ({why}), "
            f"got {_show(end)}"
        )
    out = case.output
    if out.times is not None and out.times[-1] > far:
        raise ValueError(
            f"`times` must stay <= {MAX_SCALE_TIMES:g} {tau}, i.e. <= {far:.3g} s ({why}), "
            f"got {_show(out.times[-1])}"
        )
    reach = far * system.v_ref
    gaps = -system.overlap0
    if gaps.max() > reach:
        k = int(np.argmax(gaps > reach))
        name = "`wall_gap`" if k == 0 else f"`gap` between grains {k} and {k + 1}"
        raise ValueError(
            f"{name} must be <= {reach:.3g} m: closing it at the largest `velocity`, "
            f"{system.v_ref:.6g} m/s, must take at most {MAX_SCALE_TIMES:g} {tau} ({why}), "
            f"got {_show(gaps[k])}"
        )
    if out.interval is not None:
        fine = MIN_INTERVAL_FRACTION * t_min
        if out.interval < fine:
            raise ValueError(
                f"`interval` must be >= {MIN_INTERVAL_FRACTION:g} {tau}, i.e. >= "
                f"{fine:.3g} s (contact events and force maxima are located, not sampled: "
                f"finer samples resolve nothing and make millions per T), got "
                f"{_show(out.interval)}"
            )
        if end is not None and out.interval > end:
            raise ValueError(
                f"`interval` must not exceed the end time {_show(end)} s (only t = 0 would "
                f"be sampled), got {_show(out.interval)}"
            )
    n = system.n
    most = MAX_SAMPLE_VALUES // n
    rule = (
        f"samples x grains must be <= {MAX_SAMPLE_VALUES:.0e}: four doubles each, "
        f"{32 * MAX_SAMPLE_VALUES / 1e9:g} GB"
    )
    if out.samples is not None and out.samples > most:
        raise ValueError(
            f"`samples` must be <= {most} for {n} grains ({rule}), got {_show(out.samples)}"
        )
    if out.times is not None and len(out.times) > most:
        raise ValueError(
            f"`times` must hold at most {most} times for {n} grains ({rule}), got {len(out.times)}"
        )
    if out.interval is not None and end is not None and end / out.interval + 1 > most:
        raise ValueError(
            f"`interval` must be >= {end / max(most - 1, 1):.3g} s for {n} grains and the end "
            f"time {_show(end)} s ({rule}; it would make {end / out.interval + 1:.3g} "
            f"samples), got {_show(out.interval)}"
        )


def _check_tolerances(case: Case, system) -> None:
    """Absolute tolerances well below the overlaps and speeds they measure."""
    ref = case.reference
    # the scales of reference.tolerances' defaults (in range: _check_compression passed)
    overlap_scale = min(system.length_scale, system.wall_length_scale)
    for name, value, scale, unit, what in (
        (
            "atol_overlap",
            ref.atol_overlap,
            overlap_scale,
            "m",
            "the overlap scale min(L, delta_max)",
        ),
        ("atol_velocity", ref.atol_velocity, system.v_ref, "m/s", "the largest initial speed"),
    ):
        if value is not None and value > MAX_ATOL_FRACTION * scale:
            raise ValueError(
                f"`{name}` must be <= {MAX_ATOL_FRACTION:g} of {what}, {scale:.3g} {unit}, "
                f"i.e. <= {MAX_ATOL_FRACTION * scale:.3g} {unit} (a tolerance as large as the "
                f"values themselves leaves nothing of them), got {_show(value)}"
            )


def _check_physics(case: Case) -> None:
    """The rules of the case as a whole (module docstring, "Limits")."""
    system = build_system(case)
    _check_initial_overlaps(case, system)
    _check_grains(case, system)
    _check_stiffnesses(case, system)
    _check_gravity(case, system)
    scales = contact_scales(system)
    fall = _height(system) if case.gravity > 0.0 else 0.0
    if fall > 0.0:  # the speed a grain reaches falling through the gaps
        speed = math.hypot(system.v_ref, math.sqrt(2.0 * case.gravity * fall))
        _check_compression(case, system, contact_scales(system, speed))
    else:
        _check_compression(case, system, scales)
    _check_times(case, system, scales)
    _check_tolerances(case, system)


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

    Raises
    ------
    ValueError
        For every field's own rule, and for a problem that is not, as a whole, one the
        Hertz model describes and double precision represents.  Those rules, checked
        here so that no solve starts on them (constants in the module docstring):

        * **Geometry.**  An initial ``overlap`` of grains i and i+1 must be below
          R_i + R_(i+1) (else their centres meet or cross), a ``wall_overlap`` below
          R_1 (else grain 1's centre is at or behind the wall): ``overlap = 1e-2`` on
          5 mm grains started the grains behind the wall, which left at 11 km/s.
          Likewise the collision must not compress a contact by a grain radius: its
          Hertz compression scale (5 m v^2 / (4 k))^(2/5) (m the lighter grain's mass,
          v the largest initial speed, with the free fall over the initial gaps under
          gravity) must be below the smaller radius, and so must the static compression
          (g M / k)^(2/3) by the weight M of the grains a contact carries.
        * **Hertz theory.**  Above a tenth of the radius (:data:`HERTZ_OVERLAP_WARNING`)
          any of these only warns (:class:`HertzValidityWarning`): the Hertz law is
          then a poor model of real spheres (the contact radius sqrt(R z) is no longer
          small against R), yet still a well-posed problem whose reference solution
          may be wanted, e.g. to test an integrator.  The geometric limit is a hard one.
        * **Representable scales.**  Every contact stiffness and every contact's
          compression, time and force scales lie within :data:`SCALE_RANGE`: this
          rejects ``velocity = 1e-300`` (L underflows), ``youngs_modulus = 1e-300`` and
          ``stiffness = 1e300``, which gave ZeroDivisionError, OverflowError or CVODE
          failures.
        * **Time resolution.**  ``end``, the last of ``times`` and the time to close any
          gap at the largest speed stay within :data:`MAX_SCALE_TIMES` collision times T
          (the shortest contact's); ``interval`` is at least
          :data:`MIN_INTERVAL_FRACTION` T and at most ``end``.
        * **Memory.**  Samples x grains at most :data:`MAX_SAMPLE_VALUES`, whether from
          ``samples``, ``times`` or ``interval`` and ``end``.
        * **Tolerances.**  ``atol_overlap`` and ``atol_velocity`` at most
          :data:`MAX_ATOL_FRACTION` of the overlap scale min(L, delta_max) and of the
          largest initial speed.

    Warns
    -----
    HertzValidityWarning
        For an overlap or compression above a tenth of a grain radius (see above).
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
        problems = unsupported(
            self.reference.backend, gravity=self.gravity, event_states=self.output.event_states
        )
        if problems:
            raise ValueError("; ".join(problems))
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
        _check_physics(self)

    def replace(self, **changes) -> Case:
        """A copy with fields replaced (validated again)."""
        return replace(self, **changes)
