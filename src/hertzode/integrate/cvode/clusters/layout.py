"""The clusters engine's constants and the layout of its arrays: what the compiled
scheduler returns, the columns of its per-slot and per-memory tables, its scalars."""

from __future__ import annotations

import math

import numba

INF = math.inf
#: A closing between two clusters is a candidate once their overlap exceeds this (m):
#: above the error of a gap computed from displacements of millimetres.
EPS_CLOSE = 1e-15
#: Memories above this many grains hold a multiple of it (see the package docstring).
PAD = 32
#: The end test runs after every event once at most this many clusters of two grains
#: or more are left (it assembles the whole state: O(N))
MAYBE_OVER_SOLVERS = 4
#: Force maxima of a cluster's last step kept by contact, up to this many (then scanned)
TENT_LIST = 8

# what the scheduler returns
DONE, NEED_MEMORY, FLUSH_EVENTS, FAILED, SAMPLE, PAUSE, MAYBE_OVER = range(7)
# integer scalars (the ``ints`` array; I_KEEP_STATES: states at events are kept, I_NES:
# the rows of their buffer in use, I_REANCHORS: velocity anchors moved under gravity)
(I_NEED, I_NEV, I_FLAG, I_FREE_SLOT, I_STEPS, I_REINITS, I_RHS, I_INTERP, I_SOLVERS,
 I_LAST_STATUS, I_WALL_CLOSED, I_FAILED_SLOT, I_KEEP_STATES, I_NES, I_REANCHORS,
 NI) = range(16)  # fmt: skip
# float scalars (the ``fl`` array; F_GRAVITY: m/s^2 toward the wall, F_DRIFT: how far a
# cluster's velocity state may drift from its anchor under gravity, m/s; F_SKIP_GAP: the
# gap, m, a contact between clusters must keep by the speed bounds for its closing
# search to be skipped, boundaries.check_boundary)
(F_T_END, F_T_OUT, F_EPS_OPEN, F_EPS_TRACK, F_EPS_SPEED, F_RTOL, F_ATOL_J,
 F_EWT_PARAMS, F_T_SAMPLE, F_T_NOW, F_GRAVITY, F_DRIFT, F_SKIP_GAP, NF) = range(14)  # fmt: skip
# per slot, float columns of ``cf`` (CF_VEL: a free grain's velocity at CF_T; CF_G:
# gravity, m/s^2, as every slot's motion needs it; CF_VMIN_A, CF_VMAX_B: bounds, m/s, on
# the velocities of its first and last grains for as long as it lives,
# lifecycle.speed_bounds)
(CF_T, CF_TP, CF_D0, CF_Y10, CF_U, CF_UP, CF_VEL, CF_H, CF_OPEN_T, CF_CLOSE_L, CF_CLOSE_R,
 CF_J0, CF_G, CF_VMIN_A, CF_VMAX_B, NCF) = range(16)  # fmt: skip
# rows of ``checked``, per contact between clusters: the time up to which its closing was
# looked for; the overlap (m) found at the last search that interpolated, that search's
# time, and the two slots it interpolated (boundaries.slot_stamp; -1: none)
CHK_T, CHK_Z, CHK_T_REF, CHK_L, CHK_R, NCHK = range(6)
# per slot, integer columns of ``ci``
(CI_A, CI_B, CI_MEM, CI_STEPS, CI_GEN, CI_Q, CI_OPEN_J, CI_PARTNER_L, CI_PARTNER_R,
 CI_PGEN_L, CI_PGEN_R, CI_ALIVE, CI_PAR, NCI) = range(14)  # fmt: skip


@numba.njit(cache=True)
def capacity(n):
    """Grains of the memory a cluster of ``n`` grains runs in."""
    return n if n <= PAD else PAD * ((n + PAD - 1) // PAD)
