"""Contact events: the crossing scan, event kinds, and root location.

The reference driver steps CVODE one internal step at a time and, after each step,
scans every contact for a change (:func:`scan_step`).  Candidates are located to
machine precision on CVODE's own interpolant (:func:`locate_root_newton`).  Doing this here
rather than in CVODE's root finder gives full control over the two traps of this
problem (see :mod:`hertzode.integrate.reference`): event functions that are exactly zero for a
while, and sign flips of round-off size ahead of the wave.

Thresholds
----------
* A *closed* contact opens when its overlap falls below ``-eps_open`` (hysteresis);
  the opening time is then located where the overlap crosses zero.  ``eps_open`` is
  the overlap's absolute tolerance: below it the overlap is noise by definition.
* An *open* contact closes where its overlap crosses zero upward.
* A force maximum of a closed contact is where its closing speed goes from positive
  to non-positive; it is reported only if the overlap exceeds ``eps_track``
  (100 times the overlap tolerance), so that the precursor ahead of the wave, whose
  overlaps are far below the tolerance, yields no maxima, and only if the closing speed
  has risen above ``eps_speed`` (the velocity tolerance) since the contact's last
  maximum (hysteresis: the contact is *armed*), so that round-off flickering of a speed
  that is zero in exact arithmetic (a precompressed chain at rest) yields none either.
* A force maximum can also lie inside one step whose ends do not show it: a shallow dip
  of the force (the closing speed is <= 0 at both ends but rose above 0 between them)
  or a shallow bump (> 0 at both ends, fell to <= 0 between them).  The scan sees them
  by the closing speed's *rate* d^2 z/dt^2 at the step's ends (from CVODE's Nordsieck
  array: its interpolant's slope there): a rate going from + to - with the speed <= 0
  at both ends is a top of the speed inside the step (:data:`ROOT_SPEED_AFTER_TOP`), a
  rate going from - to + with the speed > 0 at both ends a bottom
  (:data:`ROOT_SPEED_BEFORE_BOTTOM`).  The turning point is located on the interpolant
  (:func:`turn_update`); a top counts if the speed there exceeds ``eps_speed`` (it arms
  the contact), a bottom if the speed there is <= 0 on an armed contact; the maximum is
  then the speed's root after the top or before the bottom.

Damped contacts with ``limit`` (:mod:`hertzode.model.damping`) have a third mode,
*unloaded* (2): the overlap is positive but the force k z^(3/2) + a z^p dz/dt would be
attractive and is held at 0.  A loaded contact unloads where that force G falls through
zero while z > 0 (:data:`UNLOAD`), an unloaded one reloads where G rises through zero
(:data:`RELOAD`), both located as roots of G (:func:`scan_limits`); an unloaded contact
opens as a loaded one does and has no force maxima.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np

from ..model.contact import net_force_and_slope
from ..model.damping import LAW_LIMIT

__all__ = [
    "CLOSE",
    "FORCE_MAXIMUM",
    "KIND_MEANINGS",
    "MODE_AFTER",
    "OPEN",
    "RELOAD",
    "UNLOAD",
    "Scan",
    "arm",
    "hermite_root",
    "locate_root_newton",
    "locate_turn",
    "maximum_candidate",
    "maximum_root",
    "newton_update",
    "rearm",
    "scan_limits",
    "scan_step",
    "turn_counts",
    "turn_update",
]

#: Event kinds, stored as integer flags (CF ``flag_values``/``flag_meanings``).
CLOSE = 1
OPEN = 2
FORCE_MAXIMUM = 3
#: a damped contact with ``limit``: its force falls to 0 while its overlap is positive
UNLOAD = 4
#: ... and becomes positive again
RELOAD = 5
KIND_MEANINGS = {
    CLOSE: "close",
    OPEN: "open",
    FORCE_MAXIMUM: "force_maximum",
    UNLOAD: "unload",
    RELOAD: "reload",
}
#: The contact's mode after each terminal event (1 loaded, 0 open, 2 unloaded).
MODE_AFTER = {CLOSE: 1, OPEN: 0, UNLOAD: 2, RELOAD: 1}

#: Newton evaluations at most per located root (bisection guarantees progress).
MAX_NEWTON_ITERATIONS = 50

#: What a located root is a root of: the overlap, overlap + eps_open, closing speed, or
#: the damped force before its limit (:func:`hertzode.model.contact.net_force_and_slope`).
ROOT_OVERLAP = 0
ROOT_OVERLAP_SHIFTED = 1
ROOT_SPEED = 2
ROOT_FORCE = 3
#: the closing speed's root after its top inside the step (<= 0 at both ends)
ROOT_SPEED_AFTER_TOP = 4
#: the closing speed's root before its bottom inside the step (> 0 at both ends)
ROOT_SPEED_BEFORE_BOTTOM = 5
#: :func:`scan_step`'s mark of a contact armed by the end of the step it scans (it was not
#: armed at its start); 1 is armed before, 0 not armed
ARMED_NOW = 2


@numba.njit(cache=True, inline="always")
def arm(armed, s1, eps_speed):
    """A contact's arming after a step whose closing speed ends at ``s1``: 1 if it was
    armed, :data:`ARMED_NOW` if it is by the step's end only (``s1 > eps_speed``), else 0."""
    return 1 if armed != 0 else (ARMED_NOW if s1 > eps_speed else 0)


