"""Contact events between the ends of fixed steps: one detector for velocity Verlet
(:mod:`hertzode.integrate.verlet`, between its steps) and for runs known only at sample
times (:mod:`hertzode.io.lammps`, between LAMMPS's dumped snapshots).

The rules
---------
Between two ends ``t0`` and ``t0 + h`` a contact's overlap ``z`` is the cubic Hermite
polynomial of its values and rates (``dz/dt`` = the closing speed ``s``) at both ends,
and its closing speed the cubic Hermite of ``s`` and ``ds/dt`` (from the accelerations).
Events are roots of these cubics (:func:`hermite_crossing`):

* *close*: the overlap of an open contact crosses 0 upward; *open*: the overlap of a
  closed contact crosses 0 downward;
* *force maximum*: the closing speed of a closed contact goes from > 0 to <= 0; the force
  reported is the Hertz force of the interpolated overlap there.

A contact changes state only once ``|z|`` has gone past its threshold ``e`` on the other
side of zero (hysteresis); the time reported is that of the zero crossing, kept as the
contact's *pending* time until then.  A force maximum counts only if the overlap exceeds
``e`` too.  ``e = max(eps, ULP_FACTOR * |d|)`` (:func:`event_threshold`), with ``eps``
the caller's floor and ``|d|`` the larger magnitude of the two grains' positions
(displacements for Verlet, absolute positions for LAMMPS): an overlap is a difference of
positions, and ``e`` stays :data:`ULP_FACTOR` above its round-off.

Use
---
The caller owns the contacts' bookkeeping, three arrays of shape (N,): ``state`` (1
closed, 0 open), ``pending`` (the crossing time, NaN when none) and ``zpeak`` (the
largest overlap since the contact closed), and the events, four arrays ``ev_t, ev_c,
ev_k, ev_f`` (time, contact, kind, force) filled up to ``m``.  For every contact and
interval::

    pending[j], zpeak[j], flags = track_contact(state[j] == 1, pending[j], zpeak[j], ...)
    if flags:
        m = confirm_events(flags, j, event_threshold(...), ...)

and at the end of a collision :func:`confirm_opening` for every contact.
:func:`sampled_events` runs all of it over the samples of a run (the LAMMPS import).

:func:`track_contact` runs for every contact at every step: it takes and returns
scalars only and is compiled into the caller's loop (``inline="always"``).  An array
handed to an inlined function is a new reference, counted up and down (atomically) each
time: with the buffers passed per contact and step, the Verlet loop ran ten times slower.
:func:`confirm_events` runs only where ``flags`` is set (a crossing or a turning speed,
a few steps per contact and collision); it is compiled into the caller as a function of
its own (``register_jitable``): inlined, it took registers from the whole loop, which
then ran 8 % more instructions per contact and step, and about 10 % slower.  Verlet
calls it after its loop over the contacts, for the contacts flagged in it (in contact
order, with the same data: the events are the same), which keeps one more value of the
loop in a register.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable

from ..model.contact import hertz_force
from .events import CLOSE, FORCE_MAXIMUM, OPEN

__all__ = [
    "MAYBE_CLOSE",
    "MAYBE_MAXIMUM",
    "MAYBE_OPEN",
    "ULP_FACTOR",
    "closing_rate",
    "confirm_events",
    "confirm_opening",
    "contact_thresholds",
    "event_arrays",
    "event_threshold",
    "hermite",
    "hermite_crossing",
    "record_event",
    "sampled_events",
    "track_contact",
]

#: ``e`` is at least this many ulps of the positions' magnitude (64 * 2**-52).
ULP_FACTOR = 64.0 * 2.220446049250313e-16

#: What :func:`track_contact` found possible in an interval (bits of its ``flags``).
MAYBE_MAXIMUM = 1
MAYBE_OPEN = 2
MAYBE_CLOSE = 4


@numba.njit(cache=True, inline="always")
def hermite(y0, m0, y1, m1, h, th):
    """Cubic Hermite value at ``th`` in [0, 1]; slopes ``m`` per unit time, step ``h``."""
    th2 = th * th
    th3 = th2 * th
    return (
        (2.0 * th3 - 3.0 * th2 + 1.0) * y0
        + (th3 - 2.0 * th2 + th) * h * m0
        + (3.0 * th2 - 2.0 * th3) * y1
        + (th3 - th2) * h * m1
    )


@numba.njit(cache=True)
def hermite_crossing(y0, m0, y1, m1, h):
    """A root in [0, 1] of the cubic Hermite; ``y0`` and ``y1`` of opposite signs or 0.

    Illinois iteration; returns the first ``th`` past the crossing (within ~1e-15).
    """
    if y0 == 0.0:
        return 0.0
    if y1 == 0.0:
        return 1.0
    a, fa, b, fb = 0.0, y0, 1.0, y1
    side = 0
    for _ in range(100):
        if b - a <= 1e-15:
            break
        t = (a * fb - b * fa) / (fb - fa)
        if not (a < t < b):
            t = 0.5 * (a + b)
        ft = hermite(y0, m0, y1, m1, h, t)
        if ft == 0.0:
            return t
        if (ft > 0.0) == (fb > 0.0):
            b, fb = t, ft
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = t, ft
            if side == -1:
                fb *= 0.5
            side = -1
    return b


@numba.njit(cache=True, inline="always")
def event_threshold(eps, D, r, j):
    """Threshold ``e`` of contact ``j``, m: ``eps`` or :data:`ULP_FACTOR` times the
    larger ``|D[r, .]|`` of its grains (grain 1 alone for the wall contact, j = 0)."""
    dm = abs(D[r, 0]) if j == 0 else max(abs(D[r, j - 1]), abs(D[r, j]))
    return max(eps, ULP_FACTOR * dm)


@numba.njit(cache=True)
def contact_thresholds(eps, D, r):
    """:func:`event_threshold` of every contact, shape (N,)."""
    n = D.shape[1]
    out = np.empty(n)
    for j in range(n):
        out[j] = event_threshold(eps, D, r, j)
    return out


@numba.njit(cache=True, inline="always")
def closing_rate(A, r, j):
    """d/dt of contact ``j``'s closing speed from the accelerations ``A[r, .]``, m/s^2."""
    if j == 0:
        return -A[r, 0]
    return A[r, j - 1] - A[r, j]


