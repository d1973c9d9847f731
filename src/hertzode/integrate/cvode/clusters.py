"""One CVODE per cluster of grains in contact: the ``"clusters"`` backend.

A *cluster* is a run of grains joined by closed contacts (the grain next to the wall
with the wall contact too, open or closed).  Each cluster has its own CVODE (the direct
backend's: the same compiled right-hand side, tolerances, Adams with fixed-point
iteration and fast paths, :mod:`hertzode.integrate.cvode.direct`); a single grain away from the
wall moves in closed form.  Only the grains of a cluster pay for its steps: in a long
chain that breaks into debris, most contact events change a cluster of a few grains,
and a single CVODE for the whole chain would shorten the steps of every grain at each.

Events, with the direct backend's definitions (:mod:`hertzode.integrate.events`):

* a contact inside a cluster *opens* when its overlap falls to ``-eps_open``; the time
  is located on the cluster's interpolant where the overlap crosses zero (or
  ``-eps_open`` if it was already below zero at the step's start), and the cluster is
  split there into two (each restarted: ``CVodeReInit``);
* the contact between two clusters *closes* where its overlap crosses zero upward:
  candidates need an overlap above :data:`EPS_CLOSE` at the end of the interval both
  clusters have covered (their gap is a difference of displacements, good to about
  rtol times the displacements, not a state variable), then the crossing of zero is
  located on both interpolants and the two are joined into one;
* the wall contact opens and closes inside the wall's cluster with the same
  thresholds, restarting it;
* a force maximum of a contact inside a cluster is located as the direct backend
  locates it, without a restart.

Inside a cluster every force is k max(z, 0)^(3/2), so a contact that has opened by less
than ``eps_open`` carries no force, exactly as the direct backend's open mode.

Scheduling: the cluster whose next step starts earliest takes it (an indexed heap of
start times and pending events), so every cluster's last step covers the time every
other has reached: no closing between two is found after one of them has moved beyond
it, and events are taken in time order.  Samples are assembled when every cluster has
reached the sample time.  The whole loop runs in compiled code (:func:`_run`) over a
pool of CVODE memories; it returns to Python for a memory of a size the pool lacks
(created once, then reused through ``CVodeReInit``), for each sample, about every
quarter second (progress, Ctrl-C), and when the collision may be over.

Memories above :data:`PAD` grains hold a multiple of it: the grains beyond the
cluster's own carry no force and do not move, with a tolerance so large that their
weight in CVODE's norm is about 1e-300, and the others' tolerances are scaled by
``sqrt((2 n + 1) / (2 n_mem + 1))``, so that CVODE's norm (a root mean square over the
memory's length) is the norm of the cluster's own components.

Not offered here (the caller refuses them): gravity, states at events, BDF, Newton.
"""

from __future__ import annotations

import ctypes
import math

import numba
import numpy as np
from numba import types

from ...model.system import contact_rates, initial_closed
from ..events import MAX_NEWTON_ITERATIONS, hermite_root, newton_update
from . import direct
from .direct import CV_ONE_STEP, as_voidptr, last_step

__all__ = ["EPS_CLOSE", "PAD", "ClusterEngine"]

INF = math.inf
#: A closing between two clusters is a candidate once their overlap exceeds this (m):
#: above the error of a gap computed from displacements of millimetres.
EPS_CLOSE = 1e-15
#: Memories above this many grains hold a multiple of it (see the module docstring).
PAD = 32
#: The end test runs after every event once at most this many clusters of two grains
#: or more are left (it assembles the whole state: O(N))
MAYBE_OVER_SOLVERS = 4
#: Force maxima of a cluster's last step kept by contact, up to this many (then scanned)
TENT_LIST = 8

_CVode = types.ExternalFunction(
    "CVode", types.intc(types.voidptr, types.double, types.voidptr, types.voidptr, types.intc)
)
_CVodeReInit = types.ExternalFunction(
    "CVodeReInit", types.intc(types.voidptr, types.double, types.voidptr)
)
_CVodeSVtolerances = types.ExternalFunction(
    "CVodeSVtolerances", types.intc(types.voidptr, types.double, types.voidptr)
)
_CVodeGetNumRhsEvals = types.ExternalFunction(
    "CVodeGetNumRhsEvals", types.intc(types.voidptr, types.voidptr)
)

# what _run returns
DONE, NEED_MEMORY, FLUSH_EVENTS, FAILED, SAMPLE, PAUSE, MAYBE_OVER = range(7)
# integer scalars (the ``ints`` array)
(I_NEED, I_NEV, I_FLAG, I_FREE_SLOT, I_STEPS, I_REINITS, I_RHS, I_INTERP, I_SOLVERS,
 I_LAST_STATUS, I_WALL_CLOSED, I_FAILED_SLOT, NI) = range(13)  # fmt: skip
# float scalars (the ``fl`` array)
(F_T_END, F_T_OUT, F_EPS_OPEN, F_EPS_TRACK, F_EPS_SPEED, F_RTOL, F_ATOL_J,
 F_EWT_PARAMS, F_T_SAMPLE, F_T_NOW, NF) = range(11)  # fmt: skip
# per slot, float columns of ``cf``
(CF_T, CF_TP, CF_D0, CF_Y10, CF_U, CF_UP, CF_VEL, CF_H, CF_OPEN_T, CF_CLOSE_L, CF_CLOSE_R,
 CF_J0, NCF) = range(13)  # fmt: skip
# per slot, integer columns of ``ci``
(CI_A, CI_B, CI_MEM, CI_STEPS, CI_GEN, CI_Q, CI_OPEN_J, CI_PARTNER_L, CI_PARTNER_R,
 CI_PGEN_L, CI_PGEN_R, CI_ALIVE, CI_PAR, NCI) = range(14)  # fmt: skip
# per pool memory, columns of ``pm`` (uint64)
PM_MEM, PM_Y, PM_YDATA, PM_PAR, PM_ATOL, PM_ATOLDATA, PM_CAP, PM_ZN = range(8)
#: columns PM_ZN..PM_ZN+12 hold the data addresses of the memory's Nordsieck vectors
NPM = PM_ZN + 13
# event kinds (hertzode.integrate.events)
_CLOSE, _OPEN, _MAX = 1, 2, 3


@numba.njit(cache=True)
def _interp(pm, m, t, tn, h, q, lo, hi, out):
    """Rows lo..hi-1 of memory m's interpolant at t into out: the operations of
    :func:`hertzode.integrate.cvode.direct._interp_rows` (bit-identical to CVodeGetDky, checked by
    :func:`~hertzode.integrate.cvode.direct.local_interp_ok`), reading the Nordsieck vectors'
    data through the pool's table instead of CVODE's memory block."""
    s = (t - tn) / h
    for j in range(q, -1, -1):
        cj = 1.0
        for _ in range(j):
            cj *= s
        x = numba.carray(as_voidptr(pm[m, PM_ZN + j]), hi, dtype=np.float64)
        if j == q:
            for i in range(lo, hi):
                out[i] = cj * x[i]
        else:
            for i in range(lo, hi):
                out[i] += cj * x[i]


