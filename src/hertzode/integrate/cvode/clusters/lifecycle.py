"""Clusters made and retired: the event log (and the chain's states at events), the force
maxima a cluster holds until its next step or restart, the pool of CVODE memories, and a
new cluster's memory set up (parameters, tolerances, state, CVodeReInit)."""

from __future__ import annotations

import math

import numba
import numpy as np

from ....model.system import closing_rates, rhs
from ...events import FORCE_MAXIMUM
from .. import handle
from ..first_step import restart_step
from .heap import heap_set
from .layout import (
    CF_CLOSE_L,
    CF_CLOSE_R,
    CF_D0,
    CF_G,
    CF_J0,
    CF_OPEN_T,
    CF_T,
    CF_TP,
    CF_U,
    CF_UP,
    CF_VEL,
    CF_VMAX_B,
    CF_VMIN_A,
    CF_Y10,
    CI_A,
    CI_ALIVE,
    CI_B,
    CI_GEN,
    CI_MEM,
    CI_OPEN_J,
    CI_PAR,
    CI_STEPS,
    F_ATOL_J,
    F_EPS_OPEN,
    F_EPS_SPEED,
    F_EWT_PARAMS,
    F_GRAVITY,
    F_RTOL,
    F_T_OUT,
    I_FLAG,
    I_FREE_SLOT,
    I_NEED,
    I_NES,
    I_NEV,
    I_REINITS,
    I_RHS,
    I_SOLVERS,
    I_WALL_CLOSED,
    INF,
    PAD,
    TENT_LIST,
    capacity,
)
from .state import assemble


@numba.njit(cache=True)
def log_event(ev_t, ev_c, ev_k, ev_f, ints, t, c, kind, f):
    k = ints[I_NEV]
    ev_t[k], ev_c[k], ev_k[k], ev_f[k] = t, c, kind, f
    ints[I_NEV] = k + 1


@numba.njit(cache=True)
def keep_state(pm, ci, cf, owner, t, c, kind, V0, Z0, scratch, vbuf, zbuf, ints, es_y, es_t,
               es_c, es_k):  # fmt: skip
    """The whole chain's state at t, a time every cluster's last step covers, into the
    next row of the buffer of states at events (``es_y``, shape (rows, 2 N + 1)), with
    the event's time, contact and kind (``es_t``, ``es_c``, ``es_k``)."""
    r = ints[I_NES]
    assemble(pm, ci, cf, owner, t, V0, Z0, scratch, vbuf, zbuf, ints, es_y[r])
    es_t[r], es_c[r], es_k[r] = t, c, kind
    ints[I_NES] = r + 1


@numba.njit(cache=True)
def commit_maxima(ci, s, t_limit, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
                   ints):  # fmt: skip
    """Log slot s's force maxima of its last step up to t_limit; drop (and re-arm) the
    rest: a restart at t_limit finds them again.  ``tent_n[s]``: their number, then the
    contacts of the first TENT_LIST of them (with more, the slot's contacts are scanned)."""
    k = tent_n[s, 0]
    if k == 0:
        return
    if k <= TENT_LIST:
        for r in range(k):
            _commit_one(tent_n[s, 1 + r], t_limit, tent_t, tent_f, armed_max, ev_t, ev_c, ev_k,
                        ev_f, ints)  # fmt: skip
    else:
        for c in range(ci[s, CI_A], ci[s, CI_B] + 1):
            if tent_t[c] < INF:
                _commit_one(c, t_limit, tent_t, tent_f, armed_max, ev_t, ev_c, ev_k, ev_f, ints)
    tent_n[s, 0] = 0


@numba.njit(cache=True, inline="always")
def _commit_one(c, t_limit, tent_t, tent_f, armed_max, ev_t, ev_c, ev_k, ev_f, ints):
    if tent_t[c] <= t_limit:
        log_event(ev_t, ev_c, ev_k, ev_f, ints, tent_t[c], c, FORCE_MAXIMUM, tent_f[c])
    else:
        armed_max[c] = 1
    tent_t[c] = INF


@numba.njit(cache=True)
def commit_all(ci, t_limit, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f, ints):
    for s in range(ci.shape[0]):
        if ci[s, CI_ALIVE] != 0:
            commit_maxima(ci, s, t_limit, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k,
                           ev_f, ints)  # fmt: skip


@numba.njit(cache=True)
def retire(pm, ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints):
    """Free slot s (and give its memory back to the pool)."""
    m = ci[s, CI_MEM]
    if m >= 0:
        ints[I_RHS] += handle.rhs_evals(pm[m])
        nc = handle.capacity_of(pm[m])
        pool_next[m] = pool_head[nc]
        pool_head[nc] = m
    if ci[s, CI_B] > ci[s, CI_A]:
        ints[I_SOLVERS] -= 1
    heap_set(key, heap, pos, hn, s, INF)
    ci[s, CI_ALIVE] = 0
    ci[s, CI_GEN] += 1
    free_slots[ints[I_FREE_SLOT]] = s
    ints[I_FREE_SLOT] += 1


