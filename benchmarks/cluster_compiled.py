"""A measurement, not part of hertzode: one CVODE per cluster of grains, with the
scheduler compiled (README, "What does not work yet", long chains).

Run from the repository root::

    python benchmarks/cluster_compiled.py 200 0.0065 ref   # 200 grains, hertzode beside
    python benchmarks/cluster_compiled.py 2000             # to the end of the 2000-grain run

The same algorithm as ``cluster_prototype.py`` (see its docstring: one CVODE per run of
grains joined by closed contacts, every force k max(z,0)^(3/2) inside it, split where a
contact inside opens, joined where the contact between two closes, the cluster with the
lowest time stepped first, single free grains in closed form), with what a backend
would add that costs time: every force maximum is located and logged, as hertzode's
direct backend does.  The scheduler runs in compiled code (numba) over an array of
CVODE memories kept in a pool by size (created in Python when a size runs out, then
reused through CVodeReInit), and returns to Python only for that.  No samples, no
gravity, no event states.  It prints the wall time, steps by cluster size, events, and
with a third argument the largest final-velocity difference from hertzode's own run.

The right end of a cluster moves by the integral of its last grain's velocity over
CVODE's interpolant (O(q) per evaluation, instead of summing every overlap).
"""

import ctypes
import math
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import types

sys.path.insert(0, str(Path(__file__).parent))
from work_precision import chain_case

from hertzode._cvode_direct import (
    CV_ONE_STEP,
    DirectCVODE,
    _as_voidptr,
    _interp_rows,
    _last_step,
    fused_prediction_ok,
    pack_params,
)
from hertzode.events import MAX_NEWTON_ITERATIONS, hermite_root, newton_update
from hertzode.model import build_system, time_cap
from hertzode.reference import tolerances

#: a closing between clusters needs this overlap (m): above the rounding of positions
EPS_CLOSE = 1e-15
INF = math.inf

_CVode = types.ExternalFunction(
    "CVode", types.intc(types.voidptr, types.double, types.voidptr, types.voidptr, types.intc)
)
_CVodeReInit = types.ExternalFunction(
    "CVodeReInit", types.intc(types.voidptr, types.double, types.voidptr)
)

_clock_gettime = types.ExternalFunction("clock_gettime", types.intc(types.intc, types.voidptr))


@numba.njit(cache=True)
def _now(buf):
    """CLOCK_MONOTONIC in seconds (buf: two int64)."""
    _clock_gettime(1, _as_voidptr(np.uint64(buf.ctypes.data)))
    return buf[0] + 1e-9 * buf[1]


# status of run()
DONE, NEED_MEMORY, FLUSH_EVENTS, FAILED = 0, 1, 2, 3
# integer scalars (ints array)
I_NEED, I_NEV, I_FLAG, I_FREE_SLOT, I_MAXIMA, I_OPEN, I_CLOSE, I_CREATED, I_OUTSIDE = range(9)
# float scalars (floats array)
F_T_END, F_T_OUT, F_EPS, F_EPS_TRACK, F_EPS_SPEED, F_ZN = range(6)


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
# per slot, float columns of cf
CF_T, CF_TP, CF_D0, CF_Y10, CF_U, CF_UP, CF_VEL, CF_H, CF_OPEN_T = range(9)
CF_CLOSE_T = 9  # 9: left boundary, 10: right boundary
NCF = 11
# per slot, int columns of ci
CI_A, CI_B, CI_MEM, CI_STEPS, CI_GEN, CI_Q, CI_OPEN_J = range(7)
CI_PARTNER = 7  # 7, 8: partner slot of the closing at the left / right boundary
CI_PGEN = 9  # 9, 10: its generation
CI_ALIVE = 11
CI_PAR = 12  # which row of zprev/sprev holds the end of the last step
NCI = 13
# per pool memory, columns of pm (uint64): mem, y N_Vector, y data, params data
PM_MEM, PM_Y, PM_YDATA, PM_PAR = range(4)


@numba.njit(cache=True)
def _key(cf, ci, s, t_end):
    k = INF
    if ci[s, CI_MEM] >= 0 and cf[s, CF_T] < t_end:
        k = cf[s, CF_T]
    k = min(k, cf[s, CF_OPEN_T])
    k = min(k, min(cf[s, CF_CLOSE_T], cf[s, CF_CLOSE_T + 1]))
    return k


@numba.njit(cache=True)
def _rows(pm, ci, cf, s, t, lo, hi, scratch, zn_offset):
    """State rows lo..hi-1 of solver slot s at t into scratch."""
    m = ci[s, CI_MEM]
    if ci[s, CI_STEPS] == 0:
        n_state = 2 * (ci[s, CI_B] - ci[s, CI_A] + 1) + 1
        y = numba.carray(_as_voidptr(pm[m, PM_YDATA]), n_state, dtype=np.float64)
        for i in range(lo, hi):
            scratch[i] = y[i]
        return
    _interp_rows(pm[m, PM_MEM], zn_offset, t, cf[s, CF_T], cf[s, CF_H], ci[s, CI_Q], lo, hi, scratch)


