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

from ..model.contact import contact_force, damping_factor
from ..model.system import System, initial_closed
from .step_events import confirm_events, confirm_opening, event_threshold, hermite, track_contact

__all__ = [
    "ENDED",
    "EVENTS_FULL",
    "HALF_STEP",
    "IMPLICIT",
    "SAMPLES_DONE",
    "STEPS_DONE",
    "KernelState",
    "advance_steps",
]

#: return codes of :func:`advance_steps`: the steps asked for are done, the sample block
#: is done, the event arrays are nearly full, the collision is over
STEPS_DONE = 0
SAMPLES_DONE = 1
EVENTS_FULL = 2
ENDED = 3

#: codes of the velocities in a damped contact's force (:mod:`hertzode.integrate.verlet`,
#: "Damped contacts"): the half-step velocities v(t + dt/2), as LAMMPS; v(t + dt), solved
HALF_STEP = 0
IMPLICIT = 1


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
def _implicit_forces(h, mass, stiffness, damping, law, gravity, Z, V, q, force, c_work, r_work):
    """The forces at the overlaps ``Z[q]``, damped with the closing speeds of v(t + dt).

    The last half kick v_j = vh_j + h ((F_j - F_(j+1)) / m_j - g), with
    F_j = E_j + D_j (v_(j-1) - v_j), E_j = k_j z_j^(3/2) and D_j = a_j z_j^p (both 0 for
    an open contact; v_(-1) = 0 is the wall, F_N = 0), is linear in the new velocities:
    the tridiagonal system

        -s_j D_j v_(j-1) + (1 + s_j (D_j + D_(j+1))) v_j - s_j D_(j+1) v_(j+1)
            = vh_j + s_j (E_j - E_(j+1)) - h g,        s_j = h / m_j,

    diagonally dominant, solved by elimination (Thomas algorithm).  ``V[q]`` holds the
    half-step velocities vh and is left as it is; ``force[:N]`` receives
    :func:`~hertzode.model.contact.contact_force` at the solved closing speeds.
    ``c_work, r_work`` are work arrays, shape (N,).
    """
    n = mass.size
    # D_j into c_work, E_j into r_work
    for j in range(n):
        z = Z[q, j]
        if z > 0.0:
            c_work[j] = damping[j] * damping_factor(law, z)
            r_work[j] = contact_force(stiffness[j], 0.0, 0, z, 0.0)
        else:
            c_work[j] = 0.0
            r_work[j] = 0.0
    # forward elimination: row j's upper coefficient and right side, over the pivot
    c_prev = 0.0
    r_prev = 0.0
    for j in range(n):
        s = h / mass[j]
        d_j = c_work[j]
        e_j = r_work[j]
        d_next = c_work[j + 1] if j + 1 < n else 0.0
        e_next = r_work[j + 1] if j + 1 < n else 0.0
        lower = -s * d_j
        pivot = 1.0 + s * (d_j + d_next) - lower * c_prev
        c_prev = -s * d_next / pivot
        r_prev = (V[q, j] + s * (e_j - e_next) - h * gravity - lower * r_prev) / pivot
        c_work[j] = c_prev
        r_work[j] = r_prev
    # back substitution: v_j = r_j - c_j v_(j+1), into r_work
    v_next = 0.0
    for j in range(n - 1, -1, -1):
        v_next = r_work[j] - c_work[j] * v_next
        r_work[j] = v_next
    v_prev = 0.0
    for j in range(n):
        force[j] = contact_force(stiffness[j], damping[j], law, Z[q, j], v_prev - r_work[j])
        v_prev = r_work[j]


@numba.njit(cache=True)
def advance_steps(
    t_start,
    dt,
    n_steps,
    mass,
    stiffness,
    damping,
    law,
    damping_velocity,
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
    ``damping, law`` are the contacts' damping prefactors and the code of its power
    (:class:`hertzode.model.System`), ``damping_velocity`` :data:`HALF_STEP` or
    :data:`IMPLICIT`.  Returns a status code (:data:`STEPS_DONE` ...).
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
    implicit = law != 0 and damping_velocity == IMPLICIT
    work = np.empty((2, n)) if implicit else np.empty((2, 0))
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
        # kick, drift, and the forces at the new positions, damped with the closing
        # speeds of the half-step velocities (as LAMMPS: its forces are computed between
        # its two half kicks)
        d_prev = 0.0
        vh_prev = 0.0
        for j in range(n):
            vh = V[p, j] + h * A[p, j]
            V[q, j] = vh
            dj = D[p, j] + dt * vh
            D[q, j] = dj
            z = overlap0[j] - (dj - d_prev)
            Z[q, j] = z
            force[j] = contact_force(stiffness[j], damping[j], law, z, vh_prev - vh)
            d_prev = dj
            vh_prev = vh
        if implicit:
            _implicit_forces(
                h, mass, stiffness, damping, law, gravity, Z, V, q, force, work[0], work[1]
            )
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
        if check_end == 2 or (check_end == 1 and V[q, 0] >= 0.0):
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
        self.S[0, 0] = -system.velocity0[0]
        self.S[0, 1:] = system.velocity0[:-1] - system.velocity0[1:]
        # the forces at t = 0 with the initial closing speeds (LAMMPS's setup)
        f = np.array(
            [
                contact_force(k, a, system.damping_law, zz, w)
                for k, a, zz, w in zip(system.stiffness, system.damping, z, self.S[0], strict=True)
            ]
        )
        f = np.append(f, 0.0)
        self.V[0] = system.velocity0
        self.A[0] = (f[:-1] - f[1:]) / system.mass - system.gravity
        self.Z[0] = z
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
