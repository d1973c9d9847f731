"""The compiled steps of velocity Verlet (:mod:`hertzode.integrate.verlet` tells the scheme).

:func:`advance_steps` takes up to a given number of steps, filling the samples whose
times it passes and recording the contact events between the step ends
(:mod:`hertzode.integrate.step_events`); it stops early when the event arrays are
nearly full, the sample block is done or the collision is over, and says which by its
return code.  :class:`KernelState` holds what it keeps between calls.
"""

from __future__ import annotations

import numba
import numpy as np

from ..model.contact import hertz_force
from ..model.system import System, initial_closed
from .step_events import confirm_events, confirm_opening, event_threshold, hermite, track_contact

__all__ = ["ENDED", "EVENTS_FULL", "SAMPLES_DONE", "STEPS_DONE", "KernelState", "advance_steps"]

#: return codes of :func:`advance_steps`: the steps asked for are done, the sample block
#: is done, the event arrays are nearly full, the collision is over
STEPS_DONE = 0
SAMPLES_DONE = 1
EVENTS_FULL = 2
ENDED = 3


@numba.njit(cache=True)
def _fill_sample(ts, t0, h, p, q, D, V, A, Z, S, W, J, velocity0, gravity, out):
    """State vector (model layout) at ``ts`` in the step [t0, t0 + h] into ``out``."""
    n = velocity0.size
    th = (ts - t0) / h
    th = min(max(th, 0.0), 1.0)
    out[0] = hermite(J[p], W[p], J[q], W[q], h, th)
    for j in range(n):
        out[1 + 2 * j] = hermite(Z[p, j], S[p, j], Z[q, j], S[q, j], h, th)
        v = hermite(V[p, j], A[p, j], V[q, j], A[q, j], h, th)
        out[2 + 2 * j] = v - (velocity0[j] - gravity * ts)


