"""A prototype, not part of hertzode: one CVODE per cluster of grains (README, "What does
not work yet", long chains).

Run from the repository root::

    python benchmarks/cluster_prototype.py 200 0.0065 ref   # 200 grains, and hertzode beside
    python benchmarks/cluster_prototype.py 2000 0.05        # about 4.5 minutes

A *cluster* is a run of grains joined by closed contacts.  Each has its own CVODE (the
same compiled right-hand side and tolerances as hertzode's direct backend), with every
contact force k max(z,0)^(3/2) inside it; a cluster is split where a contact inside it
opens (only to save work: the motion is the same) and two are joined where the contact
between them closes (overlap above ``EPS_CLOSE``, found on both solvers' interpolants).
The cluster with the lowest time is stepped first, so each solver's last step covers the
time its neighbour has reached: no closing between clusters is missed or taken out of
order.  Single free grains move in closed form.  No gravity, no force maxima, no samples;
the scheduler is Python (one call per step), so only the time inside CVODE says what a
compiled one would cost.  It prints steps and CVODE time by cluster size and, with a
third argument, the largest final-velocity difference from hertzode's run to the same
end time.
"""

import ctypes
import heapq
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from work_precision import chain_case

from hertzode._cvode_direct import (
    CV_ONE_STEP,
    DirectCVODE,
    fused_prediction_ok,
    pack_params,
)
from hertzode.model import build_system, time_cap
from hertzode.reference import tolerances

INF = math.inf
#: a closing between clusters needs this overlap (m): above the rounding of positions
EPS_CLOSE = 1e-15


class Chain:
    def __init__(self, system, case):
        self.M = system.mass
        self.K = system.stiffness
        self.Z0 = system.overlap0.copy()
        self.V0 = system.velocity0.copy()
        self.n = system.n
        r, az, av, aj = tolerances(system, case.reference)
        self.rtol, self.az, self.av, self.aj = r, az, av, aj
        self.eps = az
        self.fused = fused_prediction_ok()
        self.t_out = time_cap(system)


class Block:
    seq = 0

    def __init__(self, ch, a, b, t0, d_first, z_int, v, wall_z=0.0):
        Block.seq += 1
        self.id = Block.seq
        self.ch, self.a, self.b, self.t0 = ch, a, b, t0
        self.d_first0 = d_first
        self.v0 = np.array(v, dtype=float)
        self.alive = True
        self.pending = []  # (t, kind, data)
        self.steps = 0
        self.cvode_seconds = 0.0
        n = b - a + 1
        self.nn = n
        self.free = n == 1 and a > 0
        self.t = t0
        self.s = t0
        if self.free:
            self.vel = float(v[0])
            return
        y = np.zeros(2 * n + 1)
        y[1] = wall_z if a == 0 else 0.0
        y[3::2] = z_int
        self.y1_0 = y[1]
        closed = np.ones(n)
        if a > 0:
            closed[0] = 0.0
        params = pack_params(ch.M[a : b + 1], ch.K[a : b + 1], closed, self.v0, 0.0)
        atol = np.empty(2 * n + 1)
        atol[0] = ch.aj
        atol[1::2] = ch.az
        atol[2::2] = ch.av
        self.cv = DirectCVODE(
            params, 2 * n + 1, method="Adams", rtol=ch.rtol, atol=atol, t0=t0, y0=y,
            nonlinear_solver="fixedpoint", max_order=8, fused_prediction=ch.fused,
            fast_norm=True,
        )  # fmt: skip
        self.cv.lib["CVodeSetMaxNumSteps"](self.cv.mem, 100_000_000)
        self.y0 = y.copy()
        self.yprev = y.copy()
        self.armed = np.asarray(z_int) > ch.eps
        self.tret = ctypes.c_double()

    # ------------------------------------------------------------- state
    def state(self, t):
        if t == self.t:
            return self.cv.y_view.copy() if self.steps else self.y0.copy()
        return self.cv.interp(t)

    def first_disp(self, t, y=None):
        if self.free:
            return self.d_first0 + self.vel * (t - self.t0)
        if y is None:
            y = self.state(t)
        if self.a == 0:
            return -(y[1] - self.ch.Z0[0])
        return self.d_first0 - (y[1] - self.y1_0)

    def disp_of(self, t, y, k):
        """displacement of grain a + k."""
        d = self.first_disp(t, y)
        if k == 0:
            return d
        a = self.a
        return d - float((y[3 : 2 * k + 2 : 2] - self.ch.Z0[a + 1 : a + k + 1]).sum())

    def last_disp(self, t, y=None):
        if self.free:
            return self.first_disp(t)
        if y is None:
            y = self.state(t)
        return self.disp_of(t, y, self.nn - 1)

    def last_vel(self, t, y=None):
        if self.free:
            return self.vel
        if y is None:
            y = self.state(t)
        return self.v0[-1] + y[-1]

    def first_vel(self, t, y=None):
        if self.free:
            return self.vel
        if y is None:
            y = self.state(t)
        return self.v0[0] + y[2]

    def velocities(self, t, y=None):
        if self.free:
            return np.array([self.vel])
        if y is None:
            y = self.state(t)
        return self.v0 + y[2::2]

    def step(self):
        t0 = time.perf_counter()
        f = self.cv.lib["CVode"](
            self.cv.mem, self.ch.t_out, self.cv.y, ctypes.byref(self.tret), CV_ONE_STEP
        )
        self.cvode_seconds += time.perf_counter() - t0
        if f < 0:
            raise RuntimeError(f"CVode flag {f} in block {self.a}..{self.b} at {self.t}")
        self.s = self.t
        self.t = self.tret.value
        self.steps += 1