@numba.njit(cache=True)
def pool_short(pm, pool_head, pool_next, n, want, freed, ints):
    """True (the capacity asked for in ints) if fewer than ``want`` memories for n grains
    are free, memory ``freed`` (-1: none) counted as free."""
    nc = capacity(n)
    have = 1 if freed >= 0 and handle.capacity_of(pm[freed]) == nc else 0
    h = pool_head[nc]
    while h >= 0 and have < want:
        have += 1
        h = pool_next[h]
    if have < want:
        ints[I_NEED] = nc
        return True
    return False


#: Slack of :func:`speed_bounds`: the internal energy is raised by this fraction of the
#: cluster's whole energy, the centre-of-mass speed widened by this fraction of itself
#: (far above what CVODE's solution drifts from either between two events)
BOUND_SLACK = 1e-9


@numba.njit(cache=True)
def speed_bounds(a, n, v, zint, M, K):
    """Bounds on the velocities of a new cluster's end grains for as long as it lives,
    m/s: (lowest of grain a's, highest of grain a + n - 1's).

    Away from the wall and without gravity a cluster conserves its momentum and its
    energy between its events (every force inside is k max(z, 0)^(3/2), a potential
    (2/5) k max(z, 0)^(5/2)), so each grain's kinetic energy about the centre of mass,
    m_i (v_i - V)^2 / 2, stays below the cluster's internal energy E (kinetic energy
    about the centre of mass plus potential): |v_i - V| <= sqrt(2 E / m_i).
    ``v`` (n,) velocities, ``zint`` (n - 1,) inner overlaps, m, at the cluster's start;
    a single grain moves at its one velocity.
    """
    if n == 1:
        return v[0], v[0]
    mass = 0.0
    momentum = 0.0
    for i in range(n):
        mass += M[a + i]
        momentum += M[a + i] * v[i]
    vc = momentum / mass
    internal = 0.0
    whole = 0.0
    for i in range(n):
        internal += 0.5 * M[a + i] * (v[i] - vc) ** 2
        whole += 0.5 * M[a + i] * v[i] ** 2
    for i in range(1, n):
        z = zint[i - 1]
        if z > 0.0:
            pe = 0.4 * K[a + i] * z * z * math.sqrt(z)
            internal += pe
            whole += pe
    internal += BOUND_SLACK * whole
    slack = BOUND_SLACK * abs(vc)
    w_first = math.sqrt(2.0 * internal / M[a])
    w_last = math.sqrt(2.0 * internal / M[a + n - 1])
    return vc - w_first - slack, vc + w_last + slack


