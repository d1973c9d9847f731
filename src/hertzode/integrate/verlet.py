"""The paper's fixed-step velocity-Verlet (DEM) integrator, in numba, on the same model.

The scheme
----------
Standard kick-drift-kick velocity Verlet, as LAMMPS ``run_style verlet``::

    v += a dt/2;   x += v dt;   a = a(x);   v += a dt/2

with the forces of :func:`hertzode.model.contact.contact_force` and the stiffnesses of
:func:`hertzode.model.build_system`, so a difference from the reference measures the
integrator, not the physics.  Velocities are lab velocities, positive away from the
wall; gravity is the acceleration ``-g`` of every grain.  The default step is the
paper's dt = 1.0e-8 s.  It is second order: global errors O(dt^2).

Damped contacts
---------------
A damped contact's force k z^(3/2) + a z^p w needs a closing speed w at the new
positions, where velocity Verlet has only the half-step velocities.  Two choices
(``damping_velocity``):

* ``"half_step"`` (default): w from the half-step velocities v(t + dt/2), as LAMMPS,
  whose ``pair granular`` and ``fix wall/gran`` run between ``fix nve``'s two half
  kicks (``initial_integrate``: half kick and drift; forces; ``final_integrate``: half
  kick), so that hertzode's Verlet and LAMMPS agree to round-off.  w is then O(dt) off
  the closing speed at t + dt, and the damping term makes the scheme *first* order:
  the final velocities' error falls as dt, not dt^2 (measured in
  ``benchmarks/damped_verlet_order.py``; ``docs/guide/damped-verlet.rst``).
* ``"implicit"``: w from v(t + dt) itself.  The last half kick is then linear in the
  new velocities (the force is linear in w at fixed positions): a tridiagonal system per
  step, solved exactly.  That is the Stoermer-Verlet (Lobatto IIIA-IIIB) scheme for
  velocity-dependent forces, second order again; it costs about one more pass over
  the chain per step.

The forces at t = 0 take the initial closing speeds (LAMMPS's ``setup``).  Undamped,
both choices are the scheme above bit for bit.

Positions are kept as *displacements* ``d_i = x_i - x_i(0)`` from the initial centres
``x_1(0) = R_1 - z_0(0)``, ``x_{i+1}(0) = x_i(0) + R_i + R_{i+1} - z_i(0)``.  In exact
arithmetic this is the same scheme step for step; in floating point the overlaps
``z_0 = z_0(0) - d_1`` and ``z_i = z_i(0) - (d_{i+1} - d_i)`` carry the precision of
``d`` (about 1e-21 m for |d| ~ 1e-5 m) instead of that of absolute centres near 0.1 m
(about 1e-17 m, 1e-11 of the overlap scale), and ahead of the wave, where the grains
still move bit for bit alike, they are exactly zero.

Wall impulse
------------
``J`` accumulates the wall force by the trapezoid rule over each step,
``J += dt (F_w(t_n) + F_w(t_{n+1})) / 2``.  That is exactly Verlet's discrete momentum
balance, so ``sum m v(t) - sum m v(0) = J(t) - g t sum m`` holds to round-off.

Samples and events between steps
--------------------------------
Samples are interpolated between the two step ends by cubic Hermite polynomials:
overlaps from (z, dz/dt) and velocities from (v, dv/dt = a), the wall impulse from
(J, F_w).  Their interpolation error is O(dt^4), below the O(dt^2) error of the scheme,
so the sample times never change what is measured.

Contact events are located on the same interpolants, as roots of a cubic (Illinois
iteration to a few ulps in time), by the detector of :mod:`hertzode.integrate.step_events`
(which the LAMMPS import runs between dumped samples):

* *close*: an overlap crosses 0 upward; *open*: it crosses 0 downward;
* *force maximum*: the closing speed of a closed contact goes from > 0 to <= 0
  (contact 0: ``-v_1``); the force reported is the Hermite overlap's force there.

Threshold
---------
A contact's change is reported only once ``|z|`` has gone past a threshold ``eps`` on
the other side of zero (hysteresis); the time reported is that of the zero crossing.
So contacts whose overlap stays within ``+-eps`` (round-off around an exactly
touching pair, or the super-exponentially small precursor ahead of the wave) yield no
events.  ``eps = max(EVENT_THRESHOLD * L, 64 * 2.2e-16 * |d|)`` with L the chain's
overlap scale (:attr:`hertzode.model.System.length_scale`) and ``|d|`` the larger
displacement of the two grains:

* ``1e-12 L`` is far above the round-off of an overlap computed from displacements
  (a few ulps of ``d``, 1e-21-1e-19 m = 1e-15-1e-13 L for |d| = 1e-5-1e-3 m); the second
  term keeps eps 64 ulps above it in very long runs;
* a real contact change of overlap below 1e-12 L would need an approach speed below
  about (1e-12)^(5/4) v0 ~ 1e-15 v0, nine orders below the error of a Verlet run at
  dt = 1e-8 s (~1e-6 v0): nothing Verlet resolves is lost.

A force maximum is reported only if the overlap exceeds ``eps`` as well.

The end of a run
----------------
At a fixed end time (the last step shortened to land on it), or by itself when the
collision is over (gravity 0): every overlap <= 0, ``v_1 >= 0`` and velocities
non-decreasing away from the wall, checked after every step.  Samples after that end are
free flight, exact.  Openings that crossed zero but not yet ``-eps`` when the collision
is over are reported (the contacts can never close again) if their overlap had
exceeded ``eps``; at a fixed end time unconfirmed crossings are dropped.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable

import numpy as np

from ..model.params import Case
from ..model.system import (
    System,
    contact_scales,
    time_cap,
)
from .run import FreeFlight, RawRun, run_with_samples
from .step_events import (
    event_arrays,
)
from .verlet_kernel import (
    ENDED,
    EVENTS_FULL,
    HALF_STEP,
    IMPLICIT,
    SAMPLES_DONE,
    KernelState,
    advance_steps,
)

__all__ = [
    "DAMPING_VELOCITIES",
    "DEFAULT_DT",
    "EVENT_THRESHOLD",
    "MAX_DT_FRACTION",
    "VerletError",
    "check_damping_velocity",
    "check_dt",
    "integrate_verlet",
    "run_verlet",
]

#: The paper's step, s.
DEFAULT_DT = 1.0e-8

#: The velocities a damped contact's force takes (module docstring, "Damped contacts");
#: the first is the default, LAMMPS's.
DAMPING_VELOCITIES = ("half_step", "implicit")
_DAMPING_CODES = {"half_step": HALF_STEP, "implicit": IMPLICIT}

#: Event threshold relative to the overlap scale L (module docstring).
EVENT_THRESHOLD = 1e-12


#: Verlet's step must stay below this fraction of the shortest contact time scale T
#: (:func:`hertzode.model.contact_scales`; the chain's T = L / v0 for the grain
#: contacts of a mono-dispersed chain).  A contact is loaded and unloaded in about
#: 3 T, and a second-order step must resolve that: measured on 5 grains of the paper's
#: steel (rigid and steel walls, a light impurity), the final velocities are off by
#: 0.5-2 % of v0 at T/10, by 12-16 % at T/2, and at T grains pass through each other
#: or the wall and the collision never ends ("did not end by t = ...").
MAX_DT_FRACTION = 0.1


class VerletError(RuntimeError):
    """A Verlet run that did not finish (the collision did not end by the time cap)."""


def _check_dt(dt: float) -> float:
    try:
        v = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"`dt` must be a number, got {dt!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"`dt` must be finite and > 0, got {dt!r}")
    return v


def check_damping_velocity(damping_velocity: str) -> str:
    """``damping_velocity`` if it is one of :data:`DAMPING_VELOCITIES`.

    Raises
    ------
    ValueError
        Naming the field, the value and the choices.
    """
    if damping_velocity not in DAMPING_VELOCITIES:
        rule = " or ".join(repr(d) for d in DAMPING_VELOCITIES)
        raise ValueError(f"`damping_velocity` must be {rule}, got {damping_velocity!r}")
    return damping_velocity


def check_dt(dt: float, system: System) -> float:
    """``float(dt)`` if velocity Verlet can integrate ``system`` with that step.

    Raises
    ------
    ValueError
        Naming ``dt``, its value and the rule: finite, > 0 and below
        :data:`MAX_DT_FRACTION` of the shortest contact time scale T, printed.
    """
    v = _check_dt(dt)
    t_min, j = contact_scales(system).shortest_time
    if not v < MAX_DT_FRACTION * t_min:
        contact = "the wall contact" if j == 0 else f"the contact of grains {j} and {j + 1}"
        raise ValueError(
            f"`dt` must be < T/{1 / MAX_DT_FRACTION:g} = {MAX_DT_FRACTION * t_min:.3g} s, "
            f"where T = {t_min:.3g} s is the shortest contact time scale (5 m v0^2 / (4 k))"
            f"^(2/5) / v0, here of {contact}: a contact lasts about 3 T, and coarser steps "
            f"miss it (at dt = T grains pass through each other), got {float(dt)!r}"
        )
    return v


def integrate_verlet(
    system: System,
    dt: float = DEFAULT_DT,
    *,
    end_time: float | None,
    sample_times: np.ndarray | None = None,
    sample_interval: float | None = None,
    progress: Callable[[float, int, float | None], None] | None = None,
    chunk_steps: int | None = None,
    damping_velocity: str = "half_step",
) -> RawRun:
    """Integrate a chain collision with fixed-step velocity Verlet.

    Parameters
    ----------
    system : System
        The resolved chain (:func:`hertzode.model.build_system`).
    dt : float
        Step, s (finite, > 0).
    end_time : float or None
        End of the run, s; None: the end of the collision (gravity 0 only).
    sample_times : ndarray, shape (n_samples,), optional
        Increasing sample times, s (>= 0).
    sample_interval : float, optional
        Or: sample every ``sample_interval`` s from t = 0 until the end.
    progress : callable, optional
        Called as ``progress(t, n_events, end_time)`` after each chunk of steps.
    chunk_steps : int, optional
        Steps per kernel call (default about 4e6 / N): bounds the time between progress
        calls; memory is bounded by the sample and event buffers.
    damping_velocity : {"half_step", "implicit"}
        The velocities of a damped contact's closing speed (module docstring): v(t + dt/2)
        as LAMMPS (first order), or v(t + dt) solved per step (second order).  Without
        damping both are the same scheme.

    Returns
    -------
    RawRun
        Samples and end state in the model's state layout, the event table in time
        order, counters ``steps``, ``events``, ``kernel_calls``.

    Raises
    ------
    ValueError
        For a bad ``dt`` (:func:`check_dt`) or ``damping_velocity``, or a run under
        gravity without an end time.
    VerletError
        If the collision does not end by a generous time cap.
    """
    dt = check_dt(dt, system)
    if system.gravity > 0 and end_time is None:
        raise ValueError("a run under gravity needs an end time")
    damping_code = _DAMPING_CODES[check_damping_velocity(damping_velocity)]
    n = system.n
    b = KernelState(system)
    eps = EVENT_THRESHOLD * system.length_scale
    # the end test: 0 none (gravity), 1 grain 1 must leave the wall, 2 no wall
    check_end = 0 if system.gravity != 0.0 else (1 if system.wall else 2)
    if chunk_steps is None:
        chunk_steps = max(1000, 4_000_000 // n)

    # the steps: K full steps, then maybe one shortened step onto the end time
    if end_time is not None:
        k_float = end_time / dt
        k_full = math.floor(k_float * (1.0 + 1e-12))
        last_dt = end_time - k_full * dt
        if last_dt <= 1e-9 * dt:
            last_dt = 0.0
        k_total_cap = k_full
    else:
        k_total_cap = math.ceil(time_cap(system) / dt)
        last_dt = 0.0

    t_list: list[np.ndarray] = []
    y_list: list[np.ndarray] = []
    ev_parts: list[tuple[np.ndarray, ...]] = []
    ev_t, ev_c, ev_k, ev_f = event_arrays(4096 + 4 * n)
    n_events = 0

    # sample blocks
    block = 4096
    if sample_times is not None:
        all_times = np.asarray(sample_times, dtype=np.float64)
    else:
        all_times = None
    next_block_start = 0  # index into all_times, or k of the interval grid

    def next_block() -> tuple[np.ndarray, bool]:
        nonlocal next_block_start
        if all_times is not None:
            ts = all_times[next_block_start : next_block_start + block]
            next_block_start += ts.size
            return ts, next_block_start < all_times.size
        if sample_interval is not None:
            ts = sample_interval * np.arange(next_block_start, next_block_start + block)
            next_block_start += block
            return ts, True
        return np.empty(0), False

    ts_block, more = next_block()
    # a sample at t = 0 is the initial state
    y0 = b.state_vector(system, 0.0)
    i0 = 0
    while i0 < ts_block.size and ts_block[i0] <= 0.0:
        i0 += 1
    if i0:
        t_list.append(ts_block[:i0].copy())
        y_list.append(np.repeat(y0[None, :], i0, axis=0))
        ts_block = ts_block[i0:]
    ys_block = np.empty((ts_block.size, system.n_state))
    b.ints[2] = 0

    def flush_samples() -> None:
        taken = int(b.ints[2])
        if taken:
            t_list.append(ts_block[:taken].copy())
            y_list.append(ys_block[:taken].copy())

    def flush_events() -> None:
        nonlocal n_events
        m = int(b.ints[1])
        if m:
            ev_parts.append((ev_t[:m].copy(), ev_c[:m].copy(), ev_k[:m].copy(), ev_f[:m].copy()))
            n_events += m
        b.ints[1] = 0

    def runadvance_steps(t0: float, step: float, nsteps: int, more_samples: bool) -> int:
        b.ints[3] = 0
        return advance_steps(
            t0,
            step,
            nsteps,
            system.mass,
            system.stiffness,
            system.damping,
            system.damping_law,
            damping_code,
            system.overlap0,
            system.velocity0,
            system.gravity,
            check_end,
            eps,
            b.D,
            b.V,
            b.A,
            b.Z,
            b.S,
            b.W,
            b.J,
            b.force,
            b.state,
            b.pending,
            b.zpeak,
            ts_block,
            ys_block,
            more_samples,
            ev_t,
            ev_c,
            ev_k,
            ev_f,
            b.ints,
        )

    wall_clock = _time.perf_counter()
    k_done = 0
    calls = 0
    ended = False
    t_now = 0.0
    while True:
        todo = min(chunk_steps, k_total_cap - k_done)
        if todo <= 0:
            break
        status = runadvance_steps(k_done * dt, dt, todo, more)
        calls += 1
        k_done += int(b.ints[3])
        t_now = k_done * dt
        if status == EVENTS_FULL:
            flush_events()
        if status == SAMPLES_DONE:
            flush_samples()
            ts_block, more = next_block()
            ys_block = np.empty((ts_block.size, system.n_state))
            b.ints[2] = 0
        if status == ENDED:
            ended = True
            break
        if progress is not None:
            progress(t_now, n_events + int(b.ints[1]), end_time)
    if not ended and end_time is None:
        raise VerletError(
            f"the collision did not end by t = {float(t_now):.9g} s (no end time was given) "
            f"with dt = {dt:.6g} s; give `[time] end`, or a smaller `dt` if the grains "
            "passed through each other"
        )
    if not ended and last_dt > 0.0:
        runadvance_steps(k_done * dt, last_dt, 1, False)
        calls += 1
        k_done += 1
    t_end = end_time if (end_time is not None and not ended) else t_now
    y_end = b.state_vector(system, t_end)
    flush_samples()
    flush_events()
    solve_seconds = _time.perf_counter() - wall_clock

    # samples after the end of the collision: free flight, exact
    t_after = end_time
    if ended and t_after is None and all_times is not None and all_times.size:
        t_after = float(all_times[-1])
    if ended:
        flight = FreeFlight(system, t_end, y_end)
        taken_t = np.concatenate(t_list) if t_list else np.empty(0)
        last_taken = taken_t[-1] if taken_t.size else -np.inf
        rest: list[float] = []
        if all_times is not None:
            rest = [float(x) for x in all_times[all_times > last_taken]]
        elif sample_interval is not None and t_after is not None:
            k = math.floor(last_taken / sample_interval) + 1 if taken_t.size else 0
            while k * sample_interval <= t_after:
                rest.append(k * sample_interval)
                k += 1
        if rest:
            tr = np.array(rest)
            t_list.append(tr)
            y_list.append(flight.states(tr))
        if end_time is not None and end_time > t_end:
            y_end = flight(end_time)
            t_end = end_time
    if progress is not None:
        progress(t_end, n_events, end_time)

    if ev_parts:
        et = np.concatenate([e[0] for e in ev_parts])
        ec = np.concatenate([e[1] for e in ev_parts])
        ek = np.concatenate([e[2] for e in ev_parts])
        ef = np.concatenate([e[3] for e in ev_parts])
        order = np.lexsort((ec, et))
        et, ec, ek, ef = et[order], ec[order], ek[order], ef[order]
    else:
        et, ec, ek, ef = np.empty(0), np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0)
    t_s = np.concatenate(t_list) if t_list else np.empty(0)
    y_s = np.concatenate(y_list) if y_list else np.empty((0, system.n_state))
    return RawRun(
        t=t_s,
        y=y_s.reshape(t_s.size, system.n_state),
        event_time=et,
        event_contact=ec,
        event_kind=ek.astype(np.int8),
        event_force=ef,
        event_y=None,
        t_end=float(t_end),
        y_end=np.asarray(y_end, dtype=np.float64),
        collision_ended=ended,
        counters={"steps": k_done, "events": et.size, "kernel_calls": calls},
        solve_seconds=solve_seconds,
    )


def run_verlet(
    case: Case,
    system: System,
    dt: float = DEFAULT_DT,
    progress: Callable[[float, int, float | None], None] | None = None,
    damping_velocity: str = "half_step",
) -> RawRun:
    """Integrate a case with Verlet and the sampling of its ``[output]`` options.

    :func:`integrate_verlet` once or twice (:func:`hertzode.integrate.run.run_with_samples`:
    ``samples = n`` without an end time needs the collision's end first); the returned
    run's ``solver_attrs`` hold ``dt``, the scheme, the interpolation, the event
    threshold and the number of passes, and for a damped chain ``damping_velocity``.

    Raises
    ------
    ValueError
        For a ``dt`` Verlet cannot integrate the case with (:func:`check_dt`), before
        any step is taken, a bad ``damping_velocity``, or ``event_states``.
    VerletError
        If the collision does not end by the time cap.
    """
    if case.output.event_states:
        raise ValueError("`event_states` is not supported by the Verlet integrator")
    dt = check_dt(dt, system)
    check_damping_velocity(damping_velocity)

    def integrate(final: bool, *, expected_end, **when) -> RawRun:
        return integrate_verlet(
            system, dt, progress=progress, damping_velocity=damping_velocity, **when
        )

    raw = run_with_samples(case, integrate)
    raw.solver_attrs = {
        "dt": dt,
        "scheme": "velocity Verlet, kick-drift-kick (LAMMPS run_style verlet)",
        "interpolation": (
            "cubic Hermite between step ends: overlaps from (z, dz/dt), velocities "
            "from (v, a), wall impulse from (J, F_wall)"
        ),
        "event_threshold": EVENT_THRESHOLD * system.length_scale,
        "event_threshold_relative": EVENT_THRESHOLD,
        **raw.solver_attrs,
    }
    if system.damped:
        raw.solver_attrs["damping_velocity"] = damping_velocity
    return raw
