"""Collision analysis of result Datasets, and the paper's theory (Ma et al. 2017).

Every function here is pure: it reads a result :class:`xarray.Dataset` in the layout
of :mod:`hertzode.io.dataset` (or plain numbers) and integrates nothing.  Quantities
that the event table holds exactly (wall-force maxima, contact openings and closings,
force peaks) are taken from it, never from the samples.

Conventions
-----------
* Grains are numbered 1..N from the wall; contact 0 is the wall and grain 1, contact
  ``j`` (1 <= j < N) grains ``j`` and ``j+1``.
* Velocities are positive *away from* the wall; the incoming chain has v = -v0.
* "Relative to the incoming chain" means ``v_i(t) - v_i(0)``: for the paper's initial
  state that is ``v_i + v0``, the velocity in the frame of the chain before impact.

The paper's theory
------------------
``tau_0 = C (4 k_0 / (5 m))^(-2/5) v0^(-1/5)`` (Eq. 2, C = 1.47 in the paper, exactly
:data:`hertzode.model.TAU0_CONSTANT`), ``tau_w = (4 k_g / (5 m))^(-2/5) v_max^(-1/5)``
(Eq. 6) and ``n_max = 1 + tau_0 / tau_w = 1 + C (v0/v_max)^(-1/5) (k_0/k_g)^(-2/5)``
(Eq. 7).  A wall is *rigid* when ``floor(n_max) == 1`` and *soft* when ``n_max >= 2``.

The package: :mod:`.events` (what the event table holds exactly), :mod:`.wave` (the
leading wave), :mod:`.theory` (the paper's equations and n_max), :mod:`.impact`
(a damped grain's restitution and its known forms).
"""

from .events import (
    F_A,
    F_B,
    MASS_TOLERANCE,
    WallMaxima,
    collision_forces,
    com_restitution,
    contact_table,
    energy_partition,
    final_velocities,
    first_peaks,
    impurities,
    initial_velocity,
    wall_leave_time,
    wall_maxima,
)
from .impact import (
    CONTACT_TIME_CONSTANT,
    LINEAR_INTEGRAL,
    VISCOELASTIC_C1,
    VISCOELASTIC_C2,
    HertzDrop,
    HertzImpact,
    hard_sphere_bounce_heights,
    hertz_drop,
    hertz_impact,
    linear_damping_restitution,
    restitution,
    viscoelastic_restitution,
)
from .theory import (
    PAPER_TAU0_CONSTANT,
    classify_wall,
    first_maximum_from_sweep,
    n_max_simulated,
    n_max_theory,
    tau0,
    tau_w,
)
from .wave import WaveSpeed, leading_wave, nesterenko_speed, v_max, wave_speed

__all__ = [
    "CONTACT_TIME_CONSTANT",
    "F_A",
    "F_B",
    "LINEAR_INTEGRAL",
    "MASS_TOLERANCE",
    "PAPER_TAU0_CONSTANT",
    "VISCOELASTIC_C1",
    "VISCOELASTIC_C2",
    "HertzDrop",
    "HertzImpact",
    "WallMaxima",
    "WaveSpeed",
    "classify_wall",
    "collision_forces",
    "com_restitution",
    "contact_table",
    "energy_partition",
    "final_velocities",
    "first_maximum_from_sweep",
    "first_peaks",
    "hard_sphere_bounce_heights",
    "hertz_drop",
    "hertz_impact",
    "impurities",
    "initial_velocity",
    "leading_wave",
    "linear_damping_restitution",
    "n_max_simulated",
    "n_max_theory",
    "nesterenko_speed",
    "restitution",
    "tau0",
    "tau_w",
    "v_max",
    "viscoelastic_restitution",
    "wall_leave_time",
    "wall_maxima",
    "wave_speed",
]