@numba.njit(cache=True, inline="always")
def rearm(root, s1, eps_speed):
    """A contact's arming once a maximum of root function ``root`` is logged in a step
    ending at closing speed ``s1``: disarmed (the next maximum needs the speed to rise
    again), unless the maximum came before a bottom inside the step and the speed has
    risen above ``eps_speed`` by the step's end."""
    return 1 if root == ROOT_SPEED_BEFORE_BOTTOM and s1 > eps_speed else 0


@numba.njit(cache=True, inline="always")
def maximum_candidate(armed, s0, s1, r0, r1):
    """Whether a step may hold a force maximum of a tracked contact (branch-free): the
    closing speed goes from > 0 to <= 0 on an armed contact, or turns inside the step
    (module docstring); ``s`` closing speeds (m/s), ``r`` their rates (m/s^2) at the
    step's ends, ``armed`` after :func:`arm`."""
    peak = (armed != 0) & (s0 > 0.0) & (s1 <= 0.0)
    top = (s0 <= 0.0) & (s1 <= 0.0) & (r0 > 0.0) & (r1 < 0.0)
    bottom = (armed == 1) & (s0 > 0.0) & (s1 > 0.0) & (r0 < 0.0) & (r1 > 0.0)
    return peak | top | bottom


@numba.njit(cache=True, inline="always")
def maximum_root(armed, s0, s1, r0, r1):
    """The root function of a step's force maximum candidate (:func:`maximum_candidate`):
    :data:`ROOT_SPEED`, :data:`ROOT_SPEED_AFTER_TOP`, :data:`ROOT_SPEED_BEFORE_BOTTOM`,
    or -1 for none."""
    if armed != 0 and s0 > 0.0 and s1 <= 0.0:
        return ROOT_SPEED
    if s0 <= 0.0 and s1 <= 0.0 and r0 > 0.0 and r1 < 0.0:
        return ROOT_SPEED_AFTER_TOP
    if armed == 1 and s0 > 0.0 and s1 > 0.0 and r0 < 0.0 and r1 > 0.0:
        return ROOT_SPEED_BEFORE_BOTTOM
    return -1