@numba.njit(cache=True)
def _params(pm, ci, s):
    n = ci[s, CI_B] - ci[s, CI_A] + 1
    return numba.carray(_as_voidptr(pm[ci[s, CI_MEM], PM_PAR]), 2 + 4 * n, dtype=np.float64)


@numba.njit(cache=True)
def _first_disp(pm, ci, cf, s, t, Z0, scratch, zn_offset):
    if ci[s, CI_MEM] < 0:
        return cf[s, CF_D0] + cf[s, CF_VEL] * (t - cf[s, CF_T])
    _rows(pm, ci, cf, s, t, 1, 2, scratch, zn_offset)
    if ci[s, CI_A] == 0:
        return -(scratch[1] - Z0[0])
    return cf[s, CF_D0] - (scratch[1] - cf[s, CF_Y10])


@numba.njit(cache=True)
def _last_disp(pm, ci, cf, s, t, Z0, scratch, zn_offset):
    """Displacement of the last grain: the integral of its velocity over CVODE's
    interpolant from the start of the last step."""
    if ci[s, CI_MEM] < 0 or ci[s, CI_B] == ci[s, CI_A]:
        return _first_disp(pm, ci, cf, s, t, Z0, scratch, zn_offset)
    if ci[s, CI_STEPS] == 0:
        return cf[s, CF_U] + _params(pm, ci, s)[1 + 4 * (ci[s, CI_B] - ci[s, CI_A] + 1) - 1] * (
            t - cf[s, CF_T]
        )
    n = ci[s, CI_B] - ci[s, CI_A] + 1
    row = 2 * n
    v0 = _params(pm, ci, s)[4 * n]  # velocity0 of the last grain: p[1 + 3 n + n - 1]
    m = ci[s, CI_MEM]
    zn = numba.carray(
        _as_voidptr(pm[m, PM_MEM] + np.uint64(zn_offset)), ci[s, CI_Q] + 1, dtype=np.uint64
    )
    h = cf[s, CF_H]
    tn = cf[s, CF_T]
    sv = (t - tn) / h
    acc = 0.0
    p = sv  # sv^(j+1)
    sgn = 1.0  # (-1)^(j+1) * -1 ...: (-1)^(j+1)
    sgn = -1.0
    for j in range(ci[s, CI_Q] + 1):
        x = numba.carray(
            _as_voidptr(numba.carray(_as_voidptr(zn[j]), 3, dtype=np.uint64)[0]), 3, dtype=np.uint64
        )
        data = numba.carray(_as_voidptr(x[1]), row + 1, dtype=np.float64)
        acc += data[row] * (p - sgn) / (j + 1)
        p *= sv
        sgn = -sgn
    return cf[s, CF_UP] + h * acc + v0 * (t - cf[s, CF_TP])


@numba.njit(cache=True)
def _overlap(pm, ci, cf, c, t, L, R, Z0, scratch, zn_offset):
    dl = _last_disp(pm, ci, cf, L, t, Z0, scratch, zn_offset)
    dr = _first_disp(pm, ci, cf, R, t, Z0, scratch, zn_offset)
    return Z0[c] - (dr - dl)


@numba.njit(cache=True)
def _set_key(cf, ci, key, heap, pos, hn, s, t_end):
    _heap_set(key, heap, pos, hn, s, _key(cf, ci, s, t_end))


@numba.njit(cache=True)
def _check_boundary(pm, ci, cf, key, heap, pos, hn, c, owner, checked, Z0, scratch, fl, ints):
    zn_offset = int(fl[F_ZN])
    t_end = fl[F_T_END]
    L = owner[c - 1]
    R = owner[c]
    lo = checked[c]
    freeL = ci[L, CI_MEM] < 0
    freeR = ci[R, CI_MEM] < 0
    if freeL and freeR:
        z = _overlap(pm, ci, cf, c, lo, L, R, Z0, scratch, zn_offset)
        rate = cf[L, CF_VEL] - cf[R, CF_VEL]
        if rate > 0 and z < EPS_CLOSE:
            tc = max(lo, lo + (EPS_CLOSE - z) / rate)
            if tc < t_end:
                cf[L, CF_CLOSE_T + 1] = tc
                ci[L, CI_PARTNER + 1] = R
                ci[L, CI_PGEN + 1] = ci[R, CI_GEN]
                _set_key(cf, ci, key, heap, pos, hn, L, t_end)
        return
    tL = INF if freeL else cf[L, CF_T]
    tR = INF if freeR else cf[R, CF_T]
    hi = min(tL, min(tR, t_end))
    if hi <= lo:
        return
    if _overlap(pm, ci, cf, c, hi, L, R, Z0, scratch, zn_offset) < EPS_CLOSE:
        checked[c] = hi
        return
    a, b = lo, hi
    for _ in range(200):
        m = 0.5 * (a + b)
        if m <= a or m >= b:
            break
        if _overlap(pm, ci, cf, c, m, L, R, Z0, scratch, zn_offset) < EPS_CLOSE:
            a = m
        else:
            b = m
    if not freeL:
        cf[L, CF_CLOSE_T + 1] = b
        ci[L, CI_PARTNER + 1] = R
        ci[L, CI_PGEN + 1] = ci[R, CI_GEN]
        _set_key(cf, ci, key, heap, pos, hn, L, t_end)
    else:
        cf[R, CF_CLOSE_T] = b
        ci[R, CI_PARTNER] = L
        ci[R, CI_PGEN] = ci[L, CI_GEN]
        _set_key(cf, ci, key, heap, pos, hn, R, t_end)


