"""The clusters engine's Python side: :class:`ClusterEngine` keeps the arrays the
compiled scheduler works on, makes the pool's CVODE memories, and hands samples, events
and counters to the driver."""

from __future__ import annotations

import numpy as np

from ....model.system import initial_closed
from ...event_files import EventSpill, EventTable
from .. import direct, handle
from .boundaries import check_boundary, set_key
from .layout import (
    CHK_T,
    CI_A,
    CI_ALIVE,
    CI_B,
    F_ATOL_J,
    F_DRIFT,
    F_EPS_OPEN,
    F_EPS_SPEED,
    F_EPS_TRACK,
    F_EWT_PARAMS,
    F_GRAVITY,
    F_RTOL,
    F_SKIP_GAP,
    F_T_END,
    F_T_NOW,
    F_T_OUT,
    F_T_SAMPLE,
    FLUSH_EVENTS,
    I_FAILED_SLOT,
    I_FLAG,
    I_FREE_SLOT,
    I_INTERP,
    I_KEEP_STATES,
    I_LAST_STATUS,
    I_NEED,
    I_NES,
    I_NEV,
    I_REANCHORS,
    I_REINITS,
    I_RHS,
    I_STEPS,
    I_WALL_CLOSED,
    INF,
    NCF,
    NCHK,
    NCI,
    NEED_MEMORY,
    NF,
    NI,
    PAD,
    PAUSE,
    SAMPLE,
    TENT_LIST,
)
from .lifecycle import commit_all, make, pool_short, rhs_evals_alive
from .scheduler import run
from .state import assemble


