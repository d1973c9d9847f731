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
  (L = (5 m v0^2 / (4 k))^(2/5), T = L / v0, F* = k L^(3/2)) within :data:`SCALE_RANGE` in SI units;
* no contact compressed, initially or by the collision, by a grain radius or more
  (:class:`HertzValidityWarning` above :data:`HERTZ_OVERLAP_WARNING` of it);
* end time, sample times and gaps within :data:`MAX_SCALE_TIMES` collision times,
  sample interval at least :data:`MIN_INTERVAL_FRACTION` of one;
* at most :data:`MAX_SAMPLE_VALUES` stored values (samples x grains);
* absolute tolerances below :data:`MAX_ATOL_FRACTION` of their scales.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from .backends import unsupported
from .chain import STEEL, Chain, Grain, Material, Wall, material_preset
from .checks import (
    HERTZ_OVERLAP_WARNING,
    MAX_ATOL_FRACTION,
    MAX_GRAINS,
    MAX_SAMPLE_VALUES,
    MAX_SCALE_TIMES,
    MIN_INTERVAL_FRACTION,
    SCALE_RANGE,
    HertzValidityWarning,
    check_nonnegative,
    check_positive,
    show,
)
from .damping import Damping
from .initial import InitialState
from .limits import check_physics
from .options import OutputOptions, ReferenceOptions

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
    damping : Damping
        The contacts' damping (:mod:`hertzode.model.damping`); default none.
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
    damping: Damping = field(default_factory=Damping)
    title: str = "hertzode case"
    source_text: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "gravity", check_nonnegative(self.gravity, "gravity"))
        if self.end_time is not None:
            object.__setattr__(self, "end_time", check_positive(self.end_time, "end"))
        if self.gravity > 0 and self.end_time is None:
            raise ValueError(
                f"`gravity` = {show(self.gravity)} > 0: grains fall back forever, so the "
                "collision has no natural end; give `[time] end`"
            )
        if self.wall.none:
            if len(self.chain) < 2:
                raise ValueError(
                    "`[wall] none = true` needs at least 2 grains (one grain alone meets "
                    f"nothing), got {len(self.chain)}"
                )
            if self.gravity > 0:
                raise ValueError(
                    f"`gravity` = {show(self.gravity)} needs a wall: with `[wall] none = "
                    "true` the chain would fall forever; give a wall or gravity = 0"
                )
            for name in ("wall_gap", "wall_overlap"):
                if getattr(self.initial, name) != 0.0:
                    raise ValueError(
                        f"`{name}` = {show(getattr(self.initial, name))} needs a wall "
                        "(`[wall] none = true` has none); leave it out"
                    )
        if not isinstance(self.damping, Damping):
            raise ValueError(f"`damping` must be a Damping, got {self.damping!r}")
        problems = unsupported(
            self.reference.backend, gravity=self.gravity, event_states=self.output.event_states,
            damped=self.damping.active, wall=self.wall.present,
        )  # fmt: skip
        if problems:
            raise ValueError("; ".join(problems))
        n = len(self.chain)
        speeds = self.initial.speeds(n)  # validates lengths
        gapped = any(z < 0.0 for z in self.initial.contact_overlaps(n))
        if not any(speeds) and not (self.gravity > 0 and gapped):
            why = "without gravity" if self.gravity == 0 else "and no gap to fall through"
            raise ValueError(
                "`velocity` must be nonzero for at least one grain (a chain at rest has no "
                "velocity scale) unless the grains fall under `gravity` through a gap, got "
                f"{show(self.initial.velocity)} {why}"
            )
        if (
            self.output.times is not None
            and self.end_time is not None
            and (self.output.times[-1] > self.end_time)
        ):
            raise ValueError(
                f"`times` must not pass the end time {show(self.end_time)}, "
                f"got {show(self.output.times[-1])}"
            )
        check_physics(self)

    def replace(self, **changes) -> Case:
        """A copy with fields replaced (validated again)."""
        return replace(self, **changes)