@numba.njit(cache=True)
def _check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints):
    n = owner.size
    if ci[s, CI_A] > 0:
        _check_boundary(pm, ci, cf, key, heap, pos, hn, ci[s, CI_A], owner, checked, Z0, scratch, fl, ints)
    if ci[s, CI_B] + 1 < n:
        _check_boundary(
            pm, ci, cf, key, heap, pos, hn, ci[s, CI_B] + 1, owner, checked, Z0, scratch, fl, ints
        )


@numba.njit(cache=True)
def _after_create(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints):
    n = owner.size
    if ci[s, CI_MEM] < 0:
        _check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints)
        return
    a, b = ci[s, CI_A], ci[s, CI_B]
    if a > 0 and ci[owner[a - 1], CI_MEM] < 0:
        _check_boundary(pm, ci, cf, key, heap, pos, hn, a, owner, checked, Z0, scratch, fl, ints)
    if b + 1 < n and ci[owner[b + 1], CI_MEM] < 0:
        _check_boundary(pm, ci, cf, key, heap, pos, hn, b + 1, owner, checked, Z0, scratch, fl, ints)


@numba.njit(cache=True)
def _retire(ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints, size_steps):
    n = ci[s, CI_B] - ci[s, CI_A] + 1
    size_steps[min(n, size_steps.size - 1)] += ci[s, CI_STEPS]
    m = ci[s, CI_MEM]
    if m >= 0:
        pool_next[m] = pool_head[n]
        pool_head[n] = m
    _heap_set(key, heap, pos, hn, s, INF)
    ci[s, CI_ALIVE] = 0
    ci[s, CI_GEN] += 1
    free_slots[ints[I_FREE_SLOT]] = s
    ints[I_FREE_SLOT] += 1


@numba.njit(cache=True)
def _make(pm, ci, cf, a, b, t, d_first, d_last, zint, v, wall_z, owner, armed_open, zprev,
          sprev, M, K, pool_head, pool_next, free_slots, ints, fl):  # fmt: skip
    """A new cluster of grains a..b at t (a memory taken from the pool); its slot.

    ``zint`` (n - 1,): overlaps of the contacts inside; ``v`` (n,): velocities (the new
    anchor of the velocity state); ``d_first``/``d_last``: displacements of the end grains.
    """
    ints[I_FREE_SLOT] -= 1
    s = free_slots[ints[I_FREE_SLOT]]
    ints[I_CREATED] += 1
    n = b - a + 1
    ci[s, CI_A] = a
    ci[s, CI_B] = b
    ci[s, CI_STEPS] = 0
    ci[s, CI_ALIVE] = 1
    cf[s, CF_T] = t
    cf[s, CF_TP] = t
    cf[s, CF_OPEN_T] = INF
    cf[s, CF_CLOSE_T] = INF
    cf[s, CF_CLOSE_T + 1] = INF
    cf[s, CF_D0] = d_first
    cf[s, CF_U] = d_last
    cf[s, CF_UP] = d_last
    for i in range(a, b + 1):
        owner[i] = s
    if n == 1 and a > 0:
        ci[s, CI_MEM] = -1
        cf[s, CF_VEL] = v[0]
        return s
    m = pool_head[n]
    pool_head[n] = pool_next[m]
    ci[s, CI_MEM] = m
    p = numba.carray(_as_voidptr(pm[m, PM_PAR]), 2 + 4 * n, dtype=np.float64)
    y = numba.carray(_as_voidptr(pm[m, PM_YDATA]), 2 * n + 1, dtype=np.float64)
    p[0] = n
    for i in range(n):
        p[1 + i] = M[a + i]
        p[1 + n + i] = K[a + i]
        p[1 + 2 * n + i] = 1.0
        p[1 + 3 * n + i] = v[i]
    if a > 0:
        p[1 + 2 * n] = 0.0  # the first contact is the boundary: only its "overlap" moves
    p[1 + 4 * n] = 0.0
    y[0] = 0.0
    y[1] = wall_z if a == 0 else 0.0
    for i in range(n):
        y[2 + 2 * i] = 0.0
        if i > 0:
            y[1 + 2 * i] = zint[i - 1]
    cf[s, CF_Y10] = y[1]
    ci[s, CI_PAR] = 0
    flag = _CVodeReInit(_as_voidptr(pm[m, PM_MEM]), t, _as_voidptr(pm[m, PM_Y]))
    if flag < 0:
        ints[I_FLAG] = flag
    eps = fl[F_EPS]
    for i in range(n):
        c = a + i
        if i == 0 and a > 0:
            continue
        zprev[0, c] = y[1 + 2 * i]
        sprev[0, c] = -v[0] if i == 0 else v[i - 1] - v[i]
        if i > 0 and y[1 + 2 * i] > eps:
            armed_open[c] = 1
    return s