@numba.njit(cache=True)
def _capacity(n):
    """Grains of the memory a cluster of ``n`` grains runs in."""
    return n if n <= PAD else PAD * ((n + PAD - 1) // PAD)


# ------------------------------------------------------------------ indexed heap
@numba.njit(cache=True)
def _less(key, heap, i, j):
    a, b = heap[i], heap[j]
    return key[a] < key[b] or (key[a] == key[b] and a < b)


@numba.njit(cache=True)
def _swap(heap, pos, i, j):
    a, b = heap[i], heap[j]
    heap[i], heap[j] = b, a
    pos[b], pos[a] = i, j


@numba.njit(cache=True)
def _sift_up(key, heap, pos, i):
    while i > 0:
        p = (i - 1) // 2
        if _less(key, heap, i, p):
            _swap(heap, pos, i, p)
            i = p
        else:
            break


@numba.njit(cache=True)
def _sift_down(key, heap, pos, i, size):
    while True:
        lft = 2 * i + 1
        if lft >= size:
            break
        m = lft
        if lft + 1 < size and _less(key, heap, lft + 1, lft):
            m = lft + 1
        if _less(key, heap, m, i):
            _swap(heap, pos, i, m)
            i = m
        else:
            break


@numba.njit(cache=True)
def _heap_set(key, heap, pos, hn, s, k):
    """Give slot s the key k (insert if absent, remove if k is inf)."""
    if pos[s] < 0:
        if k == INF:
            return
        i = hn[0]
        heap[i] = s
        pos[s] = i
        hn[0] += 1
        key[s] = k
        _sift_up(key, heap, pos, i)
        return
    i = pos[s]
    if k == INF:
        last = hn[0] - 1
        if i != last:
            _swap(heap, pos, i, last)
        hn[0] -= 1
        pos[s] = -1
        key[s] = INF
        if i < hn[0]:
            moved = heap[i]
            _sift_up(key, heap, pos, i)
            _sift_down(key, heap, pos, pos[moved], hn[0])
        return
    old = key[s]
    key[s] = k
    if k < old:
        _sift_up(key, heap, pos, i)
    else:
        _sift_down(key, heap, pos, i, hn[0])


# ------------------------------------------------------------------ cluster state
@numba.njit(cache=True)
def _key(cf, ci, s, t_end):
    """When slot s next needs the scheduler: its next step's start or a pending event."""
    k = INF
    if ci[s, CI_MEM] >= 0 and cf[s, CF_T] < t_end:
        k = cf[s, CF_T]
    return min(k, min(cf[s, CF_OPEN_T], min(cf[s, CF_CLOSE_L], cf[s, CF_CLOSE_R])))


@numba.njit(cache=True)
def _set_key(cf, ci, key, heap, pos, hn, s, t_end):
    _heap_set(key, heap, pos, hn, s, _key(cf, ci, s, t_end))


@numba.njit(cache=True)
def _params(pm, ci, s):
    """The parameter block of slot s's memory, and the memory's grains nc."""
    m = ci[s, CI_MEM]
    nc = int(pm[m, PM_CAP])
    return numba.carray(as_voidptr(pm[m, PM_PAR]), 2 + 4 * nc, dtype=np.float64), nc


@numba.njit(cache=True)
def _rows(pm, ci, cf, s, t, lo, hi, out, ints):
    """Rows lo..hi-1 of solver slot s's state at t (inside its last step) into out."""
    m = ci[s, CI_MEM]
    ints[I_INTERP] += 1
    if ci[s, CI_STEPS] == 0:
        y = numba.carray(as_voidptr(pm[m, PM_YDATA]), hi, dtype=np.float64)
        for i in range(lo, hi):
            out[i] = y[i]
        return
    _interp(pm, m, t, cf[s, CF_T], cf[s, CF_H], ci[s, CI_Q], lo, hi, out)


@numba.njit(cache=True)
def _first_disp(pm, ci, cf, s, t, Z0, scratch, ints):
    """Displacement (m, away from the wall, from t = 0) of slot s's first grain at t."""
    if ci[s, CI_MEM] < 0:
        return cf[s, CF_D0] + cf[s, CF_VEL] * (t - cf[s, CF_T])
    _rows(pm, ci, cf, s, t, 1, 2, scratch, ints)
    if ci[s, CI_A] == 0:
        return -(scratch[1] - Z0[0])
    return cf[s, CF_D0] - (scratch[1] - cf[s, CF_Y10])


@numba.njit(cache=True)
def _last_disp(pm, ci, cf, s, t, Z0, scratch, ints):
    """Displacement of slot s's last grain at t: its value at the start of the last
    step plus the integral of the grain's velocity over CVODE's interpolant, O(q)."""
    a, b = ci[s, CI_A], ci[s, CI_B]
    if ci[s, CI_MEM] < 0 or a == b:
        return _first_disp(pm, ci, cf, s, t, Z0, scratch, ints)
    p, nc = _params(pm, ci, s)
    v0 = p[1 + 3 * nc + b - a]
    if ci[s, CI_STEPS] == 0:
        return cf[s, CF_U] + v0 * (t - cf[s, CF_T])
    row = 2 * (b - a + 1)
    m = ci[s, CI_MEM]
    q = ci[s, CI_Q]
    h = cf[s, CF_H]
    sv = (t - cf[s, CF_T]) / h
    # h * sum_j zn_j [s^(j+1) - (-1)^(j+1)] / (j + 1): the integral from s = -1
    acc = 0.0
    power = sv
    minus_one = -1.0
    for j in range(q + 1):
        x = numba.carray(as_voidptr(pm[m, PM_ZN + j]), row + 1, dtype=np.float64)
        acc += x[row] * (power - minus_one) / (j + 1)
        power *= sv
        minus_one = -minus_one
    ints[I_INTERP] += 1
    return cf[s, CF_UP] + h * acc + v0 * (t - cf[s, CF_TP])


@numba.njit(cache=True)
def _overlap(pm, ci, cf, c, t, L, R, Z0, scratch, ints):
    """Overlap (m) at t of contact c between slot L's last grain and slot R's first."""
    dl = _last_disp(pm, ci, cf, L, t, Z0, scratch, ints)
    dr = _first_disp(pm, ci, cf, R, t, Z0, scratch, ints)
    return Z0[c] - (dr - dl)


@numba.njit(cache=True)
def _hold_closing(cf, ci, key, heap, pos, hn, L, R, tc, t_end):
    """Slot L (if it has a solver, else R) holds the closing of L and R at tc."""
    if ci[L, CI_MEM] >= 0:
        cf[L, CF_CLOSE_R] = tc
        ci[L, CI_PARTNER_R] = R
        ci[L, CI_PGEN_R] = ci[R, CI_GEN]
        _set_key(cf, ci, key, heap, pos, hn, L, t_end)
    else:
        cf[R, CF_CLOSE_L] = tc
        ci[R, CI_PARTNER_L] = L
        ci[R, CI_PGEN_L] = ci[L, CI_GEN]
        _set_key(cf, ci, key, heap, pos, hn, R, t_end)


@numba.njit(cache=True)
def _check_boundary(pm, ci, cf, key, heap, pos, hn, c, owner, checked, Z0, scratch, fl, ints):
    """Look for the closing of contact c (between two clusters) after ``checked[c]``,
    as far as both clusters have gone."""
    t_end = fl[F_T_END]
    L, R = owner[c - 1], owner[c]
    lo = checked[c]
    free_l, free_r = ci[L, CI_MEM] < 0, ci[R, CI_MEM] < 0
    if free_l and free_r:  # two free grains: z is linear in t
        z = _overlap(pm, ci, cf, c, lo, L, R, Z0, scratch, ints)
        rate = cf[L, CF_VEL] - cf[R, CF_VEL]
        if rate > 0.0:
            tc = lo + max(0.0, -z) / rate
            if tc <= t_end:
                _hold_closing(cf, ci, key, heap, pos, hn, L, R, tc, t_end)
        return
    hi = min(INF if free_l else cf[L, CF_T], min(INF if free_r else cf[R, CF_T], t_end))
    if hi <= lo:
        return
    if _overlap(pm, ci, cf, c, hi, L, R, Z0, scratch, ints) < EPS_CLOSE:
        checked[c] = hi
        return
    a, b = lo, hi
    if _overlap(pm, ci, cf, c, lo, L, R, Z0, scratch, ints) >= 0.0:
        b = lo
    else:  # where the overlap crosses zero: z(a) < 0 <= z(b)
        for _ in range(200):
            m = 0.5 * (a + b)
            if m <= a or m >= b:
                break
            if _overlap(pm, ci, cf, c, m, L, R, Z0, scratch, ints) < 0.0:
                a = m
            else:
                b = m
    _hold_closing(cf, ci, key, heap, pos, hn, L, R, b, t_end)


@numba.njit(cache=True)
def _check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints):
    if ci[s, CI_A] > 0:
        _check_boundary(pm, ci, cf, key, heap, pos, hn, ci[s, CI_A], owner, checked, Z0,
                        scratch, fl, ints)  # fmt: skip
    if ci[s, CI_B] + 1 < owner.size:
        _check_boundary(pm, ci, cf, key, heap, pos, hn, ci[s, CI_B] + 1, owner, checked, Z0,
                        scratch, fl, ints)  # fmt: skip