@numba.njit(cache=True)
def make(pm, ci, cf, a, b, t, d_first, d_last, zint, v, wall_z, j0, owner, zprev, sprev, M, K,
          pool_head, pool_next, free_slots, ints, fl):  # fmt: skip
    """A new cluster of grains a..b at t; returns its slot.

    ``zint`` (n - 1,): overlaps of the contacts inside, m; ``v`` (n,): velocities, m/s
    (the new anchor of the velocity state: ``v + g t``, :mod:`~.state`); ``d_first``,
    ``d_last``: displacements of the end grains, m; ``wall_z``, ``j0``: wall overlap and
    wall impulse (a = 0 only).
    """
    ints[I_FREE_SLOT] -= 1
    s = free_slots[ints[I_FREE_SLOT]]
    n = b - a + 1
    ci[s, CI_A], ci[s, CI_B] = a, b
    ci[s, CI_STEPS] = 0
    ci[s, CI_ALIVE] = 1
    ci[s, CI_PAR] = 0
    cf[s, CF_T] = cf[s, CF_TP] = t
    cf[s, CF_OPEN_T] = cf[s, CF_CLOSE_L] = cf[s, CF_CLOSE_R] = INF
    cf[s, CF_D0] = d_first
    cf[s, CF_U] = cf[s, CF_UP] = d_last
    cf[s, CF_J0] = j0
    g = cf[s, CF_G] = fl[F_GRAVITY]
    for i in range(a, b + 1):
        owner[i] = s
    if a == 0 or g != 0.0:  # the wall's cluster, or gravity: no bounds
        cf[s, CF_VMIN_A], cf[s, CF_VMAX_B] = -INF, INF
    else:
        cf[s, CF_VMIN_A], cf[s, CF_VMAX_B] = speed_bounds(a, n, v, zint, M, K)
    if n == 1 and a > 0:
        ci[s, CI_MEM] = -1
        cf[s, CF_VEL] = v[0]
        return s
    if n > 1:
        ints[I_SOLVERS] += 1
    nc = capacity(n)
    m = pool_head[nc]
    pool_head[nc] = pool_next[m]
    ci[s, CI_MEM] = m
    hd = pm[m]
    p = handle.params(hd, 2 + 4 * nc)
    y = handle.state(hd, 2 * nc + 1)
    p[0] = nc
    for i in range(nc):
        real = i < n
        p[1 + i] = M[a + i] if real else 1.0
        p[1 + nc + i] = K[a + i] if real else 0.0
        p[1 + 2 * nc + i] = 1.0 if real else 0.0
        p[1 + 3 * nc + i] = (v[i] + g * t if g != 0.0 else v[i]) if real else 0.0
    if a > 0:
        p[1 + 2 * nc] = 0.0  # the first contact is the boundary: only its "overlap" moves
    p[1 + 4 * nc] = g
    y[:] = 0.0
    y[1] = wall_z if a == 0 else 0.0
    for i in range(1, n):
        y[1 + 2 * i] = zint[i - 1]
    cf[s, CF_Y10] = y[1]
    # above PAD grains n..nc-1 are out of the norm, the others' tolerances scaled
    # (module docstring)
    scale = math.sqrt((2 * n + 1) / (2 * nc + 1)) if nc > PAD else 1.0
    # the absolute tolerances CVODE reads (the error weight words, or its atol vector)
    full = handle.params(hd, 4 + 4 * nc + 2 * nc + 1)
    atol = full[4 + 4 * nc :] if fl[F_EWT_PARAMS] != 0.0 else handle.atol_data(hd, 2 * nc + 1)
    if nc > PAD:
        if fl[F_EWT_PARAMS] != 0.0:
            full[2 + 4 * nc] = fl[F_RTOL] * scale
            full[3 + 4 * nc] = 0.0  # no atol is 0
        for r in range(2 * nc + 1):
            if r > 2 * n:
                atol[r] = 1e300
            elif r == 0:
                atol[r] = fl[F_ATOL_J] * scale
            elif r % 2 == 1:
                atol[r] = fl[F_EPS_OPEN] * scale
            else:
                atol[r] = fl[F_EPS_SPEED] * scale
        if fl[F_EWT_PARAMS] == 0.0:
            flag = handle.set_tolerances(hd, fl[F_RTOL] * scale)
            if flag < 0:
                ints[I_FLAG] = flag
    flag = handle.reinit(hd, t)
    if flag < 0:
        ints[I_FLAG] = flag
    ints[I_REINITS] += 1
    eps_open = fl[F_EPS_OPEN]
    mass, stiff = p[1 : 1 + n], p[1 + nc : 1 + nc + n]
    closed, anchor = p[1 + 2 * nc : 1 + 2 * nc + n], p[1 + 3 * nc : 1 + 3 * nc + n]
    # CVODE's first step, kept above the resolution of t (first_step; the rows of the
    # grains n..nc-1 are out of the norm)
    ydot = np.empty(2 * n + 1)
    rhs(t, y[: 2 * n + 1], ydot, mass, stiff, closed, anchor, g, mass, 0)
    h0 = restart_step(t, fl[F_T_OUT], y[: 2 * n + 1], ydot, fl[F_RTOL] * scale,
                      atol[: 2 * n + 1])  # fmt: skip
    flag = handle.set_init_step(hd, h0)
    if flag < 0:
        ints[I_FLAG] = flag
    # the closing speeds' rates at t (row 2 of sprev: the start's, parity 0)
    closing_rates(t, y, mass, stiff, closed, anchor, g, mass, 0, sprev[2, a : a + n])
    for i in range(n):
        if i == 0 and a > 0:
            continue
        z = y[1 + 2 * i]
        zprev[0, a + i] = z
        sprev[0, a + i] = -v[0] if i == 0 else v[i - 1] - v[i]
        # a contact that has opened by t (another event of the same step came first):
        # open it now, at t
        if cf[s, CF_OPEN_T] == INF:
            if i == 0:
                wall_closed = ints[I_WALL_CLOSED] != 0
                if (wall_closed and z <= -eps_open) or (not wall_closed and z > 0.0):
                    cf[s, CF_OPEN_T] = t
                    ci[s, CI_OPEN_J] = 0
            elif z <= -eps_open:
                cf[s, CF_OPEN_T] = t
                ci[s, CI_OPEN_J] = a + i
    return s


@numba.njit(cache=True)
def rhs_evals_alive(pm, ci):
    total = 0
    for s in range(ci.shape[0]):
        m = ci[s, CI_MEM]
        if ci[s, CI_ALIVE] != 0 and m >= 0:
            total += handle.rhs_evals(pm[m])
    return total
