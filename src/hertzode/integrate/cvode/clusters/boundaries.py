"""The contacts between clusters: when each slot next needs the scheduler (its key),
and the search for the closing of a contact between two clusters, as far as both have
gone.

That search interpolates both clusters at the end of the interval they have both
covered, after every step of either.  Between their events a cluster's end grains keep
within speed bounds fixed when it was made (:func:`~.lifecycle.speed_bounds`), so a
contact whose overlap at the last search of the same two clusters, plus the largest
closing speed their bounds allow times the time since, stays below minus
``fl[F_SKIP_GAP]`` cannot have closed: the search is skipped, and ``checked`` moves on
as a search that found the contact open would move it.  The events, states and samples
are those of the search at every step (tested); only the count of interpolations is
smaller."""

from __future__ import annotations

import numba

from .heap import heap_set
from .layout import (
    CF_CLOSE_L,
    CF_CLOSE_R,
    CF_G,
    CF_OPEN_T,
    CF_T,
    CF_VEL,
    CF_VMAX_B,
    CF_VMIN_A,
    CHK_L,
    CHK_R,
    CHK_T,
    CHK_T_REF,
    CHK_Z,
    CI_A,
    CI_B,
    CI_GEN,
    CI_MEM,
    CI_PARTNER_L,
    CI_PARTNER_R,
    CI_PGEN_L,
    CI_PGEN_R,
    EPS_CLOSE,
    F_SKIP_GAP,
    F_T_END,
    INF,
)
from .state import overlap


@numba.njit(cache=True)
def slot_key(cf, ci, s, t_end):
    """When slot s next needs the scheduler: its next step's start or a pending event."""
    k = INF
    if ci[s, CI_MEM] >= 0 and cf[s, CF_T] < t_end:
        k = cf[s, CF_T]
    return min(k, min(cf[s, CF_OPEN_T], min(cf[s, CF_CLOSE_L], cf[s, CF_CLOSE_R])))


@numba.njit(cache=True)
def set_key(cf, ci, key, heap, pos, hn, s, t_end):
    heap_set(key, heap, pos, hn, s, slot_key(cf, ci, s, t_end))


@numba.njit(cache=True)
def hold_closing(cf, ci, key, heap, pos, hn, L, R, tc, t_end):
    """Slot L (if it has a solver, else R) holds the closing of L and R at tc."""
    if ci[L, CI_MEM] >= 0:
        cf[L, CF_CLOSE_R] = tc
        ci[L, CI_PARTNER_R] = R
        ci[L, CI_PGEN_R] = ci[R, CI_GEN]
        set_key(cf, ci, key, heap, pos, hn, L, t_end)
    else:
        cf[R, CF_CLOSE_L] = tc
        ci[R, CI_PARTNER_L] = L
        ci[R, CI_PGEN_L] = ci[L, CI_GEN]
        set_key(cf, ci, key, heap, pos, hn, R, t_end)


@numba.njit(cache=True, inline="always")
def slot_stamp(ci, s):
    """Slot s and its generation in one number (a float that holds it exactly): two
    stamps are equal only for the same slot between the same two events."""
    return float(ci[s, CI_GEN] * ci.shape[0] + s)


@numba.njit(cache=True)
def check_boundary(pm, ci, cf, key, heap, pos, hn, c, owner, checked, Z0, scratch, fl, ints):
    """Look for the closing of contact c (between two clusters) after
    ``checked[CHK_T, c]``, as far as both clusters have gone (or skip the search if the
    speed bounds keep it open: module docstring)."""
    t_end = fl[F_T_END]
    L, R = owner[c - 1], owner[c]
    lo = checked[CHK_T, c]
    free_l, free_r = ci[L, CI_MEM] < 0, ci[R, CI_MEM] < 0
    if free_l and free_r:  # two free grains: z is linear in t (both fall alike)
        z = overlap(pm, ci, cf, c, lo, L, R, Z0, scratch, ints)
        rate = cf[L, CF_VEL] - cf[R, CF_VEL]
        g = cf[L, CF_G]
        if g != 0.0:  # (their velocities at lo)
            rate = (cf[L, CF_VEL] - g * (lo - cf[L, CF_T])) - (
                cf[R, CF_VEL] - g * (lo - cf[R, CF_T])
            )
        if rate > 0.0:
            tc = lo + max(0.0, -z) / rate
            if tc <= t_end:
                hold_closing(cf, ci, key, heap, pos, hn, L, R, tc, t_end)
        return
    hi = min(INF if free_l else cf[L, CF_T], min(INF if free_r else cf[R, CF_T], t_end))
    if hi <= lo:
        return
    stamp_l, stamp_r = slot_stamp(ci, L), slot_stamp(ci, R)
    if checked[CHK_L, c] == stamp_l and checked[CHK_R, c] == stamp_r:
        # the last search that interpolated saw these two slots: their bounds hold since
        # (an unbounded slot's are infinite)
        rate = cf[L, CF_VMAX_B] - cf[R, CF_VMIN_A]  # dz/dt is at most this, m/s
        if checked[CHK_Z, c] + rate * (hi - checked[CHK_T_REF, c]) < -fl[F_SKIP_GAP]:
            checked[CHK_T, c] = hi
            return
    z_hi = overlap(pm, ci, cf, c, hi, L, R, Z0, scratch, ints)
    if z_hi < EPS_CLOSE:
        checked[CHK_T, c] = hi
        checked[CHK_Z, c], checked[CHK_T_REF, c] = z_hi, hi
        checked[CHK_L, c], checked[CHK_R, c] = stamp_l, stamp_r
        return
    a, b = lo, hi
    if overlap(pm, ci, cf, c, lo, L, R, Z0, scratch, ints) >= 0.0:
        b = lo
    else:  # where the overlap crosses zero: z(a) < 0 <= z(b)
        for _ in range(200):
            m = 0.5 * (a + b)
            if m <= a or m >= b:
                break
            if overlap(pm, ci, cf, c, m, L, R, Z0, scratch, ints) < 0.0:
                a = m
            else:
                b = m
    hold_closing(cf, ci, key, heap, pos, hn, L, R, b, t_end)


@numba.njit(cache=True)
def check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints):
    if ci[s, CI_A] > 0:
        check_boundary(pm, ci, cf, key, heap, pos, hn, ci[s, CI_A], owner, checked, Z0,
                        scratch, fl, ints)  # fmt: skip
    if ci[s, CI_B] + 1 < owner.size:
        check_boundary(pm, ci, cf, key, heap, pos, hn, ci[s, CI_B] + 1, owner, checked, Z0,
                        scratch, fl, ints)  # fmt: skip


@numba.njit(cache=True)
def after_create(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints):
    """Boundaries of a new slot that no step of its own will check: those with free grains."""
    if ci[s, CI_MEM] < 0:
        check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl, ints)
        return
    a, b = ci[s, CI_A], ci[s, CI_B]
    if a > 0 and ci[owner[a - 1], CI_MEM] < 0:
        check_boundary(pm, ci, cf, key, heap, pos, hn, a, owner, checked, Z0, scratch, fl, ints)
    if b + 1 < owner.size and ci[owner[b + 1], CI_MEM] < 0:
        check_boundary(pm, ci, cf, key, heap, pos, hn, b + 1, owner, checked, Z0, scratch, fl,
                        ints)  # fmt: skip
