"""The compiled scheduler: the cluster whose next step starts earliest takes it, or its
pending event (an opening: a split; a closing: a join; the wall contact: a restart) is
taken, until every cluster has reached the end time or Python is needed."""

from __future__ import annotations

import numba

from ...events import CLOSE, FORCE_MAXIMUM, OPEN
from .boundaries import (
    after_create,
    check_boundary,
    check_neighbours,
    set_key,
)
from .heap import heap_set
from .layout import (
    CF_CLOSE_L,
    CF_CLOSE_R,
    CF_OPEN_T,
    CF_T,
    CHK_T,
    CI_A,
    CI_ALIVE,
    CI_B,
    CI_GEN,
    CI_MEM,
    CI_OPEN_J,
    CI_PARTNER_L,
    CI_PARTNER_R,
    CI_PGEN_L,
    CI_PGEN_R,
    DONE,
    F_DRIFT,
    F_EPS_SPEED,
    F_GRAVITY,
    F_T_END,
    F_T_NOW,
    F_T_SAMPLE,
    FAILED,
    FLUSH_EVENTS,
    I_FLAG,
    I_KEEP_STATES,
    I_LAST_STATUS,
    I_NES,
    I_NEV,
    I_SOLVERS,
    I_WALL_CLOSED,
    INF,
    MAYBE_OVER,
    MAYBE_OVER_SOLVERS,
    NEED_MEMORY,
    PAUSE,
    SAMPLE,
    TENT_LIST,
    capacity,
)
from .lifecycle import (
    commit_maxima,
    keep_state,
    log_event,
    make,
    pool_short,
    retire,
)
from .state import first_disp, last_disp, overlap, slot_state
from .step import reanchor, step_slot


@numba.njit(cache=True)
def _hold_maxima(ci, s, tent_t, tent_n, mkey, mheap, mpos, mhn):
    """The force maxima slot s's step has just found (every one it holds: its earlier
    ones were committed before the step) wait in ``mkey`` for their states."""
    k = tent_n[s, 0]
    if k <= TENT_LIST:
        for r in range(k):
            c = tent_n[s, 1 + r]
            heap_set(mkey, mheap, mpos, mhn, c, tent_t[c])
    else:
        for c in range(ci[s, CI_A], ci[s, CI_B] + 1):
            if tent_t[c] < INF:
                heap_set(mkey, mheap, mpos, mhn, c, tent_t[c])


@numba.njit(cache=True)
def run(pm, pool_head, pool_next, ci, cf, key, heap, pos, hn, free_slots, owner, checked,
         armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, M, K, Z0, V0, scratch, scratch2,
         vbuf, zbuf, tbuf, hq, ints, fl, ev_t, ev_c, ev_k, ev_f, es_y, es_t, es_c, es_k, mkey,
         mheap, mpos, mhn):  # fmt: skip
    """:func:`_scheduler`, its status kept in ``ints[I_LAST_STATUS]`` (so that an
    interrupt arriving as it returns still knows what it returned)."""
    status = _scheduler(pm, pool_head, pool_next, ci, cf, key, heap, pos, hn, free_slots,
                        owner, checked, armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n,
                        M, K, Z0, V0, scratch, scratch2, vbuf, zbuf, tbuf, hq, ints, fl, ev_t,
                        ev_c, ev_k, ev_f, es_y, es_t, es_c, es_k, mkey, mheap, mpos,
                        mhn)  # fmt: skip
    ints[I_LAST_STATUS] = status
    return status