class Scheduler:
    def __init__(self, case, t_end):
        system = build_system(case)
        self.ch = ch = Chain(system, case)
        self.t_end = t_end
        n = ch.n
        b = Block(ch, 0, n - 1, 0.0, 0.0, ch.Z0[1:], ch.V0, wall_z=ch.Z0[0])
        self.blocks = {b.id: b}
        self.owner = np.full(n, b.id)  # block of each grain
        self.checked = np.zeros(n + 1)  # boundary c: between grains c-1 and c
        self.heap = []
        self.hseq = 0
        self.push(b)
        self.events = []
        self.stats = []  # (size, steps, cvode seconds) of finished blocks
        self.creations = 0
        self.tally = {}

    def key(self, b):
        k = b.t if (not b.free and b.t < self.t_end) else INF
        for e in b.pending:
            k = min(k, e[0])
        return k

    def push(self, b):
        k = self.key(b)
        if k < INF:
            self.hseq += 1
            heapq.heappush(self.heap, (k, self.hseq, b.id, "block", None))

    def left(self, b):
        return self.blocks[self.owner[b.a - 1]] if b.a > 0 else None

    def right(self, b):
        return self.blocks[self.owner[b.b + 1]] if b.b + 1 < self.ch.n else None

    # ----------------------------------------------------------- boundaries
    def gap_overlap(self, c, t, L, R, yL=None, yR=None):
        """overlap of contact c (between L's last and R's first grain) at t."""
        dL = L.last_disp(t, yL)
        dR = R.first_disp(t, yR)
        return self.ch.Z0[c] - (dR - dL)

    def check_boundary(self, c, L, R):
        lo = self.checked[c]
        hi = min(L.t if not L.free else INF, R.t if not R.free else INF, self.t_end)
        if L.free and R.free:
            # analytic: z(t) = z(lo) + (vL - vR)(t - lo)
            z = self.gap_overlap(c, lo, L, R)
            rate = L.vel - R.vel
            if rate > 0 and z < EPS_CLOSE:
                tc = max(lo, lo + (EPS_CLOSE - z) / rate)
                if tc < self.t_end:
                    L.pending.append((tc, "close", (c, L.id, R.id)))
                    self.push(L)
            return
        if hi <= lo:
            return
        z_hi = self.gap_overlap(c, hi, L, R)
        if z_hi < EPS_CLOSE:
            self.checked[c] = hi
            return
        # closing in [lo, hi]: bisection on both interpolants
        a, b = lo, hi
        for _ in range(200):
            m = 0.5 * (a + b)
            if m <= a or m >= b:
                break
            if self.gap_overlap(c, m, L, R) < EPS_CLOSE:
                a = m
            else:
                b = m
        holder = L if not L.free else R
        holder.pending.append((b, "close", (c, L.id, R.id)))
        self.push(holder)

    def check_neighbours(self, b):
        L = self.left(b)
        if L is not None:
            self.check_boundary(b.a, L, b)
        R = self.right(b)
        if R is not None:
            self.check_boundary(b.b + 1, b, R)

    # ----------------------------------------------------------- events
    def retire(self, b):
        b.alive = False
        self.stats.append((b.nn, b.steps, b.cvode_seconds, b.free))
        del self.blocks[b.id]
        if not b.free:
            b.cv.close()

    def make(self, a, bb, t, d_first, z_int, v, wall_z=0.0):
        nb = Block(self.ch, a, bb, t, d_first, z_int, v, wall_z)
        self.creations += 1
        self.blocks[nb.id] = nb
        self.owner[a : bb + 1] = nb.id
        return nb

    def block_pieces(self, blk, t, y):
        """(a, b, d_first, z_int, v, wall_z) of block blk at t."""
        if blk.free:
            return blk.a, blk.b, blk.first_disp(t), np.zeros(0), np.array([blk.vel]), 0.0
        return (
            blk.a, blk.b, blk.first_disp(t, y), y[3::2].copy(), blk.v0 + y[2::2],
            y[1] if blk.a == 0 else 0.0,
        )  # fmt: skip

    def split(self, blk, t, j):
        """opening of internal contact j (grains j-1 | j) at t."""
        y = blk.state(t)
        a, b = blk.a, blk.b
        k = j - a  # grain index of j within block
        self.count("split", blk.nn, min(k, b - j + 1))
        v = blk.v0 + y[2::2]
        z_int = y[3::2]
        dA = blk.first_disp(t, y)
        dJ = blk.disp_of(t, y, k)
        wall_z = y[1] if a == 0 else 0.0
        self.retire(blk)
        L = self.make(a, j - 1, t, dA, z_int[: k - 1], v[:k], wall_z)
        R = self.make(j, b, t, dJ, z_int[k:], v[k:])
        self.checked[j] = t
        self.events.append((t, j, 2))
        for nb in (L, R):
            self.push(nb)
        # neighbouring boundaries keep their checks (the physics is unchanged)
        self.after_create(L)
        self.after_create(R)

    def merge(self, t, c, L, R):
        yL = None if L.free else L.state(t)
        yR = None if R.free else R.state(t)
        aL, _, dL, zL, vL, wz = self.block_pieces(L, t, yL)
        _, bR, _, zR, vR, _ = self.block_pieces(R, t, yR)
        zc = self.gap_overlap(c, t, L, R, yL, yR)
        self.count("merge", L.nn + R.nn, min(L.nn, R.nn))
        self.retire(L)
        self.retire(R)
        M = self.make(aL, bR, t, dL, np.concatenate([zL, [zc], zR]), np.concatenate([vL, vR]), wz)
        # outer boundaries: the old blocks' trajectories after t are not the motion
        if aL > 0:
            self.checked[aL] = min(self.checked[aL], t)
        if bR + 1 < self.ch.n:
            self.checked[bR + 1] = min(self.checked[bR + 1], t)
        self.events.append((t, c, 1))
        self.push(M)
        self.after_create(M)

    def count(self, kind, size, smaller):
        """Tally an event by kind, size of the cluster it restarts, and of its smaller part."""
        big = "large" if size >= 1000 else "small"
        key = (kind, big, "piece<10" if smaller < 10 else "piece>=10")
        self.tally[key] = self.tally.get(key, 0) + 1

    def after_create(self, nb):
        # free grains: analytic pair closings with free neighbours
        if nb.free:
            self.check_neighbours(nb)
        else:
            Lb, Rb = self.left(nb), self.right(nb)
            if Lb is not None and Lb.free:
                self.check_boundary(nb.a, Lb, nb)
            if Rb is not None and Rb.free:
                self.check_boundary(nb.b + 1, nb, Rb)

    def after_step(self, blk):
        # internal openings: armed contact whose overlap went below 0
        y = blk.cv.y_view
        z = y[3::2]
        hits = np.nonzero(blk.armed & (z < 0))[0]
        blk.armed |= z > self.ch.eps
        if hits.size:
            # locate the earliest: bisection per hit
            best = (INF, -1)
            for h in hits:
                a, b = blk.s, blk.t
                row = 3 + 2 * h
                for _ in range(200):
                    m = 0.5 * (a + b)
                    if m <= a or m >= b:
                        break
                    if blk.cv.interp(m)[row] > 0:
                        a = m
                    else:
                        b = m
                if b < best[0]:
                    best = (b, blk.a + 1 + h)
            if best[0] < self.t_end:
                blk.pending.append((best[0], "open", (best[1],)))
                blk.armed[best[1] - blk.a - 1] = False
        self.check_neighbours(blk)

    def run(self):
        last = time.perf_counter()
        nsteps = 0
        while self.heap:
            now = time.perf_counter()
            if now - last > 10:
                last = now
                sizes = sorted(b.nn for b in self.blocks.values() if not b.free)
                print(
                    f"  t={self.heap[0][0]:.6g} blocks={len(self.blocks)} "
                    f"cvode-blocks={len(sizes)} "
                    f"largest={sizes[-3:]} steps={nsteps} events={len(self.events)}",
                    flush=True,
                )
            k, _, bid, _, _ = heapq.heappop(self.heap)
            blk = self.blocks.get(bid)
            if blk is None or not blk.alive or self.key(blk) != k:
                continue
            if k >= self.t_end:
                continue
            # the earliest pending event, if due
            ev = min(blk.pending, default=None)
            if ev is not None and ev[0] <= k:
                blk.pending.remove(ev)
                t, kind, data = ev
                if kind == "open":
                    self.split(blk, t, data[0])
                else:
                    c, lid, rid = data
                    L, R = self.blocks.get(lid), self.blocks.get(rid)
                    if L is None or R is None:
                        self.push(blk)
                        continue
                    self.merge(t, c, L, R)
                continue
            blk.step()
            nsteps += 1
            self.after_step(blk)
            self.push(blk)
        # final velocities at t_end
        v = np.empty(self.ch.n)
        for blk in list(self.blocks.values()):
            if blk.free:
                v[blk.a] = blk.vel
            else:
                y = blk.state(self.t_end) if blk.steps else blk.y0
                v[blk.a : blk.b + 1] = blk.v0 + y[2::2]
            self.stats.append((blk.nn, blk.steps, blk.cvode_seconds, blk.free))
        return v


