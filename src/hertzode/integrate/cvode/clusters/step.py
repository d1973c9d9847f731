"""One CVODE step of a cluster, then its openings (the earliest becomes pending) and its
force maxima, located on the cluster's interpolant as the direct backend locates them."""

from __future__ import annotations

import math

import numba
import numpy as np

from ...events import arm, maximum_candidate, maximum_root, rearm
from .. import handle
from ..speed_roots import locate_speed_root
from ..sundials import as_voidptr
from .layout import (
    CF_H,
    CF_OPEN_T,
    CF_T,
    CF_TP,
    CF_U,
    CF_UP,
    CI_A,
    CI_B,
    CI_MEM,
    CI_OPEN_J,
    CI_PAR,
    CI_Q,
    CI_STEPS,
    F_EPS_OPEN,
    F_EPS_SPEED,
    F_EPS_TRACK,
    F_T_OUT,
    I_FAILED_SLOT,
    I_FLAG,
    I_INTERP,
    I_REANCHORS,
    I_STEPS,
    I_WALL_CLOSED,
    INF,
    TENT_LIST,
)
from .state import last_disp, slot_params


@numba.njit(cache=True)
def _step_ends(y, zn1, h, v0, g, zq, sq, rq, n):
    """Overlaps, closing speeds and their rates of a cluster's contacts 0..n-1 at the end
    of a step (contact 0 only matters for the wall's cluster); the rates from the
    interpolant's slope there, zn[1] / h (:func:`hertzode.integrate.cvode.stepping.end_rates`)."""
    inv = 1.0 / h
    u_prev = zn1[2] * inv
    rq[0] = g - u_prev
    for i in range(1, n):
        zq[i] = y[1 + 2 * i]
        sq[i] = (v0[i - 1] - v0[i]) + (y[2 * i] - y[2 + 2 * i])
        u = zn1[2 + 2 * i] * inv
        rq[i] = u_prev - u
        u_prev = u


@numba.njit(cache=True)
def _scan_hits(zp, sp, rp, zq, sq, rq, armed, hitf, eps_open, eps_track, eps_speed):
    """Branch-free (vectorised) candidate flags of one step's inner contacts, and their
    arming (as :func:`hertzode.integrate.events.scan_step`, every contact closed); their number."""
    hits = 0
    for j in range(zq.size):
        a, b, c0, c1 = zp[j], zq[j], sp[j], sq[j]
        armed[j] = arm(armed[j], c1, eps_speed)
        peak = maximum_candidate(armed[j], c0, c1, rp[j], rq[j]) & (max(a, b) > eps_track)
        opening = (b <= -eps_open) & (a > -eps_open)
        h = peak | opening
        hitf[j] = h
        hits += h
    return hits


@numba.njit(cache=True)
def _locate_overlap(hd, t0, t1, h, q, row, shift, sign, scratch):
    """Where row ``row`` + shift crosses zero in the step (t0, t1], bisection: downward
    for ``sign`` = 1 (an opening), upward for -1 (the wall closing)."""
    a, b = t0, t1
    for _ in range(200):
        mid = 0.5 * (a + b)
        if mid <= a or mid >= b:
            break
        handle.interp(hd, mid, t1, h, q, row, row + 1, scratch)
        if sign * (scratch[row] + shift) > 0.0:
            a = mid
        else:
            b = mid
    return b


@numba.njit(cache=True)
def reanchor(pm, ci, s, drift, ints):
    """Under gravity, after a step of slot s: once a velocity state has drifted more than
    ``drift`` (m/s) from its anchor (the state grows as g t on a grain the wall holds,
    and CVODE's relative tolerance would weigh that), move the anchors onto the
    velocities, as the direct backend does (:class:`~hertzode.integrate.driver.SteppedRun`):
    the velocity states and their rows of the head of CVODE's Nordsieck array shift by
    the same constants, the rest of the history stays valid
    (:meth:`~hertzode.integrate.cvode.solver.DirectCVODE.shift_state`)."""
    hd = pm[ci[s, CI_MEM]]
    n = ci[s, CI_B] - ci[s, CI_A] + 1
    y = handle.state(hd, 2 * n + 1)
    far = False
    for i in range(n):
        if abs(y[2 + 2 * i]) > drift:
            far = True
    if not far:
        return
    p, nc = slot_params(pm, ci, s)
    zn0 = handle.nordsieck(hd, 0, 2 * n + 1)
    for i in range(n):
        d = y[2 + 2 * i]
        p[1 + 3 * nc + i] += d
        zn0[2 + 2 * i] -= d
        y[2 + 2 * i] -= d
    ints[I_REANCHORS] += 1


