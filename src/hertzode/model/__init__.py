"""The model layer: the configuration of a chain collision and its equations.

Nothing here integrates anything.  :mod:`~hertzode.model.params` holds the frozen,
validated configuration (materials, grains, wall, initial state, options) and the
whole-case limits; :mod:`~hertzode.model.contact` the one contact law that every
integrator uses (Hertz, with :mod:`~hertzode.model.damping`'s dissipative term);
:mod:`~hertzode.model.system` the first-order ODE (state layout, compiled right-hand
side, invariants).
"""

from .damping import DAMPING_MODELS, Damping
from .params import (
    STEEL,
    Case,
    Chain,
    Grain,
    HertzValidityWarning,
    InitialState,
    Material,
    OutputOptions,
    ReferenceOptions,
    Wall,
    material_preset,
)
from .system import (
    TAU0_CONSTANT,
    VECTOR_RHS_MIN,
    ContactScales,
    System,
    build_system,
    closing_speeds,
    collision_over,
    contact_energies,
    contact_forces,
    contact_rates,
    contact_scales,
    energy,
    from_state,
    initial_closed,
    initial_state,
    momentum,
    overlaps_and_speeds,
    rhs,
    time_cap,
)

__all__ = [
    "DAMPING_MODELS",
    "STEEL",
    "TAU0_CONSTANT",
    "VECTOR_RHS_MIN",
    "Case",
    "Chain",
    "ContactScales",
    "Damping",
    "Grain",
    "HertzValidityWarning",
    "InitialState",
    "Material",
    "OutputOptions",
    "ReferenceOptions",
    "System",
    "Wall",
    "build_system",
    "closing_speeds",
    "collision_over",
    "contact_energies",
    "contact_forces",
    "contact_rates",
    "contact_scales",
    "energy",
    "from_state",
    "initial_closed",
    "initial_state",
    "material_preset",
    "momentum",
    "overlaps_and_speeds",
    "rhs",
    "time_cap",
]
