"""An independent integrator of the Hertz chain, for tests only (not part of hertzode).

Written apart from :mod:`hertzode.model` and :mod:`hertzode.integrate.reference` so that the two
can be checked against each other: another state (overlaps and closing speeds of every
contact, and the wall impulse), another method (scipy's explicit DOP853, or Radau), its
own event scan and root location (Illinois regula falsi on the step's dense output) and
its own treatment of the precursor ahead of the wave (a contact closed at the start is
armed for an opening only once its overlap has exceeded ``arm_frac`` L; a contact closed
by an event is armed at once).  Grain velocities (positive away from the wall) are
recovered as v_1 = -s_0, v_(j+1) = v_j - s_j.

Contact modes: z >= 0 counts as the closed side, z < 0 as the open side.  An opening is
a step from z >= 0 to z < 0 of an armed closed contact, a closing a step from z < 0 to
z >= 0 of an open one.  Each is located by :func:`crossing`, which keeps a bracket and
returns its end on the new side, so the restart state is on the right side of z = 0 by
construction: a contact that has just opened starts from z < 0 and its next closing is a
sign change strictly later, whatever the step that follows (a step from z = 0 across a
short dip below 0 and back would otherwise log a closing at the instant of the opening).
A force maximum is where the closing speed s of a closed contact falls through 0: a
sign change between two step ends, or, inside one step, a top of s above 0 where s is
<= 0 at both ends but its rate falls through 0 (a minimum and a maximum of the force
within one step), or a bottom of s at or below 0 where s is > 0 at both ends but its
rate rises through 0 (a maximum and a minimum): the rate's root and then s's are
located on the dense output.
The event list is checked before it is returned: each contact's openings and closings
alternate, never two at one instant (``tests/event_checks.py``).

Damping (``damping = (a, law)``, for damped chains): the contact force is
F_j = k_j z^(3/2) + a_j z^p s_j with p = 0, 1/2 or 1/4 for ``law`` 1, 2 or 3 (the
codes of :mod:`hertzode.model.damping`), written here from the formula, and the energy
each contact dissipates, the integral of (F_j - k_j z^(3/2)) s_j, is integrated as
``n`` more state components, so that kinetic + elastic + gravitational + dissipated
energy is a conserved sum (``energy_err``).  With the limit bit (4) in ``law`` a
negative force is set to 0, and the kinks where the unlimited force G crosses zero
with z > 0 are located (Illinois on the dense output, as the openings) and restarted
at: kind 4 (unload: G falls through 0) and 5 (reload: it rises through 0).

At rtol 3e-14 its final velocities on the paper's 20-grain chain change by 1.6e-13 v0
when rtol or atol change, and DOP853 and Radau agree to 2.3e-13 v0.
"""

import math
import typing

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq

from event_checks import alternation_error


def crossing(f, a, fa, b, fb):
    """Where ``f`` changes side between ``a`` (``f(a) = fa``) and ``b`` (``f(b) = fb``).

    The side of a value is ``value >= 0`` (closed) or ``value < 0`` (open); ``fa`` and
    ``fb`` lie on different sides.  Illinois regula falsi with bisection, keeping the
    bracket, until its ends are adjacent floats; returns ``(t, f(t))`` at the end on the
    side of ``fb``, so the state there is on the new side by construction.
    """
    side_a = fa >= 0
    assert side_a != (fb >= 0), (a, fa, b, fb)
    keep = 0
    for _ in range(400):
        if np.nextafter(a, b) == b:
            break
        if keep >= 2:  # the same end kept twice: bisect
            t = 0.5 * (a + b)
            keep = 0
        else:
            t = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not (min(a, b) < t < max(a, b)):
                t = 0.5 * (a + b)
        ft = f(t)
        if (ft >= 0) == side_a:
            a, fa = t, ft
            keep = keep + 1
        else:
            b, fb = t, ft
            keep = 0
    return b, fb