@numba.njit(cache=True)
def _after_create(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints):
    """Boundaries of a new slot that no step of its own will check: those with free grains."""
    if ci[s, CI_MEM] < 0:
        _check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints)
        return
    a, b = ci[s, CI_A], ci[s, CI_B]
    if a > 0 and ci[owner[a - 1], CI_MEM] < 0:
        _check_boundary(pm, ci, cf, key, heap, pos, hn, a, owner, checked, Z0, scratch, fl, ints)
    if b + 1 < owner.size and ci[owner[b + 1], CI_MEM] < 0:
        _check_boundary(pm, ci, cf, key, heap, pos, hn, b + 1, owner, checked, Z0, scratch, fl,
                        ints)  # fmt: skip


@numba.njit(cache=True)
def _log(ev_t, ev_c, ev_k, ev_f, ints, t, c, kind, f):
    k = ints[I_NEV]
    ev_t[k], ev_c[k], ev_k[k], ev_f[k] = t, c, kind, f
    ints[I_NEV] = k + 1


@numba.njit(cache=True)
def _commit_maxima(ci, s, t_limit, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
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
        _log(ev_t, ev_c, ev_k, ev_f, ints, tent_t[c], c, _MAX, tent_f[c])
    else:
        armed_max[c] = 1
    tent_t[c] = INF


@numba.njit(cache=True)
def _retire(pm, ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints):
    """Free slot s (and give its memory back to the pool)."""
    m = ci[s, CI_MEM]
    if m >= 0:
        nev = np.zeros(1, dtype=np.int64)
        _CVodeGetNumRhsEvals(as_voidptr(pm[m, PM_MEM]), as_voidptr(np.uint64(nev.ctypes.data)))
        ints[I_RHS] += nev[0]
        nc = int(pm[m, PM_CAP])
        pool_next[m] = pool_head[nc]
        pool_head[nc] = m
    if ci[s, CI_B] > ci[s, CI_A]:
        ints[I_SOLVERS] -= 1
    _heap_set(key, heap, pos, hn, s, INF)
    ci[s, CI_ALIVE] = 0
    ci[s, CI_GEN] += 1
    free_slots[ints[I_FREE_SLOT]] = s
    ints[I_FREE_SLOT] += 1


@numba.njit(cache=True)
def _pool_short(pm, pool_head, pool_next, n, want, freed, ints):
    """True (the capacity asked for in ints) if fewer than ``want`` memories for n grains
    are free, memory ``freed`` (-1: none) counted as free."""
    nc = _capacity(n)
    have = 1 if freed >= 0 and int(pm[freed, PM_CAP]) == nc else 0
    h = pool_head[nc]
    while h >= 0 and have < want:
        have += 1
        h = pool_next[h]
    if have < want:
        ints[I_NEED] = nc
        return True
    return False


@numba.njit(cache=True)
def _make(pm, ci, cf, a, b, t, d_first, d_last, zint, v, wall_z, j0, owner, zprev, sprev, M, K,
          pool_head, pool_next, free_slots, ints, fl):  # fmt: skip
    """A new cluster of grains a..b at t; returns its slot.

    ``zint`` (n - 1,): overlaps of the contacts inside, m; ``v`` (n,): velocities, m/s
    (the new anchor of the velocity state); ``d_first``, ``d_last``: displacements of the
    end grains, m; ``wall_z``, ``j0``: wall overlap and wall impulse (a = 0 only).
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
    for i in range(a, b + 1):
        owner[i] = s
    if n == 1 and a > 0:
        ci[s, CI_MEM] = -1
        cf[s, CF_VEL] = v[0]
        return s
    if n > 1:
        ints[I_SOLVERS] += 1
    nc = _capacity(n)
    m = pool_head[nc]
    pool_head[nc] = pool_next[m]
    ci[s, CI_MEM] = m
    p = numba.carray(as_voidptr(pm[m, PM_PAR]), 2 + 4 * nc, dtype=np.float64)
    y = numba.carray(as_voidptr(pm[m, PM_YDATA]), 2 * nc + 1, dtype=np.float64)
    p[0] = nc
    for i in range(nc):
        real = i < n
        p[1 + i] = M[a + i] if real else 1.0
        p[1 + nc + i] = K[a + i] if real else 0.0
        p[1 + 2 * nc + i] = 1.0 if real else 0.0
        p[1 + 3 * nc + i] = v[i] if real else 0.0
    if a > 0:
        p[1 + 2 * nc] = 0.0  # the first contact is the boundary: only its "overlap" moves
    p[1 + 4 * nc] = 0.0
    y[:] = 0.0
    y[1] = wall_z if a == 0 else 0.0
    for i in range(1, n):
        y[1 + 2 * i] = zint[i - 1]
    cf[s, CF_Y10] = y[1]
    if nc > PAD:
        # grains n..nc-1 out of the norm, the others' tolerances scaled (module docstring)
        scale = math.sqrt((2 * n + 1) / (2 * nc + 1))
        if fl[F_EWT_PARAMS] != 0.0:
            full = numba.carray(as_voidptr(pm[m, PM_PAR]), 4 + 4 * nc + 2 * nc + 1,
                                dtype=np.float64)  # fmt: skip
            full[2 + 4 * nc] = fl[F_RTOL] * scale
            full[3 + 4 * nc] = 0.0  # no atol is 0
            atol = full[4 + 4 * nc :]
        else:
            atol = numba.carray(as_voidptr(pm[m, PM_ATOLDATA]), 2 * nc + 1, dtype=np.float64)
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
            flag = _CVodeSVtolerances(
                as_voidptr(pm[m, PM_MEM]), fl[F_RTOL] * scale, as_voidptr(pm[m, PM_ATOL])
            )
            if flag < 0:
                ints[I_FLAG] = flag
    flag = _CVodeReInit(as_voidptr(pm[m, PM_MEM]), t, as_voidptr(pm[m, PM_Y]))
    if flag < 0:
        ints[I_FLAG] = flag
    ints[I_REINITS] += 1
    eps_open = fl[F_EPS_OPEN]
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
def _state(pm, ci, cf, s, t, out, v, z, ints):
    """Velocities (v[0:n], m/s) and inner overlaps (z[0:n-1], m) of slot s at t; returns
    (wall overlap, wall impulse) (zeros away from the wall)."""
    n = ci[s, CI_B] - ci[s, CI_A] + 1
    if ci[s, CI_MEM] < 0:
        v[0] = cf[s, CF_VEL]
        return 0.0, 0.0
    _rows(pm, ci, cf, s, t, 0, 2 * n + 1, out, ints)
    p, nc = _params(pm, ci, s)
    for i in range(n):
        v[i] = p[1 + 3 * nc + i] + out[2 + 2 * i]
        if i > 0:
            z[i - 1] = out[1 + 2 * i]
    if ci[s, CI_A] == 0:
        return out[1], cf[s, CF_J0] + out[0]
    return 0.0, 0.0


@numba.njit(cache=True)
def _assemble(pm, ci, cf, owner, t, V0, Z0, scratch, vbuf, zbuf, ints, y):
    """The whole chain's state at t (hertzode's layout, velocities from V0) into y."""
    N = owner.size
    i = 0
    y[0] = 0.0
    while i < N:
        s = owner[i]
        n = ci[s, CI_B] - ci[s, CI_A] + 1
        wz, j = _state(pm, ci, cf, s, t, scratch, vbuf, zbuf, ints)
        if i == 0:
            y[0] = j
            y[1] = wz
        else:  # the contact with the cluster before
            y[1 + 2 * i] = _overlap(pm, ci, cf, i, t, owner[i - 1], s, Z0, scratch, ints)
        for k in range(n):
            y[2 + 2 * (i + k)] = vbuf[k] - V0[i + k]
            if k > 0:
                y[1 + 2 * (i + k)] = zbuf[k - 1]
        i += n


@numba.njit(cache=True)
def _step_ends(y, v0, zq, sq, n):
    """Overlaps and closing speeds of a cluster's contacts 1..n-1 at the end of a step."""
    for i in range(1, n):
        zq[i] = y[1 + 2 * i]
        sq[i] = (v0[i - 1] - v0[i]) + (y[2 * i] - y[2 + 2 * i])