@numba.njit(cache=True)
def scan_step(
    z0, s0, r0, z1, s1, r1, closed, armed, eps_open, eps_track, eps_speed, out_contact,
    out_kind, out_root,
):  # fmt: skip
    """Find the contacts that changed during one step; arm the maxima of the next.

    Parameters
    ----------
    z0, s0, r0 : ndarray, shape (N,)
        Overlaps (m), closing speeds (m/s) and their rates (m/s^2) at the start of the
        step.
    z1, s1, r1 : ndarray, shape (N,)
        The same at the end of the step.
    closed : ndarray of int8, shape (N,)
        Contact modes during the step.
    armed : ndarray of int8, shape (N,)
        Whether each contact's closing speed rose above ``eps_speed`` since its last
        maximum; set here (:data:`ARMED_NOW` if by this step's end only), cleared by
        whoever logs a maximum.
    eps_open, eps_track : float
        Thresholds, m (module docstring).
    eps_speed : float
        Threshold, m/s (module docstring).
    out_contact, out_kind, out_root : ndarray of int64, shape (3 N,)
        Output: contact index, event kind and root function of each candidate.

    Returns
    -------
    int
        Number of candidates written.
    """
    n = z0.size
    # A branch-free pass first, which the compiler vectorises: in most steps no contact
    # changes and the loop below, with its branches, is not needed.  This pass also
    # arms, first: that changes no candidate at a step's end (a contact armed by this
    # step, s1 > eps_speed >= 0, has no maximum there: s1 <= 0), and a bottom inside the
    # step asks for the contact armed before it (armed == 1, not ARMED_NOW).
    hits = 0
    for j in range(n):
        a, b, c0, c1 = z0[j], z1[j], s0[j], s1[j]
        is_closed = closed[j] != 0
        opening = is_closed & (b <= -eps_open) & (a > -eps_open)
        tracked = (closed[j] == 1) & (max(a, b) > eps_track)
        armed[j] = arm(armed[j], c1, eps_speed)
        peak = tracked & maximum_candidate(armed[j], c0, c1, r0[j], r1[j])
        closing = (not is_closed) & (a < 0.0) & (b >= 0.0)
        hits += opening | peak | closing
    if hits == 0:
        return 0
    c = 0
    for j in range(n):
        if closed[j]:
            if z1[j] <= -eps_open and z0[j] > -eps_open:
                out_contact[c] = j
                out_kind[c] = OPEN
                out_root[c] = ROOT_OVERLAP if z0[j] > 0.0 else ROOT_OVERLAP_SHIFTED
                c += 1
            if closed[j] != 1 or max(z0[j], z1[j]) <= eps_track:
                continue
            root = maximum_root(armed[j], s0[j], s1[j], r0[j], r1[j])
            if root >= 0:
                out_contact[c] = j
                out_kind[c] = FORCE_MAXIMUM
                out_root[c] = root
                c += 1
        elif z0[j] < 0.0 and z1[j] >= 0.0:
            out_contact[c] = j
            out_kind[c] = CLOSE
            out_root[c] = ROOT_OVERLAP
            c += 1
    return c


@numba.njit(cache=True)
def turn_update(a, b, rate, top):
    """One bisection step towards the turning point of a closing speed in (a, b): the
    rate d^2 z/dt^2 at the midpoint was ``rate``; ``top`` for a top (the rate + then -),
    else a bottom.  Returns the halved bracket ``(a, b)``."""
    m = 0.5 * (a + b)
    if (rate > 0.0) == top:
        return m, b
    return a, m


@numba.njit(cache=True)
def turn_counts(top, speed, armed, eps_speed):
    """Whether a turning point of the closing speed inside a step, where it is ``speed``,
    makes a force maximum: a top above ``eps_speed`` (or above 0 on an ``armed``
    contact), a bottom at or below 0 (the module docstring)."""
    if top:
        return speed > eps_speed or (armed and speed > 0.0)
    return speed <= 0.0