@numba.njit(cache=True)
def _state(pm, ci, cf, s, t, out, zn_offset, v, z):
    """Velocities (into v[0:n]) and inner overlaps (z[0:n-1]) of slot s at t; returns
    the wall overlap (0 if the cluster does not touch the wall)."""
    n = ci[s, CI_B] - ci[s, CI_A] + 1
    if ci[s, CI_MEM] < 0:
        v[0] = cf[s, CF_VEL]
        return 0.0
    _rows(pm, ci, cf, s, t, 0, 2 * n + 1, out, zn_offset)
    p = _params(pm, ci, s)
    for i in range(n):
        v[i] = p[1 + 3 * n + i] + out[2 + 2 * i]
        if i > 0:
            z[i - 1] = out[1 + 2 * i]
    return out[1] if ci[s, CI_A] == 0 else 0.0


@numba.njit(cache=True)
def _log(ev_t, ev_c, ev_k, ev_f, ints, t, c, kind, f):
    k = ints[I_NEV]
    ev_t[k] = t
    ev_c[k] = c
    ev_k[k] = kind
    ev_f[k] = f
    ints[I_NEV] = k + 1


@numba.njit(cache=True)
def _pool_short(pool_head, pool_next, n, ints):
    """True (and the size asked for in ints) if fewer than two memories of n grains are free."""
    h = pool_head[n]
    if h < 0 or pool_next[h] < 0:
        ints[I_NEED] = n
        return True
    return False


@numba.njit(cache=True)
def _step_ends(y, v0, zq, sq, n):
    """Overlaps and closing speeds of contacts 1..n-1 of a cluster at the end of a step
    (index 0 of zq/sq is left alone)."""
    for i in range(1, n):
        zq[i] = y[1 + 2 * i]
        sq[i] = (v0[i - 1] - v0[i]) + (y[2 * i] - y[2 + 2 * i])


@numba.njit(cache=True)
def _scan_hits(zp, sp, zq, sq, armed_max, armed_open, hitf, eps, eps_track, eps_speed):
    """Branch-free (vectorised) candidate flags of one step, and arming; their number."""
    hits = 0
    for j in range(zq.size):
        a, b, c0, c1 = zp[j], zq[j], sp[j], sq[j]
        peak = (armed_max[j] != 0) & (c0 > 0.0) & (c1 <= 0.0) & (max(a, b) > eps_track)
        opening = (armed_open[j] != 0) & (b < 0.0)
        h = peak | opening
        hitf[j] = h
        hits += h
        # arming changes no candidate of this step: a maximum needs c1 <= 0, an opening b < 0
        armed_max[j] = (armed_max[j] != 0) | (c1 > eps_speed)
        armed_open[j] = (armed_open[j] != 0) | (b > eps)
    return hits