class ClusterEngine:
    """The ``"clusters"`` backend's state and its Python side (module docstring).

    Parameters
    ----------
    system : System
        The resolved chain.
    rtol : float
        CVODE's relative tolerance.
    atol_j, atol_z, atol_v : float
        CVODE's absolute tolerances of the wall impulse (N s), overlaps (m) and
        velocities (m/s); ``atol_z`` is also the opening threshold.
    max_order : int
        Largest order of the method.
    t_end : float
        Where the run stops, s.
    t_out : float
        The far target handed to every CVODE step (it sets the first step after each
        restart, as in the direct backend).
    max_events : int
        :meth:`advance` returns (PAUSE) once more events than this are logged.
    keep_states : bool
        Keep the whole chain's state at every event (:meth:`event_states`).
    method : {"Adams", "BDF"}
        Every cluster's CVODE method.
    nonlinear_solver : {"fixedpoint", "newton"}
        Every cluster's corrector iteration: fixed point, or Newton with the direct
        backend's band linear solver (the grains a padded memory holds beyond its
        cluster's are open and out of the norm: their Jacobian columns are harmless).
    event_folder : str or Path, optional
        Keep the events in files in a temporary folder made there
        (:class:`~hertzode.integrate.event_files.EventSpill`), not in memory:
        :meth:`event_table` then sorts a long table there.  :meth:`close` removes the
        folder, unless :attr:`event_files` holds the table.
    """

    #: Rows of the compiled scheduler's event buffer, at least (8 N for longer chains);
    #: it hands them over when nearly full
    EVENT_ROWS = 1 << 16

    #: A contact between clusters whose overlap the speed bounds keep below minus this
    #: (m) is not searched for its closing after a step (:mod:`~.boundaries`); infinite:
    #: searched after every step
    SKIP_GAP = 1e-10

    #: Rows of the compiled scheduler's buffer of states at events, at most (it hands
    #: them over when full); fewer for long chains, to keep the buffer near 16 MiB
    STATE_ROWS = 4096

    def __init__(
        self, system, *, rtol, atol_j, atol_z, atol_v, max_order, t_end, t_out, max_events,
        keep_states=False, method="Adams", nonlinear_solver="fixedpoint", event_folder=None,
    ):  # fmt: skip
        self.system = system
        self.method, self.nonlinear_solver = method, nonlinear_solver
        n = self.n = system.n
        self.rtol, self.atol_j, self.atol_z, self.atol_v = rtol, atol_j, atol_z, atol_v
        self.max_order = max_order
        self.max_events = max_events
        # the direct stepper's fast paths: the fused prediction for Adams only, the
        # eight-sum norm and the fused iteration for fixed point only
        fixed_point = nonlinear_solver == "fixedpoint"
        self._fast = {
            "fused_prediction": method == "Adams" and direct.fused_prediction_ok(),
            "fast_error_weights": direct.fast_error_weights_ok(),
            "fused_scale_add": direct.fused_scale_add_ok(),
            "fast_scale": direct.fast_scale_ok(),
            "fused_fixed_point": fixed_point and direct.fused_fixed_point_ok(),
            "fast_norm": fixed_point and direct.fast_norm_ok(),
        }
        self.solvers = []  # every DirectCVODE of the pool, kept alive here
        slots = n + 8
        self.pm = np.zeros((16, handle.NH), dtype=np.uint64)  # the pool's handles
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
        self.checked = np.full((NCHK, n + 1), -1.0)  # (boundaries.check_boundary)
        self.checked[CHK_T] = 0.0
        self.armed_max = np.zeros(n, dtype=np.int8)
        self.zprev = np.zeros((2, n))
        #: closing speeds (rows 0, 1) and their rates (rows 2, 3) at the ends of each
        #: cluster's last two steps, by the parity of its steps (``CI_PAR``)
        self.sprev = np.zeros((4, n))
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
        self.fl[F_SKIP_GAP] = self.SKIP_GAP
        self.fl[F_GRAVITY] = system.gravity
        # under gravity velocity anchors follow the motion, as on the direct backend
        self.fl[F_DRIFT] = system.v_ref if system.gravity > 0.0 else INF
        cap = max(self.EVENT_ROWS, 8 * n)
        self.ev = [np.zeros(cap), np.zeros(cap, dtype=np.int64), np.zeros(cap, dtype=np.int64),
                   np.zeros(cap)]  # fmt: skip
        # the events handed over: chunks in memory, or in the files of a spill
        self.events: list[tuple[np.ndarray, ...]] = []
        self.spill = None if event_folder is None else EventSpill(event_folder)
        self.event_files: EventTable | None = None  # the sorted table, if in files
        self._flushed = 0
        # the states at events: the compiled buffer, its rows handed over so far, and the
        # force maxima waiting for theirs (an indexed heap of contacts)
        rows = max(16, min(self.STATE_ROWS, (1 << 21) // (2 * n + 1))) if keep_states else 0
        self.es = [np.zeros((rows, 2 * n + 1)), np.zeros(rows), np.zeros(rows, dtype=np.int64),
                   np.zeros(rows, dtype=np.int64)]  # fmt: skip
        self.kept_states: list[tuple[np.ndarray, ...]] = []
        self.ints[I_KEEP_STATES] = int(keep_states)
        self.mheap = [np.full(n, INF), np.zeros(n, dtype=np.int64), np.full(n, -1, dtype=np.int64),
                      np.zeros(1, dtype=np.int64)]  # fmt: skip
        # the clusters at t = 0: runs of grains joined by closed contacts
        closed = initial_closed(system)
        self.ints[I_WALL_CLOSED] = int(closed[0])
        self.armed_max[:] = 0
        firsts = [0] + [i for i in range(1, n) if not closed[i]]
        for k, a in enumerate(firsts):
            b = (firsts[k + 1] - 1) if k + 1 < len(firsts) else n - 1
            if b > a or a == 0:
                while pool_short(self.pm, self.pool_head, self.pool_next, b - a + 1, 1, -1,
                                  self.ints):  # fmt: skip
                    self.add_memory(int(self.ints[I_NEED]))
            # (displacements are measured from t = 0)
            make(self.pm, self.ci, self.cf, a, b, 0.0, 0.0, 0.0, self.Z0[a + 1 : b + 1].copy(),
                  self.V0[a : b + 1].copy(), self.Z0[0], 0.0, self.owner, self.zprev, self.sprev,
                  self.M, self.K, self.pool_head, self.pool_next, self.free_slots, self.ints,
                  self.fl)  # fmt: skip
        for s in np.nonzero(self.ci[:, CI_ALIVE])[0]:
            set_key(self.cf, self.ci, self.key, self.heap, self.pos, self.hn, int(s), t_end)
        for c in range(1, n):
            if not closed[c]:
                check_boundary(self.pm, self.ci, self.cf, self.key, self.heap, self.pos,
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
            params, n_state, method=self.method, rtol=self.rtol, atol=atol, t0=0.0,
            y0=np.zeros(n_state), nonlinear_solver=self.nonlinear_solver,
            max_order=self.max_order,
            **self._fast,
        )  # fmt: skip
        if cv.zn_data.size != self.max_order + 1:
            cv.close()
            raise RuntimeError(
                "backend 'clusters' needs CVODE's Nordsieck vectors, which this SUNDIALS "
                "build does not clone from hertzode's N_Vector"
            )
        cv.set_max_steps(100_000_000)
        self.fl[F_EWT_PARAMS] = float(cv.fast_ewt)
        self.solvers.append(cv)
        m = len(self.solvers) - 1
        if m >= self.pm.shape[0]:
            self.pm = np.concatenate([self.pm, np.zeros_like(self.pm)])
            self.pool_next = np.concatenate([self.pool_next, np.full(self.pool_next.size, -1)])
        self.pm[m] = cv.handle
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
            status = run(
                self.pm, self.pool_head, self.pool_next, self.ci, self.cf, self.key, self.heap,
                self.pos, self.hn, self.free_slots, self.owner, self.checked, self.armed_max,
                self.zprev, self.sprev, self.hitf, self.tent_t, self.tent_f, self.tent_n,
                self.M, self.K, self.Z0, self.V0, self.scratch, self.scratch2, self.vbuf,
                self.zbuf, self.tbuf, self.hq, self.ints, self.fl, *self.ev, *self.es,
                *self.mheap,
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
        """Take the events (and states at events) the compiled buffers hold."""
        k = int(self.ints[I_NEV])
        if self.spill is not None:
            self.spill.take(*(a[:k] for a in self.ev))
        else:
            self.events.append(tuple(a[:k].copy() for a in self.ev))
        self._flushed += k
        self.ints[I_NEV] = 0
        if self.spill is not None:  # (an interrupt there leaves the run buffered)
            self.spill.write_full()
        k = int(self.ints[I_NES])
        if k:
            self.kept_states.append(tuple(a[:k].copy() for a in self.es))
            self.ints[I_NES] = 0

    def state(self, t: float) -> np.ndarray:
        """The whole chain's state at ``t``, shape (2 N + 1,), hertzode's layout; ``t``
        must be a time every cluster has reached (a sample time, an event, the end)."""
        y = np.empty(2 * self.n + 1)
        assemble(self.pm, self.ci, self.cf, self.owner, t, self.V0, self.Z0, self.scratch,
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
        return self._flushed + int(self.ints[I_NEV])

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
        (times, contacts, kinds, forces), shape (n_events,) each.

        With an event folder, once more events came than one run of the spill holds
        (:data:`EventSpill.RUN_EVENTS <hertzode.integrate.event_files.EventSpill.RUN_EVENTS>`),
        the table is sorted out of memory into files, :attr:`event_files`, and these
        are read-only memory maps of them: the same bit for bit as the table held in
        memory.
        """
        commit_all(self.ci, t_limit, self.tent_t, self.tent_f, self.tent_n, self.armed_max,
                    *self.ev, self.ints)  # fmt: skip
        self.flush_events()
        if self.spill is not None:
            if not self.spill.spilled:
                return self.spill.memory_table(t_limit)
            self.event_files = self.spill.sorted_table(t_limit)
            return self.event_files.memmaps()
        t, c, k, f = (np.concatenate(x) for x in zip(*self.events, strict=True))
        keep = t <= t_limit
        t, c, k, f = t[keep], c[keep], k[keep], f[keep]
        order = np.lexsort((c, t))  # by time, then contact (the direct backend's ties)
        return t[order], c[order], k[order], f[order]

    def event_states(self, times, contacts, kinds) -> np.ndarray:
        """The chain's states at the events ``times``, ``contacts``, ``kinds`` (an event
        table of :meth:`event_table`), shape (n_events, 2 N + 1), hertzode's layout; NaN
        for an event whose state was not taken (a run cut short before its time was
        reached by every cluster)."""
        self.flush_events()
        found = {}
        for y, t, c, k in self.kept_states:
            for r in range(t.size):
                found[(float(t[r]), int(c[r]), int(k[r]))] = y[r]
        out = np.full((len(times), 2 * self.n + 1), np.nan)
        for r, key in enumerate(zip(times.tolist(), contacts.tolist(), kinds.tolist(),
                                    strict=True)):  # fmt: skip
            y = found.get(key)
            if y is not None:
                out[r] = y
        return out

    def counters(self) -> dict:
        out = {
            "steps": int(self.ints[I_STEPS]),
            "rhs_calls": int(self.ints[I_RHS]) + int(rhs_evals_alive(self.pm, self.ci)),
            "restarts": int(self.ints[I_REINITS]),
            "interpolations": int(self.ints[I_INTERP]),
            "cvode_memories": len(self.solvers),
        }
        if self.system.gravity > 0.0:
            out["reanchors"] = int(self.ints[I_REANCHORS])
        return out

    def close(self) -> None:
        """Free the CVODE memories and the event files (not :attr:`event_files`: its
        :meth:`~hertzode.integrate.event_files.EventTable.close` removes it)."""
        for cv in self.solvers:
            cv.close()
        self.solvers.clear()
        if self.spill is not None:
            self.spill.close()