@numba.njit(cache=True)
def scan_limits(z0, s0, z1, s1, closed, stiffness, damping, law, eps_track, out_contact,
                out_kind, out_root, start):  # fmt: skip
    """The unloadings and reloadings of one step (damped contacts with ``limit``),
    appended to the candidates after the first ``start``; returns the new count.

    G = k z^(3/2) + a z^p dz/dt at both ends of the step, for contacts with z > 0 at
    both and above ``eps_track`` at one end (as force maxima: ahead of the wave the
    overlaps and closing speeds are far below the tolerances, and the sign of G there is
    round-off): a loaded contact (mode 1) unloads if G goes from > 0 to <= 0, an
    unloaded one (mode 2) reloads if G goes from <= 0 to > 0.  Arguments as
    :func:`scan_step`, with the contact law's ``stiffness``, ``damping`` (N,) and ``law``.
    """
    c = start
    for j in range(z0.size):
        mode = closed[j]
        if mode == 0 or z0[j] <= 0.0 or z1[j] <= 0.0 or max(z0[j], z1[j]) <= eps_track:
            continue
        g0, _ = net_force_and_slope(stiffness[j], damping[j], law, z0[j], s0[j], 0.0)
        g1, _ = net_force_and_slope(stiffness[j], damping[j], law, z1[j], s1[j], 0.0)
        if mode == 1 and g0 > 0.0 and g1 <= 0.0:
            kind = UNLOAD
        elif mode == 2 and g0 <= 0.0 and g1 > 0.0:
            kind = RELOAD
        else:
            continue
        out_contact[c] = j
        out_kind[c] = kind
        out_root[c] = ROOT_FORCE
        c += 1
    return c


class Scan(NamedTuple):
    """Buffers and settings of the per-step contact scan (:func:`scan_step`).

    The fields are in the argument order of the compiled step loop
    (:func:`hertzode.integrate.cvode.stepping.advance`), which takes them unpacked.
    """

    z: np.ndarray  #: (2, N) overlaps at the start and end of the step, m
    s: np.ndarray  #: (2, N) closing speeds at the start and end of the step, m/s
    r: np.ndarray  #: (2, N) the closing speeds' rates there, m/s^2
    closed: np.ndarray  #: (N,) contact modes
    armed: np.ndarray  #: (N,) int8: maxima armed (see :func:`scan_step`)
    velocity0: np.ndarray  #: (N,) initial velocities, m/s
    gravity: float  #: m/s^2
    eps_open: float  #: m
    eps_track: float  #: m
    eps_speed: float  #: m/s
    contact: np.ndarray  #: (3 N,) candidates found: contact index
    kind: np.ndarray  #: (3 N,) candidates found: event kind
    root: np.ndarray  #: (3 N,) candidates found: root function
    stiffness: np.ndarray  #: (N,) the contact law's k, N/m^1.5
    damping: np.ndarray  #: (N,) and its damping prefactors
    law: int  #: and its code (:mod:`hertzode.model.damping`)

    def run(self) -> int:
        """Scan the step held in ``z`` and ``s``; the number of candidates."""
        nc = scan_step(
            self.z[0],
            self.s[0],
            self.r[0],
            self.z[1],
            self.s[1],
            self.r[1],
            self.closed,
            self.armed,
            self.eps_open,
            self.eps_track,
            self.eps_speed,
            self.contact,
            self.kind,
            self.root,
        )
        if self.law & LAW_LIMIT:
            nc = scan_limits(
                self.z[0], self.s[0], self.z[1], self.s[1], self.closed, self.stiffness,
                self.damping, self.law, self.eps_track, self.contact, self.kind, self.root, nc,
            )  # fmt: skip
        return nc


@numba.njit(cache=True)
def hermite_root(a, fa, da, b, fb, db) -> float:
    """Root in (a, b) of the cubic Hermite interpolant of f (values and slopes at a, b).

    Newton on the cubic from the secant point, kept inside [0, 1]; the cubic's root is
    only a first guess, so a few iterations suffice.
    """
    h = b - a
    c0, c1 = fa, h * da
    c2 = 3.0 * (fb - fa) - h * (2.0 * da + db)
    c3 = 2.0 * (fa - fb) + h * (da + db)
    x = fa / (fa - fb)
    for _ in range(8):
        p = c0 + x * (c1 + x * (c2 + x * c3))
        dp = c1 + x * (2.0 * c2 + 3.0 * x * c3)
        if dp == 0.0:
            break
        x_new = min(1.0, max(0.0, x - p / dp))
        if abs(x_new - x) < 1e-15:
            x = x_new
            break
        x = x_new
    return a + x * h


