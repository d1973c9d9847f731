"""CVODE's first step after a restart, kept above the resolution of the time.

After CVodeReInit, CVODE picks its first step itself (cvHin, "Initial step size" in the
CVODE user guide): from below ``hlb = 100 u max(|t|, |t_out|)`` (u the unit round-off)
and from above by the step ``hub`` over which no component would change by more than
a tenth of itself (plus its tolerance ``1 / ewt``) at its present rate::

    hub = min(0.1 |t_out - t|, 1 / max_i |ydot_i| / (0.1 |y_i| + rtol |y_i| + atol_i))

When the two bounds cross (``hub < hlb``), the first step is their geometric mean
``sqrt(hlb hub)``, and nothing else is looked at.  A restart of hertzode's state starts
components at exactly 0 at a finite rate (a cluster's velocities, kept relative to new
anchors; the displacement of its first grain since it was made; an overlap that has
just closed), so that ``hub`` is a tolerance over a speed: 1e-20 s and below, and the
geometric mean 1e-17 to 3e-16 s.  From t = 0.1 s on that is below the resolution of t
itself (2.8e-17 s at 0.2 s): CVODE then warns ``t + h = t`` and takes a step that does
not move its time.

:func:`restart_step` computes CVODE's own choice the same way and, only where it would
fall below the resolution of t, returns a first step of :data:`RESOLVED_ULPS` units in
the last place of t for CVodeSetInitStep; everywhere else 0 (CVODE picks as it always
did: the same numbers bit for bit).  A step that short changes any component by far
less than its tolerance (the step is 1e-15 s at t = 2.7 s), and the next step may
again be 1e4 times longer.
"""

from __future__ import annotations

import math

import numba

__all__ = ["HLB_FACTOR", "HUB_FACTOR", "RESOLVED_ULPS", "cvode_first_step", "restart_step", "ulp"]

#: cvHin's factors: the lower bound on the first step in units of u max(|t|, |t_out|),
#: and the largest relative change of a component it allows in that step
HLB_FACTOR = 100.0
HUB_FACTOR = 0.1
#: The first step given to CVODE where its own would not move t, in units of ulp(t)
RESOLVED_ULPS = 4.0
#: The unit round-off of double precision (SUNDIALS' ``SUN_UNIT_ROUNDOFF``)
UNIT_ROUNDOFF = 2.220446049250313e-16


@numba.njit(cache=True)
def ulp(t):
    """The spacing of doubles at ``t`` (the unit in the last place), s; 0 at t = 0."""
    if t == 0.0:
        return 0.0
    _, e = math.frexp(abs(t))
    return math.ldexp(1.0, e - 53)


@numba.njit(cache=True)
def cvode_first_step(t, t_out, y, ydot, rtol, atol):
    """CVODE's first step after a restart at ``t`` towards ``t_out`` where its two bounds
    cross (s), else 0 (it then iterates on the second derivative, and its step is at
    least ``hlb``, a hundred units in the last place of t and more).

    ``y``, ``ydot``, ``atol`` (2 n + 1,): the state, its right-hand side and the absolute
    tolerances of its rows as CVODE was given them, with ``rtol``.
    """
    tdist = abs(t_out - t)
    tround = UNIT_ROUNDOFF * max(abs(t), abs(t_out))
    if tdist < 2.0 * tround:
        return 0.0
    hub_inv = 0.0
    for r in range(y.size):
        a = abs(y[r])
        hub_inv = max(hub_inv, abs(ydot[r]) / (HUB_FACTOR * a + (rtol * a + atol[r])))
    hub = HUB_FACTOR * tdist
    if hub * hub_inv > 1.0:
        hub = 1.0 / hub_inv
    hlb = HLB_FACTOR * tround
    if hub >= hlb:
        return 0.0
    return math.sqrt(hlb * hub)


@numba.njit(cache=True)
def restart_step(t, t_out, y, ydot, rtol, atol):
    """The first step to give CVODE at a restart (CVodeSetInitStep), s: 0 (CVODE's own
    choice) unless that (:func:`cvode_first_step`) is below two units in the last place
    of t, then :data:`RESOLVED_ULPS` of them."""
    h = cvode_first_step(t, t_out, y, ydot, rtol, atol)
    resolution = ulp(t)
    if h == 0.0 or h >= 2.0 * resolution:
        return 0.0
    return RESOLVED_ULPS * resolution
