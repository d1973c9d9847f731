"""A force maximum of one contact located on CVODE's interpolant in compiled code.

Both compiled step loops, the direct backend's (:func:`hertzode.integrate.cvode.stepping.
locate_maxima`) and the clusters engine's (:func:`hertzode.integrate.cvode.clusters.step.
step_slot`), locate their force maxima here: the closing speed's root, by the iteration
of the Python driver (:func:`hertzode.integrate.events.hermite_root`, then
:func:`hertzode.integrate.events.newton_update`), bit for bit alike; for a turning point
of the speed inside the step (:data:`~hertzode.integrate.events.ROOT_SPEED_AFTER_TOP`,
:data:`~hertzode.integrate.events.ROOT_SPEED_BEFORE_BOTTOM`) first the turn, by the
driver's bisection (:func:`hertzode.integrate.events.locate_turn`).
"""

from __future__ import annotations

import math

import numba

from ...model.system import contact_rates
from ..events import (
    MAX_NEWTON_ITERATIONS,
    ROOT_SPEED,
    ROOT_SPEED_AFTER_TOP,
    hermite_root,
    newton_update,
    turn_counts,
    turn_update,
)
from .interpolant import interp_rows
from .sundials import CVodeGetDky

__all__ = ["contact_rows", "locate_speed_root"]


@numba.njit(cache=True)
def contact_rows(j, n_state, law):
    """The state rows ``lo..hi-1`` contact j's rates read: five, or eight for a damped
    chain (``law`` not 0), whose neighbouring forces read their closing speeds."""
    if law == 0:
        return max(0, 2 * j - 1), min(n_state, 2 * j + 4)
    return max(0, 2 * j - 2), min(n_state, 2 * j + 5)


@numba.njit(cache=True)
def _interp(zn, mem_p, dky_p, t, tn, h, q, lo, hi, out):
    """The interpolant at ``t`` into ``out``: rows lo..hi-1 from the Nordsieck vectors
    ``zn`` (data addresses), or, with ``zn`` empty, the whole state by CVodeGetDky into
    ``dky_p`` (whose data is ``out``).  SUNDIALS' flag (0 for the rows)."""
    if zn.size > 0:
        interp_rows(zn, t, tn, h, q, lo, hi, out)
        return 0
    return CVodeGetDky(mem_p, t, 0, dky_p)


@numba.njit(cache=True)
def locate_speed_root(
    zn, mem_p, dky_p, out, h, q, root, j, t0, y0, t1, y1, mass, stiffness, closed, v0, g,
    damping, law, armed, eps_speed, counts,
):  # fmt: skip
    """Contact j's force maximum in the step [t0, t1]: ``(flag, t)``.

    Parameters
    ----------
    zn, mem_p, dky_p : arrays and pointer
        The interpolant's source: the Nordsieck vectors' data addresses (uint64), or,
        with ``zn`` empty, CVODE's memory and the N_Vector of ``out`` for CVodeGetDky.
    out : ndarray, shape (2 N + 1,)
        Receives the interpolated rows; at return row 1 + 2 j holds the overlap at ``t``.
    h, q : float, int
        The last step's size (s) and order.
    root : int
        :data:`~hertzode.integrate.events.ROOT_SPEED` (the speed + at t0, <= 0 at t1),
        or a turn inside the step (module docstring).
    t0, y0, t1, y1 : float, ndarray
        The step's ends and the states there (``y0`` empty: the interpolant's at t0).
    mass, stiffness, closed, v0, g, damping, law
        The right-hand side's parameters (:func:`hertzode.model.system.contact_rates`).
    armed : bool
        Whether the contact is armed (:func:`hertzode.integrate.events.turn_counts`).
    eps_speed : float
        Arming threshold, m/s.
    counts : ndarray of int64
        ``counts[0]`` counts the interpolations.

    Returns
    -------
    flag : int
        CVodeGetDky's flag (< 0: it failed), else 0.
    t : float
        The maximum's time, s; NaN if a turn makes none.
    """
    lo, hi = contact_rows(j, out.size, law)
    if y0.size == 0:  # the step's start from the interpolant
        flag = _interp(zn, mem_p, dky_p, t0, t1, h, q, lo, hi, out)
        if flag < 0:
            return flag, math.nan
        y0 = out
    _, fa, da = contact_rates(t0, y0, j, mass, stiffness, closed, v0, g, damping, law)
    _, fb, db = contact_rates(t1, y1, j, mass, stiffness, closed, v0, g, damping, law)
    a, b = t0, t1
    if root != ROOT_SPEED:
        top = root == ROOT_SPEED_AFTER_TOP
        ta, tb = t0, t1
        found = False
        tm = sm = dm = 0.0
        while True:
            tm = 0.5 * (ta + tb)
            if tm <= ta or tm >= tb:
                break
            counts[0] += 1
            flag = _interp(zn, mem_p, dky_p, tm, t1, h, q, lo, hi, out)
            if flag < 0:
                return flag, math.nan
            _, sm, dm = contact_rates(tm, out, j, mass, stiffness, closed, v0, g, damping, law)
            if turn_counts(top, sm, armed, eps_speed):
                found = True
                break
            ta, tb = turn_update(ta, tb, dm, top)
        if not found:
            return 0, math.nan
        if top:  # the root after the top
            a, fa, da = tm, sm, dm
        else:  # the root before the bottom
            b, fb, db = tm, sm, dm
    t = hermite_root(a, fa, da, b, fb, db)
    for _ in range(MAX_NEWTON_ITERATIONS):
        counts[0] += 1
        flag = _interp(zn, mem_p, dky_p, t, t1, h, q, lo, hi, out)
        if flag < 0:
            return flag, math.nan
        _, ft, dt = contact_rates(t, out, j, mass, stiffness, closed, v0, g, damping, law)
        t, a, fa, b, fb, done = newton_update(t, ft, dt, a, fa, b, fb)
        if done:
            break
    return 0, t
