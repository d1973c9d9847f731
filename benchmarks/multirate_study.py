"""A measured study of multirate stepping for the wall-side cluster: does it pay, and is
it as accurate as one CVODE for the whole chain?

    python benchmarks/multirate_study.py [--n 300] [--t1 4e-3] [--bulk 150 200 240]
        [--front 16 32] [--start-backend direct] [--windows 3e-5 3e-4] [--correct]
        [--json benchmarks/results/multirate.json]

(``--front F``: split F grains before the end of the wall's cluster, instead of at the
contacts ``--bulk`` names; ``--start-backend``: the backend of the run to t1, for long
chains ``clusters``; ``--correct``: each split also with the front's drive corrected
after every bulk step, see :func:`coupled`.)

Long barely touching chains spend nearly all their time in the cluster at the wall,
whose CVODE takes the short steps its far end needs (where the compression front meets
the arriving grains, a contact opens or closes every few microseconds and the force
k max(z, 0)^(3/2) is not smooth there) on every one of its grains.  Here the chain is
split at contact B: the bulk (grains 1..B) and the front (grains B+1..N) each get a
CVODE of their own with CVODE's tolerances of the whole-chain run, coupled through the
force of contact B:

- the front leads: its contact B closes at the velocity of grain B taken from the
  bulk's predictor polynomial (the Nordsieck array of the bulk's last step, evaluated
  beyond its end: CVODE's own prediction for the next step); it steps until it is past
  the step the bulk will attempt next (``CVodeGetCurrentStep``), and stops at the end
  of the window (``CVodeSetStopTime``);
- the bulk follows: the force of contact B on grain B is k_B z_B^(3/2) with z_B read
  from the front's interpolant of the step holding t (a ring of the front's last steps).

The front keeps every contact's force as k max(z, 0)^(3/2) and is never restarted (no
event is acted on: the force is continuous there), so the study needs no event
handling; the bulk must not hold an opening (the interface is chosen away from them).
Both start from the state of the whole chain at ``--t1`` (open contacts there taken as
touching, the same for every run compared),
and are compared at ``t1 + window`` with the direct backend run from that same state at
rtol 1e-12 (CVODE's tolerances) and at rtol 1e-13 (the yardstick): the largest velocity
difference in units of v0, over all grains and over the bulk's.  The table prints the
steps of each CVODE beside the whole-chain run's.

Not a backend: a measurement of what one would gain (hertzode's ``clusters`` backend
does not step this way).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import tempfile
from pathlib import Path

import numba
import numpy as np
from numba import types

import hertzode.api as api
from hertzode.integrate.cvode import callbacks, handle
from hertzode.integrate.cvode.solver import DirectCVODE
from hertzode.integrate.cvode.sundials import lib, nvector_data
from hertzode.integrate.events import OPEN
from hertzode.io.cases import load_case
from hertzode.model import build_system
from hertzode.model.system import rhs

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "long" / "mono-steel-2000.toml"
V0 = 0.1  # m/s, the chain's speed (cases/long)

#: steps of the front the bulk can look back on, and the words of each: t, h, q, zn[0..12]
RING = 512
ENTRY = 16


@numba.njit(cache=True)
def _nordsieck_sum(p, base, t):
    """sum_j zn[j] s^j, s = (t - tn) / h, of an entry ``p[base:]`` = (tn, h, q, zn...)."""
    tn, h, q = p[base], p[base + 1], int(p[base + 2])
    s = (t - tn) / h
    y = 0.0
    for j in range(q, -1, -1):
        cj = 1.0
        for _ in range(j):
            cj *= s
        y += cj * p[base + 3 + j]
    return y


_RHS = types.intc(types.double, types.voidptr, types.voidptr, types.voidptr)


@numba.cfunc(_RHS, cache=True)
def bulk_rhs_c(t, y_nv, yp_nv, user):
    """The chain's right-hand side on grains 1..B, then the force of contact B (from the
    front's interpolant) on grain B.  Words after the block: k_B, entries written,
    evaluations beyond the front's time, unused, then the ring."""
    n = int(numba.carray(user, 1, dtype=np.float64)[0])
    x = 6 * n + 5
    p = numba.carray(user, x + 4 + RING * ENTRY, dtype=np.float64)
    y = numba.carray(nvector_data(y_nv), 2 * n + 1, dtype=np.float64)
    yp = numba.carray(nvector_data(yp_nv), 2 * n + 1, dtype=np.float64)
    rhs(t, y, yp, p[1 : 1 + n], p[1 + n : 1 + 2 * n], p[1 + 2 * n : 1 + 3 * n],
        p[1 + 3 * n : 1 + 4 * n], p[1 + 4 * n], p[1 : 1 + n], 0)  # fmt: skip
    count = int(p[x + 1])
    kept = min(count, RING)
    base = x + 4
    for r in range(kept):  # the newest step whose interval holds t
        b = x + 4 + ((count - 1 - r) % RING) * ENTRY
        base = b
        if p[b] - p[b + 1] <= t:
            if t > p[b]:
                p[x + 2] += 1.0
            break
    z = _nordsieck_sum(p, base, t)
    f = p[x] * z * math.sqrt(z) if z > 0.0 else 0.0
    yp[2 * n] -= f / p[n]
    return 0