@numba.njit(cache=True)
def _step(pm, ci, cf, s, owner, armed_open, armed_max, zprev, sprev, hitf, M, K, Z0, scratch, tbuf,
          hq, ints, fl, ev_t, ev_c, ev_k, ev_f):  # fmt: skip
    """One CVODE step of slot s, then its openings and force maxima."""
    zn_offset = int(fl[F_ZN])
    m = ci[s, CI_MEM]
    mem = pm[m, PM_MEM]
    a, b = ci[s, CI_A], ci[s, CI_B]
    n = b - a + 1
    t_old = cf[s, CF_T]
    u_old = cf[s, CF_U]
    clk = np.empty(2, dtype=np.int64)
    w0 = _now(clk)
    flag = _CVode(
        _as_voidptr(mem), fl[F_T_OUT], _as_voidptr(pm[m, PM_Y]),
        _as_voidptr(np.uint64(tbuf.ctypes.data)), CV_ONE_STEP,
    )  # fmt: skip
    w1 = _now(clk)
    big = 1 if n >= 10 else 0
    fl[8 + big] += w1 - w0
    if flag < 0:
        ints[I_FLAG] = flag
        return
    t = tbuf[0]
    q = _last_step(mem, hq)
    cf[s, CF_TP] = t_old
    cf[s, CF_T] = t
    cf[s, CF_H] = hq[0]
    ci[s, CI_Q] = q
    ci[s, CI_STEPS] += 1
    cf[s, CF_UP] = u_old
    cf[s, CF_U] = _last_disp(pm, ci, cf, s, t, Z0, scratch, zn_offset)
    y = numba.carray(_as_voidptr(pm[m, PM_YDATA]), 2 * n + 1, dtype=np.float64)
    p = _params(pm, ci, s)
    mass = p[1 : 1 + n]
    stiff = p[1 + n : 1 + 2 * n]
    closed = p[1 + 2 * n : 1 + 3 * n]
    v0 = p[1 + 3 * n : 1 + 4 * n]
    eps, eps_track, eps_speed = fl[F_EPS], fl[F_EPS_TRACK], fl[F_EPS_SPEED]
    first_open = INF
    open_j = -1
    # A branch-free pass first, which the compiler vectorises (as hertzode's scan_step):
    # in most steps no contact changes.  It also arms (no candidate of this step can be
    # armed by it: a maximum needs s1 <= 0, an opening z1 < 0).
    i0 = 0 if a == 0 else 1
    par = ci[s, CI_PAR]
    zp, sp = zprev[par], sprev[par]  # the end of the previous step
    zq, sq = zprev[1 - par], sprev[1 - par]  # this step's end goes here
    wA = _now(clk)
    _step_ends(y, v0, zq[a : a + n], sq[a : a + n], n)
    hits = _scan_hits(
        zp[a + 1 : a + n], sp[a + 1 : a + n], zq[a + 1 : a + n], sq[a + 1 : a + n],
        armed_max[a + 1 : a + n], armed_open[a + 1 : a + n], hitf[a + 1 : a + n],
        eps, eps_track, eps_speed,
    )  # fmt: skip
    if a == 0:
        zq[0] = y[1]
        sq[0] = -(v0[0] + y[2])
        hits += 1  # the wall contact: checked below
    wB = _now(clk)
    fl[12 + big] += wB - wA
    if hits > 0:
        for i in range(i0, n):
            c = a + i
            if i > 0 and hitf[c] == 0:
                continue
            z1, s1 = zq[c], sq[c]
            if armed_max[c] != 0 and sp[c] > 0.0 and s1 <= 0.0 and max(zp[c], z1) > eps_track:
                # a force maximum: hermite start, then Newton with bisection (as hertzode)
                lo, hi = max(0, 2 * i - 1), min(2 * n + 1, 2 * i + 4)
                _interp_rows(mem, zn_offset, t_old, t, hq[0], q, lo, hi, scratch)
                _, fa, da = contact_rates(t_old, scratch, i, mass, stiff, closed, v0, 0.0)
                _, fb, db = contact_rates(t, y, i, mass, stiff, closed, v0, 0.0)
                ta, tb = t_old, t
                tr = hermite_root(ta, fa, da, tb, fb, db)
                for _ in range(MAX_NEWTON_ITERATIONS):
                    _interp_rows(mem, zn_offset, tr, t, hq[0], q, lo, hi, scratch)
                    _, ft, dt = contact_rates(tr, scratch, i, mass, stiff, closed, v0, 0.0)
                    tr, ta, fa, tb, fb, done = newton_update(tr, ft, dt, ta, fa, tb, fb)
                    if done:
                        break
                zr = scratch[1 + 2 * i]
                f = stiff[i] * zr * math.sqrt(zr) if zr > 0 else 0.0
                _log(ev_t, ev_c, ev_k, ev_f, ints, tr, c, 3, f)
                ints[I_MAXIMA] += 1
                armed_max[c] = 0
            if i == 0 and sq[0] > eps_speed:
                armed_max[0] = 1
            if i > 0 and armed_open[c] != 0 and z1 < 0.0:
                ta, tb = t_old, t
                row = 1 + 2 * i
                for _ in range(200):
                    mid = 0.5 * (ta + tb)
                    if mid <= ta or mid >= tb:
                        break
                    _interp_rows(mem, zn_offset, mid, t, hq[0], q, row, row + 1, scratch)
                    if scratch[row] > 0.0:
                        ta = mid
                    else:
                        tb = mid
                if tb < first_open:
                    first_open = tb
                    open_j = c
    ci[s, CI_PAR] = 1 - par
    fl[14 + big] += _now(clk) - wB
    fl[10 + big] += _now(clk) - w1
    if open_j >= 0:
        cf[s, CF_OPEN_T] = first_open
        ci[s, CI_OPEN_J] = open_j
        armed_open[open_j] = 0