@numba.njit(cache=True)
def step_slot(pm, ci, cf, s, armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, Z0, scratch,
          tbuf, hq, ints, fl):  # fmt: skip
    """One CVODE step of slot s, then its openings (the earliest becomes pending) and its
    force maxima (held until the slot's next step or restart: see commit_maxima)."""
    hd = pm[ci[s, CI_MEM]]
    a, b = ci[s, CI_A], ci[s, CI_B]
    n = b - a + 1
    t_old = cf[s, CF_T]
    u_old = cf[s, CF_U]
    flag, q = handle.step(hd, fl[F_T_OUT], tbuf, hq)
    if flag < 0:
        ints[I_FLAG] = flag
        ints[I_FAILED_SLOT] = s
        return
    t = tbuf[0]
    h = hq[0]
    cf[s, CF_TP], cf[s, CF_T], cf[s, CF_H] = t_old, t, h
    ci[s, CI_Q] = q
    ci[s, CI_STEPS] += 1
    ints[I_STEPS] += 1
    cf[s, CF_UP] = u_old
    cf[s, CF_U] = last_disp(pm, ci, cf, s, t, Z0, scratch, ints)
    y = handle.state(hd, 2 * n + 1)
    p, nc = slot_params(pm, ci, s)
    mass = p[1 : 1 + n]
    stiff = p[1 + nc : 1 + nc + n]
    closed = p[1 + 2 * nc : 1 + 2 * nc + n]
    v0 = p[1 + 3 * nc : 1 + 3 * nc + n]
    eps_open, eps_track, eps_speed = fl[F_EPS_OPEN], fl[F_EPS_TRACK], fl[F_EPS_SPEED]
    par = ci[s, CI_PAR]
    # the end of the previous step: overlaps, speeds and (rows 2, 3 of sprev) their rates
    zp, sp, rp = zprev[par], sprev[par], sprev[2 + par]
    zq, sq, rq = zprev[1 - par], sprev[1 - par], sprev[3 - par]  # this step's end
    ci[s, CI_PAR] = 1 - par
    g = p[1 + 4 * nc]
    _step_ends(y, handle.nordsieck(hd, 1, 2 * n + 1), h, v0, g, zq[a : a + n], sq[a : a + n],
               rq[a : a + n], n)  # fmt: skip
    hits = _scan_hits(
        zp[a + 1 : a + n], sp[a + 1 : a + n], rp[a + 1 : a + n], zq[a + 1 : a + n],
        sq[a + 1 : a + n], rq[a + 1 : a + n], armed_max[a + 1 : a + n], hitf[a + 1 : a + n],
        eps_open, eps_track, eps_speed,
    )  # fmt: skip
    wall_closed = ints[I_WALL_CLOSED] != 0
    if a == 0:  # the wall contact, checked in every step
        zq[0] = y[1]
        sq[0] = -((v0[0] - g * t) + y[2]) if g != 0.0 else -(v0[0] + y[2])
    elif hits == 0:
        return
    top = n if hits > 0 else 1  # (only the wall contact: a == 0)
    # openings first: maxima after the earliest are found again after its restart
    first_open = INF
    open_j = -1
    for i in range(0 if a == 0 else 1, top):
        c = a + i
        if i > 0 and hitf[c] == 0:
            continue
        za, zb = zp[c], zq[c]
        if i == 0 and not wall_closed:
            if za < 0.0 and zb >= 0.0:  # the wall closes: z crosses zero upward
                tr = _locate_overlap(hd, t_old, t, h, q, 1, 0.0, -1.0, scratch)
                if tr < first_open:
                    first_open, open_j = tr, c
            continue
        if zb <= -eps_open and za > -eps_open:
            tr = _locate_overlap(hd, t_old, t, h, q, 1 + 2 * i,
                                 0.0 if za > 0.0 else eps_open, 1.0, scratch)  # fmt: skip
            if tr < first_open:
                first_open, open_j = tr, c
    if open_j >= 0:
        cf[s, CF_OPEN_T] = first_open
        ci[s, CI_OPEN_J] = open_j
    zn = hd[handle.H_ZN :]
    no_ptr = as_voidptr(np.uint64(0))  # (the interpolant from zn: no CVodeGetDky)
    for i in range(0 if a == 0 else 1, top):
        c = a + i
        if i > 0 and hitf[c] == 0:
            continue
        if i == 0 and not wall_closed:
            continue
        if max(zp[c], zq[c]) <= eps_track:
            continue
        root = maximum_root(armed_max[c], sp[c], sq[c], rp[c], rq[c])
        if root < 0:
            continue
        # as the direct backend, the step's start from the interpolant
        _, tr = locate_speed_root(
            zn, no_ptr, no_ptr, scratch, h, q, root, i, t_old, y[:0], t, y, mass, stiff,
            closed, v0, g, mass, 0, armed_max[c] != 0, eps_speed, ints[I_INTERP : I_INTERP + 1],
        )  # fmt: skip
        if tr <= first_open:  # (NaN: a turn that makes no maximum)
            zr = scratch[1 + 2 * i]
            tent_t[c] = tr
            tent_f[c] = stiff[i] * zr * math.sqrt(zr) if zr > 0.0 else 0.0
            k = tent_n[s, 0]
            if k < TENT_LIST:
                tent_n[s, 1 + k] = c
            tent_n[s, 0] = k + 1
            armed_max[c] = rearm(root, sq[c], eps_speed)
    if a == 0 and sq[0] > eps_speed:
        armed_max[0] = 1  # (changes no candidate of this step: a maximum needs sq <= 0)