@numba.cfunc(_RHS, cache=True)
def front_rhs_c(t, y_nv, yp_nv, user):
    """The chain's right-hand side on grains B+1..N, its contact 0 being contact B:
    closing at the velocity of grain B (anchor, then the bulk's predictor polynomial
    after the block)."""
    n = int(numba.carray(user, 1, dtype=np.float64)[0])
    x = 6 * n + 5
    p = numba.carray(user, x + 4 + ENTRY, dtype=np.float64)
    y = numba.carray(nvector_data(y_nv), 2 * n + 1, dtype=np.float64)
    yp = numba.carray(nvector_data(yp_nv), 2 * n + 1, dtype=np.float64)
    rhs(t, y, yp, p[1 : 1 + n], p[1 + n : 1 + 2 * n], p[1 + 2 * n : 1 + 3 * n],
        p[1 + 3 * n : 1 + 4 * n], p[1 + 4 * n], p[1 : 1 + n], 0)  # fmt: skip
    yp[1] += p[x] + _nordsieck_sum(p, x + 4, t)
    return 0


def _solver(rhs_c, mass, stiffness, anchor, overlaps, extra, tol):
    n = mass.size
    params = callbacks.pack_params(mass, stiffness, np.ones(n), anchor, 0.0)
    params = np.concatenate([params, np.zeros(extra)])
    rtol, atol_z, atol_v, atol_j = tol
    atol = np.empty(2 * n + 1)
    atol[0], atol[1::2], atol[2::2] = atol_j, atol_z, atol_v
    y0 = np.zeros(2 * n + 1)
    y0[1::2] = overlaps
    cv = DirectCVODE(params, 2 * n + 1, method="Adams", rtol=rtol, atol=atol, t0=0.0, y0=y0,
                     nonlinear_solver="fixedpoint", max_order=8, rhs=rhs_c)  # fmt: skip
    return cv, params


def _drive(words, t):
    """The front's drive (the bulk's predictor polynomial, ``words`` = tn, h, q, zn...)
    at the times ``t``: sum_j zn[j] s^j, s = (t - tn) / h."""
    return np.array([_nordsieck_sum(words, 0, ti) for ti in np.atleast_1d(t)])


#: Gauss-Legendre nodes and weights on [-1, 1] (exact for the polynomials of order <= 15)
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(8)


def _integral(f, a, b):
    """The integral of ``f`` (vectorised) over [a, b] by Gauss-Legendre."""
    if b <= a:
        return 0.0
    x = 0.5 * (b - a) * _NODES + 0.5 * (a + b)
    return 0.5 * (b - a) * float(np.dot(_WEIGHTS, f(x)))


def _missed(bulk_u, old, new, t_old, t_b, t_f):
    """What the front's overlap at contact B missed, m: the bulk's step (``bulk_u``) less
    the ``old`` prediction over [t_old, t_b], and the ``new`` prediction less the old
    over [t_b, t_f]."""
    dz = _integral(lambda t: bulk_u(t) - _drive(old, t), t_old, t_b)
    return dz + _integral(lambda t: _drive(new, t) - _drive(old, t), t_b, t_f)