@numba.njit(cache=True)
def event_arrays(size):
    """Empty event arrays ``ev_t, ev_c, ev_k, ev_f`` (time, contact, kind, force) of
    ``size`` events."""
    return (
        np.empty(size),
        np.empty(size, dtype=np.int64),
        np.empty(size, dtype=np.int64),
        np.empty(size),
    )


@numba.njit(cache=True, inline="always")
def record_event(ev_t, ev_c, ev_k, ev_f, m, t, j, kind, force):
    """Write event ``m`` (time, contact, kind, force); returns ``m + 1``."""
    ev_t[m] = t
    ev_c[m] = j
    ev_k[m] = kind
    ev_f[m] = force
    return m + 1


@numba.njit(cache=True, inline="always")
def track_contact(closed, pending, zpeak, t0, h, z0, z1, s0, s1):
    """A contact's bookkeeping over the interval [t0, t0 + h], on scalars only.

    Parameters
    ----------
    closed : bool
        The contact's state at ``t0``.
    pending, zpeak : float
        Its pending crossing time (NaN: none) and largest overlap since it closed.
    t0, h : float
        Start and length of the interval, s.
    z0, z1, s0, s1 : float
        Overlap and closing speed at both ends.

    Returns
    -------
    pending, zpeak : float
        Updated: a zero crossing of the overlap in the interval is located
        (:func:`hermite_crossing`), one the overlap went back over is dropped.
    flags : int
        :data:`MAYBE_MAXIMUM`, :data:`MAYBE_OPEN`, :data:`MAYBE_CLOSE` or'ed: what
        :func:`confirm_events` must check against the threshold; 0, nearly always,
        when nothing can have happened.
    """
    flags = 0
    if closed:
        if z1 > zpeak:
            zpeak = z1
        if z0 >= 0.0 and z1 < 0.0:
            pending = t0 + h * hermite_crossing(z0, s0, z1, s1, h)
        elif z1 >= 0.0:
            pending = np.nan
        if s0 > 0.0 and s1 <= 0.0:
            flags |= MAYBE_MAXIMUM
        if z1 < 0.0 and pending == pending:
            flags |= MAYBE_OPEN
    else:
        if z0 < 0.0 and z1 >= 0.0:
            pending = t0 + h * hermite_crossing(z0, s0, z1, s1, h)
        elif z1 < 0.0:
            pending = np.nan
        if z1 > 0.0 and pending == pending:
            flags |= MAYBE_CLOSE
    return pending, zpeak, flags