@numba.njit(cache=True)
def run(pm, pool_head, pool_next, ci, cf, key, heap, pos, hn, free_slots, owner, checked,
        armed_open, armed_max, zprev, sprev, hitf, M, K, Z0, scratch, scratch2, vbuf, zbuf, tbuf, hq,
        ints, fl, ev_t, ev_c, ev_k, ev_f, size_steps):  # fmt: skip
    """The scheduler: until every cluster is at the end time, or Python is needed."""
    t_end = fl[F_T_END]
    zn_offset = int(fl[F_ZN])
    N = owner.size
    room = ev_t.size - 4 * N - 16
    while hn[0] > 0:
        if ints[I_NEV] > room:
            return FLUSH_EVENTS
        s = heap[0]
        k = key[s]
        if k >= t_end:
            break
        to = cf[s, CF_OPEN_T]
        tl, tr = cf[s, CF_CLOSE_T], cf[s, CF_CLOSE_T + 1]
        te = min(to, min(tl, tr))
        if te <= k:
            a, b = ci[s, CI_A], ci[s, CI_B]
            n = b - a + 1
            if to == te:
                j = ci[s, CI_OPEN_J]
                kk = j - a
                if (kk > 1 or a == 0) and _pool_short(pool_head, pool_next, kk, ints):
                    return NEED_MEMORY
                if n - kk > 1 and _pool_short(pool_head, pool_next, n - kk, ints):
                    return NEED_MEMORY
                wall_z = _state(pm, ci, cf, s, te, scratch2, zn_offset, vbuf, zbuf)
                d_first = _first_disp(pm, ci, cf, s, te, Z0, scratch, zn_offset)
                d_split = d_first  # first grain of the right piece
                for i in range(1, kk + 1):
                    d_split -= zbuf[i - 1] - Z0[a + i]
                d_left_last = d_split + (zbuf[kk - 1] - Z0[j])
                d_last = d_split
                for i in range(kk + 1, n):
                    d_last -= zbuf[i - 1] - Z0[a + i]
                _retire(ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints, size_steps)
                L = _make(pm, ci, cf, a, j - 1, te, d_first, d_left_last, zbuf[: kk - 1],
                          vbuf[:kk], wall_z, owner, armed_open, zprev, sprev, M, K, pool_head,
                          pool_next, free_slots, ints, fl)  # fmt: skip
                R = _make(pm, ci, cf, j, b, te, d_split, d_last, zbuf[kk:n - 1], vbuf[kk:n],
                          0.0, owner, armed_open, zprev, sprev, M, K, pool_head, pool_next,
                          free_slots, ints, fl)  # fmt: skip
                checked[j] = te
                _log(ev_t, ev_c, ev_k, ev_f, ints, te, j, 2, 0.0)
                ints[I_OPEN] += 1
                _set_key(cf, ci, key, heap, pos, hn, L, t_end)
                _set_key(cf, ci, key, heap, pos, hn, R, t_end)
                _after_create(pm, ci, cf, key, heap, pos, hn, L, owner, checked, Z0, scratch, fl, ints)
                _after_create(pm, ci, cf, key, heap, pos, hn, R, owner, checked, Z0, scratch, fl, ints)
            else:
                side = 0 if tl == te else 1
                P = ci[s, CI_PARTNER + side]
                c = a if side == 0 else b + 1
                if ci[P, CI_ALIVE] == 0 or ci[P, CI_GEN] != ci[s, CI_PGEN + side]:
                    cf[s, CF_CLOSE_T + side] = INF
                    _set_key(cf, ci, key, heap, pos, hn, s, t_end)
                    _check_boundary(pm, ci, cf, key, heap, pos, hn, c, owner, checked, Z0, scratch, fl, ints)
                    continue
                L, R = (P, s) if side == 0 else (s, P)
                aL, bR = ci[L, CI_A], ci[R, CI_B]
                nL = ci[L, CI_B] - aL + 1
                nM = bR - aL + 1
                if _pool_short(pool_head, pool_next, nM, ints):
                    return NEED_MEMORY
                zc = _overlap(pm, ci, cf, c, te, L, R, Z0, scratch, zn_offset)
                d_first = _first_disp(pm, ci, cf, L, te, Z0, scratch, zn_offset)
                wall_z = _state(pm, ci, cf, L, te, scratch2, zn_offset, vbuf, zbuf)
                zbuf[nL - 1] = zc
                _state(pm, ci, cf, R, te, scratch2, zn_offset, vbuf[nL:], zbuf[nL:])
                d_last = d_first
                for i in range(1, nM):
                    d_last -= zbuf[i - 1] - Z0[aL + i]
                _retire(ci, cf, key, heap, pos, hn, L, pool_head, pool_next, free_slots, ints, size_steps)
                _retire(ci, cf, key, heap, pos, hn, R, pool_head, pool_next, free_slots, ints, size_steps)
                Mg = _make(pm, ci, cf, aL, bR, te, d_first, d_last, zbuf[: nM - 1], vbuf[:nM],
                           wall_z, owner, armed_open, zprev, sprev, M, K, pool_head, pool_next,
                           free_slots, ints, fl)  # fmt: skip
                if aL > 0:
                    checked[aL] = min(checked[aL], te)
                if bR + 1 < N:
                    checked[bR + 1] = min(checked[bR + 1], te)
                _log(ev_t, ev_c, ev_k, ev_f, ints, te, c, 1, 0.0)
                ints[I_CLOSE] += 1
                _set_key(cf, ci, key, heap, pos, hn, Mg, t_end)
                _after_create(pm, ci, cf, key, heap, pos, hn, Mg, owner, checked, Z0, scratch, fl, ints)
            if ints[I_FLAG] < 0:
                return FAILED
            continue
        _step(pm, ci, cf, s, owner, armed_open, armed_max, zprev, sprev, hitf, M, K, Z0, scratch, tbuf,
              hq, ints, fl, ev_t, ev_c, ev_k, ev_f)  # fmt: skip
        if ints[I_FLAG] < 0:
            return FAILED
        _set_key(cf, ci, key, heap, pos, hn, s, t_end)
        _check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints)
    return DONE