def coupled(z, v, mass, stiffness, tol, b, window, correct=False):
    """Bulk and front from overlaps ``z`` and velocities ``v`` (+ away from the wall) to
    ``window``; (velocities there, bulk steps, front steps, evaluations beyond the front).

    With ``correct``, after each bulk step the front's overlap at contact B is shifted
    (:meth:`DirectCVODE.shift_state`: CVODE's history kept) by the integral of what the
    drive it was given missed: the bulk's step (its interpolant) less the prediction over
    the step, and the new prediction less the old from the step's end to the front's
    time; the ring's later entries move with it."""
    n = mass.size
    nf = n - b
    bulk, pb = _solver(bulk_rhs_c, mass[:b], stiffness[:b], v[:b], z[:b], 4 + RING * ENTRY, tol)
    front, pf = _solver(front_rhs_c, mass[b:], stiffness[b:], v[b:], z[b:], 4 + ENTRY, tol)
    xb, xf = 6 * b + 5, 6 * nf + 5
    pb[xb], pf[xf] = stiffness[b], v[b - 1]
    # before the front's first step: z_B to first order (the bulk's first step is tiny)
    pb[xb + 4 : xb + 9] = (0.0, 1.0, 1.0, z[b], v[b - 1] - v[b])
    pb[xb + 1] = 1.0
    sun = lib()
    h_next = ctypes.c_double()
    tb, hqb, tf, hqf = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
    out_f = np.zeros(2 * nf + 1)
    steps_b = steps_f = 0
    sun["CVodeSetStopTime"](front.mem, window)  # the front ends at the window
    row = 2 * b
    ub = np.zeros(2 * b + 1)
    shift = np.zeros(2 * nf + 1)

    def bulk_u(t):  # grain B's velocity state on the bulk's last step
        out = np.empty(np.size(t))
        for i, ti in enumerate(np.atleast_1d(t)):
            handle.interp(bulk.handle, ti, tb[0], hqb[0], qb, row, row + 1, ub)
            out[i] = ub[row]
        return out

    try:
        flag, qb = handle.step(bulk.handle, 1.0, tb, hqb)
        steps_b += 1
        while tb[0] < window:
            if flag < 0:
                raise RuntimeError(f"the bulk's CVODE failed with flag {flag}")
            # the bulk's predictor polynomial of grain B's velocity, for the front
            old_drive = pf[xf + 4 : xf + 4 + ENTRY].copy()
            pf[xf + 4 : xf + 7] = (tb[0], hqb[0], qb)
            for j in range(qb + 1):
                pf[xf + 7 + j] = handle.nordsieck(bulk.handle, j, 2 * b + 1)[row]
            if correct and steps_b > 1:
                new_drive = pf[xf + 4 : xf + 4 + ENTRY]
                dz = _missed(bulk_u, old_drive, new_drive, tb[0] - hqb[0], tb[0], tf[0])
                shift[1] = -dz
                front.shift_state(shift)
                for r in range(min(int(pb[xb + 1]), RING)):
                    e = xb + 4 + r * ENTRY
                    if pb[e] > tb[0]:
                        pb[e + 3] += dz
            sun["CVodeGetCurrentStep"](bulk.mem, ctypes.byref(h_next))
            target = min(tb[0] + h_next.value, window)
            while tf[0] < target:
                flag_f, qf = handle.step(front.handle, 1.0, tf, hqf)
                if flag_f < 0:
                    raise RuntimeError(f"the front's CVODE failed with flag {flag_f}")
                steps_f += 1
                e = xb + 4 + (int(pb[xb + 1]) % RING) * ENTRY
                pb[e : e + 3] = (tf[0], hqf[0], qf)
                for j in range(qf + 1):
                    pb[e + 3 + j] = handle.nordsieck(front.handle, j, 2 * nf + 1)[1]
                pb[xb + 1] += 1.0
            flag, qb = handle.step(bulk.handle, 1.0, tb, hqb)
            steps_b += 1
        if correct:  # the last bulk step's share up to the window
            last = pf[xf + 4 : xf + 4 + ENTRY]
            shift[1] = -_missed(bulk_u, last, last, tb[0] - hqb[0], min(tb[0], window), 0.0)
            front.shift_state(shift)
        out_f[:] = front.y_view  # (the front stopped at the window)
        out_b = np.zeros(2 * b + 1)
        handle.interp(bulk.handle, window, tb[0], hqb[0], qb, 0, 2 * b + 1, out_b)
    finally:
        bulk.close()
        front.close()
    v_end = np.concatenate([v[:b] + out_b[2::2], v[b:] + out_f[2::2]])
    return v_end, steps_b, steps_f, int(pb[xb + 2])


