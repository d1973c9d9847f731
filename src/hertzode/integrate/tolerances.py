"""The tolerances hertzode hands to CVODE, from the user's targets for the global error.

hertzode's ``rtol`` and absolute tolerances (:class:`hertzode.model.params.ReferenceOptions`)
are targets for the error of the result; CVODE's are local, in a weighted RMS norm over
all 2 N + 1 state components.  :func:`tolerances` makes one from the other
(:func:`cvode_factor`), and :func:`end_speed_tolerance` is the velocity tolerance of the
end test (:func:`hertzode.model.collision_over`).
"""

from __future__ import annotations

import math

from ..model.params import ReferenceOptions
from ..model.system import System

__all__ = [
    "CVODE_RTOL_FLOOR",
    "CVODE_SAFETY",
    "DEFAULT_RTOL",
    "RMS_REFERENCE_SIZE",
    "cvode_abs_factor",
    "cvode_factor",
    "end_speed_tolerance",
    "tolerances",
]


#: hertzode's tolerances are targets for the *global* error; CVODE's are local and are
#: measured in a weighted RMS norm.  CVODE is handed hertzode's tolerances times this
#: factor.  Measured against an independent integrator (DOP853 with its own events,
#: ``tests/oracle.py``) on the paper's chain, the final-velocity errors are then 0.07 to
#: 1.1 x rtol at 20 grains and 0.16 to 2.5 x rtol at 100, for rtol 1e-6 to 1e-12
#: (docs, "Tolerances").
CVODE_SAFETY = 3e-4
#: The RMS norm averages over all 2 N + 1 state components while only the few contacts
#: carrying a wave have errors: the error allowed to those grows as sqrt(2 N + 1).
#: Measured at rtol 1e-12 without this: 1.8e-11 v0 (N = 20), 5.8e-11 (100), 1.9e-10 (400).
#: Beyond this many components CVODE's tolerances shrink as 1/sqrt(2 N + 1).
RMS_REFERENCE_SIZE = 41
#: CVODE's rtol is not taken below this.  CVODE stops with "too much accuracy requested"
#: when the unit round-off times the weighted norm of the state exceeds 1; that norm is
#: at most 1 / rtol, so any rtol above 2.2e-16 is safe.  At 1e-15 (the floor until
#: 2026-12) the default reached only 3.5e-12 v0 on 20 grains and 8.2e-12 on 100.
CVODE_RTOL_FLOOR = 2.5e-16
#: hertzode's default rtol (:class:`hertzode.model.params.ReferenceOptions`).
DEFAULT_RTOL = 1e-12


def cvode_factor(system: System, rtol: float) -> float:
    """The factor from hertzode's tolerances to CVODE's for this chain and ``rtol``."""
    f = CVODE_SAFETY * min(1.0, math.sqrt(RMS_REFERENCE_SIZE / system.n_state))
    return max(f, CVODE_RTOL_FLOOR / rtol)


def cvode_abs_factor(system: System, rtol: float) -> float:
    """The factor from hertzode's absolute tolerances to CVODE's: :func:`cvode_factor` at
    ``rtol``, but at the default rtol for any ``rtol`` below it (see :func:`tolerances`)."""
    return cvode_factor(system, max(rtol, DEFAULT_RTOL))


def tolerances(system: System, options: ReferenceOptions) -> tuple[float, float, float, float]:
    """The tolerances handed to CVODE for ``options``.

    Returns
    -------
    rtol, atol_overlap, atol_velocity, atol_impulse : float
        CVODE's relative tolerance and absolute tolerances (m, m/s, N s): hertzode's
        values times :func:`cvode_factor` (:data:`CVODE_SAFETY`, times
        sqrt(41 / (2 N + 1)) for chains longer than 20 grains, and never below
        :data:`CVODE_RTOL_FLOOR` in rtol).  Below the default rtol (1e-12) the floor
        holds CVODE's rtol only: the absolute tolerances take the factor of the default
        rtol and so keep shrinking in proportion to ``rtol``.  hertzode's default
        absolute tolerances are ``rtol`` times the smaller of the grain and wall overlap
        scales, ``rtol`` times the largest initial speed, and ``rtol`` times m_ref v_ref.
    """
    rtol = options.rtol
    atol_z = options.atol_overlap
    if atol_z is None:
        atol_z = rtol * min(system.length_scale, system.wall_length_scale)
    atol_v = options.atol_velocity
    if atol_v is None:
        atol_v = rtol * system.v_ref
    atol_j = rtol * system.m_ref * system.v_ref
    s = cvode_factor(system, rtol)
    # CVODE's rtol stops at its floor; below the default rtol the absolute tolerances go
    # on shrinking with rtol, so that asking for less than the default still tightens
    # something (on chains longer than 20 grains the default already sits on the floor)
    s_abs = cvode_abs_factor(system, rtol)
    return s * rtol, s_abs * float(atol_z), s_abs * float(atol_v), s_abs * float(atol_j)


def end_speed_tolerance(system: System, options: ReferenceOptions) -> float:
    """The velocity tolerance of the end test, m/s: hertzode's own (CVODE's
    :func:`tolerances` without :func:`cvode_abs_factor`)."""
    atol_v = tolerances(system, options)[2]
    return atol_v / cvode_abs_factor(system, options.rtol)