@numba.njit(cache=True)
def advance_steps(
    t_start,
    dt,
    n_steps,
    mass,
    stiffness,
    overlap0,
    velocity0,
    gravity,
    check_end,
    eps,
    D,
    V,
    A,
    Z,
    S,
    W,
    J,
    force,
    state,
    pending,
    zpeak,
    sample_t,
    sample_y,
    stop_when_sampled,
    ev_t,
    ev_c,
    ev_k,
    ev_f,
    ints,
):
    """Advance up to ``n_steps`` Verlet steps from ``t_start``; see
    :func:`hertzode.integrate.verlet.integrate_verlet`.

    Buffers ``D, V, A, Z, S`` (2, N) and ``W, J`` (2,) hold displacements, velocities,
    accelerations, overlaps, closing speeds, wall force and impulse at the last two step
    ends; ``ints = [current buffer, events written, samples written, steps taken]``.
    Returns a status code (:data:`STEPS_DONE` ...).
    """
    n = mass.size
    cur = ints[0]
    n_ev = ints[1]
    i_s = ints[2]
    n_samp = sample_t.size
    cap = ev_t.size
    h = 0.5 * dt
    flagged = np.empty(n, dtype=np.int64)
    flagged_bits = np.empty(n, dtype=np.int64)
    status = STEPS_DONE
    steps = 0
    while steps < n_steps:
        if n_ev + 2 * n + 1 > cap:
            status = EVENTS_FULL
            break
        p = cur
        q = 1 - cur
        t0 = t_start + steps * dt
        t1 = t_start + (steps + 1) * dt
        # kick, drift, and the forces at the new positions
        d_prev = 0.0
        for j in range(n):
            vh = V[p, j] + h * A[p, j]
            V[q, j] = vh
            dj = D[p, j] + dt * vh
            D[q, j] = dj
            z = overlap0[j] - (dj - d_prev)
            Z[q, j] = z
            force[j] = hertz_force(stiffness[j], z)
            d_prev = dj
        force[n] = 0.0
        W[q] = force[0]
        J[q] = J[p] + h * (W[p] + W[q])
        # kick, closing speeds, and the contacts' bookkeeping
        v_prev = 0.0
        n_flagged = 0
        for j in range(n):
            aj = (force[j] - force[j + 1]) / mass[j] - gravity
            A[q, j] = aj
            vj = V[q, j] + h * aj
            V[q, j] = vj
            S[q, j] = v_prev - vj
            v_prev = vj
            pending[j], zpeak[j], flags = track_contact(
                state[j] == 1, pending[j], zpeak[j], t0, dt, Z[p, j], Z[q, j], S[p, j], S[q, j]
            )
            if flags:
                flagged[n_flagged] = j
                flagged_bits[n_flagged] = flags
                n_flagged += 1
        # the flagged contacts' events, in contact order and from the same values (each
        # contact's depend on its own bookkeeping only): a call kept out of the loop
        # above leaves that loop its registers (measured 3 to 10 % faster)
        for c in range(n_flagged):
            j = flagged[c]
            n_ev = confirm_events(
                flagged_bits[c], j, event_threshold(eps, D, q, j), t0, dt, Z, S, A, p, q,
                stiffness, state, pending, zpeak, ev_t, ev_c, ev_k, ev_f, n_ev,
            )  # fmt: skip
        # samples in (t0, t1]
        while i_s < n_samp and sample_t[i_s] <= t1:
            _fill_sample(
                sample_t[i_s], t0, dt, p, q, D, V, A, Z, S, W, J, velocity0, gravity, sample_y[i_s]
            )
            i_s += 1
        cur = q
        steps += 1
        # the end of the collision
        if check_end and V[q, 0] >= 0.0:
            over = True
            for j in range(n):
                if Z[q, j] > 0.0:
                    over = False
                    break
            if over:
                for j in range(n - 1):
                    if V[q, j + 1] < V[q, j]:
                        over = False
                        break
            if over:
                for j in range(n):
                    n_ev = confirm_opening(
                        j, eps, state, pending, zpeak, ev_t, ev_c, ev_k, ev_f, n_ev
                    )
                status = ENDED
                break
        if stop_when_sampled and i_s >= n_samp:
            status = SAMPLES_DONE
            break
    ints[0] = cur
    ints[1] = n_ev
    ints[2] = i_s
    ints[3] = steps
    return status


class KernelState:
    """What :func:`advance_steps` keeps between calls: the last two step ends, the contact
    modes and their event bookkeeping (the arrays it takes, by those names).

    ``state_vector(system, t)`` is the state at the last step end ``t``, model layout."""

    def __init__(self, system: System) -> None:
        n = system.n
        self.D = np.zeros((2, n))
        self.V = np.zeros((2, n))
        self.A = np.zeros((2, n))
        self.Z = np.zeros((2, n))
        self.S = np.zeros((2, n))
        self.W = np.zeros(2)
        self.J = np.zeros(2)
        self.force = np.zeros(n + 1)
        z = system.overlap0.copy()
        f = np.array([hertz_force(k, zz) for k, zz in zip(system.stiffness, z, strict=True)])
        f = np.append(f, 0.0)
        self.V[0] = system.velocity0
        self.A[0] = (f[:-1] - f[1:]) / system.mass - system.gravity
        self.Z[0] = z
        self.S[0, 0] = -system.velocity0[0]
        self.S[0, 1:] = system.velocity0[:-1] - system.velocity0[1:]
        self.W[0] = f[0]
        # contact modes as the reference's
        self.state = initial_closed(system)
        self.pending = np.full(n, np.nan)
        self.zpeak = np.maximum(z, 0.0)
        self.ints = np.zeros(4, dtype=np.int64)

    def state_vector(self, system: System, t: float) -> np.ndarray:
        c = int(self.ints[0])
        y = np.empty(system.n_state)
        y[0] = self.J[c]
        y[1::2] = self.Z[c]
        y[2::2] = self.V[c] - (system.velocity0 - system.gravity * t)
        return y