@numba.njit(cache=True)
def final_velocities(pm, ci, cf, owner, t_end, scratch, vbuf, zbuf, zn_offset, out):
    N = owner.size
    i = 0
    while i < N:
        s = owner[i]
        n = ci[s, CI_B] - ci[s, CI_A] + 1
        _state(pm, ci, cf, s, t_end, scratch, zn_offset, vbuf, zbuf)
        out[i : i + n] = vbuf[:n]
        i += n


class Engine:
    def __init__(self, case, t_end):
        system = build_system(case)
        self.system = system
        N = self.N = system.n
        rtol, az, av, aj = tolerances(system, case.reference)
        self.rtol, self.az, self.av, self.aj = rtol, az, av, aj
        self.fused = fused_prediction_ok()
        self.t_end = t_end
        self.solvers = []  # DirectCVODE objects, kept alive
        cap_slots = N + 8
        self.pm = np.zeros((64, 4), dtype=np.uint64)
        self.pool_head = np.full(N + 2, -1, dtype=np.int64)
        self.pool_next = np.full(64, -1, dtype=np.int64)
        self.ci = np.zeros((cap_slots, NCI), dtype=np.int64)
        self.cf = np.full((cap_slots, NCF), INF)
        self.key = np.full(cap_slots, INF)
        self.heap = np.zeros(cap_slots, dtype=np.int64)
        self.pos = np.full(cap_slots, -1, dtype=np.int64)
        self.hn = np.zeros(1, dtype=np.int64)
        self.free_slots = np.arange(cap_slots, dtype=np.int64)[::-1].copy()
        self.owner = np.zeros(N, dtype=np.int64)
        self.checked = np.zeros(N + 1)
        self.armed_open = np.zeros(N, dtype=np.int8)
        self.armed_max = np.zeros(N, dtype=np.int8)
        self.zprev = np.zeros((2, N))
        self.sprev = np.zeros((2, N))
        self.hitf = np.zeros(N, dtype=np.int8)
        self.M = system.mass.copy()
        self.K = system.stiffness.copy()
        self.Z0 = system.overlap0.copy()
        self.scratch = np.zeros(2 * N + 1)
        self.scratch2 = np.zeros(2 * N + 1)
        self.vbuf = np.zeros(N)
        self.zbuf = np.zeros(N)
        self.tbuf = np.zeros(1)
        self.hq = np.zeros(2)
        self.ints = np.zeros(16, dtype=np.int64)
        self.ints[I_FREE_SLOT] = cap_slots
        self.fl = np.zeros(24)
        self.fl[F_T_END] = t_end
        self.fl[F_T_OUT] = time_cap(system)
        self.fl[F_EPS] = az
        self.fl[F_EPS_TRACK] = 100.0 * az
        self.fl[F_EPS_SPEED] = av
        cap_ev = max(1 << 20, 8 * N)
        self.ev = [np.zeros(cap_ev), np.zeros(cap_ev, dtype=np.int64),
                   np.zeros(cap_ev, dtype=np.int64), np.zeros(cap_ev)]  # fmt: skip
        self.events = []
        self.size_steps = np.zeros(N + 1, dtype=np.int64)
        self.n_mem = 0
        self.add_memory(N)
        self.add_memory(N)
        self.fl[F_ZN] = self.solvers[0].zn_offset
        z = self.Z0
        d_last = -(z[1:] - z[1:]).sum()
        s = _make(self.pm, self.ci, self.cf, 0, N - 1, 0.0, 0.0, d_last, z[1:].copy(),
                  system.velocity0.copy(), z[0], self.owner, self.armed_open, self.zprev,
                  self.sprev, self.M, self.K, self.pool_head, self.pool_next, self.free_slots,
                  self.ints, self.fl)  # fmt: skip
        self.armed_max[:] = 0
        _set_key(self.cf, self.ci, self.key, self.heap, self.pos, self.hn, s, t_end)

    def add_memory(self, n):
        n_state = 2 * n + 1
        atol = np.empty(n_state)
        atol[0] = self.aj
        atol[1::2] = self.az
        atol[2::2] = self.av
        params = pack_params(np.ones(n), np.ones(n), np.ones(n), np.zeros(n), 0.0)
        cv = DirectCVODE(
            params, n_state, method="Adams", rtol=self.rtol, atol=atol, t0=0.0,
            y0=np.zeros(n_state), nonlinear_solver="fixedpoint", max_order=8,
            fused_prediction=self.fused, fast_norm=True,
        )  # fmt: skip
        cv.lib["CVodeSetMaxNumSteps"](cv.mem, 100_000_000)
        self.solvers.append(cv)
        m = self.n_mem
        if m >= self.pm.shape[0]:
            self.pm = np.concatenate([self.pm, np.zeros_like(self.pm)])
            self.pool_next = np.concatenate([self.pool_next, np.full(len(self.pool_next), -1)])
        self.pm[m] = (cv.mem.value, cv.y, cv.y_view.ctypes.data, params.ctypes.data)
        self.pool_next[m] = self.pool_head[n]
        self.pool_head[n] = m
        self.n_mem += 1

    def run(self):
        while True:
            status = run(
                self.pm, self.pool_head, self.pool_next, self.ci, self.cf, self.key, self.heap,
                self.pos, self.hn, self.free_slots, self.owner, self.checked, self.armed_open,
                self.armed_max, self.zprev, self.sprev, self.hitf, self.M, self.K, self.Z0, self.scratch,
                self.scratch2, self.vbuf, self.zbuf, self.tbuf, self.hq, self.ints, self.fl,
                *self.ev, self.size_steps,
            )  # fmt: skip
            if status == DONE:
                break
            if status == NEED_MEMORY:
                self.add_memory(int(self.ints[I_NEED]))
                self.add_memory(int(self.ints[I_NEED]))
            elif status == FLUSH_EVENTS:
                self.flush()
            else:
                raise RuntimeError(f"CVODE flag {self.ints[I_FLAG]}")
        self.flush()
        # steps of the clusters still alive
        for s in np.nonzero(self.ci[:, CI_ALIVE])[0]:
            n = self.ci[s, CI_B] - self.ci[s, CI_A] + 1
            self.size_steps[min(n, self.N)] += self.ci[s, CI_STEPS]
        out = np.empty(self.N)
        final_velocities(self.pm, self.ci, self.cf, self.owner, self.t_end, self.scratch,
                         self.vbuf, self.zbuf, int(self.fl[F_ZN]), out)  # fmt: skip
        return out

    def flush(self):
        k = int(self.ints[I_NEV])
        self.events.append(tuple(a[:k].copy() for a in self.ev))
        self.ints[I_NEV] = 0


