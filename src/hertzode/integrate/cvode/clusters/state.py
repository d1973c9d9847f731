"""Where a cluster is at a time inside its last step: rows of its state on CVODE's
interpolant, the displacements of its end grains, the overlap of the contact between two
clusters, and the whole chain's state assembled from every cluster's.

Velocities follow the model's convention (:func:`hertzode.model.system.rhs`): a grain's
velocity is ``v0 - g t + u``, ``v0`` the anchor in its memory's parameters, ``g`` the
gravity (toward the wall, so against the positive direction), ``u`` its velocity state
and ``t`` CVODE's own time; a cluster made at t_m with velocities v gets the anchor
``v + g t_m``.  A free grain made at t0 with velocity v falls in closed form: velocity
``v - g (t - t0)``, displacement ``d0 + v (t - t0) - g (t - t0)^2 / 2``.  Without
gravity every expression is the one without its gravity terms, operation for operation.
"""

from __future__ import annotations

import numba

from ..handle import capacity_of, interp, params, row_integral, state
from .layout import (
    CF_D0,
    CF_G,
    CF_H,
    CF_J0,
    CF_T,
    CF_TP,
    CF_U,
    CF_UP,
    CF_VEL,
    CF_Y10,
    CI_A,
    CI_B,
    CI_MEM,
    CI_Q,
    CI_STEPS,
    I_INTERP,
)


@numba.njit(cache=True)
def slot_params(pm, ci, s):
    """The parameter block of slot s's memory, and the memory's grains nc."""
    hd = pm[ci[s, CI_MEM]]
    nc = capacity_of(hd)
    return params(hd, 2 + 4 * nc), nc


@numba.njit(cache=True)
def slot_rows(pm, ci, cf, s, t, lo, hi, out, ints):
    """Rows lo..hi-1 of solver slot s's state at t (inside its last step) into out."""
    hd = pm[ci[s, CI_MEM]]
    ints[I_INTERP] += 1
    if ci[s, CI_STEPS] == 0:
        y = state(hd, hi)
        for i in range(lo, hi):
            out[i] = y[i]
        return
    interp(hd, t, cf[s, CF_T], cf[s, CF_H], ci[s, CI_Q], lo, hi, out)


@numba.njit(cache=True)
def first_disp(pm, ci, cf, s, t, Z0, scratch, ints):
    """Displacement (m, away from the wall, from t = 0) of slot s's first grain at t."""
    if ci[s, CI_MEM] < 0:
        g = cf[s, CF_G]
        if g != 0.0:
            dt = t - cf[s, CF_T]
            return cf[s, CF_D0] + cf[s, CF_VEL] * dt - 0.5 * g * dt * dt
        return cf[s, CF_D0] + cf[s, CF_VEL] * (t - cf[s, CF_T])
    slot_rows(pm, ci, cf, s, t, 1, 2, scratch, ints)
    if ci[s, CI_A] == 0:
        return -(scratch[1] - Z0[0])
    return cf[s, CF_D0] - (scratch[1] - cf[s, CF_Y10])


@numba.njit(cache=True)
def last_disp(pm, ci, cf, s, t, Z0, scratch, ints):
    """Displacement of slot s's last grain at t: its value at the start of the last
    step plus the integral of the grain's velocity over CVODE's interpolant, O(q)."""
    a, b = ci[s, CI_A], ci[s, CI_B]
    if ci[s, CI_MEM] < 0 or a == b:
        return first_disp(pm, ci, cf, s, t, Z0, scratch, ints)
    p, nc = slot_params(pm, ci, s)
    v0 = p[1 + 3 * nc + b - a]
    g = p[1 + 4 * nc]
    if ci[s, CI_STEPS] == 0:
        if g != 0.0:
            return cf[s, CF_U] + _anchor_path(v0, g, cf[s, CF_T], t)
        return cf[s, CF_U] + v0 * (t - cf[s, CF_T])
    row = 2 * (b - a + 1)
    hd = pm[ci[s, CI_MEM]]
    ints[I_INTERP] += 1
    # (the velocity state is relative to the anchor: its integral plus the anchor's)
    integral = row_integral(hd, row, t, cf[s, CF_T], cf[s, CF_H], ci[s, CI_Q])
    if g != 0.0:
        return cf[s, CF_UP] + integral + _anchor_path(v0, g, cf[s, CF_TP], t)
    return cf[s, CF_UP] + integral + v0 * (t - cf[s, CF_TP])


@numba.njit(cache=True, inline="always")
def _anchor_path(v0, g, t0, t):
    """The integral of the anchor velocity v0 - g t from t0 to t, m."""
    dt = t - t0
    return (v0 - g * t0) * dt - 0.5 * g * dt * dt


@numba.njit(cache=True)
def overlap(pm, ci, cf, c, t, L, R, Z0, scratch, ints):
    """Overlap (m) at t of contact c between slot L's last grain and slot R's first."""
    dl = last_disp(pm, ci, cf, L, t, Z0, scratch, ints)
    dr = first_disp(pm, ci, cf, R, t, Z0, scratch, ints)
    return Z0[c] - (dr - dl)


@numba.njit(cache=True)
def slot_state(pm, ci, cf, s, t, out, v, z, ints):
    """Velocities (v[0:n], m/s) and inner overlaps (z[0:n-1], m) of slot s at t; returns
    (wall overlap, wall impulse) (zeros away from the wall)."""
    n = ci[s, CI_B] - ci[s, CI_A] + 1
    g = cf[s, CF_G]
    if ci[s, CI_MEM] < 0:
        v[0] = cf[s, CF_VEL] - g * (t - cf[s, CF_T]) if g != 0.0 else cf[s, CF_VEL]
        return 0.0, 0.0
    slot_rows(pm, ci, cf, s, t, 0, 2 * n + 1, out, ints)
    p, nc = slot_params(pm, ci, s)
    for i in range(n):
        if g != 0.0:
            v[i] = (p[1 + 3 * nc + i] - g * t) + out[2 + 2 * i]
        else:
            v[i] = p[1 + 3 * nc + i] + out[2 + 2 * i]
        if i > 0:
            z[i - 1] = out[1 + 2 * i]
    if ci[s, CI_A] == 0:
        return out[1], cf[s, CF_J0] + out[0]
    return 0.0, 0.0


@numba.njit(cache=True)
def assemble(pm, ci, cf, owner, t, V0, Z0, scratch, vbuf, zbuf, ints, y):
    """The whole chain's state at t (hertzode's layout: velocities from the system's
    anchor V0 - g t) into y."""
    N = owner.size
    i = 0
    y[0] = 0.0
    while i < N:
        s = owner[i]
        g = cf[s, CF_G]
        n = ci[s, CI_B] - ci[s, CI_A] + 1
        wz, j = slot_state(pm, ci, cf, s, t, scratch, vbuf, zbuf, ints)
        if i == 0:
            y[0] = j
            y[1] = wz
        else:  # the contact with the cluster before
            y[1 + 2 * i] = overlap(pm, ci, cf, i, t, owner[i - 1], s, Z0, scratch, ints)
        for k in range(n):
            if g != 0.0:
                y[2 + 2 * (i + k)] = vbuf[k] - (V0[i + k] - g * t)
            else:
                y[2 + 2 * (i + k)] = vbuf[k] - V0[i + k]
            if k > 0:
                y[1 + 2 * (i + k)] = zbuf[k - 1]
        i += n