def main():
    n = int(sys.argv[1])
    t_end = float(sys.argv[2])
    case = chain_case(n, end=t_end)
    s = Scheduler(case, t_end)
    t0 = time.perf_counter()
    v = s.run()
    wall = time.perf_counter() - t0
    st = np.array([(a, b, c) for a, b, c, _ in s.stats])
    steps = st[:, 1].sum()
    grain_steps = (st[:, 0] * st[:, 1]).sum()
    print(
        f"N={n} T={t_end}: wall {wall:.1f} s, CVode calls {st[:, 2].sum():.2f} s, "
        f"steps {int(steps)}, grain-steps {grain_steps:.3g}, blocks made {s.creations}, "
        f"events {len(s.events)}"
    )
    for key in sorted(s.tally):
        print(f"  {' '.join(key)}: {s.tally[key]}")
    for lo, hi in ((1, 10), (10, 50), (50, 200), (200, 1000), (1000, 10**9)):
        m = (st[:, 0] >= lo) & (st[:, 0] < hi)
        if m.any():
            print(
                f"  size {lo}-{hi - 1}: blocks {m.sum()}, steps {int(st[m, 1].sum())}, "
                f"CVode s {st[m, 2].sum():.2f}"
            )
    if len(sys.argv) > 3:
        from hertzode.reference import solve_reference

        ds = solve_reference(case)
        ref = ds.final_velocity.values
        print(
            "vs global reference: max |dv|/v0",
            np.abs(v - ref).max() / 0.1,
            "global steps",
            ds.attrs["count_steps"],
            "solve",
            ds.attrs["solve_seconds"],
        )


if __name__ == "__main__":
    main()