@numba.njit(cache=True)
def _scan_hits(zp, sp, zq, sq, armed, hitf, eps_open, eps_track, eps_speed):
    """Branch-free (vectorised) candidate flags of one step's inner contacts, and their
    arming (as :func:`hertzode.integrate.events.scan_step`, every contact closed); their number."""
    hits = 0
    for j in range(zq.size):
        a, b, c0, c1 = zp[j], zq[j], sp[j], sq[j]
        peak = (armed[j] != 0) & (c0 > 0.0) & (c1 <= 0.0) & (max(a, b) > eps_track)
        opening = (b <= -eps_open) & (a > -eps_open)
        h = peak | opening
        hitf[j] = h
        hits += h
        armed[j] = (armed[j] != 0) | (c1 > eps_speed)  # (changes no candidate: c1 <= 0 there)
    return hits


@numba.njit(cache=True)
def _locate_overlap(pm, m, t0, t1, h, q, row, shift, sign, scratch):
    """Where row ``row`` + shift crosses zero in the step (t0, t1], bisection: downward
    for ``sign`` = 1 (an opening), upward for -1 (the wall closing)."""
    a, b = t0, t1
    for _ in range(200):
        mid = 0.5 * (a + b)
        if mid <= a or mid >= b:
            break
        _interp(pm, m, mid, t1, h, q, row, row + 1, scratch)
        if sign * (scratch[row] + shift) > 0.0:
            a = mid
        else:
            b = mid
    return b