@numba.njit(cache=True)
def _scheduler(pm, pool_head, pool_next, ci, cf, key, heap, pos, hn, free_slots, owner, checked,
         armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, M, K, Z0, V0, scratch, scratch2,
         vbuf, zbuf, tbuf, hq, ints, fl, ev_t, ev_c, ev_k, ev_f, es_y, es_t, es_c, es_k, mkey,
         mheap, mpos, mhn):  # fmt: skip
    """The scheduler: runs until every cluster has reached ``fl[F_T_END]`` (DONE) or
    Python is needed (the other statuses; ``fl[F_T_NOW]`` then holds the time).

    With ``ints[I_KEEP_STATES]`` the chain's state at every event goes to the buffer
    ``es_*`` (:func:`~.lifecycle.keep_state`): at an opening or closing once it is taken
    (every cluster's key, so its last step, reaches its time), at a force maximum once
    the scheduler's lowest key reaches the maximum's time (``mkey``, an indexed heap of
    contacts by the time of the maximum each holds): then no cluster has stepped beyond
    it yet, and every one has reached it."""
    t_end = fl[F_T_END]
    eps_speed = fl[F_EPS_SPEED]
    keep = ints[I_KEEP_STATES] != 0
    N = owner.size
    room = ev_t.size - 4 * N - 16
    loops = 0
    while True:
        s = heap[0] if hn[0] > 0 else -1
        k = key[s] if s >= 0 else INF
        if keep and mhn[0] > 0:
            c = mheap[0]
            tm = mkey[c]
            if tm <= k and tm <= t_end:
                if ints[I_NES] >= es_t.size:
                    fl[F_T_NOW] = tm
                    return FLUSH_EVENTS
                if tent_t[c] == tm:  # (still held: not dropped by a restart before it)
                    keep_state(pm, ci, cf, owner, tm, c, FORCE_MAXIMUM, V0, Z0, scratch, vbuf,
                               zbuf, ints, es_y, es_t, es_c, es_k)  # fmt: skip
                heap_set(mkey, mheap, mpos, mhn, c, INF)
                continue
        if s < 0:
            break
        if k > t_end:
            break  # (an event at the end time itself is taken, as by the direct backend)
        if k >= fl[F_T_SAMPLE]:
            fl[F_T_NOW] = fl[F_T_SAMPLE]
            return SAMPLE
        if ints[I_NEV] > room or (keep and ints[I_NES] >= es_t.size):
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
            commit_maxima(ci, s, INF, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
                           ints)  # fmt: skip
            step_slot(pm, ci, cf, s, armed_max, zprev, sprev, hitf, tent_t, tent_f, tent_n, Z0,
                  scratch, tbuf, hq, ints, fl)  # fmt: skip
            if ints[I_FLAG] < 0:
                fl[F_T_NOW] = cf[s, CF_T]
                return FAILED
            if keep:
                _hold_maxima(ci, s, tent_t, tent_n, mkey, mheap, mpos, mhn)
            if fl[F_DRIFT] < INF:
                reanchor(pm, ci, s, fl[F_DRIFT], ints)
            set_key(cf, ci, key, heap, pos, hn, s, t_end)
            check_neighbours(pm, ci, cf, key, heap, pos, hn, s, owner, checked, Z0, scratch, fl,
                              ints)  # fmt: skip
            continue
        a, b = ci[s, CI_A], ci[s, CI_B]
        n = b - a + 1
        if to == te and ci[s, CI_OPEN_J] == 0:
            # the wall contact opens or closes: restart the wall's cluster
            if pool_short(pm, pool_head, pool_next, n, 1, ci[s, CI_MEM], ints):
                return NEED_MEMORY
            wz, j0 = slot_state(pm, ci, cf, s, te, scratch2, vbuf, zbuf, ints)
            d_last = last_disp(pm, ci, cf, s, te, Z0, scratch, ints)
            commit_maxima(ci, s, te, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
                           ints)  # fmt: skip
            retire(pm, ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints)
            closing = ints[I_WALL_CLOSED] == 0
            ev_contact, ev_kind = 0, CLOSE if closing else OPEN
            log_event(ev_t, ev_c, ev_k, ev_f, ints, te, 0, ev_kind, 0.0)
            ints[I_WALL_CLOSED] = 1 if closing else 0
            W = make(pm, ci, cf, 0, b, te, -(wz - Z0[0]), d_last, zbuf[: n - 1], vbuf[:n], wz,
                      j0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            if closing and -vbuf[0] > eps_speed:
                armed_max[0] = 1
            if b + 1 < N:
                checked[CHK_T, b + 1] = max(checked[CHK_T, b + 1], te)
            set_key(cf, ci, key, heap, pos, hn, W, t_end)
            after_create(pm, ci, cf, key, heap, pos, hn, W, owner, checked, Z0, scratch, fl, ints)
        elif to == te:
            # contact j inside opens: split there
            j = ci[s, CI_OPEN_J]
            kk = j - a
            need_l, need_r = kk > 1 or a == 0, n - kk > 1
            same = need_l and need_r and capacity(kk) == capacity(n - kk)
            freed = ci[s, CI_MEM]
            if need_l and pool_short(pm, pool_head, pool_next, kk, 2 if same else 1, freed, ints):
                return NEED_MEMORY
            if need_r and pool_short(pm, pool_head, pool_next, n - kk, 2 if same else 1, freed,
                                      ints):  # fmt: skip
                return NEED_MEMORY
            wz, j0 = slot_state(pm, ci, cf, s, te, scratch2, vbuf, zbuf, ints)
            d_first = first_disp(pm, ci, cf, s, te, Z0, scratch, ints)
            d_split = d_first  # displacement of grain j
            for i in range(1, kk + 1):
                d_split -= zbuf[i - 1] - Z0[a + i]
            d_left = d_split + (zbuf[kk - 1] - Z0[j])
            d_last = d_split
            for i in range(kk + 1, n):
                d_last -= zbuf[i - 1] - Z0[a + i]
            commit_maxima(ci, s, te, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k, ev_f,
                           ints)  # fmt: skip
            retire(pm, ci, cf, key, heap, pos, hn, s, pool_head, pool_next, free_slots, ints)
            L = make(pm, ci, cf, a, j - 1, te, d_first, d_left, zbuf[: kk - 1], vbuf[:kk], wz,
                      j0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            R = make(pm, ci, cf, j, b, te, d_split, d_last, zbuf[kk : n - 1], vbuf[kk:n], 0.0,
                      0.0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            checked[CHK_T, j] = te
            # a closing held at an outer contact lies after te; if it goes stale (its
            # partner is gone), the new pieces are looked at from te, where they begin
            if a > 0:
                checked[CHK_T, a] = max(checked[CHK_T, a], te)
            if b + 1 < N:
                checked[CHK_T, b + 1] = max(checked[CHK_T, b + 1], te)
            ev_contact, ev_kind = j, OPEN
            log_event(ev_t, ev_c, ev_k, ev_f, ints, te, j, OPEN, 0.0)
            set_key(cf, ci, key, heap, pos, hn, L, t_end)
            set_key(cf, ci, key, heap, pos, hn, R, t_end)
            after_create(pm, ci, cf, key, heap, pos, hn, L, owner, checked, Z0, scratch, fl, ints)
            after_create(pm, ci, cf, key, heap, pos, hn, R, owner, checked, Z0, scratch, fl, ints)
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
                set_key(cf, ci, key, heap, pos, hn, s, t_end)
                check_boundary(pm, ci, cf, key, heap, pos, hn, c, owner, checked, Z0, scratch,
                                fl, ints)  # fmt: skip
                continue
            L, R = (P, s) if left else (s, P)
            a_l, b_r = ci[L, CI_A], ci[R, CI_B]
            n_l = ci[L, CI_B] - a_l + 1
            n_m = b_r - a_l + 1
            if pool_short(pm, pool_head, pool_next, n_m, 1, -1, ints):
                return NEED_MEMORY
            # the contact closes where its overlap is 0: a negative value here is the
            # round-off of a difference of displacements (which could reopen it at once)
            zc = max(0.0, overlap(pm, ci, cf, c, te, L, R, Z0, scratch, ints))
            d_first = first_disp(pm, ci, cf, L, te, Z0, scratch, ints)
            wz, j0 = slot_state(pm, ci, cf, L, te, scratch2, vbuf, zbuf, ints)
            zbuf[n_l - 1] = zc
            slot_state(pm, ci, cf, R, te, scratch2, vbuf[n_l:], zbuf[n_l:], ints)
            d_last = d_first
            for i in range(1, n_m):
                d_last -= zbuf[i - 1] - Z0[a_l + i]
            for X in (L, R):
                commit_maxima(ci, X, te, tent_t, tent_f, tent_n, armed_max, ev_t, ev_c, ev_k,
                               ev_f, ints)  # fmt: skip
                retire(pm, ci, cf, key, heap, pos, hn, X, pool_head, pool_next, free_slots, ints)
            G = make(pm, ci, cf, a_l, b_r, te, d_first, d_last, zbuf[: n_m - 1], vbuf[:n_m], wz,
                      j0, owner, zprev, sprev, M, K, pool_head, pool_next, free_slots, ints,
                      fl)  # fmt: skip
            if vbuf[n_l - 1] - vbuf[n_l] > eps_speed:
                armed_max[c] = 1  # as the direct backend arms an open contact approaching
            # the outer contacts: the joined cluster's motion after te is new, so look again
            # from te (a closing held there before goes stale through the generations)
            if a_l > 0:
                checked[CHK_T, a_l] = te
            if b_r + 1 < N:
                checked[CHK_T, b_r + 1] = te
            ev_contact, ev_kind = c, CLOSE
            log_event(ev_t, ev_c, ev_k, ev_f, ints, te, c, CLOSE, 0.0)
            set_key(cf, ci, key, heap, pos, hn, G, t_end)
            after_create(pm, ci, cf, key, heap, pos, hn, G, owner, checked, Z0, scratch, fl, ints)
        if ints[I_FLAG] < 0:
            fl[F_T_NOW] = te
            return FAILED
        if keep:  # (room for it was checked above)
            keep_state(pm, ci, cf, owner, te, ev_contact, ev_kind, V0, Z0, scratch, vbuf, zbuf,
                       ints, es_y, es_t, es_c, es_k)  # fmt: skip
        if ints[I_SOLVERS] <= MAYBE_OVER_SOLVERS and fl[F_GRAVITY] == 0.0:
            # few clusters left: the end test (a cluster of touching grains that move
            # apart at exactly the same speed never opens, yet the collision may be over;
            # never under gravity, where grains fall back: records.EndTest)
            fl[F_T_NOW] = te
            return MAYBE_OVER
    return DONE