@register_jitable
def confirm_events(
    flags, j, e, t0, h, Z, S, A, r0, r1, stiffness, state, pending, zpeak, ev_t, ev_c, ev_k, ev_f, m
):  # fmt: skip
    """The events of contact ``j`` in [t0, t0 + h] among :func:`track_contact`'s
    ``flags``, checked against the threshold ``e``; returns the new event count.

    Parameters
    ----------
    flags, j, e, t0, h :
        :func:`track_contact`'s result for contact ``j`` (0: the wall), the contact's
        threshold (:func:`event_threshold`) and the interval.
    Z, S, A : ndarray, shape (rows, N)
        Overlaps, closing speeds and grain accelerations; rows ``r0`` and ``r1`` are the
        interval's ends.
    stiffness : ndarray, shape (N,)
        The contacts' stiffnesses, N/m^1.5.
    state, pending, zpeak : ndarray, shape (N,)
        The contacts' bookkeeping, with :func:`track_contact`'s results stored; updated.
    ev_t, ev_c, ev_k, ev_f, m :
        The event arrays and the number of events in them; room for two more is needed.
    """
    z0 = Z[r0, j]
    z1 = Z[r1, j]
    if flags & MAYBE_MAXIMUM and max(z0, z1) > e:
        s0 = S[r0, j]
        s1 = S[r1, j]
        th = hermite_crossing(s0, closing_rate(A, r0, j), s1, closing_rate(A, r1, j), h)
        f = hertz_force(stiffness[j], hermite(z0, s0, z1, s1, h, th))
        m = record_event(ev_t, ev_c, ev_k, ev_f, m, t0 + h * th, j, FORCE_MAXIMUM, f)
    if flags & MAYBE_OPEN and z1 <= -e:
        m = record_event(ev_t, ev_c, ev_k, ev_f, m, pending[j], j, OPEN, 0.0)
        state[j] = 0
        pending[j] = np.nan
    if flags & MAYBE_CLOSE and z1 >= e:
        m = record_event(ev_t, ev_c, ev_k, ev_f, m, pending[j], j, CLOSE, 0.0)
        state[j] = 1
        zpeak[j] = z1
        pending[j] = np.nan
    return m


@numba.njit(cache=True, inline="always")
def confirm_opening(j, e, state, pending, zpeak, ev_t, ev_c, ev_k, ev_f, m):
    """At the end of the collision: the opening of contact ``j`` that crossed zero but not
    yet ``-e``, if its overlap had exceeded ``e`` (it can never close again); returns the
    new event count."""
    if state[j] == 1 and pending[j] == pending[j] and zpeak[j] > e:
        m = record_event(ev_t, ev_c, ev_k, ev_f, m, pending[j], j, OPEN, 0.0)
        state[j] = 0
        pending[j] = np.nan
    return m


@numba.njit(cache=True)
def _grown(ev_t, ev_c, ev_k, ev_f, m, need):
    """The event arrays, doubled while ``need`` more events would not fit after ``m``."""
    while m + need > ev_t.size:
        ev_t = np.concatenate((ev_t, np.empty(ev_t.size)))
        ev_c = np.concatenate((ev_c, np.empty(ev_c.size, dtype=np.int64)))
        ev_k = np.concatenate((ev_k, np.empty(ev_k.size, dtype=np.int64)))
        ev_f = np.concatenate((ev_f, np.empty(ev_f.size)))
    return ev_t, ev_c, ev_k, ev_f


@numba.njit(cache=True)
def sampled_events(t, Z, S, A, stiffness, eps, closed0, ended):
    """Contact events between the samples of a run, in the order found.

    Parameters
    ----------
    t : ndarray, shape (n_samples,)
        Increasing sample times, s.
    Z, S, A : ndarray, shape (n_samples, N)
        Overlaps, closing speeds and grain accelerations at the samples.
    stiffness : ndarray, shape (N,)
        Contact stiffnesses, N/m^1.5.
    eps : ndarray, shape (N,)
        The contacts' thresholds (:func:`contact_thresholds`), m.
    closed0 : ndarray of int8, shape (N,)
        Contact states at ``t[0]`` (1 closed).
    ended : bool
        The collision is over at ``t[-1]``: openings still pending are confirmed
        (:func:`confirm_opening`).

    Returns
    -------
    time, contact, kind, force : ndarray, shape (n_events,)
    """
    ns, n = Z.shape
    ev_t, ev_c, ev_k, ev_f = event_arrays(64 + 4 * n)
    m = 0
    state = closed0.copy()
    pending = np.full(n, np.nan)
    zpeak = np.maximum(Z[0], 0.0)
    for i in range(1, ns):
        r0 = i - 1
        t0 = t[r0]
        h = t[i] - t0
        for j in range(n):
            if m + 2 > ev_t.size:
                ev_t, ev_c, ev_k, ev_f = _grown(ev_t, ev_c, ev_k, ev_f, m, 2)
            pending[j], zpeak[j], flags = track_contact(
                state[j] == 1, pending[j], zpeak[j], t0, h, Z[r0, j], Z[i, j], S[r0, j], S[i, j]
            )
            if flags:
                m = confirm_events(
                    flags, j, eps[j], t0, h, Z, S, A, r0, i, stiffness, state, pending, zpeak,
                    ev_t, ev_c, ev_k, ev_f, m,
                )  # fmt: skip
    if ended:
        ev_t, ev_c, ev_k, ev_f = _grown(ev_t, ev_c, ev_k, ev_f, m, n)
        for j in range(n):
            m = confirm_opening(j, eps[j], state, pending, zpeak, ev_t, ev_c, ev_k, ev_f, m)
    return ev_t[:m], ev_c[:m], ev_k[:m], ev_f[:m]