@numba.njit(cache=True)
def newton_update(t, ft, dt, a, fa, b, fb):
    """One safeguarded Newton step of :func:`locate_root_newton`.

    Parameters
    ----------
    t, ft, dt : float
        The point just evaluated (s), f there and its slope.
    a, fa, b, fb : float
        The bracket and f at its ends.

    Returns
    -------
    t_next, a, fa, b, fb : float
        The next point and the shrunk bracket.
    done : bool
        True if ``t`` is the root to a few ulps (then ``t_next == t``).
    """
    if ft == 0.0:
        return t, a, fa, b, fb, True
    if (ft > 0.0) == (fa > 0.0):
        a, fa = t, ft
    else:
        b, fb = t, ft
    tol = 4.0 * np.spacing(max(abs(a), abs(b)))
    step = ft / dt if dt != 0.0 else math.inf
    if abs(step) <= tol or b - a <= tol:
        return t, a, fa, b, fb, True
    t_new = t - step
    if not (a <= t_new <= b):
        t_new = 0.5 * (a + b)
    return t_new, a, fa, b, fb, False


def locate_root_newton(
    f: Callable[[float], tuple[float, float, object]],
    a: float,
    fa: float,
    da: float,
    b: float,
    fb: float,
    db: float,
    max_iter: int = MAX_NEWTON_ITERATIONS,
):
    """Locate a sign change of f in [a, b] by safeguarded Newton from a Hermite guess.

    Parameters
    ----------
    f : callable
        ``f(t) -> (value, slope, payload)``; the payload (e.g. the interpolated state)
        of the last evaluation is returned with the root.
    a, b : float
        Bracket, s.
    fa, fb, da, db : float
        Values and slopes at the ends; ``fa`` and ``fb`` of opposite signs.

    Returns
    -------
    t : float
        The root, to a few ulps.
    payload : object
        ``f``'s payload at ``t``.

    Notes
    -----
    The first guess is the root of the cubic Hermite interpolant on the step (error
    O(h^4)); each Newton step then squares the relative error, so two or three
    evaluations reach machine precision.  Steps that leave the bracket fall back to
    bisection; the bracket shrinks with every evaluation.  The compiled step loop of the
    direct backend runs the same iteration (:func:`hermite_root`, :func:`newton_update`)
    on force maxima, so both backends locate them bit for bit alike.
    """
    t = hermite_root(a, fa, da, b, fb, db)
    payload = None
    for _ in range(max_iter):
        ft, dt, payload = f(t)
        t, a, fa, b, fb, done = newton_update(t, ft, dt, a, fa, b, fb)
        if done:
            return t, payload
    return t, payload


def locate_turn(
    f: Callable[[float], tuple[float, float, object]],
    a: float,
    b: float,
    top: bool,
    armed: bool,
    eps_speed: float,
):
    """The turning point of a closing speed inside the step (a, b), if it makes a force
    maximum (:func:`turn_counts`), by bisection on the sign of its rate.

    Parameters
    ----------
    f : callable
        ``f(t) -> (speed, rate, payload)``: the closing speed (m/s) and its rate
        (m/s^2) on the step's interpolant.
    a, b : float
        The step, s.
    top : bool
        A top of the speed (its rate + at ``a``, - at ``b``), else a bottom.
    armed : bool
        Whether the contact is armed.
    eps_speed : float
        Arming threshold, m/s.

    Returns
    -------
    (t, speed, rate, payload) or None
        A point on the maximum's side of the turn (the speed there > 0 for a top, <= 0
        for a bottom), where the bisection stopped, or None if the turn makes no maximum.
        The bisection stops as soon as a midpoint makes one; otherwise it halves the
        bracket to a few ulps (the same steps as the compiled loops, which call
        :func:`turn_update` and :func:`turn_counts` likewise).
    """
    got = None
    while True:
        m = 0.5 * (a + b)
        if m <= a or m >= b:
            break
        got = (m, *f(m))
        if turn_counts(top, got[1], armed, eps_speed):
            return got
        a, b = turn_update(a, b, got[2], top)
    return None