class Oracle:
    """A chain: masses (kg), radii (m), stiffnesses k_j (N/m^1.5; j = 0 the wall),
    initial velocities (m/s, positive away from the wall), initial overlaps (m) and
    gravity toward the wall (m/s^2); ``wall=False``: no wall (k_0 must be 0 and contact
    0 far open), so that grain 1 may end moving either way."""

    #: the power p of eta(z) = a z^p for each damping law code
    POWERS: typing.ClassVar[dict[int, float]] = {1: 0.0, 2: 0.5, 3: 0.25}

    def __init__(self, m, R, k, v_init, z_init, g=0.0, damping=None, wall=True):
        self.m = np.asarray(m, float)
        self.R = np.asarray(R, float)
        self.k = np.asarray(k, float)
        self.v_init = np.asarray(v_init, float)  # positive away from wall
        self.z_init = np.asarray(z_init, float)
        self.g = float(g)
        self.wall = bool(wall)
        self.n = len(self.m)
        n = self.n
        a, law = (np.zeros(n), 0) if damping is None else damping
        self.a = np.broadcast_to(np.asarray(a, float), (n,)).copy()
        self.damped = law != 0
        self.p = self.POWERS.get(law & 3, 0.0)
        self.limit = bool(law & 4)
        self.nd = n if self.damped else 0  # dissipated energy of each contact, J
        kg = np.median(self.k[1:]) if n > 1 else None
        self.vref = np.max(np.abs(self.v_init))
        mref = np.median(self.m)
        kk = kg if kg is not None else self.k[0]
        self.L = (5 * mref * self.vref**2 / (4 * kk)) ** 0.4
        self.T = self.L / self.vref

    @classmethod
    def from_system(cls, system) -> "Oracle":
        """The chain of a :class:`hertzode.model.System` (parameters only)."""
        s = system
        damping = (s.damping, s.damping_law)
        return cls(
            s.mass, s.radius, s.stiffness, s.velocity0, s.overlap0, s.gravity, damping, s.wall
        )

    def forces(self, z, closed):
        zp = np.where(closed & (z > 0), z, 0.0)
        return self.k * zp * np.sqrt(zp)

    def rhs_factory(self, closed):
        n, m, g = self.n, self.m, self.g
        k = self.k

        a, p, damped, limit = self.a, self.p, self.damped, self.limit

        def f(t, y):
            z = y[1 : n + 1]
            s = y[n + 1 : 2 * n + 1]
            on = closed & (z > 0)
            zp = np.where(on, z, 0.0)
            F = k * zp * np.sqrt(zp)
            if damped:
                elastic = F
                F = F + np.where(on, a * zp**p * s, 0.0)
                if limit:
                    F = np.maximum(F, 0.0)
            Fn = np.empty(n)
            Fn[:-1] = F[1:]
            Fn[-1] = 0.0
            acc = (F - Fn) / m  # acceleration without gravity
            dy = np.empty(2 * n + 1 + n * damped)
            dy[0] = F[0]
            dy[1 : n + 1] = s
            ds = np.empty(n)
            ds[0] = -acc[0] + g
            ds[1:] = acc[:-1] - acc[1:]
            dy[n + 1 : 2 * n + 1] = ds
            if damped:
                dy[2 * n + 1 :] = (F - elastic) * s
            return dy

        return f

    def unlimited_force(self, z, s):
        """G = k z^(3/2) + a z^p s where z > 0 (else 0): the force before the limit."""
        zp = np.maximum(z, 0.0)
        return np.where(z > 0, self.k * zp**1.5 + self.a * zp**self.p * s, 0.0)

    def velocities(self, y):
        s = y[self.n + 1 : 2 * self.n + 1]
        return -np.cumsum(s)  # v_1 = -s_0, v_{j+1} = v_j - s_j

    def positions(self, y):
        z = y[1 : self.n + 1]
        sp = np.empty(self.n)
        sp[0] = self.R[0] - z[0]
        sp[1:] = self.R[:-1] + self.R[1:] - z[1:]
        return np.cumsum(sp)

    def energy(self, y):
        v = self.velocities(y)
        z = y[1 : self.n + 1]
        zp = np.maximum(z, 0)
        return (
            0.5 * np.sum(self.m * v**2)
            + np.sum(0.4 * self.k * zp**2.5)
            + self.g * np.sum(self.m * self.positions(y))
            + np.sum(y[2 * self.n + 1 :])  # dissipated (damped chains)
        )

    def initial_y(self):
        n = self.n
        y = np.zeros(2 * n + 1 + self.nd)
        y[1 : n + 1] = self.z_init
        v = self.v_init
        y[n + 1] = -v[0]
        y[n + 2 : 2 * n + 1] = v[:-1] - v[1:]
        return y

    def solve(
        self,
        rtol=1e-13,
        atol_fac=1e-3,
        t_end=None,
        sample_times=None,
        method=DOP853,
        arm_frac=1e-6,
        gap_frac=1e-9,
        max_track=1e-10,
        t_max=None,
    ):
        n = self.n
        L, vref = self.L, self.vref
        atol = np.empty(2 * n + 1 + self.nd)
        atol[0] = rtol * atol_fac * np.max(self.m) * vref
        atol[1 : n + 1] = rtol * atol_fac * L
        atol[n + 1 :] = rtol * atol_fac * vref
        atol[2 * n + 1 :] = rtol * atol_fac * np.sum(self.m) * vref**2
        closed = self.z_init >= 0
        unloaded = np.zeros(n, dtype=bool)  # (limit: z > 0 but no force)
        y = self.initial_y()
        t = 0.0
        armed = self.z_init > arm_frac * L  # precompressed contacts armed
        zpeak = np.maximum(self.z_init, 0.0)
        events = []  # (t, contact, kind) kind 1 close 2 open 3 max
        fmax = []  # (t, contact, force)
        samples = {}
        st = np.array([] if sample_times is None else sample_times, float)
        isamp = 0
        if t_max is None:
            t_max = 1e5 * self.T * (n + 10)
        t_bound = t_end if t_end is not None else t_max
        nsteps = 0
        ended = False
        if st.size and st[0] == 0.0:
            samples[0] = y.copy()
            isamp = 1
        while True:
            solver = method(self.rhs_factory(closed), t, y, t_bound, rtol=rtol, atol=atol)
            restart = False
            while solver.status == "running":
                t_old, y_old, f_old = solver.t, solver.y.copy(), solver.f.copy()
                msg = solver.step()
                if solver.status == "failed":
                    raise RuntimeError(msg)
                nsteps += 1
                t_new, y_new = solver.t, solver.y
                z0, z1 = y_old[1 : n + 1], y_new[1 : n + 1]
                s0, s1 = y_old[n + 1 : 2 * n + 1], y_new[n + 1 : 2 * n + 1]
                # z >= 0 is the closed side, z < 0 the open one (module docstring)
                opening = closed & armed & (z0 >= 0) & (z1 < 0)
                closing = (~closed) & (z0 < 0) & (z1 >= 0)
                tracked = closed & ~unloaded & (np.maximum(z0, z1) > max_track * L)
                maxc = tracked & (s0 > 0) & (s1 <= 0)
                # a minimum and a maximum of the force inside one step: the closing speed
                # is <= 0 at both ends but its rate goes from + to - (it may have risen
                # above 0 and fallen back: looked for on the dense output below)
                a0, a1 = f_old[n + 1 : 2 * n + 1], solver.f[n + 1 : 2 * n + 1]
                inner = tracked & (s0 <= 0) & (s1 <= 0) & (a0 > 0) & (a1 < 0)
                # and a maximum and a minimum inside one step: > 0 at both ends, its rate
                # from - to + (it may have fallen to <= 0 and risen again)
                bottom = tracked & (s0 > 0) & (s1 > 0) & (a0 < 0) & (a1 > 0)
                sol = None
                t_term = math.inf
                term = []
                if opening.any() or closing.any():
                    sol = solver.dense_output()
                    for j in np.flatnonzero(opening | closing):

                        def fz(tt, j=j, sol=sol):
                            return sol(tt)[1 + j]

                        tr, _ = crossing(fz, t_old, z0[j], t_new, z1[j])
                        term.append((tr, j, 2 if opening[j] else 1))
                if self.limit:
                    g0, g1 = self.unlimited_force(z0, s0), self.unlimited_force(z1, s1)
                    # (ahead of the wave, z and s are round-off: no kinks there)
                    both = closed & (z0 > 0) & (z1 > 0) & (np.maximum(z0, z1) > max_track * L)
                    unload = both & ~unloaded & (g0 > 0) & (g1 <= 0)
                    reload = both & unloaded & (g0 <= 0) & (g1 > 0)
                    if unload.any() or reload.any():
                        sol = solver.dense_output() if sol is None else sol
                    for j in np.flatnonzero(unload | reload):

                        def fg(tt, j=j, sol=sol):
                            yy = sol(tt)
                            g = self.unlimited_force(yy[1 : n + 1], yy[n + 1 : 2 * n + 1])
                            return g[j]

                        tr, _ = crossing(fg, t_old, g0[j], t_new, g1[j])
                        term.append((tr, j, 4 if unload[j] else 5))
                if term:
                    term.sort()
                    t_term = term[0][0]
                if maxc.any() or inner.any() or bottom.any():
                    sol = solver.dense_output() if sol is None else sol
                    # each maximum's bracket: the step where s > 0 at its start, from the
                    # top of s inside the step where it is <= 0 at both ends, up to the
                    # bottom of s inside the step where it is > 0 at both ends
                    brackets = [(j, t_old, t_new) for j in np.flatnonzero(maxc)]
                    for j in np.flatnonzero(inner | bottom):

                        def fa(tt, j=j, sol=sol, fun=solver.fun):  # (the step's own rhs)
                            return fun(tt, sol(tt))[n + 1 + j]

                        t_turn = brentq(fa, t_old, t_new, xtol=1e-300, rtol=8.9e-16, maxiter=200)
                        s_turn = sol(t_turn)[n + 1 + j]
                        if inner[j] and s_turn > 0.0:  # (else no extremum of the force)
                            brackets.append((j, t_turn, t_new))
                        elif bottom[j] and s_turn <= 0.0:
                            brackets.append((j, t_old, t_turn))
                    for j, lo, hi in brackets:

                        def fs(tt, j=j, sol=sol):
                            return sol(tt)[n + 1 + j]

                        tr = brentq(fs, lo, hi, xtol=1e-300, rtol=8.9e-16, maxiter=200)
                        if tr <= t_term:
                            zz = max(sol(tr)[1 + j], 0.0)
                            fmax.append((tr, j, self.k[j] * zz**1.5))
                            events.append((tr, j, 3))
                t_lim = min(t_term, t_new)
                while isamp < st.size and st[isamp] <= t_lim:
                    if sol is None:
                        sol = solver.dense_output()
                    samples[isamp] = sol(st[isamp]) if st[isamp] < t_new else y_new.copy()
                    isamp += 1
                if term:
                    tr = t_term
                    y = sol(tr)
                    t = tr
                    for tt, j, kind in term:
                        if tt <= tr * (1 + 1e-15) and kind in (4, 5):
                            unloaded[j] = kind == 4
                            events.append((tt, j, kind))
                        elif tt <= tr * (1 + 1e-15):
                            closed[j] = kind == 1
                            unloaded[j] = False
                            events.append((tt, j, kind))
                            # the first root's state is on its new side (crossing); a
                            # contact switched with it, a few ulps before its own root,
                            # is put there too: z < 0 open, z >= 0 closed
                            if kind == 2:
                                y[1 + j] = min(y[1 + j], -np.finfo(float).smallest_subnormal)
                            else:
                                y[1 + j] = max(y[1 + j], 0.0)
                            # a contact closed by an event opens with an event
                            armed[j] = kind == 1
                            zpeak[j] = 0.0
                    restart = True
                    break
                zpeak = np.maximum(zpeak, z1)
                armed |= closed & (zpeak > arm_frac * L)
                # unarmed closed contact now clearly separated: switch to open (force 0 anyway)
                conv = closed & (~armed) & (z1 < -gap_frac * L)
                if conv.any():
                    closed = closed & ~conv
                    y = y_new.copy()
                    t = t_new
                    restart = True
                    break
            if not restart:
                # reached t_bound
                t = solver.t
                y = solver.y.copy()
                break
            # end condition (no gravity): all contacts unloaded/open & separating
            z = y[1 : n + 1]
            s = y[n + 1 : 2 * n + 1]
            separating = np.all(s[1:] <= 0) and (s[0] <= 0 or not self.wall)
            if self.g == 0 and np.all(z <= 1e-12 * L) and separating:
                ended = True
                break
            if t_end is not None and t >= t_end:
                break
        # free flight extrapolation for samples after end
        t_fin, y_fin = t, y.copy()
        if ended:
            while isamp < st.size:
                yy = y_fin.copy()
                yy[1 : n + 1] += y_fin[n + 1 : 2 * n + 1] * (st[isamp] - t_fin)
                samples[isamp] = yy
                isamp += 1
            if t_end is not None and t_end > t_fin:
                y_fin = y_fin.copy()
                y_fin[1 : n + 1] += y_fin[n + 1 : 2 * n + 1] * (t_end - t_fin)
                t_fin = t_end
        samp = (
            np.array([samples[i] for i in range(len(samples))])
            if samples
            else np.zeros((0, 2 * n + 1 + self.nd))
        )
        inconsistent = alternation_error(events)
        if inconsistent is not None:
            raise AssertionError(f"the oracle's own event list: {inconsistent}")
        E0 = self.energy(self.initial_y())
        return dict(
            t_end=t_fin,
            y_end=y_fin,
            v_end=self.velocities(y_fin),
            x_end=self.positions(y_fin),
            events=events,
            fmax=fmax,
            ended=ended,
            nsteps=nsteps,
            samples=samp,
            energy_err=(self.energy(y_fin) - E0) / E0,
            J=y_fin[0],
            dissipated=y_fin[2 * n + 1 :].copy(),
            momentum_err=(
                np.sum(self.m * self.velocities(y_fin))
                - np.sum(self.m * self.v_init)
                - y_fin[0]
                + (self.g * np.sum(self.m) * t_fin)
            )
            / (np.sum(self.m) * self.vref),
        )