from hertzode.model import contact_rates  # noqa: E402  (used in _step)


def main():
    n = int(sys.argv[1])
    case = chain_case(n)
    system = build_system(case)
    if len(sys.argv) > 2 and sys.argv[2] != "end":
        t_end = float(sys.argv[2])
    else:
        t_end = None
    ref = None
    if t_end is None or len(sys.argv) > 3:
        from hertzode.reference import solve_reference

        t0 = time.perf_counter()
        ds = solve_reference(chain_case(n, end=t_end))
        ref = ds.final_velocity.values
        print(f"hertzode: {time.perf_counter() - t0:.2f} s, {ds.attrs['count_steps']} steps, "
              f"{ds.attrs['count_events']} events, ends at {ds.attrs['end_time']!r} s")  # fmt: skip
        if t_end is None:
            t_end = float(ds.attrs["end_time"])
    warm = Engine(chain_case(3), 1e-5)
    warm.run()
    eng = Engine(case, t_end)
    t0 = time.perf_counter()
    v = eng.run()
    wall = time.perf_counter() - t0
    ev = [np.concatenate(x) for x in zip(*eng.events)] if eng.events else [np.zeros(0)] * 4
    steps = eng.size_steps
    print(
        f"N={n} T={t_end:.6g}: clusters {wall:.2f} s, steps {int(steps.sum())}, "
        f"grain-steps {(steps * np.arange(steps.size)).sum():.3g}, clusters made "
        f"{eng.ints[I_CREATED]}, memories {eng.n_mem}, openings {eng.ints[I_OPEN]}, "
        f"closings {eng.ints[I_CLOSE]}, maxima {eng.ints[I_MAXIMA]}, events {ev[0].size}"
    )
    print("  pass A: small %.2f, >=10 %.2f; detailed: small %.2f, >=10 %.2f" % tuple(eng.fl[12:16]))
    print("  CVode seconds: small %.2f, >=10 %.2f; rest of step: small %.2f, >=10 %.2f" % tuple(eng.fl[8:12]))
    for lo, hi in ((1, 10), (10, 50), (50, 200), (200, 1000), (1000, 10**9)):
        m = (np.arange(steps.size) >= lo) & (np.arange(steps.size) < hi)
        print(f"  size {lo}-{min(hi, n) - 1}: steps {int(steps[m].sum())}")
    if ref is not None:
        print("vs hertzode: max |dv|/v0", np.abs(v - ref).max() / np.abs(system.velocity0).max())
    return eng, v


if __name__ == "__main__":
    main()