@numba.njit(cache=True)
def _step(pm, ci, cf, s, armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, Z0, scratch,
          tbuf, hq, ints, fl):  # fmt: skip
    """One CVODE step of slot s, then its openings (the earliest becomes pending) and its
    force maxima (held until the slot's next step or restart: see _commit_maxima)."""
    m = ci[s, CI_MEM]
    mem = pm[m, PM_MEM]
    a, b = ci[s, CI_A], ci[s, CI_B]
    n = b - a + 1
    t_old = cf[s, CF_T]
    u_old = cf[s, CF_U]
    flag = _CVode(
        as_voidptr(mem), fl[F_T_OUT], as_voidptr(pm[m, PM_Y]),
        as_voidptr(np.uint64(tbuf.ctypes.data)), CV_ONE_STEP,
    )  # fmt: skip
    if flag < 0:
        ints[I_FLAG] = flag
        ints[I_FAILED_SLOT] = s
        return
    t = tbuf[0]
    q = last_step(mem, hq)
    h = hq[0]
    cf[s, CF_TP], cf[s, CF_T], cf[s, CF_H] = t_old, t, h
    ci[s, CI_Q] = q
    ci[s, CI_STEPS] += 1
    ints[I_STEPS] += 1
    cf[s, CF_UP] = u_old
    cf[s, CF_U] = _last_disp(pm, ci, cf, s, t, Z0, scratch, ints)
    y = numba.carray(as_voidptr(pm[m, PM_YDATA]), 2 * n + 1, dtype=np.float64)
    p, nc = _params(pm, ci, s)
    mass = p[1 : 1 + n]
    stiff = p[1 + nc : 1 + nc + n]
    closed = p[1 + 2 * nc : 1 + 2 * nc + n]
    v0 = p[1 + 3 * nc : 1 + 3 * nc + n]
    eps_open, eps_track, eps_speed = fl[F_EPS_OPEN], fl[F_EPS_TRACK], fl[F_EPS_SPEED]
    par = ci[s, CI_PAR]
    zp, sp = zprev[par], sprev[par]  # the end of the previous step
    zq, sq = zprev[1 - par], sprev[1 - par]  # this step's end
    ci[s, CI_PAR] = 1 - par
    _step_ends(y, v0, zq[a : a + n], sq[a : a + n], n)
    hits = _scan_hits(
        zp[a + 1 : a + n], sp[a + 1 : a + n], zq[a + 1 : a + n], sq[a + 1 : a + n],
        armed_max[a + 1 : a + n], hitf[a + 1 : a + n], eps_open, eps_track, eps_speed,
    )  # fmt: skip
    wall_closed = ints[I_WALL_CLOSED] != 0
    if a == 0:  # the wall contact, checked in every step
        zq[0] = y[1]
        sq[0] = -(v0[0] + y[2])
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
                tr = _locate_overlap(pm, m, t_old, t, h, q, 1, 0.0, -1.0, scratch)
                if tr < first_open:
                    first_open, open_j = tr, c
            continue
        if zb <= -eps_open and za > -eps_open:
            tr = _locate_overlap(pm, m, t_old, t, h, q, 1 + 2 * i,
                                 0.0 if za > 0.0 else eps_open, 1.0, scratch)  # fmt: skip
            if tr < first_open:
                first_open, open_j = tr, c
    if open_j >= 0:
        cf[s, CF_OPEN_T] = first_open
        ci[s, CI_OPEN_J] = open_j
    for i in range(0 if a == 0 else 1, top):
        c = a + i
        if i > 0 and hitf[c] == 0:
            continue
        if i == 0 and not wall_closed:
            continue
        if armed_max[c] != 0 and sp[c] > 0.0 and sq[c] <= 0.0 and max(zp[c], zq[c]) > eps_track:
            # hermite start, then Newton with bisection, as the direct backend
            lo, hi = max(0, 2 * i - 1), min(2 * n + 1, 2 * i + 4)
            _interp(pm, m, t_old, t, h, q, lo, hi, scratch)
            _, fa, da = contact_rates(t_old, scratch, i, mass, stiff, closed, v0, 0.0)
            _, fb, db = contact_rates(t, y, i, mass, stiff, closed, v0, 0.0)
            ta, tb = t_old, t
            tr = hermite_root(ta, fa, da, tb, fb, db)
            for _ in range(MAX_NEWTON_ITERATIONS):
                ints[I_INTERP] += 1
                _interp(pm, m, tr, t, h, q, lo, hi, scratch)
                _, ft, dt = contact_rates(tr, scratch, i, mass, stiff, closed, v0, 0.0)
                tr, ta, fa, tb, fb, done = newton_update(tr, ft, dt, ta, fa, tb, fb)
                if done:
                    break
            if tr <= first_open:
                zr = scratch[1 + 2 * i]
                tent_t[c] = tr
                tent_f[c] = stiff[i] * zr * math.sqrt(zr) if zr > 0.0 else 0.0
                k = tent_n[s, 0]
                if k < TENT_LIST:
                    tent_n[s, 1 + k] = c
                tent_n[s, 0] = k + 1
                armed_max[c] = 0
    if a == 0 and sq[0] > eps_speed:
        armed_max[0] = 1  # (changes no candidate of this step: a maximum needs sq <= 0)


@numba.njit(cache=True)
def _run(pm, pool_head, pool_next, ci, cf, key, heap, pos, hn, free_slots, owner, checked,
         armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, M, K, Z0, scratch, scratch2,
         vbuf, zbuf, tbuf, hq, ints, fl, ev_t, ev_c, ev_k, ev_f):  # fmt: skip
    """:func:`_scheduler`, its status kept in ``ints[I_LAST_STATUS]`` (so that an
    interrupt arriving as it returns still knows what it returned)."""
    status = _scheduler(pm, pool_head, pool_next, ci, cf, key, heap, pos, hn, free_slots,
                        owner, checked, armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n,
                        M, K, Z0, scratch, scratch2, vbuf, zbuf, tbuf, hq, ints, fl, ev_t, ev_c,
                        ev_k, ev_f)  # fmt: skip
    ints[I_LAST_STATUS] = status
    return status