def _case_text(n, body):
    text = CASE.read_text().replace("count = 2000", f"count = {n}")
    return text.split("[reference]")[0] + body


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=300)
    p.add_argument("--t1", type=float, default=4e-3)
    p.add_argument("--bulk", type=int, nargs="+", default=[150, 200, 240])
    p.add_argument("--front", type=int, nargs="+", help="grains of the wall's cluster in the front")
    p.add_argument(
        "--start-backend", default="direct", help="the run to t1 (long chains: clusters)"
    )
    p.add_argument("--correct", action="store_true", help="also with the drive corrected")
    p.add_argument("--windows", type=float, nargs="+", default=[3e-5, 3e-4])
    p.add_argument("--json", type=Path)
    a = p.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="hertzode-multirate-"))
    start = folder / "start.toml"
    start.write_text(
        _case_text(
            a.n,
            f"[time]\nend = {a.t1!r}\n[reference]\nrtol = 1e-12\n"
            f'backend = "{a.start_backend}"\n[output]\ntimes = [{a.t1!r}]\n',
        )
    )
    ds = api.solve_reference(load_case(start))
    z, v = ds["overlap"].values[-1], ds["velocity"].values[-1]
    z = np.concatenate([z[:1], np.maximum(z[1:], 0.0)])  # (open contacts: as touching)
    first_open = int(np.argmax(z[1:] <= 0.0)) + 1
    print(
        f"{a.n} grains, state at t1 = {a.t1:g} s: the wall's cluster ends at contact "
        f"{first_open}; open contacts taken as touching (overlap 0)"
    )
    splits = [first_open - f for f in a.front] if a.front else a.bulk
    rows = []
    for window in a.windows:
        runs = {}
        for rtol in ("1e-12", "1e-13"):
            path = folder / f"from-state-{rtol}.toml"
            path.write_text(
                _case_text(a.n, "").split("[initial]")[0]
                + f"[initial]\nvelocity = {[-float(x) for x in v]}\n"
                f"overlap = {[float(x) for x in z[1:]]}\nwall_overlap = {float(z[0])!r}\n"
                f'[time]\nend = {window!r}\n[reference]\nrtol = {rtol}\nbackend = "direct"\n'
                f"[output]\ntimes = [{window!r}]\n"
            )
            runs[rtol] = api.solve_reference(load_case(path))
        ref = runs["1e-13"]["velocity"].values[-1]
        mono = runs["1e-12"]
        attrs = mono.attrs
        tol = (attrs["cvode_rtol"], attrs["cvode_atol_overlap"], attrs["cvode_atol_velocity"],
               attrs["cvode_atol_impulse"])  # fmt: skip
        system = build_system(load_case(folder / "from-state-1e-12.toml"))
        mono_err = np.abs(mono["velocity"].values[-1] - ref) / V0
        opened = mono["event_contact"].values[mono["event_kind"].values == OPEN]
        for b, corrected in [
            (b, c) for b in splits for c in ((False, True) if a.correct else (False,))
        ]:
            try:
                v_end, sb, sf, beyond = coupled(
                    z, v, system.mass, system.stiffness, tol, b, window, correct=corrected
                )
            except RuntimeError:  # (a split holding an opening can make the bulk fail)
                v_end, sb, sf, beyond = np.full(a.n, np.nan), 0, 0, 0
            err = np.abs(v_end - ref) / V0
            rows.append({
                "window": window, "bulk": b, "corrected": corrected, "front": a.n - b,
                "steps_bulk": sb, "steps_front": sf, "steps_whole": int(attrs["count_steps"]),
                "error": float(err.max()), "error_bulk": float(err[:b].max()),
                "error_whole": float(mono_err.max()),
                "error_whole_bulk": float(mono_err[:b].max()), "beyond": beyond,
                "openings_in_bulk": int((opened <= b).sum()),
            })  # fmt: skip
    print(f"{'window s':>9} {'B':>4} {'corr':>4} {'bulk steps':>10} {'front steps':>11} "
          f"{'whole steps':>11} {'err':>8} {'err bulk':>8} {'whole err':>9} "
          f"{'whole bulk':>10} {'opened <= B':>11}")  # fmt: skip
    for r in rows:
        print(f"{r['window']:9.1e} {r['bulk']:4d} {'yes' if r['corrected'] else 'no':>4} "
              f"{r['steps_bulk']:10d} {r['steps_front']:11d} "
              f"{r['steps_whole']:11d} {r['error']:8.1e} {r['error_bulk']:8.1e} "
              f"{r['error_whole']:9.1e} {r['error_whole_bulk']:10.1e} "
              f"{r['openings_in_bulk']:11d}")  # fmt: skip
    print(
        "errors: max |v - v(rtol 1e-13)| / v0 over all grains (err) and grains 1..B (bulk), "
        "of the coupled pair and of one CVODE for the whole chain (whole); opened <= B: "
        "openings of contacts 1..B in the whole chain's run (the split holds none); nan: "
        "the bulk's CVODE failed; corr: the front's drive corrected after each bulk step"
    )
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