@numba.njit(cache=True)
def _scheduler(pm, pool_head, pool_next, ci, cf, key, heap, pos, hn, free_slots, owner, checked,
         armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, M, K, Z0, scratch, scratch2,
         vbuf, zbuf, tbuf, hq, ints, fl, ev_t, ev_c, ev_k, ev_f):  # fmt: skip
    """The scheduler: runs until every cluster has reached ``fl[F_T_END]`` (DONE) or
    Python is needed (the other statuses; ``fl[F_T_NOW]`` then holds the time)."""
    t_end = fl[F_T_END]
    eps_speed = fl[F_EPS_SPEED]
    N = owner.size
    room = ev_t.size - 4 * N - 16
    loops = 0
    while hn[0] > 0:
        s = heap[0]
        k = key[s]
        if k > t_end:
            break  # (an event at the end time itself is taken, as by the direct backend)
        if k >= fl[F_T_SAMPLE]:
            fl[F_T_NOW] = fl[F_T_SAMPLE]
            return SAMPLE
        if ints[I_NEV] > room:
            fl[F_T_NOW] = k
            return FLUSH_EVENTS
        loops += 1
        if loops >= 65536:
            fl[F_T_NOW] = k
            return PAUSE
        to = cf[s, CF_OPEN_T]
        tl, tr = cf[s, CF_CLOSE_L], cf[s, CF_CLOSE_R]
        te = min(to, min(tl, tr))
        if te > k:  # a step
            _commit_maxima(ci, s, INF, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
                           ints)  # fmt: skip
            _step(pm, ci, cf, s, armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, Z0,
                  scratch, tbuf, hq, ints, fl)  # fmt: skip
            if ints[I_FLAG] < 0:
                fl[F_T_NOW] = cf[s, CF_T]
                return FAILED
            _set_key(cf, ci, key, heap, pos, hn, s, t_end)
            _check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl,
                              ints)  # fmt: skip
            continue
        a, b = ci[s, CI_A], ci[s, CI_B]
        n = b - a + 1
        if to == te and ci[s, CI_OPEN_J] == 0:
            # the wall contact opens or closes: restart the wall's cluster
            if _pool_short(pm, pool_head, pool_next, n, 1, ci[s, CI_MEM], ints):
                return NEED_MEMORY
            wz, j0 = _state(pm, ci, cf, s, te, scratch2, vbuf, zbuf, ints)
            d_last = _last_disp(pm, ci, cf, s, te, Z0, scratch, ints)
            _commit_maxima(ci, s, te, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
                           ints)  # fmt: skip
            _retire(pm, ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints)
            closing = ints[I_WALL_CLOSED] == 0
            _log(ev_t, ev_c, ev_k, ev_f, ints, te, 0, _CLOSE if closing else _OPEN, 0.0)
            ints[I_WALL_CLOSED] = 1 if closing else 0
            W = _make(pm, ci, cf, 0, b, te, -(wz - Z0[0]), d_last, zbuf[: n - 1], vbuf[:n], wz,
                      j0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            if closing and -vbuf[0] > eps_speed:
                armed_max[0] = 1
            if b + 1 < N:
                checked[b + 1] = max(checked[b + 1], te)
            _set_key(cf, ci, key, heap, pos, hn, W, t_end)
            _after_create(pm, ci, cf, key, heap, pos, hn, W, owner, checked, Z0, scratch, fl, ints)
        elif to == te:
            # contact j inside opens: split there
            j = ci[s, CI_OPEN_J]
            kk = j - a
            need_l, need_r = kk > 1 or a == 0, n - kk > 1
            same = need_l and need_r and _capacity(kk) == _capacity(n - kk)
            freed = ci[s, CI_MEM]
            if need_l and _pool_short(pm, pool_head, pool_next, kk, 2 if same else 1, freed, ints):
                return NEED_MEMORY
            if need_r and _pool_short(pm, pool_head, pool_next, n - kk, 2 if same else 1, freed,
                                      ints):  # fmt: skip
                return NEED_MEMORY
            wz, j0 = _state(pm, ci, cf, s, te, scratch2, vbuf, zbuf, ints)
            d_first = _first_disp(pm, ci, cf, s, te, Z0, scratch, ints)
            d_split = d_first  # displacement of grain j
            for i in range(1, kk + 1):
                d_split -= zbuf[i - 1] - Z0[a + i]
            d_left = d_split + (zbuf[kk - 1] - Z0[j])
            d_last = d_split
            for i in range(kk + 1, n):
                d_last -= zbuf[i - 1] - Z0[a + i]
            _commit_maxima(ci, s, te, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
                           ints)  # fmt: skip
            _retire(pm, ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints)
            L = _make(pm, ci, cf, a, j - 1, te, d_first, d_left, zbuf[: kk - 1], vbuf[:kk], wz,
                      j0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            R = _make(pm, ci, cf, j, b, te, d_split, d_last, zbuf[kk : n - 1], vbuf[kk:n], 0.0,
                      0.0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            checked[j] = te
            # a closing held at an outer contact lies after te; if it goes stale (its
            # partner is gone), the new pieces are looked at from te, where they begin
            if a > 0:
                checked[a] = max(checked[a], te)
            if b + 1 < N:
                checked[b + 1] = max(checked[b + 1], te)
            _log(ev_t, ev_c, ev_k, ev_f, ints, te, j, _OPEN, 0.0)
            _set_key(cf, ci, key, heap, pos, hn, L, t_end)
            _set_key(cf, ci, key, heap, pos, hn, R, t_end)
            _after_create(pm, ci, cf, key, heap, pos, hn, L, owner, checked, Z0, scratch, fl, ints)
            _after_create(pm, ci, cf, key, heap, pos, hn, R, owner, checked, Z0, scratch, fl, ints)
        else:
            # the contact with a neighbour closes: join the two
            left = tl == te
            P = ci[s, CI_PARTNER_L] if left else ci[s, CI_PARTNER_R]
            gen = ci[s, CI_PGEN_L] if left else ci[s, CI_PGEN_R]
            c = a if left else b + 1
            if ci[P, CI_ALIVE] == 0 or ci[P, CI_GEN] != gen:
                # the neighbour has changed since: look again
                if left:
                    cf[s, CF_CLOSE_L] = INF
                else:
                    cf[s, CF_CLOSE_R] = INF
                _set_key(cf, ci, key, heap, pos, hn, s, t_end)
                _check_boundary(pm, ci, cf, key, heap, pos, hn, c, owner, checked, Z0, scratch,
                                fl, ints)  # fmt: skip
                continue
            L, R = (P, s) if left else (s, P)
            a_l, b_r = ci[L, CI_A], ci[R, CI_B]
            n_l = ci[L, CI_B] - a_l + 1
            n_m = b_r - a_l + 1
            if _pool_short(pm, pool_head, pool_next, n_m, 1, -1, ints):
                return NEED_MEMORY
            # the contact closes where its overlap is 0: a negative value here is the
            # round-off of a difference of displacements (which could reopen it at once)
            zc = max(0.0, _overlap(pm, ci, cf, c, te, L, R, Z0, scratch, ints))
            d_first = _first_disp(pm, ci, cf, L, te, Z0, scratch, ints)
            wz, j0 = _state(pm, ci, cf, L, te, scratch2, vbuf, zbuf, ints)
            zbuf[n_l - 1] = zc
            _state(pm, ci, cf, R, te, scratch2, vbuf[n_l:], zbuf[n_l:], ints)
            d_last = d_first
            for i in range(1, n_m):
                d_last -= zbuf[i - 1] - Z0[a_l + i]
            for X in (L, R):
                _commit_maxima(ci, X, te, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k,
                               ev_f, ints)  # fmt: skip
                _retire(pm, ci, cf, key, heap, pos, hn, X, pool_head, pool_next, free_slots, ints)
            G = _make(pm, ci, cf, a_l, b_r, te, d_first, d_last, zbuf[: n_m - 1], vbuf[:n_m], wz,
                      j0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            if vbuf[n_l - 1] - vbuf[n_l] > eps_speed:
                armed_max[c] = 1  # as the direct backend arms an open contact approaching
            # the outer contacts: the joined cluster's motion after te is new, so look again
            # from te (a closing held there before goes stale through the generations)
            if a_l > 0:
                checked[a_l] = te
            if b_r + 1 < N:
                checked[b_r + 1] = te
            _log(ev_t, ev_c, ev_k, ev_f, ints, te, c, _CLOSE, 0.0)
            _set_key(cf, ci, key, heap, pos, hn, G, t_end)
            _after_create(pm, ci, cf, key, heap, pos, hn, G, owner, checked, Z0, scratch, fl, ints)
        if ints[I_FLAG] < 0:
            fl[F_T_NOW] = te
            return FAILED
        if ints[I_SOLVERS] <= MAYBE_OVER_SOLVERS:
            # few clusters left: the end test (a cluster of touching grains that move
            # apart at exactly the same speed never opens, yet the collision may be over)
            fl[F_T_NOW] = te
            return MAYBE_OVER
    return DONE


@numba.njit(cache=True)
def _commit_all(ci, t_limit, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f, ints):
    for s in range(ci.shape[0]):
        if ci[s, CI_ALIVE] != 0:
            _commit_maxima(ci, s, t_limit, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k,
                           ev_f, ints)  # fmt: skip


@numba.njit(cache=True)
def _rhs_evals_alive(pm, ci):
    total = 0
    nev = np.zeros(1, dtype=np.int64)
    for s in range(ci.shape[0]):
        m = ci[s, CI_MEM]
        if ci[s, CI_ALIVE] != 0 and m >= 0:
            address = as_voidptr(np.uint64(nev.ctypes.data))
            _CVodeGetNumRhsEvals(as_voidptr(pm[m, PM_MEM]), address)
            total += nev[0]
    return total


class ClusterEngine:
    """The ``"clusters"`` backend's state and its Python side (module docstring).

    Parameters
    ----------
    system : System
        The resolved chain (no gravity).
    rtol : float
        CVODE's relative tolerance.
    atol_j, atol_z, atol_v : float
        CVODE's absolute tolerances of the wall impulse (N s), overlaps (m) and
        velocities (m/s); ``atol_z`` is also the opening threshold.
    max_order : int
        Largest Adams order.
    t_end : float
        Where the run stops, s.
    t_out : float
        The far target handed to every CVODE step (it sets the first step after each
        restart, as in the direct backend).
    max_events : int
        :meth:`advance` returns (PAUSE) once more events than this are logged.
    """

    def __init__(
        self, system, *, rtol, atol_j, atol_z, atol_v, max_order, t_end, t_out, max_events
    ):
        self.system = system
        n = self.n = system.n
        self.rtol, self.atol_j, self.atol_z, self.atol_v = rtol, atol_j, atol_z, atol_v
        self.max_order = max_order
        self.max_events = max_events
        self._fast = {
            "fused_prediction": direct.fused_prediction_ok(),
            "fast_error_weights": direct.fast_error_weights_ok(),
            "fused_scale_add": direct.fused_scale_add_ok(),
            "fast_scale": direct.fast_scale_ok(),
            "fused_fixed_point": direct.fused_fixed_point_ok(),
        }
        self.solvers = []  # every DirectCVODE of the pool, kept alive here
        slots = n + 8
        self.pm = np.zeros((16, NPM), dtype=np.uint64)
        self.pool_head = np.full(n + PAD + 2, -1, dtype=np.int64)
        self.pool_next = np.full(16, -1, dtype=np.int64)
        self.ci = np.zeros((slots, NCI), dtype=np.int64)
        self.cf = np.full((slots, NCF), INF)
        self.key = np.full(slots, INF)
        self.heap = np.zeros(slots, dtype=np.int64)
        self.pos = np.full(slots, -1, dtype=np.int64)
        self.hn = np.zeros(1, dtype=np.int64)
        self.free_slots = np.arange(slots, dtype=np.int64)[::-1].copy()
        self.owner = np.zeros(n, dtype=np.int64)
        self.checked = np.zeros(n + 1)
        self.armed_max = np.zeros(n, dtype=np.int8)
        self.zprev = np.zeros((2, n))
        self.sprev = np.zeros((2, n))
        self.hitf = np.zeros(n, dtype=np.int8)
        self.tent_t = np.full(n, INF)
        self.tent_f = np.zeros(n)
        self.tent_n = np.zeros((slots, 1 + TENT_LIST), dtype=np.int64)
        self.M = np.ascontiguousarray(system.mass, dtype=np.float64)
        self.K = np.ascontiguousarray(system.stiffness, dtype=np.float64)
        self.Z0 = np.ascontiguousarray(system.overlap0, dtype=np.float64)
        self.V0 = np.ascontiguousarray(system.velocity0, dtype=np.float64)
        self.scratch = np.zeros(2 * n + 1)
        self.scratch2 = np.zeros(2 * n + 1)
        self.vbuf = np.zeros(n)
        self.zbuf = np.zeros(n)
        self.tbuf = np.zeros(1)
        self.hq = np.zeros(2)
        self.ints = np.zeros(NI, dtype=np.int64)
        self.ints[I_FREE_SLOT] = slots
        self.fl = np.zeros(NF)
        self.fl[F_T_END] = t_end
        self.fl[F_T_OUT] = t_out
        self.fl[F_EPS_OPEN] = atol_z
        self.fl[F_EPS_TRACK] = 100.0 * atol_z
        self.fl[F_EPS_SPEED] = atol_v
        self.fl[F_RTOL] = rtol
        self.fl[F_ATOL_J] = atol_j
        self.fl[F_T_SAMPLE] = INF
        cap = max(1 << 16, 8 * n)
        self.ev = [np.zeros(cap), np.zeros(cap, dtype=np.int64), np.zeros(cap, dtype=np.int64),
                   np.zeros(cap)]  # fmt: skip
        self.events: list[tuple[np.ndarray, ...]] = []
        # the clusters at t = 0: runs of grains joined by closed contacts
        closed = initial_closed(system)
        self.ints[I_WALL_CLOSED] = int(closed[0])
        self.armed_max[:] = 0
        firsts = [0] + [i for i in range(1, n) if not closed[i]]
        for k, a in enumerate(firsts):
            b = (firsts[k + 1] - 1) if k + 1 < len(firsts) else n - 1
            if b > a or a == 0:
                while _pool_short(self.pm, self.pool_head, self.pool_next, b - a + 1, 1, -1,
                                  self.ints):  # fmt: skip
                    self.add_memory(int(self.ints[I_NEED]))
            # (displacements are measured from t = 0)
            _make(self.pm, self.ci, self.cf, a, b, 0.0, 0.0, 0.0, self.Z0[a + 1 : b + 1].copy(),
                  self.V0[a : b + 1].copy(), self.Z0[0], 0.0, self.owner, self.zprev, self.sprev,
                  self.M, self.K, self.pool_head, self.pool_next, self.free_slots, self.ints,
                  self.fl)  # fmt: skip
        for s in np.nonzero(self.ci[:, CI_ALIVE])[0]:
            _set_key(self.cf, self.ci, self.key, self.heap, self.pos, self.hn, int(s), t_end)
        for c in range(1, n):
            if not closed[c]:
                _check_boundary(self.pm, self.ci, self.cf, self.key, self.heap, self.pos,
                                self.hn, c, self.owner, self.checked, self.Z0, self.scratch,
                                self.fl, self.ints)  # fmt: skip
        self.ints[I_REINITS] = 0

    def add_memory(self, nc: int) -> None:
        """Add a CVODE memory of ``nc`` grains to the pool."""
        n_state = 2 * nc + 1
        atol = np.empty(n_state)
        atol[0] = self.atol_j
        atol[1::2] = self.atol_z
        atol[2::2] = self.atol_v
        params = direct.pack_params(np.ones(nc), np.zeros(nc), np.ones(nc), np.zeros(nc), 0.0)
        cv = direct.DirectCVODE(
            params, n_state, method="Adams", rtol=self.rtol, atol=atol, t0=0.0,
            y0=np.zeros(n_state), nonlinear_solver="fixedpoint", max_order=self.max_order,
            fast_norm=True, **self._fast,
        )  # fmt: skip
        cv.lib["CVodeSetMaxNumSteps"](cv.mem, 100_000_000)
        self.fl[F_EWT_PARAMS] = float(cv.fast_ewt)
        self.solvers.append(cv)
        m = len(self.solvers) - 1
        if m >= self.pm.shape[0]:
            self.pm = np.concatenate([self.pm, np.zeros_like(self.pm)])
            self.pool_next = np.concatenate([self.pool_next, np.full(self.pool_next.size, -1)])
        atol_data = ctypes.cast(cv.lib["N_VGetArrayPointer_Serial"](cv.atol), ctypes.c_void_p).value
        self.pm[m, :PM_ZN] = (cv.mem.value, cv.y, cv.y_view.ctypes.data, params.ctypes.data,
                              cv.atol, atol_data, nc)  # fmt: skip
        heads = ctypes.cast(cv.mem.value + cv.zn_offset, ctypes.POINTER(ctypes.c_uint64))
        for j in range(self.max_order + 1):
            data = cv.lib["N_VGetArrayPointer_Serial"](ctypes.c_void_p(heads[j]))
            self.pm[m, PM_ZN + j] = ctypes.cast(data, ctypes.c_void_p).value
        self.pool_next[m] = self.pool_head[nc]
        self.pool_head[nc] = m

    def fast_paths(self) -> str:
        """The direct backend's fast paths of the pool's solvers, and this backend's own."""
        return f"{self.solvers[0].fast_paths()}; one CVODE per cluster of grains in contact"

    def advance(self, t_sample: float) -> tuple[int, float]:
        """Run the scheduler with the next sample at ``t_sample``; (status, time).

        Memories the pool lacks are made here; every other status goes to the caller.
        """
        self.fl[F_T_SAMPLE] = t_sample
        while True:
            status = _run(
                self.pm, self.pool_head, self.pool_next, self.ci, self.cf, self.key, self.heap,
                self.pos, self.hn, self.free_slots, self.owner, self.checked, self.armed_max,
                self.zprev, self.sprev, self.hitf, self.tent_t, self.tent_f, self.tent_n,
                self.M, self.K, self.Z0, self.scratch, self.scratch2, self.vbuf, self.zbuf,
                self.tbuf, self.hq, self.ints, self.fl, *self.ev,
            )  # fmt: skip
            if status == NEED_MEMORY:
                self.add_memory(int(self.ints[I_NEED]))
                continue
            if status == FLUSH_EVENTS:
                self.flush_events()
                if self.event_count() > self.max_events:
                    return PAUSE, float(self.fl[F_T_NOW])  # the caller stops the run
                continue
            return status, float(self.fl[F_T_NOW])

    def flush_events(self) -> None:
        k = int(self.ints[I_NEV])
        self.events.append(tuple(a[:k].copy() for a in self.ev))
        self.ints[I_NEV] = 0

    def state(self, t: float) -> np.ndarray:
        """The whole chain's state at ``t``, shape (2 N + 1,), hertzode's layout; ``t``
        must be a time every cluster has reached (a sample time, an event, the end)."""
        y = np.empty(2 * self.n + 1)
        _assemble(self.pm, self.ci, self.cf, self.owner, t, self.V0, self.Z0, self.scratch,
                  self.vbuf, self.zbuf, self.ints, y)  # fmt: skip
        return y

    def pending_sample(self, next_time: float) -> float | None:
        """The sample time the scheduler last stopped for, if the sample at ``next_time``
        (the caller's next) is that one and not yet taken; else None."""
        if int(self.ints[I_LAST_STATUS]) == SAMPLE and self.fl[F_T_SAMPLE] == next_time:
            return float(next_time)
        return None

    def frontier(self) -> float:
        """The time every cluster has reached (the scheduler's lowest key, at most the end
        time): the state there can be assembled (:meth:`state`)."""
        t_end = float(self.fl[F_T_END])
        return min(float(self.key[self.heap[0]]), t_end) if self.hn[0] > 0 else t_end

    def event_count(self) -> int:
        """Events logged so far (force maxima held by clusters not counted)."""
        return sum(int(e[0].size) for e in self.events) + int(self.ints[I_NEV])

    def wall_closed(self) -> bool:
        return bool(self.ints[I_WALL_CLOSED])

    def failure_text(self) -> str:
        s = int(self.ints[I_FAILED_SLOT])
        a, b = int(self.ci[s, CI_A]), int(self.ci[s, CI_B])
        cv_errors = [e for cv in self.solvers for e in cv.errors[-1:]]
        detail = f" ({cv_errors[-1]})" if cv_errors else ""
        return f"CVode returned flag {int(self.ints[I_FLAG])} for grains {a + 1}-{b + 1}{detail}"

    def event_table(self, t_limit: float) -> tuple[np.ndarray, ...]:
        """Every event up to ``t_limit`` (maxima held by clusters included), time-sorted:
        (times, contacts, kinds, forces)."""
        _commit_all(self.ci, t_limit, self.tent_t, self.tent_f, self.tent_n, self.armed_max,
                    *self.ev, self.ints)  # fmt: skip
        self.flush_events()
        t, c, k, f = (np.concatenate(x) for x in zip(*self.events, strict=True))
        keep = t <= t_limit
        t, c, k, f = t[keep], c[keep], k[keep], f[keep]
        order = np.lexsort((c, t))  # by time, then contact (the direct backend's ties)
        return t[order], c[order], k[order], f[order]

    def counters(self) -> dict:
        return {
            "steps": int(self.ints[I_STEPS]),
            "rhs_calls": int(self.ints[I_RHS]) + int(_rhs_evals_alive(self.pm, self.ci)),
            "restarts": int(self.ints[I_REINITS]),
            "interpolations": int(self.ints[I_INTERP]),
            "cvode_memories": len(self.solvers),
        }

    def close(self) -> None:
        for cv in self.solvers:
            cv.close()
        self.solvers.clear()
